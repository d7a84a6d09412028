//! The Gaussian product and activations against a direct computation, the policy's
//! limits, its refusal of bad input, and the model file.
// The loops index several arrays at once by the equations' subscripts, as the code under
// test does.
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use nalgebra::{DMatrix, DVector};
use supple_tpgmm::gauss::{kernel_for, StepError};
use supple_tpgmm::model::TpGmm;
use supple_tpgmm::policy::{Policy, PolicyConfig};
use supple_tpgmm::{fit, FitOptions, StiffnessSet};

fn model(d: usize, p: usize, k: usize, seed: u64) -> TpGmm {
    let (data, _) = sample(d, p, k, 4, 120, seed);
    fit(&data, &FitOptions { components: k, max_iter: 30, seed, ..Default::default() }, |_, _| {}).unwrap().model
}

/// A pose-like frame: blockdiag(B, …, B) of one scaled, turned 3 × 3 block, b = [p; 0; …].
fn block_frame(d: usize, r: &mut rand_pcg::Pcg64Mcg) -> (DMatrix<f64>, DVector<f64>) {
    let (q, _) = random_frame(3, r);
    let a = DMatrix::from_fn(d, d, |i, j| if i / 3 == j / 3 { q[(i % 3, j % 3)] } else { 0.0 });
    (a, DVector::from_fn(d, |i, _| if i < 3 { normal(r) * 3.0 } else { 0.0 }))
}

#[test]
fn product_and_activations_match_a_direct_computation() {
    // D = 9 with K > 4 is the kernel's eight lanes (K = 9: two groups, the second one
    // component and seven copies), every other case four
    for (d, p, k, seed) in [(9, 2, 5, 1), (3, 2, 3, 2), (6, 3, 2, 3), (9, 2, 3, 4), (9, 2, 9, 5)] {
        let m = model(d, p, k, seed);
        let mut ker = kernel_for(&m).unwrap();
        let mut r = rng(seed + 100);
        for it in 0..30 {
            // dense frames; pose frames (3 × 3 blocks, the kernel's block path), their
            // offset on the position only; and the identity first, then pose frames
            let frames: Vec<_> = (0..p)
                .map(|j| match it % 3 {
                    0 => random_frame(d, &mut r),
                    1 => block_frame(d, &mut r),
                    _ if j == 0 => (DMatrix::identity(d, d), DVector::zeros(d)),
                    _ => block_frame(d, &mut r),
                })
                .collect();
            let xi = DVector::from_fn(d, |_, _| normal(&mut r));
            let a: Vec<f64> = frames.iter().flat_map(|(aj, _)| aj.transpose().iter().copied().collect::<Vec<_>>()).collect();
            let b: Vec<f64> = frames.iter().flat_map(|(_, bj)| bj.iter().copied().collect::<Vec<_>>()).collect();
            ker.step(xi.as_slice(), &a, &b, true).unwrap();
            // direct: Eq. (1) with explicit inverses, Eq. (2) with global-frame densities
            let mut logp = vec![];
            for i in 0..k {
                let mut lam = DMatrix::zeros(d, d);
                let mut eta = DVector::zeros(d);
                let mut lp = m.priors[i].ln();
                for (j, (aj, bj)) in frames.iter().enumerate() {
                    let s = DMatrix::from_row_slice(d, d, m.sigma(i, j));
                    let mu = DVector::from_column_slice(m.mu(i, j));
                    let sg = aj * &s * aj.transpose();
                    let mg = aj * mu + bj;
                    let inv = sg.clone().try_inverse().unwrap();
                    eta += &inv * &mg;
                    lam += &inv;
                    let diff = &xi - &mg;
                    lp += -0.5 * (diff.transpose() * &inv * &diff)[0] - 0.5 * sg.determinant().ln();
                }
                let cov = lam.try_inverse().unwrap();
                let mean = &cov * eta;
                let got = DVector::from_column_slice(&ker.mu_hat()[i * d..(i + 1) * d]);
                assert!((&got - &mean).norm() < 1e-8 * (1.0 + mean.norm()), "µ̂ {i}: {got} vs {mean}");
                let sh = DMatrix::from_row_slice(d, d, &ker.sigma_hat(i));
                assert!((&sh - &cov).norm() < 1e-8 * (1.0 + cov.norm()));
                for rr in 0..3 {
                    for cc in 0..3 {
                        let v = ker.position_cov()[i * 9 + rr * 3 + cc];
                        assert!((v - cov[(rr, cc)]).abs() < 1e-8 * (1.0 + cov.norm()));
                    }
                }
                logp.push(lp);
            }
            let mx = logp.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let z: f64 = logp.iter().map(|v| (v - mx).exp()).sum();
            for i in 0..k {
                let h = (logp[i] - mx).exp() / z;
                assert!((ker.activations()[i] - h).abs() < 1e-9, "h {i}");
            }
        }
    }
}

fn with_stiffness(mut m: TpGmm) -> TpGmm {
    let k = m.components;
    m.stiffness = Some(StiffnessSet {
        estimator: "test".into(),
        matrices: (0..k)
            .map(|i| {
                let s = 100.0 * (i + 1) as f64;
                [s, 0.0, 0.0, 0.0, 2.0 * s, 0.0, 0.0, 0.0, 50.0 * (i + 1) as f64]
            })
            .collect(),
        made_by: None,
    });
    m
}

#[test]
fn policy_respects_its_limits_and_refuses_bad_input() {
    let m = with_stiffness(model(9, 2, 5, 4));
    let cfg = PolicyConfig { k_min: 120.0, k_max: 600.0, f_max: 5.0, ..Default::default() };
    let mut pol = Policy::new(&m, cfg.clone()).unwrap();
    let mut r = rng(9);
    for _ in 0..200 {
        let frames: Vec<_> = (0..2).map(|_| random_frame(9, &mut r)).collect();
        let xi: Vec<f64> = (0..9).map(|_| normal(&mut r) * 3.0).collect();
        let a: Vec<f64> = frames.iter().flat_map(|(aj, _)| aj.transpose().iter().copied().collect::<Vec<_>>()).collect();
        let b: Vec<f64> = frames.iter().flat_map(|(_, bj)| bj.iter().copied().collect::<Vec<_>>()).collect();
        let c = pol.step(&xi, &a, &b).unwrap().clone();
        let k = nalgebra::Matrix3::from_row_slice(&c.stiffness);
        let e = nalgebra::SymmetricEigen::new(k).eigenvalues;
        assert!(e.min() >= cfg.k_min - 1e-9 && e.max() <= cfg.k_max + 1e-9, "{e}");
        let f = (c.force[0].powi(2) + c.force[1].powi(2) + c.force[2].powi(2)).sqrt();
        assert!(f <= cfg.f_max + 1e-9, "{f}");
        assert!((c.activations.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(c.stiffness.iter().chain(&c.damping).chain(&c.force).all(|v| v.is_finite()));
    }
    let good_a: Vec<f64> =
        [DMatrix::<f64>::identity(9, 9), DMatrix::identity(9, 9)].iter().flat_map(|m| m.iter().copied().collect::<Vec<_>>()).collect();
    let mut xi = vec![0.0; 9];
    xi[0] = f64::NAN;
    assert_eq!(pol.step(&xi, &good_a, &[0.0; 18]).unwrap_err(), StepError::NotFinite);
    let mut sing = good_a.clone();
    for v in sing[81..].iter_mut() {
        *v = 0.0;
    }
    assert_eq!(pol.step(&[0.0; 9], &sing, &[0.0; 18]).unwrap_err(), StepError::SingularFrame(1));
    assert!(matches!(pol.step(&[0.0; 8], &good_a, &[0.0; 18]).unwrap_err(), StepError::Shape(_)));
    // no stiffness, no policy
    assert!(Policy::new(&model(9, 2, 2, 5), PolicyConfig::default()).is_err());
    assert!(Policy::new(&m, PolicyConfig { k_min: 10.0, k_max: 5.0, ..Default::default() }).is_err());
}

#[test]
fn model_file_round_trip_and_bad_files() {
    let dir = supple_testing::Scratch::new("model", "policy");
    let m = with_stiffness(model(9, 2, 3, 6));
    let path = dir.join("m.ron");
    m.save(&path).unwrap();
    let back = TpGmm::load(&path).unwrap();
    assert_eq!(back, m, "RON round trip is exact");
    m.save_json(&dir.join("m.json")).unwrap();
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("m.json")).unwrap()).unwrap();
    assert_eq!(j["components"], 3);
    assert_eq!(j["centers"][0][1].as_array().unwrap().len(), 9);
    let text = std::fs::read_to_string(&path).unwrap();
    // another version
    std::fs::write(dir.join("v2.ron"), text.replace("format_version: 1", "format_version: 2")).unwrap();
    let e = TpGmm::load(&dir.join("v2.ron")).unwrap_err();
    assert!(e.message.contains("format version 2; this supple reads version 1"), "{e}");
    // does not parse
    std::fs::write(dir.join("bad.ron"), &text[..text.len() / 2]).unwrap();
    let e = TpGmm::load(&dir.join("bad.ron")).unwrap_err();
    assert!(e.message.contains("does not parse at line"), "{e}");
    // inconsistent sizes
    std::fs::write(dir.join("dim.ron"), text.replace("dim: 9", "dim: 8")).unwrap();
    assert!(TpGmm::load(&dir.join("dim.ron")).is_err());
    // missing file
    assert!(TpGmm::load(&dir.join("none.ron")).unwrap_err().message.contains("cannot read"));
}

/// The activations' low-pass filter: the first step is Eq. (2)'s, each later one moves
/// a fraction dt / (τ + dt) of the way to Eq. (2)'s; τ = 0 is Eq. (2) as is, and a reset
/// starts over.
#[test]
fn the_activation_filter_is_first_order_and_resets() {
    let m = with_stiffness(model(9, 2, 5, 4));
    let ident: Vec<f64> =
        [DMatrix::<f64>::identity(9, 9), DMatrix::identity(9, 9)].iter().flat_map(|m| m.iter().copied().collect::<Vec<_>>()).collect();
    let mut r = rng(4);
    let xis: Vec<Vec<f64>> = (0..6).map(|_| (0..9).map(|_| normal(&mut r) * 3.0).collect()).collect();
    let mut raw = Policy::new(&m, PolicyConfig::default()).unwrap();
    let eq2: Vec<Vec<f64>> = xis.iter().map(|xi| raw.step(xi, &ident, &[0.0; 18]).unwrap().activations.clone()).collect();
    let cfg = PolicyConfig { activation_tau_s: 0.009, step_s: 0.001, ..Default::default() };
    let mut pol = Policy::new(&m, cfg).unwrap();
    let alpha = 0.001 / (0.009 + 0.001);
    let mut expect = eq2[0].clone();
    for (n, xi) in xis.iter().enumerate() {
        let h = pol.step(xi, &ident, &[0.0; 18]).unwrap().activations.clone();
        if n > 0 {
            for (e, q) in expect.iter_mut().zip(&eq2[n]) {
                *e += alpha * (q - *e);
            }
        }
        for (a, b) in h.iter().zip(&expect) {
            assert!((a - b).abs() < 1e-12, "step {n}: {h:?} against {expect:?}");
        }
        assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-12, "the filtered activations still sum to 1");
    }
    pol.reset();
    let h = pol.step(&xis[3], &ident, &[0.0; 18]).unwrap().activations.clone();
    for (a, b) in h.iter().zip(&eq2[3]) {
        assert!((a - b).abs() < 1e-12);
    }
    for bad in [-0.1, f64::NAN] {
        assert!(Policy::new(&m, PolicyConfig { activation_tau_s: bad, ..Default::default() }).is_err());
    }
    assert!(Policy::new(&m, PolicyConfig { step_s: 0.0, ..Default::default() }).is_err());
}
