//! The `impedance` estimator: the stiffness estimated jointly with its attractor, the
//! damping and the inertia, so that none of them biases it (issue 30).
//!
//! Eq. (5) of Rozo et al. (2013) regresses the recorded force on the offsets µ̂x_n − x_n.
//! Two things bias that slope. (1) Errors in the variables: µ̂x_n is the product of the
//! frames' Gaussians (Eq. 1) under the frames measured at step n, so the motion capture's
//! noise on the task frame enters the regressor and attenuates the slope toward zero
//! (by Var(noise) / Var(offsets), some per cent here). (2) The recorded wrench is not the
//! spring's alone: it also holds the damper's −D ẋ and the inertia's −M ẍ of what the
//! sensor carries, and where the motion oscillates (screwing strokes) the inertia reads as
//! a softer spring, K − Mω².
//!
//! The model here is the arm's second-order impedance about a rest position a_m of each
//! demonstration m, as human and robot endpoint impedance is identified by least squares
//! (Perreault, Kirsch and Crago, "Multijoint dynamics and postural stability of the human
//! arm", Exp. Brain Res. 157, 2004):
//!
//! ```text
//! F_n = K (a_m − x_n) − D ẋ_n − M ẍ_n            (n in demonstration m)
//! ```
//!
//! with x_n the robot's own measurement of the tool's position (no frame noise in it),
//! ẋ and ẍ by central differences within each demonstration, and a_m unknown: Eq. (5)'s
//! attractor µ̂x estimated jointly with K instead of taken from the model, one per
//! demonstration (within a demonstration the component's attractor stands still where the
//! arm holds the table). The a_m are eliminated exactly by centring each demonstration's
//! data on its weighted mean (Frisch–Waugh–Lovell), leaving a 9 × 9 weighted least-squares
//! problem for [K D M]. The weights are the activations h_n,i, times Tukey's biweight of
//! each point's residual (Beaton and Tukey 1974; c = 4.685 robust scales, the scale from
//! the median absolute residual), refitted until the weights settle: the points where the
//! teacher blends two springs about two rest positions fit no single spring, and the
//! biweight gives them no say. Then Eq. (6): the nearest SPSD matrix.

use crate::{arr9, nearest_spsd};
use nalgebra::{Matrix3, SMatrix, SVector};
use supple_plugin_api::{ComponentData, Estimator, EstimatorError, Motion};

/// Tukey's biweight constant, in robust scales: 95 % efficiency under Gaussian errors.
pub const TUKEY_C: f64 = 4.685;

/// The estimator's options.
#[derive(Clone, Debug, PartialEq)]
pub struct ImpedanceOptions {
    /// Reweight by Tukey's biweight (false: one weighted least-squares solve).
    pub robust: bool,
    /// The most reweighting rounds.
    pub max_rounds: usize,
}

impl Default for ImpedanceOptions {
    fn default() -> Self {
        ImpedanceOptions { robust: true, max_rounds: 50 }
    }
}

/// What the joint fit found besides K (for the log and the tests).
#[derive(Clone, Debug)]
pub struct ImpedanceFit {
    /// K, before Eq. (6)'s projection, N/m.
    pub stiffness: Matrix3<f64>,
    /// D, N·s/m.
    pub damping: Matrix3<f64>,
    /// M, kg.
    pub inertia: Matrix3<f64>,
    /// The reweighting rounds run.
    pub rounds: usize,
}

type Vec9 = SVector<f64, 9>;
type Mat9 = SMatrix<f64, 9, 9>;
type Mat93 = SMatrix<f64, 9, 3>;

/// The regressors [−x, −ẋ, −ẍ] of every interior point of each demonstration, and whether
/// the point has them (a demonstration's first and last points have no central difference).
fn regressors(motion: &Motion<'_>, n: usize) -> (Vec<Vec9>, Vec<bool>) {
    let mut z = vec![Vec9::zeros(); n];
    let mut ok = vec![false; n];
    for (k, &s) in motion.demo_starts.iter().enumerate() {
        let e = motion.demo_starts.get(k + 1).copied().unwrap_or(n);
        for j in s + 1..e.saturating_sub(1) {
            let (t0, t1, t2) = (motion.times[j - 1], motion.times[j], motion.times[j + 1]);
            let (hm, hp) = (t1 - t0, t2 - t1);
            let (x0, x1, x2) = (motion.positions[j - 1], motion.positions[j], motion.positions[j + 1]);
            for c in 0..3 {
                // second-order central differences on an uneven grid
                let v = (hm * hm * x2[c] - hp * hp * x0[c] + (hp * hp - hm * hm) * x1[c]) / (hm * hp * (hm + hp));
                let a = 2.0 * ((x2[c] - x1[c]) / hp - (x1[c] - x0[c]) / hm) / (hm + hp);
                z[j][c] = -x1[c];
                z[j][3 + c] = -v;
                z[j][6 + c] = -a;
            }
            ok[j] = z[j].iter().all(|v| v.is_finite());
        }
    }
    (z, ok)
}

/// One weighted least-squares solve of the centred problem: [K D M]ᵀ (9 × 3) and each
/// point's residual norm (infinite in a demonstration without weight).
fn solve(z: &[Vec9], f: &[[f64; 3]], w: &[f64], motion: &Motion<'_>, resid: &mut [f64]) -> Result<Mat93, EstimatorError> {
    let n = z.len();
    let mut s = Mat9::zeros();
    let mut r = Mat93::zeros();
    let mut centres = vec![None; motion.demo_starts.len()];
    for (k, &st) in motion.demo_starts.iter().enumerate() {
        let e = motion.demo_starts.get(k + 1).copied().unwrap_or(n);
        let ws: f64 = w[st..e].iter().sum();
        if ws <= 0.0 {
            // a demonstration without weight has no rest position: its points stay out
            resid[st..e].fill(f64::INFINITY);
            continue;
        }
        let (mut zm, mut fm) = (Vec9::zeros(), SVector::<f64, 3>::zeros());
        for j in st..e {
            zm += z[j] * w[j];
            fm += SVector::<f64, 3>::from(f[j]) * w[j];
        }
        let (zm, fm) = (zm / ws, fm / ws);
        for j in st..e {
            if w[j] > 0.0 {
                let (zc, fc) = (z[j] - zm, SVector::<f64, 3>::from(f[j]) - fm);
                s += zc * zc.transpose() * w[j];
                r += zc * fc.transpose() * w[j];
            }
        }
        centres[k] = Some((zm, fm));
    }
    // scaled to unit diagonal so that metres, m/s and m/s² compare
    let scale = Vec9::from_iterator(s.diagonal().iter().map(|v| if *v > 0.0 { 1.0 / v.sqrt() } else { 0.0 }));
    if scale.iter().any(|v| *v == 0.0) {
        return Err(EstimatorError(
            "the tool does not move in every direction while this component is active: its impedance is not observable".into(),
        ));
    }
    let sn = Mat9::from_fn(|a, b| s[(a, b)] * scale[a] * scale[b]);
    let e = sn.symmetric_eigenvalues();
    let (lo, hi) = (e.min(), e.max());
    if !(lo > hi * 1e-10) {
        return Err(EstimatorError(format!(
            "the positions, velocities and accelerations do not vary independently (scaled scatter eigenvalues {lo:.3e} … {hi:.3e}): the stiffness is not observable apart from the damping and inertia"
        )));
    }
    let chol = sn.cholesky().ok_or_else(|| EstimatorError("the motion's scatter is not positive definite".into()))?;
    let rn = Mat93::from_fn(|a, b| r[(a, b)] * scale[a]);
    let bn = chol.solve(&rn);
    let b = Mat93::from_fn(|a, c| bn[(a, c)] * scale[a]);
    // every point's residual, those weighed out included: a point the biweight dropped
    // in one round comes back in the next if the fit moved toward it
    for (k, &st) in motion.demo_starts.iter().enumerate() {
        let e = motion.demo_starts.get(k + 1).copied().unwrap_or(n);
        let Some((zm, fm)) = centres[k] else { continue };
        for j in st..e {
            let pred = b.transpose() * (z[j] - zm) + fm;
            resid[j] = (SVector::<f64, 3>::from(f[j]) - pred).norm();
        }
    }
    Ok(b)
}

/// The median of `values` weighted by `weights` (positive weights only).
fn weighted_median(values: &[f64], weights: &[f64]) -> f64 {
    let mut pairs: Vec<(f64, f64)> = values.iter().zip(weights).filter(|(_, w)| **w > 0.0).map(|(v, w)| (*v, *w)).collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = pairs.iter().map(|p| p.1).sum::<f64>() / 2.0;
    let mut acc = 0.0;
    for (v, w) in &pairs {
        acc += w;
        if acc >= half {
            return *v;
        }
    }
    pairs.last().map_or(0.0, |p| p.0)
}

/// The joint fit of K, D, M and the rest positions (module docs), before Eq. (6).
pub fn impedance_fit(data: &ComponentData<'_>, motion: &Motion<'_>, opts: &ImpedanceOptions) -> Result<ImpedanceFit, EstimatorError> {
    let n = data.check()?;
    motion.check(n)?;
    let (z, ok) = regressors(motion, n);
    let h: Vec<f64> = data.weights.iter().zip(&ok).map(|(w, ok)| if *ok { *w } else { 0.0 }).collect();
    if h.iter().sum::<f64>() <= 0.0 {
        return Err(EstimatorError(
            "no weight on a point with a neighbour on each side in its demonstration: no velocity, no acceleration, no estimate".into(),
        ));
    }
    let mut w = h.clone();
    let mut resid = vec![0.0; n];
    let mut b = solve(&z, data.forces, &w, motion, &mut resid)?;
    let mut rounds = 0;
    while opts.robust && rounds < opts.max_rounds {
        let sigma = 1.4826 * weighted_median(&resid, &h);
        if !(sigma > 0.0) {
            break; // an exact fit: nothing to reweigh
        }
        let c = TUKEY_C * sigma;
        let mut change = 0.0f64;
        for j in 0..n {
            let u = resid[j] / c;
            let nw = if u < 1.0 { h[j] * (1.0 - u * u).powi(2) } else { 0.0 };
            change = change.max((nw - w[j]).abs());
            w[j] = nw;
        }
        rounds += 1;
        match solve(&z, data.forces, &w, motion, &mut resid) {
            Ok(nb) => b = nb,
            // the biweight left too few steps to see every direction: the round before stands
            Err(_) => break,
        }
        if change < 1e-6 {
            break;
        }
    }
    let block = |o: usize| Matrix3::from_fn(|r, c| b[(o + c, r)]);
    let fit = ImpedanceFit { stiffness: block(0), damping: block(3), inertia: block(6), rounds };
    if !fit.stiffness.iter().chain(fit.damping.iter()).chain(fit.inertia.iter()).all(|v| v.is_finite()) {
        return Err(EstimatorError("the joint impedance fit is not finite".into()));
    }
    Ok(fit)
}

/// The `impedance` estimator with its options.
pub struct Impedance(pub ImpedanceOptions);

impl Estimator for Impedance {
    fn estimate(&self, _: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
        Err(EstimatorError(
            "the impedance estimator needs the tool's positions and times beside Eq. (5)'s data; the fit job and `supple fit` give them"
                .into(),
        ))
    }
    fn estimate_with_motion(&self, data: &ComponentData<'_>, motion: &Motion<'_>) -> Result<[f64; 9], EstimatorError> {
        let fit = impedance_fit(data, motion, &self.0)?;
        tracing::debug!(rounds = fit.rounds, damping = ?fit.damping, inertia = ?fit.inertia, "impedance estimate");
        Ok(arr9(&nearest_spsd(&fit.stiffness)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{mat3, wls_higham};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Four demonstrations of an arm about a rest position each, moved by sinusoids of a few
    /// millimetres at 0.7-2.3 Hz, sampled at 100 Hz: the wrench is K (a − x) − D ẋ − M ẍ plus
    /// sensor noise, and Eq. (5)'s offsets µ̂x − x take µ̂x with frame noise of 0.5 mm.
    struct Case {
        offsets: Vec<[f64; 3]>,
        forces: Vec<[f64; 3]>,
        weights: Vec<f64>,
        cov: Vec<[f64; 9]>,
        positions: Vec<[f64; 3]>,
        times: Vec<f64>,
        starts: Vec<usize>,
    }

    const K: [f64; 9] = [1400.0, 150.0, 0.0, 150.0, 1700.0, -80.0, 0.0, -80.0, 2600.0];
    const D: [f64; 9] = [90.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 120.0];
    const M: f64 = 4.0;

    fn case() -> Case {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
        let frame = Normal::new(0.0, 0.0005).unwrap();
        let sensor = Normal::new(0.0, 0.05).unwrap();
        let (k, d) = (mat3(&K), mat3(&D));
        let mut c =
            Case { offsets: vec![], forces: vec![], weights: vec![], cov: vec![], positions: vec![], times: vec![], starts: vec![] };
        for m in 0..4 {
            c.starts.push(c.times.len());
            let rest = Vector3::new(0.1 * m as f64, -0.05 * m as f64, 0.3);
            for j in 0..600 {
                let t = j as f64 * 0.01;
                let (mut x, mut v, mut a) = (rest, Vector3::zeros(), Vector3::zeros());
                // two frequencies of each axis's own (no one frequency: with it alone the
                // inertia and the stiffness cannot be told apart), each felt on the next axis too
                let waves = [(0.003, 0.7), (0.002, 1.9), (0.002, 1.1), (0.003, 2.3), (0.004, 0.9), (0.002, 1.6)];
                for (wv, &(amp, hz)) in waves.iter().enumerate() {
                    let (axis, ph) = (wv / 2, 0.7 * wv as f64 + m as f64);
                    for (e, w) in [(axis, 1.0), ((axis + 1) % 3, 0.4)] {
                        let om = std::f64::consts::TAU * hz;
                        x[e] += w * amp * (om * t + ph).sin();
                        v[e] += w * amp * om * (om * t + ph).cos();
                        a[e] -= w * amp * om * om * (om * t + ph).sin();
                    }
                }
                let f = k * (rest - x) - d * v - a * M + Vector3::from_fn(|_, _| sensor.sample(&mut rng));
                let mu = rest + Vector3::from_fn(|_, _| frame.sample(&mut rng));
                c.offsets.push((mu - x).into());
                c.forces.push(f.into());
                c.weights.push(1.0);
                c.cov.push([0.0; 9]);
                c.positions.push(x.into());
                c.times.push(100.0 * m as f64 + t);
            }
        }
        c
    }

    use nalgebra::Vector3;

    impl Case {
        fn data(&self) -> ComponentData<'_> {
            ComponentData { offsets: &self.offsets, forces: &self.forces, weights: &self.weights, covariances: &self.cov }
        }
        fn motion(&self) -> Motion<'_> {
            Motion { positions: &self.positions, times: &self.times, demo_starts: &self.starts }
        }
    }

    fn rel(k: &Matrix3<f64>) -> f64 {
        (k - mat3(&K)).norm() / mat3(&K).norm()
    }

    #[test]
    fn recovers_the_stiffness_where_eq5_is_biased() {
        let c = case();
        let est = Impedance(ImpedanceOptions::default()).estimate_with_motion(&c.data(), &c.motion()).unwrap();
        let fit = impedance_fit(&c.data(), &c.motion(), &ImpedanceOptions::default()).unwrap();
        assert!(rel(&mat3(&est)) < 0.01, "impedance {est:?}");
        assert!((fit.damping - mat3(&D)).norm() / mat3(&D).norm() < 0.1, "damping {}", fit.damping);
        assert!((fit.inertia.trace() / 3.0 - M).abs() < 0.4, "inertia {}", fit.inertia);
        // Eq. (5) on the same data: the frame noise and the inertia bias it
        let wls = wls_higham(&c.data()).unwrap();
        assert!(rel(&mat3(&wls)) > 0.05, "WLS + Higham should be biased here: {wls:?}");
    }

    #[test]
    fn the_biweight_leaves_out_a_blend_of_two_springs() {
        let mut c = case();
        // a tenth of the first demonstration pulled by a spring ten times as stiff about a
        // rest position 2 mm away, as where the teacher blends into its stiff spring
        for j in 0..60 {
            let x = Vector3::from(c.positions[j]);
            let other = Vector3::from(c.positions[0]) + Vector3::new(0.002, 0.0, 0.0);
            c.forces[j] = (mat3(&K) * 10.0 * (other - x)).into();
        }
        let plain = impedance_fit(&c.data(), &c.motion(), &ImpedanceOptions { robust: false, ..Default::default() }).unwrap();
        let robust = impedance_fit(&c.data(), &c.motion(), &ImpedanceOptions::default()).unwrap();
        assert!(rel(&plain.stiffness) > 0.05, "without the biweight: {}", plain.stiffness);
        assert!(rel(&robust.stiffness) < 0.02, "with it: {} after {} rounds", robust.stiffness, robust.rounds);
    }

    #[test]
    fn says_what_is_wrong_with_the_motion() {
        let c = case();
        let est = Impedance(ImpedanceOptions::default());
        let err = |m: &Motion<'_>| est.estimate_with_motion(&c.data(), m).unwrap_err().0;
        assert!(est.estimate(&c.data()).unwrap_err().0.contains("needs the tool's positions and times"));
        let short = Motion { positions: &c.positions[..10], ..c.motion() };
        assert!(err(&short).contains("10 positions"), "{}", err(&short));
        let mut times = c.times.clone();
        times[5] = times[4];
        assert!(err(&Motion { times: &times, ..c.motion() }).contains("point 5"));
        let mut pos = c.positions.clone();
        pos[7][1] = f64::NAN;
        assert!(err(&Motion { positions: &pos, ..c.motion() }).contains("data point 7"));
        assert!(err(&Motion { demo_starts: &[0, 600, 600], ..c.motion() }).contains("ascending"));
        assert!(err(&Motion { demo_starts: &[1, 600], ..c.motion() }).contains("the first 0"));
        // one point per demonstration: no central differences
        let every: Vec<usize> = (0..c.times.len()).collect();
        assert!(err(&Motion { demo_starts: &every, ..c.motion() }).contains("no velocity"));
        // a tool that stands still in z
        let flat: Vec<[f64; 3]> = c.positions.iter().map(|p| [p[0], p[1], 0.3]).collect();
        assert!(err(&Motion { positions: &flat, ..c.motion() }).contains("not observable"));
    }
}
