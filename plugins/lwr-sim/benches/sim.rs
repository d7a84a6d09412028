//! One simulated second of the arm and its controller at 1 kHz (1,000 steps), holding the
//! table under a stiff command and a push.
//!
//! cargo bench -p supple-lwr-sim --bench sim

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use supple_lwr_sim::sim_api::*;

fn bench(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf");
    let k = [1500.0, 0.0, 0.0, 0.0, 1500.0, 0.0, 0.0, 0.0, 800.0];
    let d = [100.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 70.0];
    let cmd = CartesianCommand { stiffness: k, damping: d, force: [0.0; 3] };
    let mut g = c.benchmark_group("lwr_sim");
    g.sample_size(30);
    g.bench_function("one_simulated_second_1khz", |b| {
        b.iter_batched(
            || {
                Sim::new(
                    &root.join("kuka_lwr4plus.urdf"),
                    Some(&root.join("table_payload.urdf")),
                    SimConfig { setpoint: Setpoint::Initial, ..Default::default() },
                )
                .unwrap()
            },
            |mut sim| {
                for i in 0..1000 {
                    let push = if i > 200 { 8.0 } else { 0.0 };
                    sim.step(0.001, &cmd, &[push, 0.0, -push, 0.0, 0.0, 0.0]).unwrap();
                }
                black_box(sim.state().q[0])
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
