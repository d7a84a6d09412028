//! Virtual stiffness estimators for the components of a TP-GMM.
//!
//! - [`wls_higham`]: Rozo et al. 2013, Eq. (5) solved by weighted least squares per
//!   component, F_n ≈ KP_i (µx_n,i − x_n) with weights h_n,i, then Eq. (6): the nearest
//!   symmetric positive semi-definite matrix in the Frobenius norm (Higham 1988).
//! - [`sdp::sdp`]: Rozo et al. 2016 (IEEE T-RO): Eq. (5)'s residual minimised over
//!   symmetric K with k_min·I ⪯ K (⪯ k_max·I), in the Frobenius or the spectral norm, by
//!   the convex solver clarabel.
//! - [`inverse_covariance`]: the baseline of Calinon, Sardellitti and Caldwell (IROS 2010):
//!   stiffness proportional to the inverse of the positional covariance Σx_n,i,
//!   averaged over the time steps with weights h_n,i and scaled by a gain.
//!
//! - [`impedance::Impedance`]: the stiffness estimated jointly with a rest position per
//!   demonstration, the damping and the inertia, on the robot's own position, robustly
//!   reweighted: Eq. (5) without its biases (errors in the variables, the wrench's
//!   damping and inertia); the module derives it.
//!
//! All four are [`Estimator`]s of supple-plugin-api and plugins selectable by name.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod impedance;
pub mod sdp;

pub use sdp::Moments;

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector3};
use serde::Deserialize;
use supple_plugin_api::{
    ComponentData, DeclaredParams, Estimator, EstimatorError, NodeError, ParamError, Params, Plugin, PluginInfo, Role,
};

/// Row-major 3×3 to a matrix.
pub fn mat3(k: &[f64; 9]) -> Matrix3<f64> {
    Matrix3::from_row_slice(k)
}

/// A matrix to row-major 3×3.
pub fn arr9(m: &Matrix3<f64>) -> [f64; 9] {
    let mut a = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            a[r * 3 + c] = m[(r, c)];
        }
    }
    a
}

/// ‖scale · K − K_truth‖_F / ‖K_truth‖_F for 3×3 row-major matrices: how an estimate (or
/// an estimate scaled to another's range) stands against the truth. The fit job and the
/// assembly report measure every estimator with it.
pub fn relative_frobenius(k: &[f64], truth: &[f64], scale: f64) -> f64 {
    let num: f64 = k.iter().zip(truth).map(|(a, b)| (scale * a - b).powi(2)).sum::<f64>().sqrt();
    let den: f64 = truth.iter().map(|v| v * v).sum::<f64>().sqrt();
    num / den
}

/// Eq. (6): the nearest symmetric positive semi-definite matrix to `k` in the Frobenius
/// norm (Higham 1988, Theorem 2.1): with B = (K + Kᵀ)/2 and its polar decomposition
/// B = U H, the answer is (B + H)/2. H = (BᵀB)^½ is computed from B's symmetric
/// eigendecomposition (|λ| on the eigenvectors), so for symmetric input this is exactly
/// eigenvalue clipping at zero.
pub fn nearest_spsd(k: &Matrix3<f64>) -> Matrix3<f64> {
    let b = (k + k.transpose()) * 0.5;
    let e = SymmetricEigen::new(b);
    let abs = Matrix3::from_diagonal(&e.eigenvalues.map(f64::abs));
    let h = e.eigenvectors * abs * e.eigenvectors.transpose();
    let x = (b + h) * 0.5;
    // exact symmetry, so later eigensolvers see a symmetric matrix
    (x + x.transpose()) * 0.5
}

/// The eigenbasis of a symmetric 3×3 matrix (a stiffness, a covariance): V (a proper rotation, its columns the
/// eigenvectors) and the eigenvalues, K = V diag(λ) Vᵀ. Negative eigenvalues (rounding of
/// a PSD matrix) come back as 0.
pub fn eigenbasis(k: &Matrix3<f64>) -> (Rotation3<f64>, Vector3<f64>) {
    let sym = (k + k.transpose()) * 0.5;
    let e = sym.symmetric_eigen();
    let mut v = e.eigenvectors;
    if v.determinant() < 0.0 {
        // a reflection: flip one axis (an eigenvector's sign is free)
        v.column_mut(2).neg_mut();
    }
    // re-orthonormalise (the solver's vectors are orthonormal to rounding only)
    let r = Rotation3::from_matrix_eps(&v, 1e-12, 20, Rotation3::identity());
    (r, e.eigenvalues.map(|l| l.max(0.0)))
}

/// Eq. (5) by weighted least squares: KP minimising Σ h_n ‖F_n − KP d_n‖², with
/// d_n = µx_n − x_n. Normal equations: KPᵀ = (Σ h d dᵀ)⁻¹ Σ h d Fᵀ. Returns the raw
/// (possibly asymmetric, indefinite) estimate; [`wls_higham`] projects it.
pub fn weighted_least_squares(data: &ComponentData<'_>) -> Result<Matrix3<f64>, EstimatorError> {
    let Moments { dd, df, .. } = Moments::of(data)?;
    // The offsets must span 3-D for KP to be observable; the relative condition of the
    // weighted scatter says whether they do.
    let e = SymmetricEigen::new(dd);
    let (lo, hi) = (e.eigenvalues.min(), e.eigenvalues.max());
    if hi.is_nan() || hi <= 0.0 || lo <= hi * 1e-12 {
        return Err(EstimatorError(format!(
            "the position offsets do not span three directions (scatter eigenvalues {:.3e} … {:.3e}): the stiffness is not observable",
            lo, hi
        )));
    }
    let chol = dd.cholesky().ok_or_else(|| EstimatorError("the offset scatter is not positive definite".into()))?;
    let kt = chol.solve(&df);
    let k = kt.transpose();
    if !k.iter().all(|v| v.is_finite()) {
        return Err(EstimatorError("the least-squares stiffness is not finite".into()));
    }
    Ok(k)
}

/// Eqs. (5) and (6): weighted least squares, then the nearest SPSD matrix.
pub fn wls_higham(data: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
    Ok(arr9(&nearest_spsd(&weighted_least_squares(data)?)))
}

/// The inverse-covariance baseline: K = gain · Σ_n h_n Σx_n⁻¹ / Σ_n h_n.
pub fn inverse_covariance(data: &ComponentData<'_>, gain: f64) -> Result<[f64; 9], EstimatorError> {
    data.check()?;
    let mut acc = Matrix3::<f64>::zeros();
    let mut wsum = 0.0;
    for (c, &h) in data.covariances.iter().zip(data.weights) {
        if h == 0.0 {
            continue;
        }
        let s = mat3(c);
        let inv = s.cholesky().ok_or_else(|| EstimatorError("a positional covariance is not positive definite".into()))?.inverse();
        acc += inv * h;
        wsum += h;
    }
    if wsum <= 0.0 {
        return Err(EstimatorError("every weight is zero: no data for this component".into()));
    }
    let k = acc * (gain / wsum);
    Ok(arr9(&((k + k.transpose()) * 0.5)))
}

/// The `wls-higham` estimator.
pub struct WlsHigham;

impl Estimator for WlsHigham {
    fn estimate(&self, data: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
        wls_higham(data)
    }
}

/// The `inverse-covariance` estimator with its gain.
pub struct InverseCovariance {
    /// N·m: maps Σx⁻¹ (1/m²) to a stiffness (N/m).
    pub gain: f64,
}

impl Estimator for InverseCovariance {
    fn estimate(&self, data: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
        inverse_covariance(data, self.gain)
    }
}

/// The default gain of the inverse-covariance estimator, N·m: a component whose
/// positional standard deviation is 1 cm in every direction gets 100 N/m (0.01 N·m /
/// 1e-4 m²), the compliant end of the LWR's Cartesian stiffness range.
pub const DEFAULT_INVERSE_COVARIANCE_GAIN: f64 = 0.01;

#[supple_plugin_api::params]
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NoParams {}

#[supple_plugin_api::params]
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GainParams {
    /// N·m; 1 cm of positional spread gives 100 N/m
    #[param(default = DEFAULT_INVERSE_COVARIANCE_GAIN)]
    gain: f64,
}

struct WlsHighamPlugin;
struct InverseCovariancePlugin;

impl Plugin for WlsHighamPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "wls-higham".into(),
            role: Role::Estimator,
            doc: "weighted least squares of F = KP (µx − x), then the nearest SPSD matrix (Rozo et al. 2013, Eqs. 5-6)".into(),
            params: NoParams::specs(),
        }
    }
    fn create_estimator(&self, params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        let _: NoParams = params.parse()?;
        Ok(Box::new(WlsHigham))
    }
}

impl Plugin for InverseCovariancePlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "inverse-covariance".into(),
            role: Role::Estimator,
            doc: "gain × activation-weighted mean of Σx⁻¹ (Calinon, Sardellitti, Caldwell 2010)".into(),
            params: GainParams::specs(),
        }
    }
    fn create_estimator(&self, params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        let p: GainParams = params.parse()?;
        if !(p.gain.is_finite() && p.gain > 0.0) {
            return Err(ParamError::new(format!("gain is {}; expected a positive number (N·m)", p.gain)).into());
        }
        Ok(Box::new(InverseCovariance { gain: p.gain }))
    }
}

/// The `sdp` estimator with its options.
pub struct Sdp(pub sdp::SdpOptions);

impl Estimator for Sdp {
    fn estimate(&self, data: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
        let s = sdp::sdp(data, &self.0)?;
        // the solver's status of an estimate it made (a refusal carries its own)
        tracing::debug!(status = ?s.status, rounds = s.rounds, cuts = s.cuts, iterations = s.iterations, objective = s.objective, "sdp estimate");
        Ok(arr9(&s.stiffness))
    }
}

#[supple_plugin_api::params]
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SdpParams {
    /// N/m; the least eigenvalue of K
    #[param(default = sdp::DEFAULT_K_MIN)]
    k_min: f64,
    /// N/m; the largest, if bounded
    #[param(default)]
    k_max: Option<f64>,
    /// the norm of the residual minimised
    #[param(default = sdp::Objective::Frobenius, ty = "Frobenius | Spectral")]
    objective: sdp::Objective,
}

struct SdpPlugin;

impl Plugin for SdpPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "sdp".into(),
            role: Role::Estimator,
            doc: "Eq. (5)'s weighted residual minimised over symmetric K with k_min·I ⪯ K ⪯ k_max·I, by clarabel (Rozo et al. 2016)".into(),
            params: SdpParams::specs(),
        }
    }
    fn create_estimator(&self, params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        let p: SdpParams = params.parse()?;
        let options = sdp::SdpOptions { k_min: p.k_min, k_max: p.k_max, objective: p.objective, ..sdp::SdpOptions::default() };
        options.check().map_err(ParamError::new)?;
        Ok(Box::new(Sdp(options)))
    }
}

#[supple_plugin_api::params]
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ImpedanceParams {
    /// reweight by Tukey's biweight until the weights settle (false: one least-squares solve)
    #[param(default = true)]
    robust: bool,
    /// the most reweighting rounds
    #[param(default = 50)]
    max_rounds: usize,
}

struct ImpedancePlugin;

impl Plugin for ImpedancePlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "impedance".into(),
            role: Role::Estimator,
            doc: "K jointly with a rest position per demonstration, damping and inertia, F = K (a − x) − D ẋ − M ẍ on the robot's position, Tukey-reweighted; then Eq. (6)".into(),
            params: ImpedanceParams::specs(),
        }
    }
    fn create_estimator(&self, params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        let p: ImpedanceParams = params.parse()?;
        Ok(Box::new(impedance::Impedance(impedance::ImpedanceOptions { robust: p.robust, max_rounds: p.max_rounds })))
    }
}

/// Hands the estimator plugins to a registry.
pub fn register(mut add: impl FnMut(Box<dyn Plugin>)) {
    add(Box::new(WlsHighamPlugin));
    add(Box::new(SdpPlugin));
    add(Box::new(InverseCovariancePlugin));
    add(Box::new(ImpedancePlugin));
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn is_spsd(m: &Matrix3<f64>) -> bool {
        (m - m.transpose()).norm() < 1e-12 * (1.0 + m.norm()) && SymmetricEigen::new(*m).eigenvalues.min() >= -1e-9 * (1.0 + m.norm())
    }

    #[test]
    fn higham_returns_spsd_and_fixes_spsd_input() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        let n = Normal::new(0.0, 100.0).unwrap();
        for _ in 0..500 {
            let k = Matrix3::from_fn(|_, _| n.sample(&mut rng));
            let x = nearest_spsd(&k);
            assert!(is_spsd(&x), "{x}");
            // SPSD input is left unchanged
            let a = Matrix3::from_fn(|_, _| n.sample(&mut rng));
            let spd = a * a.transpose();
            assert!((nearest_spsd(&spd) - spd).norm() < 1e-9 * spd.norm());
            // symmetric input: the same as clipping the eigenvalues at zero
            let sym = (k + k.transpose()) * 0.5;
            let e = SymmetricEigen::new(sym);
            let clipped = e.eigenvectors * Matrix3::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0))) * e.eigenvectors.transpose();
            assert!((nearest_spsd(&sym) - clipped).norm() < 1e-9 * (1.0 + sym.norm()));
            // and no SPSD matrix nearby is closer (Frobenius): try random SPSD perturbations
            for _ in 0..5 {
                let b = Matrix3::from_fn(|_, _| n.sample(&mut rng) * 0.01);
                let other = nearest_spsd(&(x + b * b.transpose()));
                assert!((k - x).norm() <= (k - other).norm() + 1e-9);
            }
        }
    }

    /// Synthetic springs with sensor noise: F = K (µ − x) + ε, ε ~ N(0, σ² I).
    fn springs(k: &Matrix3<f64>, n: usize, noise: f64, seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<f64>) {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let off = Normal::new(0.0, 0.02).unwrap();
        let eps = Normal::new(0.0, noise).unwrap();
        let mut o = vec![];
        let mut f = vec![];
        for _ in 0..n {
            let d = Vector3::from_fn(|_, _| off.sample(&mut rng));
            let fv = k * d + Vector3::from_fn(|_, _| eps.sample(&mut rng));
            o.push([d.x, d.y, d.z]);
            f.push([fv.x, fv.y, fv.z]);
        }
        (o, f, vec![1.0; n])
    }

    #[test]
    fn wls_higham_recovers_known_stiffness_with_noise() {
        // anisotropic stiff spring (LWR-like range), 2 cm offsets, 0.5 N of F/T noise
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1);
        let k = r * Matrix3::from_diagonal(&Vector3::new(2000.0, 800.0, 300.0)) * r.transpose();
        let (o, f, h) = springs(&k, 2000, 0.5, 3);
        let cov = vec![[0.0; 9]; o.len()];
        let est = mat3(&wls_higham(&ComponentData { offsets: &o, forces: &f, weights: &h, covariances: &cov }).unwrap());
        let rel = (est - k).norm() / k.norm();
        // Noise of 0.5 N over 2 cm offsets and 2000 points: the error is about 0.1 %
        eprintln!("wls-higham: relative Frobenius error {rel:.5} (2000 points, 2 cm offsets, 0.5 N noise)");
        assert!(rel < 0.005, "relative Frobenius error {rel}");
        // weights select the points: half the data from another spring, weight 0
        let k2 = Matrix3::from_diagonal(&Vector3::new(50.0, 50.0, 50.0));
        let (o2, f2, _) = springs(&k2, 2000, 0.5, 4);
        let oo: Vec<_> = o.iter().chain(&o2).copied().collect();
        let ff: Vec<_> = f.iter().chain(&f2).copied().collect();
        let hh: Vec<f64> = (0..4000).map(|i| if i < 2000 { 1.0 } else { 0.0 }).collect();
        let cov = vec![[0.0; 9]; 4000];
        let est = mat3(&wls_higham(&ComponentData { offsets: &oo, forces: &ff, weights: &hh, covariances: &cov }).unwrap());
        assert!((est - k).norm() / k.norm() < 0.005);
    }

    #[test]
    fn a_wrong_force_sign_projects_to_zero() {
        // F measured as the reaction (−K d): the raw estimate is negative definite and the
        // projection leaves nothing, which is why the sign convention matters (see assembly)
        let k = Matrix3::from_diagonal(&Vector3::new(1000.0, 500.0, 200.0));
        let (o, f, h) = springs(&k, 500, 0.1, 5);
        let neg: Vec<[f64; 3]> = f.iter().map(|v| [-v[0], -v[1], -v[2]]).collect();
        let cov = vec![[0.0; 9]; o.len()];
        let est = mat3(&wls_higham(&ComponentData { offsets: &o, forces: &neg, weights: &h, covariances: &cov }).unwrap());
        assert!(est.norm() < 1e-6 * k.norm(), "{est}");
    }

    #[test]
    fn degenerate_offsets_are_an_error() {
        let o = vec![[0.01, 0.0, 0.0]; 10];
        let f = vec![[10.0, 0.0, 0.0]; 10];
        let e = wls_higham(&ComponentData { offsets: &o, forces: &f, weights: &[1.0; 10], covariances: &[[0.0; 9]; 10] });
        assert!(e.unwrap_err().0.contains("not observable"));
        let e = wls_higham(&ComponentData { offsets: &o, forces: &f, weights: &[0.0; 10], covariances: &[[0.0; 9]; 10] });
        assert!(e.is_err());
        let e = wls_higham(&ComponentData { offsets: &[[f64::NAN; 3]], forces: &[[0.0; 3]], weights: &[1.0], covariances: &[[0.0; 9]] });
        assert!(e.unwrap_err().0.contains("finite"));
    }

    #[test]
    fn inverse_covariance_scales_the_precision() {
        let s = [1e-4, 0.0, 0.0, 0.0, 4e-4, 0.0, 0.0, 0.0, 1e-4];
        let k = inverse_covariance(
            &ComponentData { offsets: &[[0.0; 3]; 2], forces: &[[0.0; 3]; 2], weights: &[1.0, 3.0], covariances: &[s, s] },
            0.01,
        )
        .unwrap();
        assert!((k[0] - 100.0).abs() < 1e-9 && (k[4] - 25.0).abs() < 1e-9 && (k[8] - 100.0).abs() < 1e-9, "{k:?}");
    }
}
