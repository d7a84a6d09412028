//! The CDR codec against bytes computed by hand from the CDR rules, and decoding of
//! random and mutated bytes (never a panic).

use supple_msgs::cdr::CdrErrorKind;
use supple_msgs::scene::*;
use supple_msgs::*;

fn hdr(sec: i32, nanosec: u32, frame: &str) -> Header {
    Header { stamp: Time { sec, nanosec }, frame_id: frame.into() }
}

fn f64s(out: &mut Vec<u8>, v: &[f64]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

#[test]
fn wrench_stamped_bytes() {
    let m = WrenchStamped {
        header: hdr(1, 2, "ab"),
        wrench: Wrench { force: Vector3 { x: 1.0, y: 2.0, z: 3.0 }, torque: Vector3 { x: 4.0, y: 5.0, z: 6.0 } },
    };
    // body offsets: sec@0, nanosec@4, strlen@8 = 3, "ab\0"@12..15, pad@15, f64s@16..64
    let mut want = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0];
    f64s(&mut want, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    assert_eq!(want.len(), 4 + 64);
    assert_eq!(m.to_cdr(), want);
    assert_eq!(WrenchStamped::from_cdr(&want).unwrap(), m);
}

#[test]
fn pose_stamped_bytes() {
    let m = PoseStamped {
        header: hdr(-3, 999_999_999, "base"),
        pose: Pose { position: Point { x: 0.5, y: -0.25, z: 1.0 }, orientation: Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 } },
    };
    // sec@0 = -3, nanosec@4, strlen@8 = 5, "base\0"@12..17, pad 17..24, f64s@24
    let mut want = vec![0, 1, 0, 0];
    want.extend_from_slice(&(-3i32).to_le_bytes());
    want.extend_from_slice(&999_999_999u32.to_le_bytes());
    want.extend_from_slice(&[5, 0, 0, 0, b'b', b'a', b's', b'e', 0, 0, 0, 0, 0, 0, 0, 0]);
    f64s(&mut want, &[0.5, -0.25, 1.0, 0.0, 0.0, 0.6, 0.8]);
    assert_eq!(want.len(), 4 + 24 + 56);
    assert_eq!(m.to_cdr(), want);
    assert_eq!(PoseStamped::from_cdr(&want).unwrap(), m);
}

#[test]
fn joint_state_bytes() {
    let m = JointState {
        header: hdr(7, 0, ""),
        name: vec!["a1".into(), "a".into()],
        position: vec![0.5],
        velocity: vec![],
        effort: vec![1.5, -2.0],
    };
    // sec@0, nanosec@4, strlen@8 = 1, "\0"@12, pad 13..16,
    // name count@16 = 2, len@20 = 3, "a1\0"@24..27, pad@27, len@28 = 2, "a\0"@32..34,
    // pad 34..36, position count@36 = 1, 0.5@40 (already 8-aligned), velocity count@48 = 0,
    // effort count@52 = 2, 1.5@56, -2.0@64, end@72
    let mut want = vec![0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
    want.extend_from_slice(&[2, 0, 0, 0, 3, 0, 0, 0, b'a', b'1', 0, 0, 2, 0, 0, 0, b'a', 0, 0, 0]);
    want.extend_from_slice(&[1, 0, 0, 0]);
    f64s(&mut want, &[0.5]);
    want.extend_from_slice(&[0, 0, 0, 0, 2, 0, 0, 0]);
    f64s(&mut want, &[1.5, -2.0]);
    assert_eq!(want.len(), 4 + 72);
    assert_eq!(m.to_cdr(), want);
    assert_eq!(JointState::from_cdr(&want).unwrap(), m);
}

#[test]
fn impedance_bytes() {
    let k: [f64; 9] = std::array::from_fn(|i| i as f64 * 100.0);
    let d: [f64; 9] = std::array::from_fn(|i| i as f64 * 0.5);
    let m = Impedance {
        header: hdr(0, 5, "tool"),
        stiffness: k,
        damping: d,
        force: Vector3 { x: -1.0, y: 0.0, z: 2.5 },
        activations: vec![0.25, 0.75],
        safe_mode: true,
    };
    // sec@0, ns@4, strlen@8 = 5, "tool\0"@12..17, pad 17..24, K@24..96, D@96..168,
    // force@168..192, count@192 = 2, pad 196..200, h@200..216, bool@216
    let mut want = vec![0, 1, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 5, 0, 0, 0];
    want.extend_from_slice(&[b't', b'o', b'o', b'l', 0, 0, 0, 0, 0, 0, 0, 0]);
    f64s(&mut want, &k);
    f64s(&mut want, &d);
    f64s(&mut want, &[-1.0, 0.0, 2.5]);
    want.extend_from_slice(&[2, 0, 0, 0, 0, 0, 0, 0]);
    f64s(&mut want, &[0.25, 0.75]);
    want.push(1);
    assert_eq!(want.len(), 4 + 217);
    assert_eq!(m.to_cdr(), want);
    assert_eq!(Impedance::from_cdr(&want).unwrap(), m);
}

#[test]
fn encode_reuses_the_buffer() {
    let m = WrenchStamped { header: hdr(1, 2, "ft"), ..Default::default() };
    let mut buf = Vec::with_capacity(128);
    let p = buf.as_ptr();
    m.encode_into(&mut buf);
    m.encode_into(&mut buf);
    assert_eq!(buf.as_ptr(), p);
    assert_eq!(buf, m.to_cdr());
}

#[test]
fn precise_errors() {
    let e = WrenchStamped::from_cdr(&[0, 1]).unwrap_err();
    assert_eq!(e.kind, CdrErrorKind::MissingHeader);
    let e = WrenchStamped::from_cdr(&[0, 0, 0, 0, 1, 0, 0, 0]).unwrap_err();
    assert_eq!(e.kind, CdrErrorKind::UnsupportedEncapsulation([0, 0, 0, 0]));
    assert!(e.to_string().contains("expected encapsulation header 00 01 00 00"), "{e}");
    // truncated in the force
    let full = WrenchStamped::default().to_cdr();
    let e = WrenchStamped::from_cdr(&full[..30]).unwrap_err();
    assert!(matches!(e.kind, CdrErrorKind::UnexpectedEnd { what: "wrench.force", .. }), "{e:?}");
    // a string length that claims 4 GB
    let mut b = vec![0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
    b.extend_from_slice(&u32::MAX.to_le_bytes());
    let e = WrenchStamped::from_cdr(&b).unwrap_err();
    assert_eq!(e.offset, 16);
    assert!(matches!(e.kind, CdrErrorKind::LengthTooLarge { what: "header.frame_id", .. }));
    // a string without its NUL
    let mut b = WrenchStamped { header: hdr(0, 0, "x"), ..Default::default() }.to_cdr();
    b[17] = b'y';
    assert_eq!(WrenchStamped::from_cdr(&b).unwrap_err().kind, CdrErrorKind::StringNotTerminated);
    // a sequence count larger than what remains
    let mut b = JointState::default().to_cdr();
    b[20..24].copy_from_slice(&1_000_000u32.to_le_bytes());
    assert!(matches!(JointState::from_cdr(&b).unwrap_err().kind, CdrErrorKind::LengthTooLarge { .. }));
    // a bool that is neither 0 nor 1
    let mut b = Impedance::default().to_cdr();
    let last = b.len() - 1;
    b[last] = 7;
    assert_eq!(Impedance::from_cdr(&b).unwrap_err().kind, CdrErrorKind::InvalidBool(7));
}

#[test]
fn pose_with_covariance_stamped_bytes() {
    let mut covariance = [0.0; 36];
    for (n, c) in covariance.iter_mut().enumerate() {
        *c = n as f64 * 0.5;
    }
    let m = PoseWithCovarianceStamped {
        header: hdr(7, 8, "base"),
        pose: Pose { position: Point { x: 0.5, y: -0.25, z: 1.0 }, orientation: Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 } },
        covariance,
    };
    // the PoseStamped layout, then the 36 covariance values (a fixed array: no count)
    let mut want = vec![0, 1, 0, 0];
    want.extend_from_slice(&7i32.to_le_bytes());
    want.extend_from_slice(&8u32.to_le_bytes());
    want.extend_from_slice(&[5, 0, 0, 0, b'b', b'a', b's', b'e', 0, 0, 0, 0, 0, 0, 0, 0]);
    f64s(&mut want, &[0.5, -0.25, 1.0, 0.0, 0.0, 0.6, 0.8]);
    f64s(&mut want, &covariance);
    assert_eq!(want.len(), 4 + 24 + 56 + 288);
    assert_eq!(m.to_cdr(), want);
    assert_eq!(PoseWithCovarianceStamped::from_cdr(&want).unwrap(), m);
    assert!(PoseWithCovarianceStamped::from_cdr(&want[..want.len() - 1]).unwrap_err().to_string().contains("covariance"));
    let s = ros2msg_schema(MsgType::PoseWithCovarianceStamped);
    assert!(s.starts_with("std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n") && s.contains("float64[36] covariance"));
    // JSON (replay's output) keeps all 36
    let back: PoseWithCovarianceStamped = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
    assert_eq!(back, m);
}

#[test]
fn schemas_name_their_dependencies() {
    let s = ros2msg_schema(MsgType::WrenchStamped);
    assert!(s.starts_with("std_msgs/Header header\ngeometry_msgs/Wrench wrench\n"));
    for dep in ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/Vector3"] {
        assert!(s.contains(dep), "{dep} missing");
    }
    assert!(ros2msg_schema(MsgType::Impedance).contains("float64[9] stiffness"));
}

/// A small deterministic generator for the fuzz loops (xorshift64*).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
}

fn cdr_of(m: Msg) -> Vec<u8> {
    let mut b = vec![];
    m.encode_into(&mut b);
    b
}

/// A scene update with one of each primitive, a deletion and a metadata pair.
fn scene_update() -> Vec<u8> {
    let line =
        LinePrimitive { points: vec![Point::default(); 2], colors: vec![Color::default()], indices: vec![0, 1], ..Default::default() };
    let entity = SceneEntity {
        frame_id: "table".into(),
        id: "leg".into(),
        metadata: vec![KeyValuePair { key: "k".into(), value: "v".into() }],
        arrows: vec![ArrowPrimitive::default()],
        cubes: vec![ShapePrimitive::default()],
        spheres: vec![ShapePrimitive::default()],
        cylinders: vec![CylinderPrimitive::default()],
        lines: vec![line],
        triangles: vec![TriangleListPrimitive { points: vec![Point::default(); 3], ..Default::default() }],
        texts: vec![TextPrimitive { text: "leg 1".into(), ..Default::default() }],
        models: vec![ModelPrimitive { url: "m.stl".into(), media_type: "model/stl".into(), data: vec![1, 2, 3], ..Default::default() }],
        ..Default::default()
    };
    let deletion = SceneEntityDeletion { id: "old".into(), ..Default::default() };
    cdr_of(Msg::SceneUpdate(SceneUpdate { header: hdr(11, 12, "world"), deletions: vec![deletion], entities: vec![entity] }))
}

/// Random bytes and mutations of valid payloads, through every decoder: errors are fine,
/// panics are not, and whatever decodes re-encodes to a payload that decodes the same.
#[test]
fn fuzz_decoders_never_panic() {
    let seeds: Vec<Vec<u8>> = vec![
        WrenchStamped { header: hdr(1, 2, "ft_sensor"), ..Default::default() }.to_cdr(),
        PoseStamped { header: hdr(3, 4, "world"), ..Default::default() }.to_cdr(),
        JointState {
            header: hdr(5, 6, "lwr"),
            name: vec!["a1".into(), "a2".into()],
            position: vec![0.1, 0.2],
            velocity: vec![0.0, 0.0],
            effort: vec![1.0, 2.0],
        }
        .to_cdr(),
        Impedance { activations: vec![0.5, 0.5], ..Default::default() }.to_cdr(),
        // every other type too, with its sequences and strings not empty, so that the
        // mutations reach their nested decoders
        scene_update(),
        {
            let t = FrameTransform { parent_frame_id: "world".into(), child_frame_id: "tool".into(), ..Default::default() };
            cdr_of(Msg::FrameTransforms(FrameTransforms { header: hdr(7, 8, "world"), transforms: vec![t.clone(), t] }))
        },
        cdr_of(Msg::PoseWithCovarianceStamped(PoseWithCovarianceStamped { header: hdr(9, 10, "map"), ..Default::default() })),
    ];
    assert_eq!(seeds.len(), MsgType::ALL.len(), "a seed of every type");
    let mut rng = Rng(0x9E3779B97F4A7C15);
    // SUPPLE_FUZZ_ITERATIONS runs a longer soak than the default of the normal test run
    let iterations: usize = std::env::var("SUPPLE_FUZZ_ITERATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(200_000);
    let mut decoded = 0usize;
    for i in 0..iterations {
        let bytes: Vec<u8> = if i % 4 == 0 {
            let n = (rng.next() % 300) as usize;
            let mut b: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            if n >= 2 {
                b[0] = 0;
                b[1] = 1;
            }
            b
        } else {
            let mut b = seeds[(rng.next() % seeds.len() as u64) as usize].clone();
            for _ in 0..1 + rng.next() % 4 {
                match rng.next() % 3 {
                    0 if !b.is_empty() => {
                        let at = (rng.next() as usize) % b.len();
                        b[at] = rng.next() as u8;
                    }
                    1 => b.truncate((rng.next() as usize) % (b.len() + 1)),
                    _ => {
                        let at = (rng.next() as usize) % (b.len() + 1);
                        b.insert(at, rng.next() as u8);
                    }
                }
            }
            b
        };
        for ty in MsgType::ALL {
            if let Ok(m) = ty.decode(&bytes) {
                decoded += 1;
                let mut again = Vec::new();
                m.encode_into(&mut again);
                let m2 = ty.decode(&again).expect("re-encoded payload decodes");
                // NaN payloads are legal CDR; compare the bytes, not the floats.
                let mut again2 = Vec::new();
                m2.encode_into(&mut again2);
                assert_eq!(again, again2);
            }
        }
    }
    assert!(decoded > 1000, "the mutations should leave many payloads decodable ({decoded})");
}

#[test]
fn decode_into_gives_what_from_cdr_gives_reusing_the_message() {
    let a = JointState {
        header: hdr(3, 4, "base_long_frame_name"),
        name: (0..7).map(|i| format!("joint_{i}")).collect(),
        position: vec![0.5; 7],
        velocity: vec![0.25; 7],
        effort: vec![1.0; 7],
    };
    let b = JointState { header: hdr(5, 6, "b"), name: vec!["j".into(); 2], position: vec![1.0; 2], velocity: vec![], effort: vec![2.0] };
    let c = Impedance { header: hdr(7, 8, "base"), activations: vec![0.1, 0.9], safe_mode: true, ..Default::default() };
    let mut into = MsgType::WrenchStamped.default_msg();
    // another type, a longer message, then a shorter one over it: each equals its decode
    for m in [Msg::JointState(a.clone()), Msg::JointState(b), Msg::JointState(a), Msg::Impedance(c)] {
        let mut bytes = vec![];
        m.encode_into(&mut bytes);
        m.msg_type().decode_into(&bytes, &mut into).unwrap();
        assert_eq!(into, m.msg_type().decode(&bytes).unwrap());
        assert_eq!(into, m);
        // a cut payload is an error, as from_cdr says
        let e = m.msg_type().decode_into(&bytes[..bytes.len() - 3], &mut into).unwrap_err();
        assert_eq!(e, m.msg_type().decode(&bytes[..bytes.len() - 3]).unwrap_err());
    }
    let w = WrenchStamped { header: hdr(1, 2, "ft"), ..Default::default() };
    let mut into = Msg::WrenchStamped(WrenchStamped::default());
    MsgType::WrenchStamped.decode_into(&w.to_cdr(), &mut into).unwrap();
    assert_eq!(into, Msg::WrenchStamped(w));
    let mut p = MsgType::PoseStamped.default_msg();
    let pose = PoseStamped { header: hdr(9, 1, "x"), ..Default::default() };
    MsgType::PoseStamped.decode_into(&pose.to_cdr(), &mut p).unwrap();
    assert_eq!(p, Msg::PoseStamped(pose));
}
