//! Mutated frames against the frame walk: flipped bits, overwritten counts, cut and grown
//! datagrams and random bytes, from frames of the four versions with every section in use.
//! The walk never panics (and allocates nothing: tests/alloc.rs), and wherever the natnet
//! crate's strict decoder reads a frame the walk reads the same bodies and times. (The
//! long campaign is `fuzz/`: cargo-fuzz on nightly; this runs in every test run.)

use natnet::{FrameOfData, FrameTiming, LabeledMarker, MarkerSet, ParsePolicy, RawSection, RigidBody, Skeleton, Version};
use rand::{Rng, SeedableRng};
use supple_optitrack::frame::{parse_frame, Layout};

fn seeds() -> Vec<(Version, Vec<u8>)> {
    let mut out = Vec::new();
    for v in [Version::new(3, 0, 0, 0), Version::new(3, 1, 0, 0), Version::new(4, 0, 0, 0), Version::V4_1] {
        for n in 0..4 {
            let body = |i: i32| RigidBody {
                id: i,
                position: [0.1 * i as f32, 1.5, -0.2],
                orientation: [0.0, 0.0, 0.0, 1.0],
                mean_marker_error: 0.0002,
                params: 1,
            };
            let f = FrameOfData {
                frame_number: 7 + n,
                marker_sets: (0..n)
                    .map(|i| MarkerSet { name: format!("set{i}"), markers: vec![[0.1, 0.2, 0.3]; i as usize + 1] })
                    .collect(),
                other_markers: vec![[0.5, 0.5, 0.5]; n as usize],
                rigid_bodies: (0..n).map(body).collect(),
                skeletons: RawSection::from_skeletons(
                    &(0..n.min(2)).map(|i| Skeleton { id: i, rigid_bodies: vec![body(100 + i)] }).collect::<Vec<_>>(),
                )
                .unwrap(),
                assets: RawSection { count: 0, payload: Vec::new() },
                labeled_markers: (0..n)
                    .map(|i| LabeledMarker { id: (1 << 16) | i, position: [0.1, 1.4, -0.7], size: 0.014, params: 0x0a, residual: 0.0001 })
                    .collect(),
                force_plates: RawSection { count: 0, payload: Vec::new() },
                devices: RawSection { count: 0, payload: Vec::new() },
                timing: FrameTiming {
                    timecode: 1,
                    timecode_subframe: 2,
                    timestamp: 3.5,
                    camera_mid_exposure: 100,
                    camera_data_received: 150,
                    transmit: 200,
                    precision_timestamp_secs: 0,
                    precision_timestamp_fractional_secs: 0,
                },
                params: 0,
            };
            out.push((v, f.to_datagram(v).unwrap()));
        }
    }
    out
}

fn check(v: Version, d: &[u8]) -> bool {
    let walked = parse_frame(d, Layout::of(v).unwrap());
    if let Ok(f) = &walked {
        for b in f.bodies() {
            std::hint::black_box(b);
        }
    }
    match FrameOfData::parse_with_policy(d, v, ParsePolicy::Strict) {
        Ok(full) => {
            let f = walked.unwrap_or_else(|e| panic!("NatNet {v}: the crate read a frame the walk refused ({e}): {d:02x?}"));
            let a: Vec<_> = f.bodies().map(|b| (b.id, b.position.map(f32::to_bits), b.orientation.map(f32::to_bits), b.params)).collect();
            let b: Vec<_> =
                full.rigid_bodies.iter().map(|b| (b.id, b.position.map(f32::to_bits), b.orientation.map(f32::to_bits), b.params)).collect();
            assert_eq!(a, b, "NatNet {v}: {d:02x?}");
            assert_eq!((f.frame_number, f.timing.transmit, f.params), (full.frame_number, full.timing.transmit, full.params));
            true
        }
        Err(_) => false,
    }
}

#[test]
fn mutated_frames_never_panic_and_agree_with_the_crate_where_it_reads_them() {
    let seeds = seeds();
    for (v, d) in &seeds {
        assert!(check(*v, d), "a seed of NatNet {v} does not decode");
    }
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2013);
    let (mut agreed, mut n) = (0usize, 0usize);
    // 300,000 mutants: some seconds in the test profile
    for _ in 0..300_000 {
        let (v, seed) = &seeds[rng.random_range(0..seeds.len())];
        let mut d = seed.clone();
        for _ in 0..rng.random_range(1..4) {
            match rng.random_range(0..6) {
                0 if !d.is_empty() => {
                    let i = rng.random_range(0..d.len());
                    d[i] ^= 1 << rng.random_range(0..8);
                }
                1 if d.len() >= 12 => {
                    // a count or size overwritten: at an aligned word, a value from the edges
                    let i = 4 + 4 * rng.random_range(0..(d.len() - 4) / 4);
                    let w = [0i32, 1, -1, 2, 38, 1000, i32::MAX, i32::MIN, rng.random()][rng.random_range(0..9)];
                    if i + 4 <= d.len() {
                        d[i..i + 4].copy_from_slice(&w.to_le_bytes());
                    }
                }
                2 => d.truncate(rng.random_range(0..=d.len())),
                3 => {
                    let extra: Vec<u8> = (0..rng.random_range(1..64)).map(|_| rng.random()).collect();
                    let at = rng.random_range(0..=d.len());
                    d.splice(at..at, extra);
                }
                4 => d = (0..rng.random_range(0..300)).map(|_| rng.random()).collect(),
                _ => {
                    if !d.is_empty() {
                        let i = rng.random_range(0..d.len());
                        d[i] = rng.random();
                    }
                }
            }
        }
        if d.len() >= 2 && rng.random_bool(0.9) {
            d[0] = 7;
            d[1] = 0;
        }
        n += 1;
        agreed += check(*v, &d) as usize;
    }
    // some mutants still decode (a changed float, a grown tail the walk ignores): both read them alike
    assert!(agreed > 1000, "{agreed} of {n} mutants decoded");
}
