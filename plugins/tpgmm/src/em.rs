//! Fitting a TP-GMM by EM (Rozo et al. 2013, Eqs. 2-3), with the task-parameterized
//! k-means and the time-based initialisations, and BIC model selection.
//!
//! E-step (Eq. 2): h_n,i ∝ π_i Π_j N(X_n,j | µ_i,j, Σ_i,j), the per-frame Gaussians
//! multiplied and the prior taken once, evaluated in log space with each covariance's
//! Cholesky factor (triangular solves, log-det from the diagonal; no inverse, no
//! determinant) and normalised with log-sum-exp. X_n,j = A_n,j⁻¹(ξ_n − b_n,j) are the
//! data seen from frame j. The log-likelihood is that of the frame-local data; it differs
//! from the one in global coordinates by Σ_n Σ_j log |det A_n,j|, a constant of the data
//! that changes neither the responsibilities nor the choice of K.
//!
//! M-step (Eq. 3), per frame on the frame-local data: π_i = Σ_n h_n,i / N,
//! µ_i,j = Σ_n h_n,i X_n,j / Σ_n h_n,i, and
//! Σ_i,j = Σ_n h_n,i (X_n,j − µ_i,j)(·)ᵀ / Σ_n h_n,i + reg·I.
//!
//! The EM state and its two steps are in `em_state.rs`, the initialisations in `init.rs`. The kernels (`kernels.rs`) work on the data
//! laid out per dimension, in chunks that stay in cache, compiled for the baseline and for AVX2 + FMA, and split over
//! threads so that the result does not depend on the thread count. The M-step's
//! covariance is one pass over the data shifted by the previous centre.

use crate::data::TaskData;
pub use crate::em_state::{Em, FitError};
use crate::init::{kmeans_labels, model_from_labels, time_labels};
use crate::linalg::cholesky;
use crate::model::{TpGmm, TrainingSummary};
use std::time::Instant;

/// How EM starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Init {
    /// Task-parameterized k-means: one clustering of the frames' data stacked (so the
    /// labels agree across frames), k-means++ seeding with a fixed seed.
    KMeans,
    /// Equal-width bins along t.
    Time,
}

impl Init {
    /// `kmeans` or `time`.
    pub fn name(self) -> &'static str {
        match self {
            Init::KMeans => "kmeans",
            Init::Time => "time",
        }
    }
}

/// EM settings. The defaults suit data in SI units (m, N, N·m).
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// K, the number of components.
    pub components: usize,
    /// Added to the diagonal of every covariance (units of the data, squared): keeps
    /// covariances invertible when a variable barely moves. Default 1e-6.
    pub reg: f64,
    /// EM stops when the mean log-likelihood per point gains less than this. Default 1e-6.
    pub tol: f64,
    /// EM runs at least this many iterations. Default 5.
    pub min_iter: usize,
    /// and at most this many. Default 200.
    pub max_iter: usize,
    /// Initialisation. Default k-means.
    pub init: Init,
    /// Seed of the initialisation. Default 0.
    pub seed: u64,
    /// Threads (0: as many as the machine has). Results do not depend on it.
    pub threads: usize,
    /// k-means initialisations tried (seeds `seed`, `seed + 1`, …); the fit with the
    /// highest final log-likelihood is kept. Default 1.
    pub restarts: usize,
    /// Raised by another thread to stop the fit (a front-end's Ctrl-C); EM looks at it
    /// before each E-step and returns [`FitError`] "stopped". Default: never raised.
    pub stop: StopSignal,
}

/// A flag another thread raises to stop a fit between two EM iterations: a long fit
/// started from Python or a front-end ends on Ctrl-C without waiting for convergence.
#[derive(Clone, Debug, Default)]
pub struct StopSignal(Option<std::sync::Arc<std::sync::atomic::AtomicBool>>);

impl StopSignal {
    /// A signal raised when `flag` is set.
    pub fn new(flag: std::sync::Arc<std::sync::atomic::AtomicBool>) -> Self {
        StopSignal(Some(flag))
    }
    /// Whether the fit was asked to stop.
    pub fn raised(&self) -> bool {
        self.0.as_ref().is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
    }
    fn check(&self) -> Result<(), FitError> {
        if self.raised() {
            return Err(FitError("stopped: the fit was interrupted".into()));
        }
        Ok(())
    }
}

/// Two options are equal whatever their stop signals.
impl PartialEq for StopSignal {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            components: 5,
            reg: 1e-6,
            tol: 1e-6,
            min_iter: 5,
            max_iter: 200,
            init: Init::KMeans,
            seed: 0,
            threads: 0,
            restarts: 1,
            stop: StopSignal::default(),
        }
    }
}

/// A fitted model and how the fit went.
#[derive(Clone, Debug)]
pub struct Fit {
    /// The model.
    pub model: TpGmm,
    /// Mean log-likelihood per point at each E-step.
    pub history: Vec<f64>,
    /// Final mean log-likelihood.
    pub avg_log_likelihood: f64,
    /// BIC = −2 Σ log-lik + Np ln N.
    pub bic: f64,
    /// Iterations (E-steps) run.
    pub iterations: usize,
    /// Stopped on the tolerance.
    pub converged: bool,
    /// Seconds spent in EM (not counting the initialisation).
    pub em_seconds: f64,
    /// Responsibilities h_n,i of the final E-step, `[i * N + n]`.
    pub responsibilities: Vec<f64>,
}

/// Np = (K − 1) + K·P·(D + D(D+1)/2), the free parameters of a TP-GMM.
pub fn parameter_count(k: usize, p: usize, d: usize) -> usize {
    (k - 1) + k * p * (d + d * (d + 1) / 2)
}

fn check_data(data: &TaskData, k: usize) -> Result<(), FitError> {
    let n = data.len();
    if k == 0 {
        return Err(FitError("the number of components must be at least 1".into()));
    }
    if n < k {
        return Err(FitError(format!("{n} data points for {k} components; expected at least one point per component")));
    }
    let first = data.xi_at(0);
    if (1..n).all(|i| data.xi_at(i).iter().zip(first).all(|(a, b)| a == b)) {
        return Err(FitError(format!("all {n} data points are identical: there is nothing to model")));
    }
    Ok(())
}

/// Fits a TP-GMM. `progress` is called after each E-step with (iteration, mean log-lik).
/// With `restarts > 1` (k-means only), EM runs from each initialisation and the fit of
/// highest log-likelihood is returned (ties go to the earliest seed).
pub fn fit(data: &TaskData, opts: &FitOptions, mut progress: impl FnMut(usize, f64)) -> Result<Fit, FitError> {
    check_data(data, opts.components)?;
    // one EM state for every restart: the responsibilities are held once, not per fit
    let mut em = Em::new(data, opts.components, opts.threads);
    let restarts = if opts.init == Init::KMeans { opts.restarts.max(1) } else { 1 };
    let mut best: Option<Fit> = None;
    let mut best_is_last = false;
    for r in 0..restarts as u64 {
        let o = FitOptions { seed: opts.seed.wrapping_add(r), restarts: 1, ..opts.clone() };
        let f = fit_once(data, &o, &mut progress, &mut em)?;
        best_is_last = best.as_ref().is_none_or(|b| f.avg_log_likelihood > b.avg_log_likelihood);
        if best_is_last {
            best = Some(f);
        }
    }
    let mut best = best.expect("at least one restart");
    if !best_is_last {
        // the E-step that ended the best fit, once more: the same responsibilities
        em.e_step(&best.model)?;
    }
    best.responsibilities = std::mem::take(&mut em.h);
    Ok(best)
}

/// One EM run from one initialisation, on `em` (of this data and K); the responsibilities
/// stay in `em`.
fn fit_once(data: &TaskData, opts: &FitOptions, progress: &mut dyn FnMut(usize, f64), em: &mut Em<'_>) -> Result<Fit, FitError> {
    let k = opts.components;
    check_data(data, k)?;
    if !(opts.reg >= 0.0 && opts.reg.is_finite() && opts.tol >= 0.0) || opts.max_iter == 0 || opts.min_iter > opts.max_iter {
        return Err(FitError(format!(
            "reg {} and tol {} must be ≥ 0, and 1 ≤ max_iter ({}) with min_iter ({}) ≤ max_iter",
            opts.reg, opts.tol, opts.max_iter, opts.min_iter
        )));
    }
    if opts.init == Init::Time {
        let (lo, hi) = data.t.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| (a.min(t), b.max(t)));
        if !(hi > lo) {
            return Err(FitError("time-based initialisation needs t to vary; every t is the same".into()));
        }
    }
    opts.stop.check()?;
    let labels = match opts.init {
        Init::KMeans => kmeans_labels(em, k, opts.seed, &opts.stop),
        Init::Time => time_labels(data, k),
    };
    opts.stop.check()?;
    let mut model = model_from_labels(em, data, &labels, k, opts.reg);
    drop(labels);
    let t0 = Instant::now();
    let mut history = vec![];
    let mut prev = f64::NEG_INFINITY;
    let mut converged = false;
    let mut iterations = 0;
    let mut avg = f64::NEG_INFINITY;
    for it in 0..opts.max_iter {
        opts.stop.check()?;
        // the E-step and the M-step's sums in one pass over the data
        avg = em.e_step_with_sums(&model)?;
        iterations = it + 1;
        history.push(avg);
        progress(iterations, avg);
        if it >= opts.min_iter && avg - prev < opts.tol {
            converged = true;
            break;
        }
        prev = avg;
        if it + 1 == opts.max_iter {
            break;
        }
        em.m_step_from_sums(&mut model, opts.reg);
    }
    let em_seconds = t0.elapsed().as_secs_f64();
    let n = data.len();
    let bic = -2.0 * avg * n as f64 + parameter_count(k, data.frames, data.dim) as f64 * (n as f64).ln();
    model.training = Some(TrainingSummary {
        demos: data.demos.len(),
        points: n,
        iterations,
        converged,
        avg_log_likelihood: avg,
        bic,
        init: opts.init.name().into(),
        reg: opts.reg,
        tol: opts.tol,
        seed: opts.seed,
    });
    Ok(Fit { model, history, avg_log_likelihood: avg, bic, iterations, converged, em_seconds, responsibilities: vec![] })
}

/// Fits every K in `range` and returns the fit with the lowest BIC, with all BICs.
pub fn select_by_bic(
    data: &TaskData,
    range: std::ops::RangeInclusive<usize>,
    opts: &FitOptions,
    mut progress: impl FnMut(usize, usize, f64),
) -> Result<(Fit, Vec<(usize, f64)>), FitError> {
    let mut best: Option<Fit> = None;
    let mut all = vec![];
    for k in range {
        let o = FitOptions { components: k, ..opts.clone() };
        let f = fit(data, &o, |it, ll| progress(k, it, ll))?;
        all.push((k, f.bic));
        if best.as_ref().is_none_or(|b| f.bic < b.bic) {
            best = Some(f);
        }
    }
    best.map(|b| (b, all)).ok_or_else(|| FitError("the range of K is empty".into()))
}

/// One candidate K of [`select_by_cv`]: the held-out mean log-likelihood per point of
/// each left-out demonstration, and their mean.
#[derive(Clone, Debug, PartialEq)]
pub struct CvScore {
    /// K.
    pub components: usize,
    /// The mean over the left-out demonstrations of their mean log-likelihood per point.
    pub mean: f64,
    /// Each left-out demonstration's, in the data's order.
    pub per_demo: Vec<f64>,
}

/// What [`select_by_cv`] chose, and why.
#[derive(Clone, Debug)]
pub struct CvSelection {
    /// The chosen K, fitted on all the data.
    pub fit: Fit,
    /// Each candidate's held-out scores.
    pub scores: Vec<CvScore>,
    /// Each candidate's BIC on all the data.
    pub bics: Vec<(usize, f64)>,
}

/// The data of demonstration `m` alone and the data without it.
fn split_out(data: &TaskData, m: usize) -> (TaskData, TaskData) {
    let (d, p) = (data.dim, data.frames);
    let mut held = TaskData::new(d, p);
    let mut rest = TaskData::new(d, p);
    for (k, demo) in data.demos.iter().enumerate() {
        let into = if k == m { &mut held } else { &mut rest };
        let mut b = into.begin_demo(&demo.name);
        for n in demo.start..demo.start + demo.len {
            let (fa, fb) = data.frames_at(n);
            b.push(data.t[n], data.xi_at(n), fa, fb, None).expect("a demonstration of valid data stays valid");
        }
        b.finish().expect("a demonstration of valid data stays valid");
    }
    (held, rest)
}

/// Chooses K by leave-one-demonstration-out cross-validation: each candidate K is fitted
/// once per left-out demonstration on the others (with `opts`' restarts), and scored by
/// the left-out demonstration's mean log-likelihood per point; the K of the highest mean
/// over the demonstrations is fitted on all the data and returned, with every score and
/// every candidate's BIC (on all the data, for the comparison). Unlike the BIC, whose
/// penalty assumes the P frames' views of a point are independent evidence, the held-out
/// likelihood does not reward a component that only fits the data it was fitted on.
pub fn select_by_cv(
    data: &TaskData,
    range: std::ops::RangeInclusive<usize>,
    opts: &FitOptions,
    mut progress: impl FnMut(usize, usize, f64),
) -> Result<CvSelection, FitError> {
    let m = data.demos.len();
    if m < 2 {
        return Err(FitError(format!("cross-validation leaves one demonstration out: expected at least 2 demonstrations, got {m}")));
    }
    let mut scores = vec![];
    let mut bics = vec![];
    let mut best: Option<(usize, f64, Fit)> = None;
    for k in range {
        let o = FitOptions { components: k, ..opts.clone() };
        let mut per_demo = Vec::with_capacity(m);
        for fold in 0..m {
            // made again for each K: holding every fold at once took the data M times over
            let (held, rest) = split_out(data, fold);
            let (held, rest) = (&held, &rest);
            let f = fit(rest, &o, |it, ll| progress(k, it, ll))
                .map_err(|e| FitError(format!("K = {k}, without demonstration {} ({}): {e}", fold + 1, data.demos[fold].name)))?;
            let ll = heldout_log_likelihood(&f.model, held)
                .map_err(|e| FitError(format!("K = {k}, demonstration {} ({}) held out: {e}", fold + 1, data.demos[fold].name)))?;
            per_demo.push(ll);
        }
        let mean = per_demo.iter().sum::<f64>() / m as f64;
        let all = fit(data, &o, |it, ll| progress(k, it, ll))?;
        bics.push((k, all.bic));
        if best.as_ref().is_none_or(|(_, b, _)| mean > *b) {
            best = Some((k, mean, all));
        }
        scores.push(CvScore { components: k, mean, per_demo });
    }
    let (_, _, fit) = best.ok_or_else(|| FitError("the range of K is empty".into()))?;
    Ok(CvSelection { fit, scores, bics })
}

/// The mean log-likelihood per point of `data` under the model's density in ξ for each
/// step's frames: the mixture Σ_i π_i N(ξ | µ̂_i, Σ̂_i) of the products of Eq. (1) (what
/// the model predicts for those frames, a proper density in ξ). The frames are set again
/// only where they change.
pub fn heldout_log_likelihood(model: &TpGmm, data: &TaskData) -> Result<f64, FitError> {
    let (k, d, p) = (model.components, model.dim, model.frames);
    if data.dim != d || data.frames != p {
        return Err(FitError(format!("the data has D = {} and P = {}; the model D = {d} and P = {p}", data.dim, data.frames)));
    }
    let mut g = crate::gmr::Product::new(model).map_err(|e| FitError(e.0))?;
    let mut chol = vec![0.0; k * d * d];
    let mut logdet = vec![0.0; k];
    let log_priors: Vec<f64> = model.priors.iter().map(|&v| if v > 0.0 { v.ln() } else { f64::NEG_INFINITY }).collect();
    let mut z = vec![0.0; d];
    let mut lp = vec![0.0; k];
    let mut total = 0.0;
    for n in 0..data.len() {
        let (a, b) = data.frames_at(n);
        // consecutive steps that share frames share their entry
        if n == 0 || data.frame_of[n - 1] != data.frame_of[n] {
            g.set_frames(a, b).map_err(|e| FitError(format!("step {n}: {e}")))?;
            for i in 0..k {
                let l = &mut chol[i * d * d..(i + 1) * d * d];
                cholesky(g.sigma_hat(i), d, l)
                    .map_err(|_| FitError(format!("step {n}: component {i}'s product is not positive definite")))?;
                logdet[i] = crate::linalg::chol_logdet(l, d);
            }
        }
        let xi = data.xi_at(n);
        let mut best = f64::NEG_INFINITY;
        for i in 0..k {
            let mu = g.mu_hat(i);
            for c in 0..d {
                z[c] = xi[c] - mu[c];
            }
            crate::linalg::forward_solve(&chol[i * d * d..(i + 1) * d * d], d, &mut z);
            let q: f64 = z.iter().map(|v| v * v).sum();
            lp[i] = log_priors[i] - 0.5 * (q + logdet[i] + d as f64 * 1.8378770664093453);
            best = best.max(lp[i]);
        }
        if !best.is_finite() {
            return Err(FitError(format!("step {n}: no component has weight")));
        }
        total += best + lp.iter().map(|v| (v - best).exp()).sum::<f64>().ln();
    }
    Ok(total / data.len() as f64)
}
