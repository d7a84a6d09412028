//! The reproduction policy (Table 1, step 4): every control step, the model under the
//! current frames gives the activations h_i (Eq. 2) and centres µ̂_i (Eq. 1); the robot
//! is commanded K = Σ h_i KP_i, with its eigenvalues clamped to [K min, K max], and
//! F = Σ h_i KP_i (µ̂x_i − x), bounded in norm by F max (Eq. 5). Damping follows the
//! stiffness: D = V diag(2ζ √(λ m)) Vᵀ in K's eigenbasis, that is 2ζ√m · K^½ (in closed
//! form, `spd3`, when no eigenvalue is clamped).
//!
//! Optionally the activations pass a first-order low-pass filter of time constant
//! `activation_tau_s` before they weigh the stiffness and force. Why: when reproducing,
//! the F of ξ is the wrench the arm applies, which is the policy's own force command one
//! control step earlier; a switch between two components changes that force at once, so
//! the next step's Eq. (2) can switch back, and the command chatters at the control rate.
//! A filter slower than a step and faster than a person stiffening (tenths of a second)
//! breaks that loop. With `activation_tau_s = 0` the activations are Eq. (2)'s as is.
//!
//! A step allocates nothing and never returns a non-finite command.

use crate::gauss::{kernel_for, StepError, StepKernel};
use crate::model::TpGmm;
use crate::spd3;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::Deserialize;

/// Safety and damping limits of the policy.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyConfig {
    /// Smallest stiffness eigenvalue commanded, N/m.
    pub k_min: f64,
    /// Largest stiffness eigenvalue commanded, N/m (the LWR 4+ allows up to 5000).
    pub k_max: f64,
    /// Largest force command, N.
    pub f_max: f64,
    /// Damping ratio ζ.
    pub damping_ratio: f64,
    /// Apparent mass for the damping, kg.
    pub mass: f64,
    /// Time constant of the activations' low-pass filter, s (0: none).
    pub activation_tau_s: f64,
    /// The control step, s (for the filter).
    pub step_s: f64,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig { k_min: 10.0, k_max: 3000.0, f_max: 40.0, damping_ratio: 0.7, mass: 5.0, activation_tau_s: 0.0, step_s: 0.001 }
    }
}

impl PolicyConfig {
    /// Checks the limits make sense.
    pub fn check(&self) -> Result<(), String> {
        let all = [self.k_min, self.k_max, self.f_max, self.damping_ratio, self.mass, self.activation_tau_s, self.step_s];
        if !all.iter().all(|v| v.is_finite()) {
            return Err("policy limits must be finite".into());
        }
        if !(0.0 <= self.k_min && self.k_min <= self.k_max) {
            return Err(format!("expected 0 ≤ k_min ≤ k_max, got k_min {} and k_max {}", self.k_min, self.k_max));
        }
        if !(self.f_max >= 0.0 && self.damping_ratio >= 0.0 && self.mass > 0.0) {
            return Err("expected f_max ≥ 0, damping_ratio ≥ 0 and mass > 0".into());
        }
        if !(self.activation_tau_s >= 0.0 && self.step_s > 0.0) {
            return Err(format!(
                "expected activation_tau_s ≥ 0 and a control step > 0 s, got {} and {}",
                self.activation_tau_s, self.step_s
            ));
        }
        Ok(())
    }
}

/// One command of the policy.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Command {
    /// K, 3×3 row-major, N/m.
    pub stiffness: [f64; 9],
    /// D, 3×3 row-major, N·s/m.
    pub damping: [f64; 9],
    /// F, N.
    pub force: [f64; 3],
    /// h_i.
    pub activations: Vec<f64>,
    /// µ̂x_i, the attractor of each component in the base frame, m.
    pub attractors: Vec<[f64; 3]>,
}

/// The policy of a model with stiffness.
pub struct Policy {
    kernel: Box<dyn StepKernel>,
    kp: Vec<Matrix3<f64>>,
    position: [usize; 3],
    dim: usize,
    cfg: PolicyConfig,
    cmd: Command,
    /// The filtered activations (valid when `filtered` is true).
    h_bar: Vec<f64>,
    filtered: bool,
}

/// Damping for a stiffness in its eigenbasis: 2ζ√(λ m) per direction (2ζ√m · K^½ in
/// closed form where K is positive definite).
pub fn damping_for(k: &Matrix3<f64>, ratio: f64, mass: f64) -> Matrix3<f64> {
    if let Some(root) = spd3::spd_sqrt(k, &spd3::symmetric_eigenvalues(k)) {
        return root * (2.0 * ratio * mass.sqrt());
    }
    let e = SymmetricEigen::new(*k);
    let d = e.eigenvalues.map(|l| 2.0 * ratio * (l.max(0.0) * mass).sqrt());
    e.eigenvectors * Matrix3::from_diagonal(&d) * e.eigenvectors.transpose()
}

fn arr9(m: &Matrix3<f64>) -> [f64; 9] {
    let mut a = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            a[r * 3 + c] = m[(r, c)];
        }
    }
    a
}

impl Policy {
    /// A policy for a model that has stiffness matrices.
    pub fn new(model: &TpGmm, cfg: PolicyConfig) -> Result<Self, String> {
        cfg.check()?;
        let st = model.stiffness.as_ref().ok_or("the model has no stiffness matrices; fit it with an estimator")?;
        if model.position.len() != 3 {
            return Err("the model does not say which variables are the position".into());
        }
        let kp = st.matrices.iter().map(|m| Matrix3::from_row_slice(m)).collect();
        let k = model.components;
        Ok(Policy {
            kernel: kernel_for(model)?,
            kp,
            position: [model.position[0], model.position[1], model.position[2]],
            dim: model.dim,
            cfg,
            cmd: Command { activations: vec![0.0; k], attractors: vec![[0.0; 3]; k], ..Default::default() },
            h_bar: vec![0.0; k],
            filtered: false,
        })
    }

    /// The limits.
    pub fn config(&self) -> &PolicyConfig {
        &self.cfg
    }

    /// Forgets the filtered activations: the next step starts from Eq. (2)'s (after the
    /// inputs were stale, say).
    pub fn reset(&mut self) {
        self.filtered = false;
    }

    /// One control step for ξ (D values) and the frames A (P×D×D), b (P×D).
    pub fn step(&mut self, xi: &[f64], a: &[f64], b: &[f64]) -> Result<&Command, StepError> {
        self.kernel.step(xi, a, b, false)?;
        let raw = self.kernel.activations();
        let alpha = if self.filtered { self.cfg.step_s / (self.cfg.activation_tau_s + self.cfg.step_s) } else { 1.0 };
        for (hb, &h) in self.h_bar.iter_mut().zip(raw) {
            *hb += alpha * (h - *hb);
        }
        self.filtered = true;
        let h = &self.h_bar;
        let mu = self.kernel.mu_hat();
        let x = Vector3::new(xi[self.position[0]], xi[self.position[1]], xi[self.position[2]]);
        let mut k = Matrix3::<f64>::zeros();
        let mut f = Vector3::<f64>::zeros();
        for (i, kp) in self.kp.iter().enumerate() {
            let o = i * self.dim;
            let att = Vector3::new(mu[o + self.position[0]], mu[o + self.position[1]], mu[o + self.position[2]]);
            k += kp * h[i];
            f += kp * (att - x) * h[i];
            self.cmd.activations[i] = h[i];
            self.cmd.attractors[i] = [att.x, att.y, att.z];
        }
        let k = (k + k.transpose()) * 0.5;
        let (kc, dc) = self.limited(&k);
        let norm = f.norm();
        if norm > self.cfg.f_max {
            f *= self.cfg.f_max / norm;
        }
        if !(kc.iter().chain(dc.iter()).chain(f.iter()).all(|v| v.is_finite())) {
            return Err(StepError::Degenerate);
        }
        self.cmd.stiffness = arr9(&((kc + kc.transpose()) * 0.5));
        self.cmd.damping = arr9(&((dc + dc.transpose()) * 0.5));
        self.cmd.force = [f.x, f.y, f.z];
        Ok(&self.cmd)
    }

    /// K with its eigenvalues clamped to the limits, and its damping 2ζ√m · K^½. A blend
    /// of stiffnesses within the limits is within them (its eigenvalues lie between the
    /// blended ones'), so K stays as it is and its root comes in closed form (`spd3`);
    /// a model with a stiffness outside the limits takes the eigendecomposition.
    fn limited(&self, k: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
        let gain = 2.0 * self.cfg.damping_ratio * self.cfg.mass.sqrt();
        let lam = spd3::symmetric_eigenvalues(k);
        if lam[2] >= self.cfg.k_min && lam[0] <= self.cfg.k_max {
            if let Some(root) = spd3::spd_sqrt(k, &lam) {
                return (*k, root * gain);
            }
        }
        let e = SymmetricEigen::new(*k);
        let lam = e.eigenvalues.map(|l| l.clamp(self.cfg.k_min, self.cfg.k_max));
        let kc = e.eigenvectors * Matrix3::from_diagonal(&lam) * e.eigenvectors.transpose();
        let dv = lam.map(|l| gain * l.sqrt());
        (kc, e.eigenvectors * Matrix3::from_diagonal(&dv) * e.eigenvectors.transpose())
    }

    /// The step kernel (µ̂, h of the last step).
    pub fn kernel(&self) -> &dyn StepKernel {
        self.kernel.as_ref()
    }
}
