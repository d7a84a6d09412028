//! Stiffness estimators: one model component's demonstration data → its stiffness KP_i.

/// The demonstration data of one model component i, one row per time step n, in the frame
/// the demonstrations give ξ in (the robot's base frame for supple's recordings).
///
/// Rozo et al. 2013, Eq. (5): F_n ≈ KP_i (µ̂x_n,i − x_n), weighted by the activation
/// h_n,i. All slices have the same length.
#[derive(Clone, Copy, Debug)]
pub struct ComponentData<'a> {
    /// Position offsets µ̂x_n,i − x_n, m: the centre of component i's position under step
    /// n's frames (the product of Eq. 1) minus the tool's position; they point from the
    /// tool to the attractor.
    pub offsets: &'a [[f64; 3]],
    /// Forces F_n, N: the force variables of ξ (the virtual spring's force on the robot in
    /// the assembly), along the offset for a spring that pulls the tool to its attractor.
    pub forces: &'a [[f64; 3]],
    /// Activations h_n,i (Eq. 2), in [0, 1], summing to 1 over the components at each step.
    pub weights: &'a [f64],
    /// Positional covariance blocks Σ̂x_n,i under step n's frames (Eq. 1), 3×3 row-major, m².
    pub covariances: &'a [[f64; 9]],
}

/// Why an estimate could not be made.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorError(pub String);

impl std::fmt::Display for EstimatorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for EstimatorError {}

impl ComponentData<'_> {
    /// Checks that the slices agree in length, that there are points, and that every
    /// value is finite and every weight non-negative.
    pub fn check(&self) -> Result<usize, EstimatorError> {
        let n = self.offsets.len();
        if self.forces.len() != n || self.weights.len() != n || self.covariances.len() != n {
            return Err(EstimatorError(format!(
                "component data of unequal lengths: {} offsets, {} forces, {} weights, {} covariances",
                n,
                self.forces.len(),
                self.weights.len(),
                self.covariances.len()
            )));
        }
        if n == 0 {
            return Err(EstimatorError("no data points for this component".into()));
        }
        for i in 0..n {
            let finite = self.offsets[i].iter().chain(&self.forces[i]).chain(&self.covariances[i]).all(|v| v.is_finite());
            if !finite || !self.weights[i].is_finite() || self.weights[i] < 0.0 {
                return Err(EstimatorError(format!("data point {i}: expected finite values and a weight ≥ 0")));
            }
        }
        Ok(n)
    }
}

/// Estimates the virtual stiffness of one model component.
pub trait Estimator: Send + Sync {
    /// KP_i as a 3×3 row-major symmetric positive semi-definite matrix, N/m. supple holds
    /// the answer to [`crate::check_stiffness`] before it writes a model.
    fn estimate(&self, data: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError>;
}
