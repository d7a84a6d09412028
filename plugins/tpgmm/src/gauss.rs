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

mod kernel;

use crate::model::TpGmm;
use kernel::Kernel;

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
                // the paper's ξ = [x; F; T] with more than four components: eight lanes,
                // whose two registers' chains interleave (K = 5: 1.86 µs a step against
                // 2.15 µs, BENCHMARKS.md); every D in eight lanes would double the crate's
                // build (38 s to 98 s)
                9 if model.components > 4 => Ok(Box::new(Kernel::<9, 8>::new(model)?)),
                $($d => Ok(Box::new(Kernel::<$d, 4>::new(model)?)),)*
                d => Err(format!("the step kernel supports D up to {MAX_DIM}; the model has D = {d}")),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8 9 10 11 12)
}
