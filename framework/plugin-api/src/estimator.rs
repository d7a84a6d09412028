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

/// The motion behind the points of a [`ComponentData`] (the same points, in the same
/// order; shared by every component): what an estimator of the arm's whole impedance
/// needs beside Eq. (5)'s offsets. Eq. (5) alone reads the recorded wrench as a spring's;
/// the wrench also holds the damper's −D ẋ and the inertia's −M ẍ of what the sensor
/// carries, and the offsets µ̂x − x carry the frames' measurement noise through µ̂x.
#[derive(Clone, Copy, Debug)]
pub struct Motion<'a> {
    /// x_n, the tool's position in the base frame, m (the robot's own measurement).
    pub positions: &'a [[f64; 3]],
    /// t_n, s, increasing within each demonstration.
    pub times: &'a [f64],
    /// Where each demonstration starts among the points: ascending, the first 0.
    pub demo_starts: &'a [usize],
}

impl Motion<'_> {
    /// Checks the motion against `n` points: lengths, finite values, times that increase
    /// within each demonstration, demonstrations in order.
    pub fn check(&self, n: usize) -> Result<(), EstimatorError> {
        if self.positions.len() != n || self.times.len() != n {
            return Err(EstimatorError(format!(
                "motion of {} positions and {} times for {n} data points; expected {n} of each",
                self.positions.len(),
                self.times.len()
            )));
        }
        if self.demo_starts.first() != Some(&0)
            || self.demo_starts.windows(2).any(|w| w[0] >= w[1])
            || self.demo_starts.iter().any(|&s| s >= n)
        {
            return Err(EstimatorError(format!(
                "demonstration starts {:?}: expected ascending indices below {n}, the first 0",
                &self.demo_starts[..self.demo_starts.len().min(8)]
            )));
        }
        for (i, (p, t)) in self.positions.iter().zip(self.times).enumerate() {
            if !(p.iter().all(|v| v.is_finite()) && t.is_finite()) {
                return Err(EstimatorError(format!("data point {i}: the position or the time is not finite")));
            }
        }
        for (k, &s) in self.demo_starts.iter().enumerate() {
            let e = self.demo_starts.get(k + 1).copied().unwrap_or(n);
            if let Some(j) = (s + 1..e).find(|&j| !(self.times[j] > self.times[j - 1])) {
                return Err(EstimatorError(format!(
                    "demonstration {k}: the time of point {j} ({} s) does not follow the one before ({} s)",
                    self.times[j],
                    self.times[j - 1]
                )));
            }
        }
        Ok(())
    }
}

/// Estimates the virtual stiffness of one model component.
pub trait Estimator: Send + Sync {
    /// KP_i as a 3×3 row-major symmetric positive semi-definite matrix, N/m. supple holds
    /// the answer to [`crate::check_stiffness`] before it writes a model.
    fn estimate(&self, data: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError>;
    /// The same where the motion behind the points is known (the fit job and `supple fit`
    /// give it). By default the motion is not needed: [`Estimator::estimate`].
    fn estimate_with_motion(&self, data: &ComponentData<'_>, motion: &Motion<'_>) -> Result<[f64; 9], EstimatorError> {
        let _ = motion;
        self.estimate(data)
    }
}
