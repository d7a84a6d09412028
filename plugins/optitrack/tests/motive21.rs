//! The Motive 2.1 captures (NatNet 3.0, `../shared/data/natnet-motive21`): each decodes to
//! the values its README gives, by the natnet crate and by the source's own frame walk,
//! and the optitrack source, talking to a peer that answers with the captured bytes over
//! loopback UDP, publishes the captured pose.

mod support;
use std::net::UdpSocket;
use std::time::Duration;
use supple_optitrack::frame::{parse_frame, Layout};
use support::*;

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn every_capture_decodes_to_the_values_motive_printed() {
    let Some(_) = captures() else { return };
    // the connect request of Motive's own client: message 0, 264 bytes of sender block
    let connect = capture("connect_packet_v3.bin");
    assert_eq!((u16::from_le_bytes([connect[0], connect[1]]), connect.len()), (0, 268));
    let info = natnet::ServerInfo::parse(&capture("serverinfo_packet_v3.bin")).unwrap();
    assert_eq!(info.application_name, "Motive");
    assert_eq!((info.protocol_version.major, info.protocol_version.minor), (3, 0));
    let v = info.protocol_version;
    let models = natnet::ModelDef::parse(&capture("modeldef_packet_v3.bin"), v).unwrap();
    let bodies: Vec<(i32, String)> = models
        .datasets
        .iter()
        .filter_map(|d| match d {
            natnet::DataSet::RigidBody(b) => Some((b.id, b.name.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(bodies, vec![(2, "RaceQuad".to_string())]);
    // the same captures in turn through the reader `supple natnet decode` uses: the server
    // information sets the version, the model definitions the names, then a frame reads
    {
        use supple_optitrack::datagram::{Datagram, DatagramReader};
        let mut reader = DatagramReader::new(None);
        let frame = capture("mocapframe_packet_v3.bin");
        assert!(reader.read(&frame).err().expect("refused").contains("before any server information"));
        assert!(matches!(reader.read(&capture("serverinfo_packet_v3.bin")), Ok(Datagram::ServerInfo(_))));
        assert!(matches!(reader.read(&capture("modeldef_packet_v3.bin")), Ok(Datagram::ModelDefinitions(_))));
        assert_eq!(reader.names(), [(2, "RaceQuad".to_string())]);
        assert_eq!(reader.name_of(2), Some("RaceQuad"));
        assert_eq!(reader.clock_hz(), Some(info.high_res_clock_frequency));
        match reader.read(&frame) {
            Ok(Datagram::Frame(f)) => assert_eq!(f.frame_number, 162734),
            _ => panic!("the frame did not read"),
        }
        assert!(reader.read(&[7]).err().expect("refused").contains("shorter than a NatNet header"));
    }
    let frame_bytes = capture("mocapframe_packet_v3.bin");
    let walked = parse_frame(&frame_bytes, Layout::of(v).unwrap()).unwrap();
    assert_eq!(walked.frame_number, 162734);
    let b: Vec<_> = walked.bodies().collect();
    assert_eq!(b.len(), 1);
    assert_eq!(b[0].id, 2);
    assert!(b[0].tracking_valid());
    // Motive's sample client printed two decimals
    let (p, q) = (b[0].position, b[0].orientation);
    assert!(close(p[0], 0.17, 0.005) && close(p[1], 1.45, 0.005) && close(p[2], -0.73, 0.005), "{p:?}");
    assert!(close(q[0], -0.05, 0.005) && close(q[1], 0.51, 0.005) && close(q[2], 0.04, 0.005) && close(q[3], -0.86, 0.005), "{q:?}");
    // the crate's decoder reads the same body and times
    let full = natnet::FrameOfData::parse(&frame_bytes, v).unwrap();
    assert_eq!(full.frame_number, 162734);
    assert_eq!(full.rigid_bodies.len(), 1);
    let r = full.rigid_bodies[0];
    assert_eq!((r.id, r.position, r.orientation, r.params), (b[0].id, p, q, b[0].params));
    assert_eq!(full.timing.timestamp, walked.timing.timestamp);
    assert_eq!(full.timing.camera_mid_exposure, walked.timing.mid_exposure);
    assert_eq!(full.timing.transmit, walked.timing.transmit);
    // five markers labelled as the body's (model 2, markers 1 to 5), and one the flags
    // call unlabelled (0x10)
    let of_body: Vec<i32> = full.labeled_markers.iter().filter(|m| m.params & 0x10 == 0).map(|m| m.id).collect();
    assert_eq!(of_body, (1..=5).map(|k| (2 << 16) | k).collect::<Vec<_>>());
    assert_eq!(full.labeled_markers.len(), 6);
    assert_eq!(full.other_markers.len(), 5);
    // Motive's latency, mid-exposure to transmission, on its clock: milliseconds
    let latency = walked.timing.latency_s(info.high_res_clock_frequency);
    assert!(latency > 0.0 && latency < 0.05, "{latency}");
}

#[test]
fn the_source_publishes_the_captured_pose_from_a_peer_answering_with_the_captures() {
    let Some(_) = captures() else { return };
    let motive = UdpSocket::bind("127.0.0.1:0").unwrap();
    motive.set_read_timeout(Some(Duration::from_millis(2))).unwrap();
    let addr = motive.local_addr().unwrap();
    // unicast: the captured server information says multicast, the source is told otherwise
    let (mut node, mut io) =
        source(&format!("(server: \"{addr}\", local: \"127.0.0.1\", data: Unicast, bodies: [\"RaceQuad\"], calibration: Identity)"));
    let (info, models, frame) =
        (capture("serverinfo_packet_v3.bin"), capture("modeldef_packet_v3.bin"), capture("mocapframe_packet_v3.bin"));
    let mut data_socket = None;
    let mut got = None;
    let mut buf = [0u8; 2048];
    for _ in 0..2000 {
        while let Ok((n, from)) = motive.recv_from(&mut buf) {
            match u16::from_le_bytes([buf[0], buf[1]]) {
                0 if n == 4 + 270 => {
                    motive.send_to(&info, from).unwrap();
                }
                4 => {
                    motive.send_to(&models, from).unwrap();
                }
                10 => data_socket = Some(from),
                id => panic!("message {id} from the source"),
            }
        }
        if let Some(d) = data_socket {
            motive.send_to(&frame, d).unwrap();
        }
        if let Some(p) = step_until(&mut node, &mut io, 0, Duration::from_millis(2), |_| true).unwrap() {
            got = Some(p);
            break;
        }
    }
    let (pose, stamp_tick) = got.expect("the captured pose within 4 s");
    let p = &pose.pose.position;
    assert!((p.x - 0.17).abs() < 0.005 && (p.y - 1.45).abs() < 0.005 && (p.z + 0.73).abs() < 0.005, "{p:?}");
    let q = &pose.pose.orientation;
    // the same rotation (a quaternion and its negative are one)
    let s = if q.w * -0.86 < 0.0 { -1.0 } else { 1.0 };
    assert!((s * q.x + 0.05).abs() < 0.005 && (s * q.y - 0.51).abs() < 0.005 && (s * q.w + 0.86).abs() < 0.005, "{q:?}");
    // stamped Motive's latency before the tick
    let lag = stamp_tick.as_secs_f64() - pose.header.stamp.as_secs_f64();
    assert!(lag > 0.0 && lag < 0.05, "{lag}");
    assert_eq!(counter(&*node, "malformed"), 0);
}
