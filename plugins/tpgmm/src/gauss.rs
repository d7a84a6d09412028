//! One time step of the model under the current frames: the Gaussian product of Eq. (1)
//! and the activations of Eq. (2). This is the inner loop of the policy and of the
//! stiffness estimation, so it is compiled for each D up to [`MAX_DIM`] with fixed-size
//! arrays and allocates nothing per step.
//!
//! Eq. (1): N(µ̂_i, Σ̂_i) ∝ Π_j N(A_j µ_i,j + b_j, A_j Σ_i,j A_jᵀ). With Σ_i,j = L Lᵀ and
//! M = L⁻¹ A_j⁻¹, the precision of frame j's term is A_j⁻ᵀ Σ_i,j⁻¹ A_j⁻¹ = MᵀM and its
//! information vector is Mᵀ(L⁻¹µ_i,j + M b_j); the product sums both over j and solves
//! once with the Cholesky factor of the summed precision.
//!
//! Eq. (2): h_i ∝ π_i Π_j N(ξ | A_j µ_i,j + b_j, A_j Σ_i,j A_jᵀ), computed in frame
//! coordinates as log π_i + Σ_j log N(A_j⁻¹(ξ − b_j) | µ_i,j, Σ_i,j) (the Jacobians
//! |det A_j| are the same for every i and cancel), normalised with log-sum-exp.

use crate::linalg::{cholesky, lower_inverse};
use crate::model::TpGmm;

/// The largest D the step kernel is compiled for.
pub const MAX_DIM: usize = 12;

/// What a step can fail on.
#[derive(Clone, Debug, PartialEq)]
pub enum StepError {
    /// ξ or a frame has the wrong size.
    Shape(String),
    /// ξ or a frame holds a NaN or an infinity.
    NotFinite,
    /// A frame's A is singular.
    SingularFrame(usize),
    /// The product's precision is not positive definite (numerically).
    Degenerate,
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepError::Shape(s) => f.write_str(s),
            StepError::NotFinite => f.write_str("ξ or a frame is not finite"),
            StepError::SingularFrame(j) => write!(f, "the A of frame {j} is singular"),
            StepError::Degenerate => f.write_str("the Gaussian product is degenerate"),
        }
    }
}

impl std::error::Error for StepError {}

/// The model evaluated at one step, for any D (dispatch on D happens once, at creation).
pub trait StepKernel: Send + Sync {
    /// Evaluates Eqs. (1) and (2) for ξ (D values) and frames A (P×D×D), b (P×D).
    /// With `position_cov`, also the position block of each Σ̂_i.
    fn step(&mut self, xi: &[f64], a: &[f64], b: &[f64], position_cov: bool) -> Result<(), StepError>;
    /// µ̂_i, `[i * D + c]`.
    fn mu_hat(&self) -> &[f64];
    /// h_i.
    fn activations(&self) -> &[f64];
    /// The position block of Σ̂_i, `[i * 9 + r * 3 + c]` (after a step with `position_cov`).
    fn position_cov(&self) -> &[f64];
    /// The full Σ̂_i, `[i * D * D + r * D + c]`, computed on demand (allocates; not for
    /// the control path).
    fn sigma_hat(&self, i: usize) -> Vec<f64>;
}

/// Makes the step kernel of a model.
pub fn kernel_for(model: &TpGmm) -> Result<Box<dyn StepKernel>, String> {
    macro_rules! dispatch {
        ($($d:literal)*) => {
            match model.dim {
                $($d => Ok(Box::new(Kernel::<$d>::new(model)?)),)*
                d => Err(format!("the step kernel supports D up to {MAX_DIM}; the model has D = {d}")),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8 9 10 11 12)
}

struct Pair<const D: usize> {
    linv: [[f64; D]; D],
    linv_mu: [f64; D],
    /// Σ⁻¹ and Σ⁻¹µ, for frames that are the identity.
    prec: [[f64; D]; D],
    prec_mu: [f64; D],
    mu: [f64; D],
    cst: f64,
}

struct Kernel<const D: usize> {
    k: usize,
    p: usize,
    pairs: Vec<Pair<D>>,
    log_priors: Vec<f64>,
    position: [usize; 3],
    has_position: bool,
    // per step
    ainv: Vec<[[f64; D]; D]>,
    identity: Vec<bool>,
    x_local: Vec<[f64; D]>,
    b: Vec<[f64; D]>,
    lambda: Vec<[[f64; D]; D]>,
    chol: Vec<[[f64; D]; D]>,
    chol_inv_diag: Vec<[f64; D]>,
    mu_hat: Vec<f64>,
    h: Vec<f64>,
    pos_cov: Vec<f64>,
}

impl<const D: usize> Kernel<D> {
    fn new(m: &TpGmm) -> Result<Self, String> {
        let (k, p) = (m.components, m.frames);
        let mut pairs = Vec::with_capacity(k * p);
        let mut l = vec![0.0; D * D];
        let mut li = vec![0.0; D * D];
        for i in 0..k {
            for j in 0..p {
                cholesky(m.sigma(i, j), D, &mut l).map_err(|_| format!("covariance {i},{j} is not positive definite"))?;
                lower_inverse(&l, D, &mut li);
                let mut pr =
                    Pair { linv: [[0.0; D]; D], linv_mu: [0.0; D], prec: [[0.0; D]; D], prec_mu: [0.0; D], mu: [0.0; D], cst: 0.0 };
                let mu = m.mu(i, j);
                let mut logdet = 0.0;
                for r in 0..D {
                    for c in 0..D {
                        pr.linv[r][c] = li[r * D + c];
                    }
                    pr.mu[r] = mu[r];
                    logdet += 2.0 * l[r * D + r].ln();
                }
                for r in 0..D {
                    pr.linv_mu[r] = (0..D).map(|c| pr.linv[r][c] * mu[c]).sum();
                }
                for r in 0..D {
                    for c in 0..D {
                        pr.prec[r][c] = (0..D).map(|t| pr.linv[t][r] * pr.linv[t][c]).sum();
                    }
                }
                for r in 0..D {
                    pr.prec_mu[r] = (0..D).map(|c| pr.prec[r][c] * mu[c]).sum();
                }
                pr.cst = -0.5 * (logdet + D as f64 * 1.8378770664093453);
                pairs.push(pr);
            }
        }
        let has_position = m.position.len() == 3;
        let position = if has_position { [m.position[0], m.position[1], m.position[2]] } else { [0, 0, 0] };
        Ok(Kernel {
            k,
            p,
            pairs,
            log_priors: m.priors.iter().map(|&v| if v > 0.0 { v.ln() } else { f64::NEG_INFINITY }).collect(),
            position,
            has_position,
            ainv: vec![[[0.0; D]; D]; p],
            identity: vec![false; p],
            x_local: vec![[0.0; D]; p],
            b: vec![[0.0; D]; p],
            lambda: vec![[[0.0; D]; D]; k],
            chol: vec![[[0.0; D]; D]; k],
            chol_inv_diag: vec![[0.0; D]; k],
            mu_hat: vec![0.0; k * D],
            h: vec![0.0; k],
            pos_cov: vec![0.0; k * 9],
        })
    }

    /// Cholesky of a fixed-size SPD matrix into `l` (lower), with the reciprocals of its
    /// diagonal in `inv_diag` (divisions are
    /// the long pole of a 9×9 factorisation; each pivot is divided by once).
    #[inline(always)]
    fn chol(a: &[[f64; D]; D], l: &mut [[f64; D]; D], inv_diag: &mut [f64; D]) -> bool {
        for i in 0..D {
            for j in 0..=i {
                let mut s = a[i][j];
                for t in 0..j {
                    s -= l[i][t] * l[j][t];
                }
                if i == j {
                    if !(s > 0.0) {
                        return false;
                    }
                    let d = s.sqrt();
                    l[i][i] = d;
                    inv_diag[i] = 1.0 / d;
                } else {
                    l[i][j] = s * inv_diag[j];
                }
            }
            for j in i + 1..D {
                l[i][j] = 0.0;
            }
        }
        true
    }

    /// Solves L Lᵀ x = v in place.
    #[inline(always)]
    fn chol_solve(l: &[[f64; D]; D], inv_diag: &[f64; D], v: &mut [f64; D]) {
        for i in 0..D {
            let mut s = v[i];
            for t in 0..i {
                s -= l[i][t] * v[t];
            }
            v[i] = s * inv_diag[i];
        }
        for i in (0..D).rev() {
            let mut s = v[i];
            for t in i + 1..D {
                s -= l[t][i] * v[t];
            }
            v[i] = s * inv_diag[i];
        }
    }

    /// Gauss-Jordan inversion with partial pivoting; false if A is (relatively) singular,
    /// with the same threshold as [`crate::linalg::lu`].
    #[inline(always)]
    fn invert(a: &mut [[f64; D]; D], inv: &mut [[f64; D]; D]) -> bool {
        let mut scale = 0.0f64;
        for r in 0..D {
            for c in 0..D {
                scale = scale.max(a[r][c].abs());
                inv[r][c] = if r == c { 1.0 } else { 0.0 };
            }
        }
        if !(scale > 0.0) {
            return false;
        }
        for c in 0..D {
            let mut best = c;
            for r in c + 1..D {
                if a[r][c].abs() > a[best][c].abs() {
                    best = r;
                }
            }
            if a[best][c].abs() <= 1e-12 * scale {
                return false;
            }
            a.swap(c, best);
            inv.swap(c, best);
            let ip = 1.0 / a[c][c];
            for t in 0..D {
                a[c][t] *= ip;
                inv[c][t] *= ip;
            }
            for r in 0..D {
                if r != c {
                    let f = a[r][c];
                    if f != 0.0 {
                        for t in 0..D {
                            a[r][t] -= f * a[c][t];
                            inv[r][t] -= f * inv[c][t];
                        }
                    }
                }
            }
        }
        true
    }
}

impl<const D: usize> StepKernel for Kernel<D> {
    fn step(&mut self, xi: &[f64], a: &[f64], b: &[f64], position_cov: bool) -> Result<(), StepError> {
        let (k, p) = (self.k, self.p);
        if xi.len() != D || a.len() != p * D * D || b.len() != p * D {
            return Err(StepError::Shape(format!(
                "expected ξ of {D} values and {p} frames of {}+{D} values; got {}, {} and {}",
                D * D,
                xi.len(),
                a.len(),
                b.len()
            )));
        }
        if !xi.iter().chain(a).chain(b).all(|v| v.is_finite()) {
            return Err(StepError::NotFinite);
        }
        // Frames: A⁻¹ (one LU each), the data in frame coordinates.
        let mut lu_buf = [[0.0f64; D]; D];
        for j in 0..p {
            let aj = &a[j * D * D..(j + 1) * D * D];
            let bj = &b[j * D..(j + 1) * D];
            let mut is_id = bj.iter().all(|&v| v == 0.0);
            for r in 0..D {
                for c in 0..D {
                    let v = aj[r * D + c];
                    lu_buf[r][c] = v;
                    if v != if r == c { 1.0 } else { 0.0 } {
                        is_id = false;
                    }
                }
                self.b[j][r] = bj[r];
            }
            self.identity[j] = is_id;
            if is_id {
                self.x_local[j].copy_from_slice(xi);
                continue;
            }
            if !Self::invert(&mut lu_buf, &mut self.ainv[j]) {
                return Err(StepError::SingularFrame(j));
            }
            let ai = &self.ainv[j];
            let mut xl = [0.0f64; D];
            for r in 0..D {
                let mut acc = 0.0;
                for c in 0..D {
                    acc += ai[r][c] * (xi[c] - bj[c]);
                }
                xl[r] = acc;
            }
            self.x_local[j] = xl;
        }
        // Components.
        let mut best = f64::NEG_INFINITY;
        for i in 0..k {
            let lam = &mut self.lambda[i];
            *lam = [[0.0; D]; D];
            let mut eta = [0.0f64; D];
            let mut logp = self.log_priors[i];
            for j in 0..p {
                let pr = &self.pairs[i * p + j];
                // activation term: z = L⁻¹(X_j − µ)
                let x = &self.x_local[j];
                let mut q = 0.0;
                for r in 0..=D - 1 {
                    let mut z = -pr.linv_mu[r];
                    for c in 0..=r {
                        z += pr.linv[r][c] * x[c];
                    }
                    q += z * z;
                }
                logp += pr.cst - 0.5 * q;
                if self.identity[j] {
                    for r in 0..D {
                        for c in 0..D {
                            lam[r][c] += pr.prec[r][c];
                        }
                        eta[r] += pr.prec_mu[r];
                    }
                    continue;
                }
                // M = L⁻¹ A⁻¹ (L⁻¹ is lower triangular)
                let ai = &self.ainv[j];
                let mut mm = [[0.0f64; D]; D];
                for r in 0..D {
                    for t in 0..=r {
                        let w = pr.linv[r][t];
                        for c in 0..D {
                            mm[r][c] += w * ai[t][c];
                        }
                    }
                }
                // Λ += MᵀM, whole rows so that the loop vectorises
                for t in 0..D {
                    for r in 0..D {
                        let w = mm[t][r];
                        for c in 0..D {
                            lam[r][c] += w * mm[t][c];
                        }
                    }
                }
                // η += Mᵀ (L⁻¹µ + M b)
                let bj = &self.b[j];
                let mut v = pr.linv_mu;
                for r in 0..D {
                    let mut s = 0.0;
                    for c in 0..D {
                        s += mm[r][c] * bj[c];
                    }
                    v[r] += s;
                }
                for t in 0..D {
                    let w = v[t];
                    for r in 0..D {
                        eta[r] += mm[t][r] * w;
                    }
                }
            }
            if !Self::chol(lam, &mut self.chol[i], &mut self.chol_inv_diag[i]) {
                return Err(StepError::Degenerate);
            }
            Self::chol_solve(&self.chol[i], &self.chol_inv_diag[i], &mut eta);
            self.mu_hat[i * D..(i + 1) * D].copy_from_slice(&eta);
            self.h[i] = logp;
            best = best.max(logp);
        }
        if !best.is_finite() {
            return Err(StepError::Degenerate);
        }
        let mut sum = 0.0;
        for v in self.h.iter_mut() {
            *v = (*v - best).exp();
            sum += *v;
        }
        for v in self.h.iter_mut() {
            *v /= sum;
        }
        if position_cov && self.has_position {
            for i in 0..k {
                for (c, &pc) in self.position.iter().enumerate() {
                    let mut e = [0.0f64; D];
                    e[pc] = 1.0;
                    Self::chol_solve(&self.chol[i], &self.chol_inv_diag[i], &mut e);
                    for (r, &pr) in self.position.iter().enumerate() {
                        self.pos_cov[i * 9 + r * 3 + c] = e[pr];
                    }
                }
            }
        }
        Ok(())
    }
    fn mu_hat(&self) -> &[f64] {
        &self.mu_hat
    }
    fn activations(&self) -> &[f64] {
        &self.h
    }
    fn position_cov(&self) -> &[f64] {
        &self.pos_cov
    }
    fn sigma_hat(&self, i: usize) -> Vec<f64> {
        let mut out = vec![0.0; D * D];
        for c in 0..D {
            let mut e = [0.0f64; D];
            e[c] = 1.0;
            Self::chol_solve(&self.chol[i], &self.chol_inv_diag[i], &mut e);
            for r in 0..D {
                out[r * D + c] = e[r];
            }
        }
        out
    }
}
