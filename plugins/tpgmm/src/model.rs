//! The task-parameterized GMM and its model file.

use crate::linalg::{cholesky, LinalgError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The version of the model file format this build reads and writes.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// Per-component stiffness matrices and the estimator that made them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StiffnessSet {
    /// Estimator name (`wls-higham`, `inverse-covariance`, a plugin's).
    pub estimator: String,
    /// KP_i, 3×3 row-major, N/m, one per component.
    pub matrices: Vec<[f64; 9]>,
    /// The estimator's parameters and where it comes from (built in, or its library's
    /// path and hash); none in a file written before supple recorded them, or by hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub made_by: Option<supple_plugin_api::Provenance>,
}

impl StiffnessSet {
    /// Matrices with the estimator's name only (tests, hand-made models).
    pub fn new(estimator: impl Into<String>, matrices: Vec<[f64; 9]>) -> Self {
        StiffnessSet { estimator: estimator.into(), matrices, made_by: None }
    }
}

/// How the model was fitted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Demonstrations.
    pub demos: usize,
    /// Time steps.
    pub points: usize,
    /// EM iterations run.
    pub iterations: usize,
    /// True if EM stopped on the tolerance (not on the iteration limit).
    pub converged: bool,
    /// Mean log-likelihood per point, in frame-local coordinates.
    pub avg_log_likelihood: f64,
    /// Bayesian information criterion (lower is better).
    pub bic: f64,
    /// `kmeans` or `time`.
    pub init: String,
    /// Diagonal regularisation.
    pub reg: f64,
    /// Tolerance on the mean log-likelihood gain.
    pub tol: f64,
    /// Seed of the initialisation.
    pub seed: u64,
}

/// A TP-GMM: K components, each with a prior and one Gaussian per frame (in that
/// frame's coordinates).
#[derive(Clone, Debug, PartialEq)]
pub struct TpGmm {
    /// D.
    pub dim: usize,
    /// P.
    pub frames: usize,
    /// K.
    pub components: usize,
    /// π_i.
    pub priors: Vec<f64>,
    /// µ_i,j, flattened `[(i * P + j) * D + c]`.
    pub mu: Vec<f64>,
    /// Σ_i,j, flattened `[(i * P + j) * D * D + r * D + c]`.
    pub sigma: Vec<f64>,
    /// Names of the D variables.
    pub variables: Vec<String>,
    /// Names of the P frames.
    pub frame_names: Vec<String>,
    /// Which variables are the Cartesian position x (for the stiffness and the policy).
    pub position: Vec<usize>,
    /// KP_i, once estimated.
    pub stiffness: Option<StiffnessSet>,
    /// How it was fitted.
    pub training: Option<TrainingSummary>,
}

/// The model file (RON): the model in nested, readable form.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// [`MODEL_FORMAT_VERSION`].
    pub format_version: u32,
    /// D.
    pub dim: usize,
    /// P.
    pub frames: usize,
    /// K.
    pub components: usize,
    /// Variable names (D).
    pub variables: Vec<String>,
    /// Frame names (P).
    pub frame_names: Vec<String>,
    /// Position variable indices (3).
    pub position: Vec<usize>,
    /// Priors (K).
    pub priors: Vec<f64>,
    /// Centres: K × P × D.
    pub centers: Vec<Vec<Vec<f64>>>,
    /// Covariances: K × P × (D × D row-major).
    pub covariances: Vec<Vec<Vec<f64>>>,
    /// Stiffness per component.
    pub stiffness: Option<StiffnessSet>,
    /// Training summary.
    pub training: Option<TrainingSummary>,
}

/// A model file that cannot be used, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelError {
    /// The file.
    pub file: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "model {}: {}", self.file, self.message)
    }
}

impl std::error::Error for ModelError {}

impl TpGmm {
    /// µ_i,j.
    pub fn mu(&self, i: usize, j: usize) -> &[f64] {
        let o = (i * self.frames + j) * self.dim;
        &self.mu[o..o + self.dim]
    }
    /// Σ_i,j.
    pub fn sigma(&self, i: usize, j: usize) -> &[f64] {
        let dd = self.dim * self.dim;
        let o = (i * self.frames + j) * dd;
        &self.sigma[o..o + dd]
    }
    /// Default names: `xi_0…`, `frame_0…`, position `[0, 1, 2]` (when D ≥ 3).
    pub fn default_names(dim: usize, frames: usize) -> (Vec<String>, Vec<String>, Vec<usize>) {
        let vars = (0..dim).map(|c| format!("xi_{c}")).collect();
        let fr = (0..frames).map(|j| format!("frame_{j}")).collect();
        let pos = if dim >= 3 { vec![0, 1, 2] } else { vec![] };
        (vars, fr, pos)
    }

    /// Checks that `names` are the model's frames, in its order (a node's `frames`
    /// parameter), saying which differs.
    pub fn check_frame_names<'a>(&self, names: impl ExactSizeIterator<Item = &'a str>) -> Result<(), String> {
        if self.frames != names.len() {
            return Err(format!(
                "the model has {} frames ({}), the parameters name {}",
                self.frames,
                self.frame_names.join(", "),
                names.len()
            ));
        }
        for (j, name) in names.enumerate() {
            if self.frame_names[j] != name {
                return Err(format!("frame {j} of the model is `{}`, the parameters call it `{name}`", self.frame_names[j]));
            }
        }
        Ok(())
    }

    /// Checks that every size agrees, values are finite, priors are a distribution and
    /// every covariance is symmetric positive definite.
    pub fn check(&self) -> Result<(), String> {
        let (d, p, k) = (self.dim, self.frames, self.components);
        if d == 0 || p == 0 || k == 0 {
            return Err(format!("dim {d}, frames {p}, components {k}: each must be at least 1"));
        }
        if self.priors.len() != k {
            return Err(format!("{} priors for {k} components", self.priors.len()));
        }
        if self.mu.len() != k * p * d || self.sigma.len() != k * p * d * d {
            return Err(format!("centres or covariances do not have K × P = {k} × {p} entries of dimension {d}"));
        }
        if self.variables.len() != d || self.frame_names.len() != p {
            return Err(format!("{} variable names for D = {d}, {} frame names for P = {p}", self.variables.len(), self.frame_names.len()));
        }
        if !self.priors.iter().chain(&self.mu).chain(&self.sigma).all(|v| v.is_finite()) {
            return Err("a prior, centre or covariance is not finite".into());
        }
        if self.priors.iter().any(|&v| v < 0.0) || (self.priors.iter().sum::<f64>() - 1.0).abs() > 1e-6 {
            return Err("the priors must be ≥ 0 and sum to 1".into());
        }
        if !self.position.is_empty() && (self.position.len() != 3 || self.position.iter().any(|&c| c >= d)) {
            return Err(format!("position {:?}: expected three variable indices below D = {d}", self.position));
        }
        let mut l = vec![0.0; d * d];
        for i in 0..k {
            for j in 0..p {
                let s = self.sigma(i, j);
                for r in 0..d {
                    for c in 0..r {
                        if (s[r * d + c] - s[c * d + r]).abs() > 1e-9 * (s[r * d + r].abs() + s[c * d + c].abs()) {
                            return Err(format!("covariance of component {i}, frame {j} is not symmetric"));
                        }
                    }
                }
                if let Err(LinalgError::NotPositiveDefinite) = cholesky(s, d, &mut l) {
                    return Err(format!("covariance of component {i}, frame {j} is not positive definite"));
                }
            }
        }
        if let Some(st) = &self.stiffness {
            if st.matrices.len() != k {
                return Err(format!("{} stiffness matrices for {k} components", st.matrices.len()));
            }
            if !st.matrices.iter().flatten().all(|v| v.is_finite()) {
                return Err("a stiffness matrix is not finite".into());
            }
            if self.position.len() != 3 {
                return Err("stiffness without the three position variables".into());
            }
        }
        Ok(())
    }

    /// The model file form.
    pub fn to_file(&self) -> ModelFile {
        let (d, p, k) = (self.dim, self.frames, self.components);
        ModelFile {
            format_version: MODEL_FORMAT_VERSION,
            dim: d,
            frames: p,
            components: k,
            variables: self.variables.clone(),
            frame_names: self.frame_names.clone(),
            position: self.position.clone(),
            priors: self.priors.clone(),
            centers: (0..k).map(|i| (0..p).map(|j| self.mu(i, j).to_vec()).collect()).collect(),
            covariances: (0..k).map(|i| (0..p).map(|j| self.sigma(i, j).to_vec()).collect()).collect(),
            stiffness: self.stiffness.clone(),
            training: self.training.clone(),
        }
    }

    /// The model from its file form, checked.
    pub fn from_file(f: ModelFile) -> Result<TpGmm, String> {
        if f.format_version != MODEL_FORMAT_VERSION {
            return Err(format!("format version {}; this supple reads version {MODEL_FORMAT_VERSION}", f.format_version));
        }
        let (d, p, k) = (f.dim, f.frames, f.components);
        if f.centers.len() != k || f.covariances.len() != k {
            return Err(format!("{} centres and {} covariances for {k} components", f.centers.len(), f.covariances.len()));
        }
        let mut mu = Vec::with_capacity(k * p * d);
        let mut sigma = Vec::with_capacity(k * p * d * d);
        for i in 0..k {
            if f.centers[i].len() != p || f.covariances[i].len() != p {
                return Err(format!("component {i} has {} centres for {p} frames", f.centers[i].len()));
            }
            for j in 0..p {
                if f.centers[i][j].len() != d || f.covariances[i][j].len() != d * d {
                    return Err(format!("component {i}, frame {j}: expected a centre of {d} values and a covariance of {} values", d * d));
                }
                mu.extend_from_slice(&f.centers[i][j]);
                sigma.extend_from_slice(&f.covariances[i][j]);
            }
        }
        let m = TpGmm {
            dim: d,
            frames: p,
            components: k,
            priors: f.priors,
            mu,
            sigma,
            variables: f.variables,
            frame_names: f.frame_names,
            position: f.position,
            stiffness: f.stiffness,
            training: f.training,
        };
        m.check()?;
        Ok(m)
    }

    /// Writes the model as RON, atomically (a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let fail = |m: String| ModelError { file: path.display().to_string(), message: m };
        let text =
            ron::ser::to_string_pretty(&self.to_file(), ron::ser::PrettyConfig::new().depth_limit(3)).map_err(|e| fail(e.to_string()))?;
        write_atomic(path, text.as_bytes()).map_err(fail)
    }

    /// Writes the model as JSON (same fields), atomically.
    pub fn save_json(&self, path: &Path) -> Result<(), ModelError> {
        let fail = |m: String| ModelError { file: path.display().to_string(), message: m };
        let text = serde_json::to_string_pretty(&self.to_file()).map_err(|e| fail(e.to_string()))?;
        write_atomic(path, text.as_bytes()).map_err(fail)
    }

    /// Reads and checks a model file.
    pub fn load(path: &Path) -> Result<TpGmm, ModelError> {
        let fail = |m: String| ModelError { file: path.display().to_string(), message: m };
        let text = std::fs::read_to_string(path).map_err(|e| fail(format!("cannot read: {e}")))?;
        // Read the version alone first, so another version is named as such rather than
        // reported as whatever field it happens to break.
        #[derive(Deserialize)]
        struct Version {
            format_version: u32,
        }
        let lenient = ron::Options::default();
        if let Ok(v) = lenient.from_str::<ron::Value>(&text) {
            if let Ok(Version { format_version }) = v.into_rust::<Version>() {
                if format_version != MODEL_FORMAT_VERSION {
                    return Err(fail(format!("format version {format_version}; this supple reads version {MODEL_FORMAT_VERSION}")));
                }
            }
        }
        let f: ModelFile = ron::from_str(&text)
            .map_err(|e| fail(format!("does not parse at line {}, column {}: {}", e.span.start.line, e.span.start.col, e.code)))?;
        TpGmm::from_file(f).map_err(fail)
    }

    /// Reads and checks a model written by [`TpGmm::save_json`].
    pub fn load_json(path: &Path) -> Result<TpGmm, ModelError> {
        let fail = |m: String| ModelError { file: path.display().to_string(), message: m };
        let text = std::fs::read_to_string(path).map_err(|e| fail(format!("cannot read: {e}")))?;
        let f: ModelFile =
            serde_json::from_str(&text).map_err(|e| fail(format!("does not parse at line {}, column {}: {e}", e.line(), e.column())))?;
        TpGmm::from_file(f).map_err(fail)
    }
}

use supple_plugin_api::fs::write_atomic;
