//! TP-GMR: one regression step for K = 5, D = 9, one input (goal: under 2 µs, no
//! allocation), and setting the frames (the product of Eq. 1 and the conditioning's
//! constant parts; once per situation for constant frames, every step for moving ones).
//!
//!   cargo bench -p supple-tpgmm --bench gmr

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use supple_tpgmm::gmr::Gmr;
use supple_tpgmm::TpGmm;

fn model(k: usize, p: usize, d: usize) -> TpGmm {
    let mut r = rand_pcg::Pcg64::seed_from_u64(5);
    let (variables, frame_names, position) = TpGmm::default_names(d, p);
    let mut sigma = vec![];
    for _ in 0..k * p {
        let a = DMatrix::from_fn(d, d, |_, _| r.random_range(-1.0..1.0));
        let s = &a * a.transpose() + DMatrix::identity(d, d) * 0.3;
        sigma.extend((0..d * d).map(|n| s[(n / d, n % d)]));
    }
    TpGmm {
        dim: d,
        frames: p,
        components: k,
        priors: vec![1.0 / k as f64; k],
        mu: (0..k * p * d).map(|_| r.random_range(-2.0..2.0)).collect(),
        sigma,
        variables,
        frame_names,
        position,
        stiffness: None,
        training: None,
    }
}

fn bench(c: &mut Criterion) {
    let (k, p, d) = (5, 2, 9);
    let m = model(k, p, d);
    let mut g = Gmr::new(&m, &[0]).unwrap();
    let mut a = vec![0.0; p * d * d];
    for j in 0..p {
        for r in 0..d {
            a[j * d * d + r * d + r] = 1.0;
        }
        a[j * d * d + 1] = 0.2 * j as f64;
    }
    let b: Vec<f64> = (0..p * d).map(|n| 0.1 * n as f64).collect();
    g.set_frames(&a, &b).unwrap();
    let mut group = c.benchmark_group("gmr");
    let mut t = 0.0;
    group.bench_function("step_k5_d9_one_input", |bn| {
        bn.iter(|| {
            t += 1e-3;
            if t > 2.0 {
                t = -2.0;
            }
            g.step(black_box(&[t])).unwrap();
            g.mean()[0]
        })
    });
    group.bench_function("set_frames_k5_p2_d9", |bn| bn.iter(|| g.set_frames(black_box(&a), &b).unwrap()));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
