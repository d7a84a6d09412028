//! The LWR 4+ model's speed: RNEA and the mass matrix at random configurations.
//!
//! cargo bench -p supple-robot --bench dynamics

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../urdf/kuka_lwr4plus.urdf");
    let mut robot = supple_robot::Robot::from_urdf(&urdf).unwrap();
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let qs: Vec<[f64; 7]> = (0..64).map(|_| std::array::from_fn(|_| r.random_range(-1.5..1.5))).collect();
    let qd = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6];
    let qdd = [1.0, -0.5, 0.2, 0.3, -1.0, 0.4, 0.1];
    let mut tau = [0.0; 7];
    let mut m = [0.0; 49];
    let mut k = 0;
    let mut g = c.benchmark_group("lwr4plus");
    g.bench_function("rnea", |b| {
        b.iter(|| {
            k = (k + 1) % 64;
            robot.rnea(&qs[k], &qd, &qdd, &mut tau).unwrap();
            black_box(tau[0])
        })
    });
    g.bench_function("mass_matrix", |b| {
        b.iter(|| {
            k = (k + 1) % 64;
            robot.mass_matrix(&qs[k], &mut m).unwrap();
            black_box(m[0])
        })
    });
    g.bench_function("forward_kinematics", |b| {
        b.iter(|| {
            k = (k + 1) % 64;
            robot.update_kinematics(&qs[k]).unwrap();
            black_box(robot.frame_pose(0))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
