//! Estimating each component's stiffness from the demonstrations: at every time step the
//! model under that step's frames gives µ̂x_n,i, Σ̂x_n,i (Eq. 1) and h_n,i (Eq. 2); each
//! component's offsets µ̂x_n,i − x_n, forces F_n, weights h_n,i and covariances go to an
//! [`Estimator`] (Eq. 5, then Eq. 6 for WLS + Higham).

use crate::data::TaskData;
use crate::gauss::kernel_for;
use crate::model::{StiffnessSet, TpGmm};
use supple_plugin_api::{CheckedEstimator, ComponentData, Motion};

/// The per-component data of Eq. (5), ready for an estimator.
pub struct ComponentSeries {
    /// µ̂x − x per step.
    pub offsets: Vec<[f64; 3]>,
    /// F per step.
    pub forces: Vec<[f64; 3]>,
    /// h per step.
    pub weights: Vec<f64>,
    /// Σ̂x per step.
    pub covariances: Vec<[f64; 9]>,
}

/// Builds the series of every component from the data; `force` names the three force
/// variables of ξ.
pub fn component_series(model: &TpGmm, data: &TaskData, force: [usize; 3]) -> Result<Vec<ComponentSeries>, String> {
    if model.position.len() != 3 {
        return Err("the model does not say which variables are the position".into());
    }
    if force.iter().any(|&f| f >= model.dim) {
        return Err(format!("force variables {force:?} do not exist for D = {}", model.dim));
    }
    if data.dim != model.dim || data.frames != model.frames {
        return Err(format!("data D = {}, P = {} against a model with D = {}, P = {}", data.dim, data.frames, model.dim, model.frames));
    }
    let mut kernel = kernel_for(model)?;
    let k = model.components;
    let n = data.len();
    let mut out: Vec<ComponentSeries> = (0..k)
        .map(|_| ComponentSeries {
            offsets: Vec::with_capacity(n),
            forces: Vec::with_capacity(n),
            weights: Vec::with_capacity(n),
            covariances: Vec::with_capacity(n),
        })
        .collect();
    let d = data.dim;
    let pos = [model.position[0], model.position[1], model.position[2]];
    for t in 0..n {
        let xi = data.xi_at(t);
        let (a, b) = data.frames_at(t);
        kernel.step(xi, a, b, true).map_err(|e| format!("time step {t}: {e}"))?;
        let (mu, h, cov) = (kernel.mu_hat(), kernel.activations(), kernel.position_cov());
        for (i, s) in out.iter_mut().enumerate() {
            s.offsets.push([mu[i * d + pos[0]] - xi[pos[0]], mu[i * d + pos[1]] - xi[pos[1]], mu[i * d + pos[2]] - xi[pos[2]]]);
            s.forces.push([xi[force[0]], xi[force[1]], xi[force[2]]]);
            s.weights.push(h[i]);
            let mut c = [0.0; 9];
            c.copy_from_slice(&cov[i * 9..i * 9 + 9]);
            s.covariances.push(c);
        }
    }
    Ok(out)
}

/// The motion behind the series (every component's points): the tool's positions, the
/// times and where each demonstration starts, for the estimators that use it.
#[derive(Default)]
pub struct MotionSeries {
    /// x per step, base frame, m.
    pub positions: Vec<[f64; 3]>,
    /// t per step, s.
    pub times: Vec<f64>,
    /// The first step of each demonstration.
    pub demo_starts: Vec<usize>,
}

impl MotionSeries {
    /// The motion of `data`, with the position variables of `model`.
    pub fn of(model: &TpGmm, data: &TaskData) -> Result<Self, String> {
        if model.position.len() != 3 {
            return Err("the model does not say which variables are the position".into());
        }
        let p = [model.position[0], model.position[1], model.position[2]];
        let positions = (0..data.len()).map(|t| data.xi_at(t)).map(|xi| [xi[p[0]], xi[p[1]], xi[p[2]]]).collect();
        Ok(MotionSeries { positions, times: data.t.clone(), demo_starts: data.demos.iter().map(|d| d.start).collect() })
    }
    /// As the estimators take it.
    pub fn as_motion(&self) -> Motion<'_> {
        Motion { positions: &self.positions, times: &self.times, demo_starts: &self.demo_starts }
    }
}

/// Runs an estimator over every component with the motion behind the points
/// ([`supple_plugin_api::Estimator::estimate_with_motion`], which is `estimate` for an
/// estimator that needs none), each result held to the stiffness contract.
pub fn estimate(series: &[ComponentSeries], motion: &MotionSeries, estimator: &CheckedEstimator) -> Result<StiffnessSet, String> {
    let mut matrices = vec![];
    let motion = motion.as_motion();
    for (i, s) in series.iter().enumerate() {
        let data = ComponentData { offsets: &s.offsets, forces: &s.forces, weights: &s.weights, covariances: &s.covariances };
        matrices.push(estimator.estimate_with_motion(i, &data, &motion)?);
    }
    let made_by = estimator.provenance().clone();
    Ok(StiffnessSet { estimator: made_by.estimator.clone(), matrices, made_by: Some(made_by) })
}
