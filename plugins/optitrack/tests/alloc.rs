//! The optitrack source allocates nothing per step once streaming: 2 s of frames (NatNet
//! 4.1 by multicast and 3.0 by unicast, from the simulated Motive) stepped at 1 kHz on this
//! thread make no allocation on it.

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;
use supple_testing::allocations_on_this_thread as mine;

mod support;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::time::{Duration, Instant};
use supple_msgs::Time;
use supple_optitrack::server::{builtin_motion, Motion, Server, ServerConfig, ServerData};
use supple_plugin_api::StepIo;

#[test]
fn stepping_the_source_allocates_nothing_once_it_streams() {
    for (v, unicast) in [((4, 1), false), ((3, 0), true)] {
        let port = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let mut cfg =
            ServerConfig::new(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0), Ipv4Addr::LOCALHOST, vec![("leg".into(), 1), ("table".into(), 2)]);
        cfg.version = natnet::Version::new(v.0, v.1, 0, 0);
        cfg.data = if unicast {
            ServerData::Unicast
        } else {
            ServerData::Multicast {
                group: SocketAddrV4::new(Ipv4Addr::new(239, 255, 42, 99), port),
                interface: Ipv4Addr::LOCALHOST,
                ttl: 0,
            }
        };
        let server = Server::start(cfg, Motion::Signal(Box::new(builtin_motion(2)))).unwrap();
        let (mut node, mut io) = support::source(&format!(
            "(server: \"{}\", local: \"127.0.0.1\", bodies: [\"leg\", \"table\"], calibration: YUpToZUp)",
            server.local_addr()
        ));
        // until both ports publish (the handshake and model definitions allocate)
        let (mut tick, t0) = (0u64, Instant::now());
        while !(io.written[0] && io.written[1]) && t0.elapsed() < Duration::from_secs(5) {
            node.step(&mut StepIo::new(Time::from_nanos(tick as i64 * 1_000_000), tick, &mut io)).unwrap();
            tick += 1;
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(io.written[0] && io.written[1], "NatNet {v:?}: no poses within 5 s");
        // (the counters allocate their names: read before counting starts)
        let frames_before = support::counter(&*node, "frames");
        let before = mine();
        for _ in 0..2000 {
            node.step(&mut StepIo::new(Time::from_nanos(tick as i64 * 1_000_000), tick, &mut io)).unwrap();
            tick += 1;
            std::thread::sleep(Duration::from_millis(1));
        }
        let after = mine();
        let frames = support::counter(&*node, "frames") - frames_before;
        assert!(frames > 100, "NatNet {v:?}: {frames} frames in 2 s");
        assert_eq!(after - before, 0, "NatNet {v:?}: {} allocations in 2000 steps over {frames} frames", after - before);
    }
}
