//! The `netft` source against the simulated sensor over loopback UDP: counts and scaling
//! (from the calibration page), the software bias, sequence gaps, status bits, how a
//! tick's records are handed on, refused datagrams, and a sensor that answers late.
//! Every socket is on 127.0.0.1; every wait is bounded.

use std::net::UdpSocket;
use std::time::{Duration, Instant};
use supple_msgs::{Msg, MsgType, Time, WrenchStamped};
use supple_netft::client::RdtClient;
use supple_netft::rdt::{Command, CountsPerUnit, Record};
use supple_netft::simulator::{Drive, SimConfig, Simulator};
use supple_plugin_api::{Node, NodeContext, Params, Plugin, StepIo};

use supple_testing::Io;

fn local() -> std::net::SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

fn source(params: &str) -> Box<dyn Node> {
    let p = Params::from_ron(params.to_string());
    let mut n = supple_netft::NetFtPlugin.create_node(&p, &NodeContext::for_test("ft")).unwrap();
    n.start(&NodeContext::for_test("ft")).unwrap();
    n
}

/// Steps the node every millisecond for up to `bound` until `until` holds of what it wrote.
fn step_until(node: &mut Box<dyn Node>, bound: Duration, mut until: impl FnMut(&WrenchStamped) -> bool) -> Option<WrenchStamped> {
    let mut io = Io::outputs(&[MsgType::WrenchStamped]);
    let t0 = Instant::now();
    let mut tick = 0;
    while t0.elapsed() < bound {
        io.clear_written();
        let mut s = StepIo::new(Time::from_nanos(tick * 1_000_000), tick as u64, &mut io);
        node.step(&mut s).unwrap();
        tick += 1;
        if io.written[0] {
            let Msg::WrenchStamped(w) = &io.outputs[0] else { unreachable!() };
            if until(w) {
                return Some(w.clone());
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    None
}

fn v(w: &WrenchStamped) -> [f64; 6] {
    [w.wrench.force.x, w.wrench.force.y, w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z]
}

fn counter(node: &dyn Node, name: &str) -> u64 {
    node.counters().into_iter().find(|(k, _)| k == name).map(|(_, v)| v).unwrap_or_else(|| panic!("no counter {name}"))
}

const HELD: [f64; 6] = [1.5, -2.25, 3.0, 0.125, -0.2, 0.3];

#[test]
fn counts_are_scaled_by_the_calibration_page_in_newtons_and_newton_metres() {
    let mut cfg = SimConfig::new(local());
    cfg.page = Some(local());
    cfg.scale = CountsPerUnit { force: 1_000_000.0, torque: 200_000.0 };
    let sim = Simulator::start(cfg, Drive::Signal(Box::new(|_| HELD))).unwrap();
    let params =
        format!("(sensor: \"{}\", calibration_page: Some(\"{}\"), bias_at_start: false)", sim.local_addr(), sim.page_addr().unwrap());
    let mut node = source(&params);
    let w = step_until(&mut node, Duration::from_secs(3), |_| true).expect("a wrench within 3 s");
    for (got, want) in v(&w).iter().zip(HELD) {
        // one count: 1e-6 N, 5e-6 N·m
        assert!((got - want).abs() <= 5e-6, "{:?} against {HELD:?}", v(&w));
    }
    assert_eq!(w.header.frame_id, "ft_sensor");
    // counts given in the file are used as given: twice the page's makes half the force
    let mut wrong =
        source(&format!("(sensor: \"{}\", counts_per_force: 2e6, counts_per_torque: 4e5, bias_at_start: false)", sim.local_addr()));
    let w = step_until(&mut wrong, Duration::from_secs(3), |_| true).unwrap();
    assert!((v(&w)[2] - 1.5).abs() < 1e-5, "{:?}", v(&w));
    node.stop().unwrap();
    wrong.stop().unwrap();
}

/// A request that arrives in pieces (a client that writes its head in several writes, a
/// network that splits it) is read to its blank line before the page is sent: answering
/// the first piece and closing with the rest unread reset the connection under the answer,
/// which failed the lab's start now and then ("Connection reset by peer").
#[test]
fn the_simulated_page_answers_a_request_that_arrives_in_pieces() {
    use std::io::{Read, Write};
    let mut cfg = SimConfig::new(local());
    cfg.page = Some(local());
    let sim = Simulator::start(cfg, Drive::Shared).unwrap();
    for _ in 0..3 {
        let mut s = std::net::TcpStream::connect(sim.page_addr().unwrap()).unwrap();
        s.write_all(b"GET /netftapi2.xml HTTP/1.0\r\n").unwrap();
        // half a request: no answer yet (the old page answered here, and closed)
        s.set_read_timeout(Some(Duration::from_millis(150))).unwrap();
        let mut early = [0u8; 64];
        let e = s.read(&mut early).expect_err("no answer to half a request");
        assert!(matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut), "{e}");
        s.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
        s.write_all(b"Host: 127.0.0.1\r\n\r\n").unwrap();
        let mut answer = String::new();
        s.read_to_string(&mut answer).expect("the whole answer, no reset");
        assert!(answer.starts_with("HTTP/1.0 200 OK") && answer.contains("<cfgcpf>"), "{answer}");
    }
    let scale = supple_netft::calibration::fetch(&sim.page_addr().unwrap().to_string(), Duration::from_secs(3)).unwrap();
    assert!(scale.force > 0.0 && scale.torque > 0.0, "{scale:?}");
}

#[test]
fn the_bias_at_start_tares_the_sensors_offset_and_the_load_then_on() {
    let mut cfg = SimConfig::new(local());
    cfg.offset = [4.0, -1.0, 2.5, 0.05, 0.0, -0.1];
    let sim = Simulator::start(cfg, Drive::Shared).unwrap();
    sim.set(HELD);
    let mut node = source(&format!("(sensor: \"{}\", counts_per_force: 1e6, counts_per_torque: 1e6)", sim.local_addr()));
    let w = step_until(&mut node, Duration::from_secs(3), |_| true).unwrap();
    assert!(v(&w).iter().all(|x| x.abs() < 1e-5), "tared: {:?}", v(&w));
    // 10 N more along z after the tare: seen as 10 N
    sim.set([HELD[0], HELD[1], HELD[2] + 10.0, HELD[3], HELD[4], HELD[5]]);
    let w = step_until(&mut node, Duration::from_secs(2), |w| w.wrench.force.z > 5.0).expect("the new load");
    assert!((w.wrench.force.z - 10.0).abs() < 1e-5 && w.wrench.force.x.abs() < 1e-5, "{:?}", v(&w));
    assert_eq!(sim.stats.biases.load(std::sync::atomic::Ordering::Relaxed), 1);
    // without the bias the offset stays in
    let mut raw =
        source(&format!("(sensor: \"{}\", counts_per_force: 1e6, counts_per_torque: 1e6, bias_at_start: false)", sim.local_addr()));
    let w = step_until(&mut raw, Duration::from_secs(2), |_| true).unwrap();
    // the sensor's bias stays as the first client took it (it is the sensor's own): what
    // the second sees is the change since, 10 N along z
    assert!((w.wrench.force.z - 10.0).abs() < 1e-5, "{:?}", v(&w));
    node.stop().unwrap();
    raw.stop().unwrap();
}

#[test]
fn gaps_in_the_sequence_and_status_bits_are_counted_exactly() {
    let mut cfg = SimConfig::new(local());
    cfg.gap_every = Some(100);
    cfg.status_every = Some(50);
    cfg.status_bits = 0x0000_0400;
    let sim = Simulator::start(cfg, Drive::Signal(Box::new(|_| HELD))).unwrap();
    let mut c = RdtClient::open(&sim.local_addr().to_string(), None).unwrap();
    c.send(Command::StartRealTime, 1000).unwrap();
    let (mut statuses, mut ft) = (Vec::new(), Vec::new());
    let t0 = Instant::now();
    while c.stats.records < 1000 && t0.elapsed() < Duration::from_secs(5) {
        c.wait(Duration::from_millis(50), |r: &Record| {
            if r.status != 0 {
                statuses.push(r.status);
            }
            ft.push(r.ft_sequence);
        });
    }
    let s = c.stats;
    assert_eq!(s.records, 1000, "{s:?}");
    assert_eq!(s.lost, 10, "a gap every 100 records: {s:?}");
    assert_eq!(s.status_errors, 20, "{s:?}");
    assert!(statuses.iter().all(|&st| st == 0x8000_0400), "{statuses:x?}");
    // the F/T sequence counts the sensor's own samples: one apart at the full rate
    assert!(ft.windows(2).all(|w| w[1] == w[0] + 1), "ft_sequence");
    // the stream ended by itself at its count
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(c.poll(|_| {}), 0);
    assert_eq!(s.malformed + s.foreign + s.out_of_order, 0);
}

#[test]
fn a_ticks_records_are_handed_on_as_the_latest_or_their_mean() {
    for (hand_on, want) in [("Latest", 7.0), ("Mean", 4.0)] {
        // a sensor that sends 7 records (1 to 7 N along x) between two ticks
        let fake = UdpSocket::bind(local()).unwrap();
        fake.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let mut node = source(&format!(
            "(sensor: \"{}\", counts_per_force: 1e6, counts_per_torque: 1e6, bias_at_start: false, hand_on: {hand_on})",
            fake.local_addr().unwrap()
        ));
        let mut req = [0u8; 16];
        let (_, client) = fake.recv_from(&mut req).unwrap();
        for k in 1..=7u32 {
            let r = Record { rdt_sequence: k, ft_sequence: k, status: 0, counts: [k as i32 * 1_000_000, 0, 0, 0, 0, 0] };
            fake.send_to(&r.encode(), client).unwrap();
        }
        std::thread::sleep(Duration::from_millis(30));
        let w = step_until(&mut node, Duration::from_millis(10), |_| true).expect("the tick's records");
        assert_eq!(w.wrench.force.x, want, "{hand_on}");
        assert_eq!(counter(&*node, "records"), 7);
        assert_eq!(counter(&*node, "lost"), 0);
    }
}

#[test]
fn datagrams_that_are_not_records_or_not_from_the_sensor_are_counted_and_dropped() {
    // a fake sensor: the client's peer socket, sending what it likes
    let fake = UdpSocket::bind(local()).unwrap();
    let mut c = RdtClient::open(&fake.local_addr().unwrap().to_string(), None).unwrap();
    c.send(Command::StartRealTime, 0).unwrap();
    let mut req = [0u8; 16];
    let (n, client) = fake.recv_from(&mut req).unwrap();
    assert_eq!(&req[..n], &[0x12, 0x34, 0, 2, 0, 0, 0, 0]);
    let good = Record { rdt_sequence: 1, ft_sequence: 9, status: 0, counts: [1, 2, 3, 4, 5, 6] }.encode();
    for bad in [&[][..], &good[..35], &[0u8; 37][..], &[0u8; 36 * 41][..], &[0xff; 1000][..]] {
        fake.send_to(bad, client).unwrap();
    }
    fake.send_to(&good, client).unwrap();
    let other = UdpSocket::bind(local()).unwrap();
    other.send_to(&good, client).unwrap();
    let mut got = Vec::new();
    let t0 = Instant::now();
    while (c.stats.malformed < 5 || c.stats.foreign < 1 || got.is_empty()) && t0.elapsed() < Duration::from_secs(3) {
        c.wait(Duration::from_millis(20), |r| got.push(*r));
    }
    assert_eq!(c.stats.malformed, 5, "{:?}", c.stats);
    assert_eq!(c.stats.foreign, 1, "{:?}", c.stats);
    assert_eq!(got, vec![Record::decode(&good)]);
    // the same record again goes back in the sequence: dropped
    fake.send_to(&good, client).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    assert_eq!(c.poll(|_| panic!("a repeated record was taken")), 0);
    assert_eq!(c.stats.out_of_order, 1);
}

#[test]
fn a_sensor_that_comes_up_after_the_source_is_asked_again_and_read() {
    // a port nobody listens on yet
    let port = UdpSocket::bind(local()).unwrap().local_addr().unwrap();
    let mut node =
        source(&format!("(sensor: \"{port}\", counts_per_force: 1e6, counts_per_torque: 1e6, bias_at_start: false, silence_s: 0.2)"));
    assert!(step_until(&mut node, Duration::from_millis(300), |_| true).is_none());
    let sim = Simulator::start(SimConfig::new(port), Drive::Signal(Box::new(|_| HELD))).unwrap();
    let w = step_until(&mut node, Duration::from_secs(3), |_| true).expect("asked again within silence_s");
    assert!((v(&w)[0] - HELD[0]).abs() < 1e-5);
    drop(sim);
}

#[test]
fn the_plugins_refuse_what_a_sensor_could_not_have() {
    let refused = |plugin: &dyn Plugin, p: &str| plugin.ports(&Params::from_ron(p.to_string())).unwrap_err().to_string();
    let ft = supple_netft::NetFtPlugin;
    assert!(refused(&ft, "(sensor: \"127.0.0.1:49152\", counts_per_force: 1e6)").contains("both"));
    assert!(refused(&ft, "(sensor: \"127.0.0.1:49152\", counts_per_force: 0.0, counts_per_torque: 1.0)").contains("> 0"));
    assert!(refused(&ft, "(sensor: \"no such host:x\")").contains("sensor address"));
    assert!(refused(&ft, "(sensor: \"127.0.0.1\", hand_on: Median)").contains("Median"));
    let sim = supple_netft::NetFtSimPlugin;
    assert!(refused(&sim, "(rate_hz: 8000.0)").contains("7000"));
    assert!(refused(&sim, "(listen: \"localhost\")").contains("ip:port"));
    assert!(refused(&sim, "(gap_every: Some(0))").contains("≥ 1"));
}
