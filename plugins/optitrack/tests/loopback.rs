//! The optitrack source against the simulated Motive over loopback UDP: NatNet 3.0, 3.1,
//! 4.0 and 4.1, multicast (out of 127.0.0.1) and unicast; a pose fed to the simulator in
//! the base frame comes out of the source in the base frame within f32 precision after
//! the calibration; stamps corrected by the reported latency; bodies lost and found; a
//! model changed under the source; untrusted datagrams. Every wait is bounded.

mod support;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::time::Duration;
use supple_msgs::PoseStamped;
use supple_optitrack::server::{Motion, Server, ServerConfig, ServerData};
use support::*;

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A simulated Motive on 127.0.0.1, multicast out of loopback (TTL 0) on a port of its own.
fn motive(version: (u8, u8), unicast: bool) -> Server {
    motive_holding(version, unicast, 0.1)
}

/// The same, holding a pose handed in for `stale_s`.
fn motive_holding(version: (u8, u8), unicast: bool, stale_s: f64) -> Server {
    let mut cfg =
        ServerConfig::new(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0), Ipv4Addr::LOCALHOST, vec![("leg".into(), 1), ("table".into(), 2)]);
    cfg.version = natnet::Version::new(version.0, version.1, 0, 0);
    cfg.data = if unicast {
        ServerData::Unicast
    } else {
        ServerData::Multicast {
            group: SocketAddrV4::new(Ipv4Addr::new(239, 255, 42, 99), free_port()),
            interface: Ipv4Addr::LOCALHOST,
            ttl: 0,
        }
    };
    cfg.stale_s = stale_s;
    Server::start(cfg, Motion::Shared).unwrap()
}

/// A calibration that is neither identity nor a pure axis swap.
fn calibration() -> Isometry3<f64> {
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
        * UnitQuaternion::from_euler_angles(0.02, -0.05, 0.7);
    Isometry3::from_parts(Translation3::new(0.8, -1.25, 0.12), r)
}

fn calibration_param(t: &Isometry3<f64>) -> String {
    let (p, q) = (t.translation.vector, t.rotation);
    format!("Transform(translation: [{:?}, {:?}, {:?}], rotation: [{:?}, {:?}, {:?}, {:?}])", p.x, p.y, p.z, q.i, q.j, q.k, q.w)
}

fn base_pose(k: f64) -> PoseStamped {
    let mut p = PoseStamped::default();
    p.pose.position = supple_msgs::Point { x: 0.45 + 0.01 * k, y: -0.3, z: 0.72 };
    let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1 + 0.05 * k);
    p.pose.orientation = supple_msgs::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w };
    p
}

fn angle(a: &PoseStamped, b: &PoseStamped) -> f64 {
    let q = |p: &PoseStamped| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            p.pose.orientation.w,
            p.pose.orientation.x,
            p.pose.orientation.y,
            p.pose.orientation.z,
        ))
    };
    q(a).angle_to(&q(b))
}

fn distance(a: &PoseStamped, b: &PoseStamped) -> f64 {
    let (p, q) = (&a.pose.position, &b.pose.position);
    ((p.x - q.x).powi(2) + (p.y - q.y).powi(2) + (p.z - q.z).powi(2)).sqrt()
}

fn follows(version: (u8, u8), unicast: bool) {
    let server = motive(version, unicast);
    let t = calibration();
    let data = if unicast { "Unicast" } else { "FromServer" };
    let (mut node, mut io) = source(&format!(
        "(server: \"{}\", local: \"127.0.0.1\", data: {data}, bodies: [\"table\", \"leg\"], calibration: {})",
        server.local_addr(),
        calibration_param(&t)
    ));
    let to_mocap = t.inverse();
    for k in 0..3 {
        let want = base_pose(k as f64);
        server.set(0, Some(supple_optitrack::to_mocap(&to_mocap, &want)));
        let (got, tick) = step_until(&mut node, &mut io, 1, Duration::from_secs(3), |p| distance(p, &want) < 1e-3)
            .unwrap()
            .unwrap_or_else(|| panic!("NatNet {version:?}: pose {k} did not come through"));
        // f32 on the wire: some 1e-7 relative, of metres
        assert!(distance(&got, &want) < 2e-6, "NatNet {version:?}: {} m off", distance(&got, &want));
        assert!(angle(&got, &want) < 2e-6, "NatNet {version:?}: {} rad off", angle(&got, &want));
        assert_eq!(got.header.frame_id, "base");
        // stamped at mid-exposure: the simulator's 4 ms before the tick
        let lag = tick.as_secs_f64() - got.header.stamp.as_secs_f64();
        assert!((lag - 0.004).abs() < 1e-6, "NatNet {version:?}: stamped {lag} s before the tick");
    }
    assert_eq!(counter(&*node, "malformed"), 0);
    assert!(counter(&*node, "model_definitions") >= 1);
    node.stop().unwrap();
}

#[test]
fn the_source_follows_natnet_3_0_by_multicast() {
    follows((3, 0), false);
}
#[test]
fn the_source_follows_natnet_3_1_by_multicast() {
    follows((3, 1), false);
}
#[test]
fn the_source_follows_natnet_4_0_by_multicast() {
    follows((4, 0), false);
}
#[test]
fn the_source_follows_natnet_4_1_by_multicast() {
    follows((4, 1), false);
}
#[test]
fn the_source_follows_natnet_4_1_by_unicast() {
    follows((4, 1), true);
}
#[test]
fn the_source_follows_natnet_3_0_by_unicast() {
    follows((3, 0), true);
}

#[test]
fn a_body_not_tracked_publishes_nothing_until_it_is_seen_again() {
    let server = motive((4, 1), true);
    let (mut node, mut io) =
        source(&format!("(server: \"{}\", local: \"127.0.0.1\", bodies: [\"leg\"], calibration: Identity)", server.local_addr()));
    let want = base_pose(0.0);
    server.set(0, Some(supple_optitrack::to_mocap(&Isometry3::identity(), &want)));
    assert!(step_until(&mut node, &mut io, 0, Duration::from_secs(3), |_| true).unwrap().is_some());
    // hidden: the simulator streams it with tracking-valid off
    server.set(0, None);
    std::thread::sleep(Duration::from_millis(30));
    let _ = step_until(&mut node, &mut io, 0, Duration::from_millis(30), |_| false);
    assert!(step_until(&mut node, &mut io, 0, Duration::from_millis(300), |_| true).unwrap().is_none(), "published while not tracked");
    let moved = base_pose(2.0);
    server.set(0, Some(supple_optitrack::to_mocap(&Isometry3::identity(), &moved)));
    let (got, _) = step_until(&mut node, &mut io, 0, Duration::from_secs(2), |_| true).unwrap().expect("seen again");
    assert!(distance(&got, &moved) < 2e-6);
}

#[test]
fn a_model_changed_in_motive_is_asked_for_again_and_followed() {
    // poses held (the model's definitions are asked for again within a second)
    let server = motive_holding((3, 0), true, 10.0);
    let (mut node, mut io) =
        source(&format!("(server: \"{}\", local: \"127.0.0.1\", bodies: [\"leg\"], calibration: Identity)", server.local_addr()));
    server.set(0, Some(supple_optitrack::to_mocap(&Isometry3::identity(), &base_pose(0.0))));
    assert!(step_until(&mut node, &mut io, 0, Duration::from_secs(3), |_| true).unwrap().is_some());
    let before = counter(&*node, "model_definitions");
    // the user re-made the assets: "leg" is id 7 now, id 1 is another body
    server.set_bodies(vec![("other".into(), 1), ("leg".into(), 7)]);
    server.set(0, Some(([9.0, 9.0, 9.0], [0.0, 0.0, 0.0, 1.0])));
    let moved = base_pose(3.0);
    server.set(1, Some(supple_optitrack::to_mocap(&Isometry3::identity(), &moved)));
    let (got, _) = step_until(&mut node, &mut io, 0, Duration::from_secs(3), |p| distance(p, &moved) < 1e-3)
        .unwrap()
        .unwrap_or_else(|| panic!("the leg under its new id: {:?}", node.counters()));
    assert!(distance(&got, &moved) < 2e-6);
    assert!(counter(&*node, "model_definitions") > before);
    // and never the other body's pose on the leg's port meanwhile
    assert!(step_until(&mut node, &mut io, 0, Duration::from_millis(100), |p| p.pose.position.x > 5.0).unwrap().is_none());
}

#[test]
fn datagrams_that_are_no_natnet_are_counted_and_dropped_and_a_version_it_cannot_read_stops_it() {
    // a peer that answers the connect with garbage first, then with a server information
    // for NatNet 2.9
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let (mut node, mut io) = source(&format!(
        "(server: \"{}\", local: \"127.0.0.1\", data: Unicast, bodies: [\"leg\"], calibration: Identity)",
        peer.local_addr().unwrap()
    ));
    let mut buf = [0u8; 512];
    let (_, client) = peer.recv_from(&mut buf).unwrap();
    let mut info = natnet::ServerInfo {
        application_name: "Motive".into(),
        server_version: natnet::Version::new(2, 9, 0, 0),
        protocol_version: natnet::Version::new(3, 0, 0, 0),
        high_res_clock_frequency: 1,
        connection: natnet::ConnectionInfo { data_port: 1511, multicast: false, multicast_group: [0; 4] },
    };
    let good = info.to_datagram().unwrap();
    for bad in [&[][..], &[1, 0][..], &good[..40], &[7, 0, 0, 0][..], &[0xff; 600][..]] {
        peer.send_to(bad, client).unwrap();
    }
    // a frame before the server information cannot be read: counted, not decoded
    let other = UdpSocket::bind("127.0.0.1:0").unwrap();
    other.send_to(&good, client).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    assert!(step_until(&mut node, &mut io, 0, Duration::from_millis(20), |_| true).unwrap().is_none());
    assert!(counter(&*node, "malformed") >= 3, "{:?}", node.counters());
    assert_eq!(counter(&*node, "foreign"), 1, "{:?}", node.counters());
    info.protocol_version = natnet::Version::new(2, 9, 0, 0);
    peer.send_to(&info.to_datagram().unwrap(), client).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    let e = step_until(&mut node, &mut io, 0, Duration::from_millis(200), |_| true).unwrap_err();
    assert!(e.message.contains("NatNet 2.9") && e.message.contains("3.0, 3.1, 4.0 and 4.1"), "{e}");
}

#[test]
fn the_plugins_refuse_what_cannot_work() {
    use supple_plugin_api::{Params, Plugin};
    let refused = |plugin: &dyn Plugin, p: &str| plugin.ports(&Params::from_ron(p.to_string())).unwrap_err().to_string();
    let s = supple_optitrack::OptiTrackPlugin;
    assert!(refused(&s, "(server: \"127.0.0.1\", bodies: [], calibration: Identity)").contains("at least one"));
    assert!(refused(&s, "(server: \"127.0.0.1\", bodies: [\"a b\"], calibration: Identity)").contains("port"));
    assert!(refused(&s, "(server: \"127.0.0.1\", bodies: [\"a\", \"a\"], calibration: Identity)").contains("twice"));
    assert!(refused(&s, "(server: \"127.0.0.1\", bodies: [\"a\"], version: Some(\"4.2\"), calibration: Identity)").contains("4.1"));
    assert!(refused(&s, "(server: \"127.0.0.1\", bodies: [\"a\"], data: Multicast(\"10.0.0.1:1511\"), calibration: Identity)")
        .contains("multicast"));
    assert!(refused(&s, "(server: \"127.0.0.1\", bodies: [\"a\"], calibration: Transform(translation: [0.0, 0.0, 0.0], rotation: [0.0, 0.0, 0.5, 0.5]))").contains("norm"), "{}", refused(&s, "(server: \"127.0.0.1\", bodies: [\"a\"], calibration: Transform(translation: [0.0, 0.0, 0.0], rotation: [0.0, 0.0, 0.5, 0.5]))"));
    assert!(refused(&s, "(server: \"127.0.0.1\", bodies: [\"a\"])").contains("calibration"));
    let m = supple_optitrack::NatNetServerPlugin;
    assert!(refused(&m, "(bodies: [(\"a\", 1), (\"b\", 1)], calibration: Identity)").contains("unique"));
    assert!(refused(&m, "(bodies: [(\"a\", 1)], calibration: Identity, version: \"2.9\")").contains("3.0"));
    assert!(refused(&m, "(bodies: [(\"a\", 1)], calibration: Identity, rate_hz: 0.0)").contains("rate_hz"));
    // a calibration file that is absent is refused when the node is made, naming it
    let p = Params::from_ron("(server: \"127.0.0.1\", bodies: [\"a\"], calibration: File(\"/nonexistent/cal.ron\"))".to_string());
    let e = s.create_node(&p, &supple_plugin_api::NodeContext::for_test("mocap")).err().unwrap();
    assert!(e.message.contains("/nonexistent/cal.ron"), "{e}");
}
