//! Choosing K: the BIC against leave-one-demonstration-out cross-validation, on data
//! whose number of components is known. Where two frames see the data identically (the
//! same A and b in every demonstration), each point is counted by both frames' terms of
//! the likelihood while the BIC's penalty counts each parameter once: the measurement
//! the README quotes.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use supple_tpgmm::{select_by_bic, select_by_cv, FitOptions, Init, TaskData};

fn normal(r: &mut Pcg64) -> f64 {
    // Box–Muller
    let (u, v): (f64, f64) = (r.random_range(1e-12..1.0), r.random_range(0.0..1.0));
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// `demos` demonstrations of `len` steps through three components (a third of the time
/// each), seen by P = 2 frames: with `same`, frame 2 is frame 1's copy and all three
/// components are in it; otherwise the frames are drawn apart and the last component is
/// in frame 2 (the demonstration starts at frame 1 and ends at frame 2).
fn data(same: bool, demos: usize, len: usize, seed: u64) -> TaskData {
    let mut r = Pcg64::seed_from_u64(seed);
    let d = 3;
    let centres = [[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [2.0, 0.0, 0.5]];
    let mut out = TaskData::new(d, 2);
    for m in 0..demos {
        let frame = |r: &mut Pcg64| {
            let rot =
                nalgebra::Rotation3::from_euler_angles(r.random_range(-0.5..0.5), r.random_range(-0.5..0.5), r.random_range(-3.0..3.0));
            (DMatrix::from_fn(3, 3, |i, j| rot[(i, j)]), DVector::from_fn(3, |_, _| r.random_range(-1.0..1.0)))
        };
        let f1 = frame(&mut r);
        let f2 = if same { f1.clone() } else { frame(&mut r) };
        let (mut t, mut xi, mut a, mut b) = (vec![], vec![], vec![], vec![]);
        for s in 0..len {
            let i = s * 3 / len;
            let z = DVector::from_fn(3, |c, _| centres[i][c] + 0.08 * normal(&mut r));
            let (fa, fb) = if !same && i == 2 { (&f2.0, &f2.1) } else { (&f1.0, &f1.1) };
            let x = fa * z + fb;
            t.push(s as f64);
            xi.extend(x.iter());
            for (aj, bj) in [&f1, &f2] {
                a.extend(aj.transpose().iter());
                b.extend(bj.iter());
            }
        }
        out.push_demo(&format!("demo{m}"), &t, &xi, &a, &b, None).unwrap();
    }
    out
}

/// A criterion's choice and its curve, (K, score).
type Choice = (usize, Vec<(usize, f64)>);

/// The BIC's choice and the cross-validation's.
fn choose(data: &TaskData) -> (Choice, Choice) {
    let opts = FitOptions { reg: 1e-4, init: Init::Time, seed: 1, ..Default::default() };
    let (bic_fit, bics) = select_by_bic(data, 1..=6, &opts, |_, _, _| {}).unwrap();
    let cv = select_by_cv(data, 1..=6, &opts, |_, _, _| {}).unwrap();
    assert_eq!(bics, cv.bics, "the same fits on all the data");
    ((bic_fit.model.components, bics), (cv.fit.model.components, cv.scores.iter().map(|s| (s.components, s.mean)).collect()))
}

#[test]
fn cross_validation_chooses_the_true_k_where_two_frames_see_the_data_alike() {
    for (same, label) in [(true, "two frames alike"), (false, "two different frames")] {
        let d = data(same, 8, 150, 4);
        let ((kb, bics), (kc, cv)) = choose(&d);
        eprintln!(
            "{label}: BIC chooses K = {kb} ({}); cross-validation K = {kc} ({})",
            bics.iter().map(|(k, b)| format!("{k}: {b:.0}")).collect::<Vec<_>>().join(", "),
            cv.iter().map(|(k, s)| format!("{k}: {s:.3}")).collect::<Vec<_>>().join(", ")
        );
        assert_eq!(kc, 3, "{label}: cross-validation chose K = {kc}");
    }
}

#[test]
fn cross_validation_needs_two_demonstrations() {
    let d = data(false, 1, 90, 2);
    let e = select_by_cv(&d, 1..=2, &FitOptions::default(), |_, _, _| {}).unwrap_err();
    assert!(e.0.contains("at least 2 demonstrations, got 1"), "{e}");
}
