//! Decoding one NatNet frame with 4 rigid bodies (and 20 labelled markers, as Motive sends
//! with the bodies' markers), NatNet 3.0 and 4.1: the source's walk in place beside the
//! natnet crate's full decoder, side by side in one run. Goal: under 1 µs a frame.
//!
//! cargo bench -p supple-optitrack --bench natnet

use criterion::{criterion_group, criterion_main, Criterion};
use natnet::{FrameOfData, FrameTiming, LabeledMarker, RawSection, RigidBody, Version};
use std::hint::black_box;
use supple_optitrack::frame::{parse_frame, Layout};

fn frame(v: Version) -> Vec<u8> {
    let empty = || RawSection { count: 0, payload: Vec::new() };
    FrameOfData {
        frame_number: 162_734,
        marker_sets: Vec::new(),
        other_markers: Vec::new(),
        rigid_bodies: (1..=4)
            .map(|i| RigidBody {
                id: i,
                position: [0.1 * i as f32, 1.45, -0.73],
                orientation: [-0.05, 0.51, 0.04, -0.86],
                mean_marker_error: 0.0002,
                params: 1,
            })
            .collect(),
        skeletons: empty(),
        assets: empty(),
        labeled_markers: (0..20)
            .map(|k| LabeledMarker {
                id: ((k / 5 + 1) << 16) | (k % 5 + 1),
                position: [0.1, 1.4, -0.7],
                size: 0.014,
                params: 0x0a,
                residual: 0.0001,
            })
            .collect(),
        force_plates: empty(),
        devices: empty(),
        timing: FrameTiming {
            timecode: 0,
            timecode_subframe: 0,
            timestamp: 1356.1,
            camera_mid_exposure: 4_490_000_000,
            camera_data_received: 4_490_010_000,
            transmit: 4_490_018_000,
            precision_timestamp_secs: 0,
            precision_timestamp_fractional_secs: 0,
        },
        params: 0,
    }
    .to_datagram(v)
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("natnet_frame_4_bodies");
    for (name, v) in [("3.0", Version::new(3, 0, 0, 0)), ("4.1", Version::V4_1)] {
        let d = frame(v);
        let layout = Layout::of(v).unwrap();
        g.bench_function(format!("{name}_walk_in_place"), |b| {
            b.iter(|| {
                let f = parse_frame(black_box(&d), layout).unwrap();
                let mut s = 0.0f32;
                for body in f.bodies() {
                    s += body.position[0] + body.orientation[3];
                }
                (s, f.timing.latency_s(10_000_000))
            })
        });
        g.bench_function(format!("{name}_natnet_crate_decoder"), |b| {
            b.iter(|| {
                let f = FrameOfData::parse(black_box(&d), v).unwrap();
                f.rigid_bodies.iter().map(|b| b.position[0] + b.orientation[3]).sum::<f32>()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
