//! The TP-GMM's speed goals, beside the NumPy reference (../shared/tools/numpy_em_bench.py):
//! one EM iteration at N = 27,000, D = 9, P = 2, K = 5, and one policy step at K = 5,
//! P = 2, D = 9.
//!
//!   cargo bench -p supple-tpgmm --bench tpgmm
//!   SUPPLE_BENCH_CSV=DIR cargo bench ...   (DIR from numpy_em_bench.py --csv-dir DIR: the same data)

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Rotation3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::hint::black_box;
use supple_tpgmm::em::Em;
use supple_tpgmm::model::TpGmm;
use supple_tpgmm::policy::{Policy, PolicyConfig};
use supple_tpgmm::{StiffnessSet, TaskData};

const N: usize = 27_000;
const D: usize = 9;
const P: usize = 2;
const K: usize = 5;

/// The NumPy benchmark's data: ξ ~ N(0, I); frame 0 the identity; frame 1 a random
/// rotation R (blockdiag(R, R, R)) and b = [p; 0; 0], p ~ N(0, I).
fn data() -> TaskData {
    if let Ok(dir) = std::env::var("SUPPLE_BENCH_CSV") {
        let mut d = TaskData::new(0, P);
        let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        for f in files {
            supple_tpgmm::read_csv(&f, &mut d).unwrap();
        }
        return d;
    }
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let mut nrm = || -> f64 { StandardNormal.sample(&mut r) };
    let mut t = vec![];
    let mut xi = vec![];
    let mut a = vec![];
    let mut b = vec![];
    let mut r2 = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    for n in 0..N {
        t.push(n as f64 * 0.01);
        for _ in 0..D {
            xi.push(nrm());
        }
        for rr in 0..D {
            for c in 0..D {
                a.push(if rr == c { 1.0 } else { 0.0 });
            }
        }
        b.extend([0.0; D]);
        let axis = Unit::new_normalize(Vector3::new(r2.random::<f64>() - 0.5, r2.random::<f64>() - 0.5, r2.random::<f64>() - 0.5));
        let rot = Rotation3::from_axis_angle(&axis, r2.random::<f64>() * std::f64::consts::TAU);
        let mut blk = [0.0; D * D];
        for k in 0..3 {
            for rr in 0..3 {
                for c in 0..3 {
                    blk[(3 * k + rr) * D + 3 * k + c] = rot[(rr, c)];
                }
            }
        }
        a.extend(blk);
        b.extend([nrm(), nrm(), nrm(), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }
    let mut d = TaskData::new(D, P);
    d.push_demo("bench", &t, &xi, &a, &b, None).unwrap();
    d
}

/// The NumPy benchmark's start: priors 1/K, centres at K data points, identity covariances.
fn start_model(data: &TaskData) -> TpGmm {
    let (vars, frames, pos) = TpGmm::default_names(D, P);
    let n = data.len();
    let local = data.local();
    let mut mu = vec![];
    for i in 0..K {
        let pick = (i * 7919 + 13) % n;
        for frame in &local {
            for c in 0..D {
                mu.push(frame[c * n + pick]);
            }
        }
    }
    let mut sigma = vec![];
    for _ in 0..K * P {
        for r in 0..D {
            for c in 0..D {
                sigma.push(if r == c { 1.0 } else { 0.0 });
            }
        }
    }
    TpGmm {
        dim: D,
        frames: P,
        components: K,
        priors: vec![1.0 / K as f64; K],
        mu,
        sigma,
        variables: vars,
        frame_names: frames,
        position: pos,
        stiffness: None,
        training: None,
    }
}

fn bench(c: &mut Criterion) {
    let data = data();
    let mut em = Em::new(&data, K, 0);
    let mut model = start_model(&data);
    let mut g = c.benchmark_group("tpgmm");
    g.sample_size(40);
    // as the fit runs it: the E-step and the M-step's sums in one pass
    g.bench_function("em_iteration_n27000_d9_p2_k5", |b| {
        b.iter(|| {
            let ll = em.e_step_with_sums(&model).unwrap();
            em.m_step_from_sums(&mut model, 1e-8);
            black_box(ll)
        })
    });
    g.bench_function("em_iteration_two_passes", |b| {
        b.iter(|| {
            let ll = em.e_step(&model).unwrap();
            em.m_step(&mut model, 1e-8);
            black_box(ll)
        })
    });
    g.bench_function("e_step", |b| b.iter(|| black_box(em.e_step(&model).unwrap())));
    g.bench_function("m_step", |b| b.iter(|| em.m_step(black_box(&mut model), 1e-8)));
    let mut em1 = Em::new(&data, K, 1);
    g.bench_function("em_iteration_one_thread", |b| {
        b.iter(|| {
            let ll = em1.e_step_with_sums(&model).unwrap();
            em1.m_step_from_sums(&mut model, 1e-8);
            black_box(ll)
        })
    });
    // the policy on the fitted model, frames changing at every step as in the NumPy loop
    model.stiffness = Some(StiffnessSet {
        estimator: "bench".into(),
        matrices: (0..K)
            .map(|i| {
                let s = 200.0 * (i + 1) as f64;
                [s, 10.0, 0.0, 10.0, s, 0.0, 0.0, 0.0, s]
            })
            .collect(),
        made_by: None,
    });
    let mut pol = Policy::new(&model, PolicyConfig::default()).unwrap();
    // and with the node's default: activations low-passed with τ = 50 ms at 1 kHz
    let mut filtered = Policy::new(&model, PolicyConfig { activation_tau_s: 0.05, step_s: 0.001, ..Default::default() }).unwrap();
    let steps: Vec<usize> = (0..100).collect();
    let mut k = 0;
    for (name, p) in [("policy_step_k5_p2_d9", &mut pol), ("policy_step_filtered", &mut filtered)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let n = steps[k % 100];
                k += 1;
                let (a, bb) = data.frames_at(n);
                black_box(p.step(data.xi_at(n), a, bb).unwrap().force[0])
            })
        });
    }
    let mut ker = supple_tpgmm::gauss::kernel_for(&model).unwrap();
    g.bench_function("gauss_step_only", |b| {
        b.iter(|| {
            let n = steps[k % 100];
            k += 1;
            let (a, bb) = data.frames_at(n);
            ker.step(data.xi_at(n), a, bb, false).unwrap();
            black_box(ker.activations()[0])
        })
    });
    // worst case: both frames move (no identity frame to take the fast path)
    let mut moved_a: Vec<f64> = (0..100).flat_map(|n| data.frames_at(n).0.to_vec()).collect();
    for n in 0..100 {
        let o = n * P * D * D;
        let second: Vec<f64> = moved_a[o + D * D..o + 2 * D * D].to_vec();
        moved_a[o..o + D * D].copy_from_slice(&second);
    }
    g.bench_function("policy_step_two_moving_frames", |b| {
        b.iter(|| {
            let n = steps[k % 100];
            k += 1;
            let a = &moved_a[n * P * D * D..(n + 1) * P * D * D];
            let bb = data.frames_at(n).1;
            black_box(pol.step(data.xi_at(n), a, bb).unwrap().force[0])
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
