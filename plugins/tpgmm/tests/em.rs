//! EM: monotone likelihood, agreement with a plain GMM computed independently, recovery
//! of known parameters under known frames, the real PbDlib demonstrations, BIC.
// The loops index several arrays at once by the equations' subscripts, as the code under
// test does.
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use nalgebra::{DMatrix, DVector};
use supple_tpgmm::em::parameter_count;
use supple_tpgmm::{fit, select_by_bic, FitOptions, Init, TaskData};

#[test]
fn em_never_decreases_the_log_likelihood() {
    for (seed, init) in [(1, Init::KMeans), (2, Init::Time), (3, Init::KMeans)] {
        let (data, _) = sample(4, 2, 3, 6, 150, seed);
        // reg = 0: plain EM, whose monotonicity is a theorem (a regularised M-step is not an exact maximisation)
        let f = fit(
            &data,
            &FitOptions { components: 3, reg: 0.0, tol: 0.0, min_iter: 60, max_iter: 60, init, seed, ..Default::default() },
            |_, _| {},
        )
        .unwrap();
        assert_eq!(f.history.len(), 60);
        for w in f.history.windows(2) {
            assert!(w[1] >= w[0] - 1e-10 * w[0].abs().max(1.0), "decreased: {} -> {}", w[0], w[1]);
        }
    }
}

/// log-likelihood of a plain GMM by a direct formula (nalgebra determinant and inverse).
fn direct_gmm_loglik(x: &[DVector<f64>], pri: &[f64], mu: &[DVector<f64>], sg: &[DMatrix<f64>]) -> f64 {
    let d = mu[0].len() as f64;
    x.iter()
        .map(|xi| {
            let p: f64 = (0..pri.len())
                .map(|i| {
                    let diff = xi - &mu[i];
                    let inv = sg[i].clone().try_inverse().unwrap();
                    let q = (diff.transpose() * inv * &diff)[0];
                    pri[i] * (-0.5 * q).exp() / ((2.0 * std::f64::consts::PI).powf(d) * sg[i].determinant()).sqrt()
                })
                .sum();
            p.ln()
        })
        .sum::<f64>()
        / x.len() as f64
}

#[test]
fn one_identity_frame_is_a_plain_gmm() {
    let (d, k) = (3, 3);
    let mut r = rng(11);
    let centres = [[0.0, 0.0, 0.0], [5.0, 1.0, -2.0], [-3.0, 4.0, 1.0]];
    let mut data = TaskData::new(d, 1);
    let (mut t, mut xi, mut a, mut b) = (vec![], vec![], vec![], vec![]);
    let mut pts = vec![];
    for s in 0..900 {
        let c = centres[s % 3];
        let x = DVector::from_fn(d, |e, _| c[e] + normal(&mut r) * (0.5 + 0.3 * e as f64));
        t.push(s as f64);
        xi.extend(x.iter());
        a.extend(DMatrix::<f64>::identity(d, d).transpose().iter());
        b.extend([0.0; 3]);
        pts.push(x);
    }
    data.push_demo("gmm", &t, &xi, &a, &b, None).unwrap();
    let f = fit(&data, &FitOptions { components: k, reg: 0.0, tol: 1e-10, seed: 5, ..Default::default() }, |_, _| {}).unwrap();
    let m = &f.model;
    let mu: Vec<DVector<f64>> = (0..k).map(|i| DVector::from_column_slice(m.mu(i, 0))).collect();
    let sg: Vec<DMatrix<f64>> = (0..k).map(|i| DMatrix::from_row_slice(d, d, m.sigma(i, 0))).collect();
    let direct = direct_gmm_loglik(&pts, &m.priors, &mu, &sg);
    assert!((direct - f.avg_log_likelihood).abs() < 1e-9 * direct.abs(), "direct {direct} vs EM {}", f.avg_log_likelihood);
    // and the fixed point of EM: the M-step of the fitted model's responsibilities is the model
    let n = pts.len();
    for i in 0..k {
        let h = &f.responsibilities[i * n..(i + 1) * n];
        let nk: f64 = h.iter().sum();
        let mean: DVector<f64> = pts.iter().zip(h).map(|(x, w)| x * *w).sum::<DVector<f64>>() / nk;
        assert!((mean - &mu[i]).norm() < 1e-4, "component {i} centre is an EM fixed point");
    }
    // the centres found are the true ones, in some order
    for c in centres {
        let c = DVector::from_row_slice(&c);
        let best = mu.iter().map(|m| (m - &c).norm()).fold(f64::INFINITY, f64::min);
        assert!(best < 0.15, "centre {c} found within {best}");
    }
}

#[test]
fn parameters_are_recovered_under_known_frames() {
    // Component i is generated in frame i: its data seen from that frame is exactly
    // N(µ_i,i, Σ_i,i), while every demonstration moves the frames. EM must recover those
    // Gaussians, and find the other frame's view of each component broad.
    let (d, k, demos, len) = (3, 2, 30, 200);
    let (data, truth) = sample_in_own_frame(d, k, demos, len, 21);
    for init in [Init::Time, Init::KMeans] {
        let f = fit(&data, &FitOptions { components: k, tol: 1e-9, seed: 3, init, ..Default::default() }, |_, _| {}).unwrap();
        let m = &f.model;
        for i in 0..k {
            // match components by their consistent frame, whatever the labels
            let fi = (0..k)
                .min_by(|&a, &b| {
                    let ea = (DVector::from_column_slice(m.mu(a, i)) - &truth.mu[i][i]).norm();
                    let eb = (DVector::from_column_slice(m.mu(b, i)) - &truth.mu[i][i]).norm();
                    ea.total_cmp(&eb)
                })
                .unwrap();
            let mu = DVector::from_column_slice(m.mu(fi, i));
            let sg = DMatrix::from_row_slice(d, d, m.sigma(fi, i));
            let em = (&mu - &truth.mu[i][i]).norm();
            let es = (&sg - &truth.sigma[i][i]).norm() / truth.sigma[i][i].norm();
            // 6000 samples of a 3-D Gaussian: errors of a few percent of its spread
            assert!(em < 0.03, "{}: µ of component {i} in its frame: error {em}", init.name());
            assert!(es < 0.08, "{}: Σ of component {i} in its frame: relative error {es}", init.name());
            let other = DMatrix::from_row_slice(d, d, m.sigma(fi, 1 - i));
            assert!(other.trace() > 10.0 * sg.trace(), "the other frame sees component {i} spread out");
            assert!((m.priors[fi] - 0.5).abs() < 0.01);
        }
    }
}

/// Demonstrations whose component i is drawn in frame i's coordinates.
fn sample_in_own_frame(d: usize, k: usize, demos: usize, len: usize, seed: u64) -> (TaskData, Truth) {
    let mut r = rng(seed);
    let truth = Truth {
        mu: (0..k).map(|_| (0..k).map(|_| DVector::from_fn(d, |_, _| normal(&mut r) * 2.0)).collect()).collect(),
        sigma: (0..k).map(|_| (0..k).map(|_| random_spd(d, 0.2, &mut r)).collect()).collect(),
    };
    let mut data = TaskData::new(d, k);
    for m in 0..demos {
        let frames: Vec<_> = (0..k).map(|_| random_frame(d, &mut r)).collect();
        let (mut t, mut xi, mut a, mut b) = (vec![], vec![], vec![], vec![]);
        for s in 0..len {
            let i = s * k / len;
            let l = truth.sigma[i][i].clone().cholesky().unwrap().l();
            let z = &truth.mu[i][i] + l * DVector::from_fn(d, |_, _| normal(&mut r));
            let (ai, bi) = &frames[i];
            let x = ai * z + bi;
            t.push(s as f64);
            xi.extend(x.iter());
            for (aj, bj) in &frames {
                a.extend(aj.transpose().iter());
                b.extend(bj.iter());
            }
        }
        data.push_demo(&format!("demo{m}"), &t, &xi, &a, &b, None).unwrap();
    }
    (data, truth)
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (data, _) = sample(5, 2, 3, 4, 500, 8);
    let o = FitOptions { components: 3, max_iter: 20, tol: 0.0, ..Default::default() };
    let a = fit(&data, &FitOptions { threads: 1, ..o.clone() }, |_, _| {}).unwrap();
    let b = fit(&data, &FitOptions { threads: 3, ..o }, |_, _| {}).unwrap();
    assert_eq!(a.model, b.model, "bit for bit");
}

/// The fit's one pass (the E-step and the M-step's sums together) gives the model the
/// two steps give, bit for bit, over several iterations and on 1 and 2 threads; the data
/// span several chunks, with frames that move at every step and frames that do not.
#[test]
fn one_pass_is_the_e_step_then_the_m_step() {
    for moving in [false, true] {
        let (mut data, _) = sample(9, 2, 4, 3, 1500, 12);
        if moving {
            // the same points with frame 1 turned a little further at every step: the
            // frame-local data are then held, not remade per chunk
            let mut m = TaskData::new(9, 2);
            let mut b = m.begin_demo("moving");
            for n in 0..data.len() {
                let (a, off) = data.frames_at(n);
                let mut a = a.to_vec();
                let (c, s) = ((n as f64 * 1e-3).cos(), (n as f64 * 1e-3).sin());
                for r in 0..9 {
                    let (x, y) = (a[81 + r * 9], a[81 + r * 9 + 1]);
                    a[81 + r * 9] = c * x - s * y;
                    a[81 + r * 9 + 1] = s * x + c * y;
                }
                b.push(data.t[n], data.xi_at(n), &a, off, None).unwrap();
            }
            b.finish().unwrap();
            data = m;
        }
        let start = fit(&data, &FitOptions { components: 4, max_iter: 2, min_iter: 1, ..Default::default() }, |_, _| {}).unwrap().model;
        for threads in [1, 2] {
            let (mut two, mut one) = (start.clone(), start.clone());
            let mut em_two = supple_tpgmm::em::Em::new(&data, 4, threads);
            let mut em_one = supple_tpgmm::em::Em::new(&data, 4, threads);
            for it in 0..4 {
                let a = em_two.e_step(&two).unwrap();
                em_two.m_step(&mut two, 1e-6);
                let b = em_one.e_step_with_sums(&one).unwrap();
                em_one.m_step_from_sums(&mut one, 1e-6);
                assert_eq!(a.to_bits(), b.to_bits(), "iteration {it}, {threads} threads: log-likelihood");
                assert_eq!(two, one, "iteration {it}, {threads} threads, moving frames {moving}: bit for bit");
                assert_eq!(em_two.responsibilities(), em_one.responsibilities());
            }
        }
    }
}

#[test]
fn bic_picks_the_true_number_of_components() {
    // Three well separated clusters, one identity frame. (With two frames that see the
    // same data, the product of per-frame densities counts every point twice while the
    // prior is counted once, and BIC then prefers more components: a property of the
    // TP-GMM likelihood, not of the criterion's formula.)
    let mut r = rng(31);
    let mut data = TaskData::new(2, 1);
    let centres = [[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]];
    let (mut t, mut xi, mut a, mut b) = (vec![], vec![], vec![], vec![]);
    for s in 0..600 {
        let c = centres[s % 3];
        t.push(s as f64);
        xi.extend([c[0] + normal(&mut r), c[1] + normal(&mut r) * 0.5]);
        a.extend([1.0, 0.0, 0.0, 1.0]);
        b.extend([0.0, 0.0]);
    }
    data.push_demo("clusters", &t, &xi, &a, &b, None).unwrap();
    let (best, all) = select_by_bic(&data, 1..=5, &FitOptions { seed: 1, ..Default::default() }, |_, _, _| {}).unwrap();
    assert_eq!(best.model.components, 3, "{all:?}");
    assert_eq!(all.len(), 5);
    assert_eq!(parameter_count(5, 2, 9), 4 + 5 * 2 * (9 + 45));
}

#[test]
fn bad_fits_are_errors() {
    let (data, _) = sample(3, 1, 1, 1, 3, 1);
    let e = fit(&data, &FitOptions { components: 5, ..Default::default() }, |_, _| {}).unwrap_err();
    assert!(e.0.contains("3 data points for 5 components"), "{e}");
    let mut same = TaskData::new(2, 1);
    same.push_demo("same", &[0.0, 1.0, 2.0], &[1.0, 2.0, 1.0, 2.0, 1.0, 2.0], &[1.0, 0.0, 0.0, 1.0].repeat(3), &[0.0; 6], None).unwrap();
    let e = fit(&same, &FitOptions { components: 1, ..Default::default() }, |_, _| {}).unwrap_err();
    assert!(e.0.contains("identical"), "{e}");
}

/// PbDlib's demonstrations: Data0m.txt (t, x1, x2 per row) and Param0m.txt (per frame:
/// b, then the three rows of A).
fn pbdlib() -> Option<TaskData> {
    let demos = common::pbdlib_demos()?;
    Some(common::joined(&demos.iter().collect::<Vec<_>>()))
}

#[test]
fn pbdlib_demonstrations_fit_with_both_initialisations() {
    let Some(data) = pbdlib() else { return };
    assert_eq!(data.len(), 800);
    for init in [Init::KMeans, Init::Time] {
        let f = fit(&data, &FitOptions { components: 3, reg: 1e-4, tol: 1e-6, init, seed: 0, ..Default::default() }, |_, _| {}).unwrap();
        eprintln!(
            "pbdlib-tpgmm, K = 3, init {}: {} iterations, average log-likelihood {:.4}, BIC {:.1}",
            init.name(),
            f.iterations,
            f.avg_log_likelihood,
            f.bic
        );
        assert!(f.avg_log_likelihood.is_finite());
        // PbDlib's reg = 1e-4 is not an exact maximisation, so the last iterations may dip
        // by O(reg); EM stops there. The fit still improves on its start.
        assert!(f.avg_log_likelihood > f.history[0], "{:?}", f.history);
        assert!(f.converged);
        // the scaled reflection frame is solved, not transposed: the data seen from each
        // frame must line up across demonstrations at the start (frame 1) and end (frame 2)
        let local = data.local();
        let x = &local[0];
        let n = data.len();
        let starts: Vec<f64> = (0..4).map(|m| x[n + m * 200]).collect();
        let spread = starts.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b)) - starts.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(spread < 0.5, "demonstrations start together in frame 1: {starts:?}");
    }
}

#[test]
fn restarts_keep_the_most_likely_fit() {
    let (data, _) = sample(3, 2, 3, 6, 150, 41);
    let o = FitOptions { components: 3, seed: 10, ..Default::default() };
    let singles: Vec<f64> =
        (0..4).map(|r| fit(&data, &FitOptions { seed: 10 + r, ..o.clone() }, |_, _| {}).unwrap().avg_log_likelihood).collect();
    let best = fit(&data, &FitOptions { restarts: 4, ..o }, |_, _| {}).unwrap().avg_log_likelihood;
    assert_eq!(best, singles.iter().cloned().fold(f64::NEG_INFINITY, f64::max), "{singles:?}");
}

#[test]
fn a_raised_stop_signal_ends_the_fit_at_the_next_iteration() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let (data, _) = sample(4, 2, 3, 6, 150, 5);
    let flag = Arc::new(AtomicBool::new(false));
    let opts = FitOptions {
        components: 3,
        tol: 0.0,
        min_iter: 50,
        max_iter: 50,
        stop: supple_tpgmm::StopSignal::new(flag.clone()),
        ..Default::default()
    };
    // raised after the third E-step: the fourth is not run
    let mut seen = 0;
    let e = fit(&data, &opts, |it, _| {
        seen = it;
        if it == 3 {
            flag.store(true, Ordering::Relaxed);
        }
    })
    .expect_err("stopped");
    assert_eq!(seen, 3);
    assert!(e.to_string().contains("stopped: the fit was interrupted"), "{e}");
    // raised before the start: k-means does not run its passes, nothing is fitted
    let e = fit(&data, &opts, |_, _| panic!("no E-step after a stop")).expect_err("stopped");
    assert!(e.to_string().contains("stopped"), "{e}");
    // never raised: the fit runs as without one
    flag.store(false, Ordering::Relaxed);
    let with = fit(&data, &opts, |_, _| {}).unwrap();
    let without = fit(&data, &FitOptions { stop: Default::default(), ..opts.clone() }, |_, _| {}).unwrap();
    assert_eq!(with.model, without.model);
}
