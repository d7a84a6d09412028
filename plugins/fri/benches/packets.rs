//! Decoding one FRI measurement (916 bytes) and encoding one command (376 bytes), what
//! the sink does every KRC cycle. Goal: under 100 ns each.
//!
//! cargo bench -p supple-fri --bench packets

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use supple_fri::packet::{flags, Command, Measurement, Quality, State, COMMAND_LEN, MEASUREMENT_LEN};

fn bench(c: &mut Criterion) {
    let mut m = Measurement::default();
    m.interface.state = State::Command;
    m.interface.quality = Quality::Perfect;
    m.msr_jnt_pos = [0.1, -0.4, 0.2, 1.2, 0.0, -0.6, 0.3];
    for (i, v) in m.jacobian.iter_mut().enumerate() {
        *v = i as f32 * 0.01;
    }
    let mut wire = [0u8; MEASUREMENT_LEN];
    m.encode(&mut wire);
    let mut cmd = Command {
        cmd_flags: flags::JOINT_POSITION | flags::JOINT_TORQUE | flags::JOINT_STIFFNESS | flags::JOINT_DAMPING,
        ..Default::default()
    };
    cmd.add_jnt_trq = [1.0, -2.0, 3.0, -4.0, 0.5, 0.25, -0.125];
    cmd.jnt_damping = [0.7; 7];
    let mut out = [0u8; COMMAND_LEN];
    let mut g = c.benchmark_group("fri");
    g.bench_function("decode_measurement", |b| b.iter(|| Measurement::decode(black_box(&wire[..])).unwrap()));
    g.bench_function("encode_command", |b| {
        b.iter(|| {
            black_box(&cmd).encode(&mut out);
            out[10]
        })
    });
    g.bench_function("answer_checked_and_encoded", |b| {
        let mut counter = 0u16;
        b.iter(|| {
            let m = Measurement::decode(black_box(&wire[..])).unwrap();
            cmd.answering(&m, &mut counter);
            assert!(cmd.all_finite());
            cmd.encode(&mut out);
            out[0]
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
