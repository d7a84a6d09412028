//! `supple.Model` (a TP-GMM with its stiffness and the fit's summary), its regression
//! (`Model.gmr`, Gaussian mixture regression under given frames) and its reproduction
//! policy (`Model.policy`, Table 1 step 4), over `supple_tpgmm`'s own types.

use crate::arrays::{self, expect_shape, read};
use crate::errors::{input, Error, InputError};
use pyo3::prelude::*;
use std::path::PathBuf;
use supple_tpgmm::gmr::{input_variables, Gmr as GmrCore};
use supple_tpgmm::{Policy as PolicyCore, PolicyConfig, TpGmm};

/// A TP-GMM: K components of P frames over D variables (Eqs. 1–3), with its stiffness
/// (one 3×3 per component, Eq. 5) where an estimator made one.
#[pyclass(frozen, module = "supple")]
pub(crate) struct Model {
    pub(crate) model: TpGmm,
    summary: Option<Py<PyAny>>,
}

impl Model {
    pub(crate) fn new(py: Python<'_>, model: TpGmm, summary: Option<serde_json::Value>) -> PyResult<Model> {
        let summary = match summary {
            Some(s) => Some(py.import("json")?.call_method1("loads", (s.to_string(),))?.unbind()),
            None => None,
        };
        Ok(Model { model, summary })
    }
}

/// The frames of one situation: A (P, D, D) and b (P, D) of a model's P and D.
fn frames_of(m: &TpGmm, a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (p, d) = (m.frames, m.dim);
    let a = read(a, "A")?;
    expect_shape(&a, &[Some(p), Some(d), Some(d)], "A", &format!("(P, D, D) = ({p}, {d}, {d})"))?;
    let b = read(b, "b")?;
    expect_shape(&b, &[Some(p), Some(d)], "b", &format!("(P, D) = ({p}, {d})"))?;
    Ok((a.values, b.values))
}

#[pymethods]
impl Model {
    /// K.
    #[getter]
    fn components(&self) -> usize {
        self.model.components
    }
    /// P.
    #[getter]
    fn frames(&self) -> usize {
        self.model.frames
    }
    /// D.
    #[getter]
    fn dim(&self) -> usize {
        self.model.dim
    }
    /// The variables' names.
    #[getter]
    fn variables(&self) -> Vec<String> {
        self.model.variables.clone()
    }
    /// The frames' names.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.model.frame_names.clone()
    }
    /// π_i, (K,).
    #[getter]
    fn priors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(arrays::new(py, self.model.priors.clone(), &[self.model.components])?.into_any())
    }
    /// µ_i,j in frame j's coordinates, (K, P, D).
    #[getter]
    fn centers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = &self.model;
        Ok(arrays::new(py, m.mu.clone(), &[m.components, m.frames, m.dim])?.into_any())
    }
    /// Σ_i,j in frame j's coordinates, (K, P, D, D).
    #[getter]
    fn covariances<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = &self.model;
        Ok(arrays::new(py, m.sigma.clone(), &[m.components, m.frames, m.dim, m.dim])?.into_any())
    }
    /// KP_i, (K, 3, 3) N/m, or None for a model without stiffness.
    #[getter]
    fn stiffness<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(s) = &self.model.stiffness else { return Ok(None) };
        let flat: Vec<f64> = s.matrices.iter().flatten().copied().collect();
        Ok(Some(arrays::new(py, flat, &[s.matrices.len(), 3, 3])?.into_any()))
    }
    /// The fit's summary (the fields `supple fit` prints), or None for a loaded model.
    #[getter]
    fn summary(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.summary.as_ref().map(|s| s.clone_ref(py))
    }
    /// Writes the model: JSON for a `.json` name, RON (the command's model file) otherwise;
    /// atomically, the folder made where missing.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        supple_tpgmm::fit_job::prepare_output("save", &path).map_err(input)?;
        let json = path.extension().is_some_and(|e| e == "json");
        py.detach(|| if json { self.model.save_json(&path) } else { self.model.save(&path) }).map_err(|e| Error::new_err(e.to_string()))
    }
    /// The mean log-likelihood per point of demonstrations (arrays or files, as `fit`
    /// takes them) under the model's density for each step's frames.
    #[pyo3(signature = (demos, *, pose_topic="/lwr/tool", wrench_topic="/ft/wrench", frame_topics=Vec::new(), sample_hz=None, max_frame_age=None))]
    fn log_likelihood(
        &self,
        py: Python<'_>,
        demos: &Bound<'_, PyAny>,
        pose_topic: &str,
        wrench_topic: &str,
        frame_topics: Vec<String>,
        sample_hz: Option<f64>,
        max_frame_age: Option<f64>,
    ) -> PyResult<f64> {
        let data = match crate::demos::from_python(demos)? {
            crate::demos::Demos::Data(d) => d,
            crate::demos::Demos::Files(files) => {
                let args = supple_tpgmm::fit_job::FitArgs {
                    frames: self.model.frames,
                    pose_topic: pose_topic.to_string(),
                    wrench_topic: wrench_topic.to_string(),
                    frame_topics,
                    sample_hz,
                    max_frame_age_s: max_frame_age,
                    ..Default::default()
                };
                py.detach(|| supple_tpgmm::fit_job::load_files(&files, &args, &mut |_, _| {})).map_err(crate::errors::DataError::new_err)?.0
            }
        };
        py.detach(|| supple_tpgmm::em::heldout_log_likelihood(&self.model, &data)).map_err(|e| input(e.0))
    }
    /// The regression of the other variables on `inputs` (names, `xi_C` or indices; the
    /// first variable, time in a PbDlib-style model, by default) under the frames
    /// A (P, D, D), b (P, D).
    #[pyo3(signature = (A, b, inputs=None))]
    #[allow(non_snake_case)]
    fn gmr(&self, A: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>, inputs: Option<Vec<String>>) -> PyResult<Gmr> {
        let (a, bv) = frames_of(&self.model, A, b)?;
        let inputs = inputs.unwrap_or_else(|| vec![self.model.variables[0].clone()]);
        let ins = input_variables(&self.model, &inputs.join(",")).map_err(|e| input(e.0))?;
        let mut g = GmrCore::new(&self.model, &ins).map_err(|e| input(e.0))?;
        g.set_frames(&a, &bv).map_err(|e| input(e.0))?;
        let names = |ix: &[usize]| ix.iter().map(|&i| self.model.variables[i].clone()).collect();
        Ok(Gmr { inputs: names(g.inputs()), outputs: names(g.outputs()), g: std::sync::Mutex::new(g) })
    }
    /// The reproduction policy of a model with stiffness, with its limits (N/m, N, kg, s).
    #[pyo3(signature = (*, k_min=10.0, k_max=3000.0, f_max=40.0, damping_ratio=0.7, mass=5.0, activation_tau_s=0.0, step_s=0.001))]
    fn policy(
        &self,
        k_min: f64,
        k_max: f64,
        f_max: f64,
        damping_ratio: f64,
        mass: f64,
        activation_tau_s: f64,
        step_s: f64,
    ) -> PyResult<Policy> {
        let cfg = PolicyConfig { k_min, k_max, f_max, damping_ratio, mass, activation_tau_s, step_s };
        cfg.check().map_err(input)?;
        let p = PolicyCore::new(&self.model, cfg).map_err(input)?;
        Ok(Policy { p: std::sync::Mutex::new(p), dim: self.model.dim, frames: self.model.frames })
    }
    fn __repr__(&self) -> String {
        let m = &self.model;
        let k = m.stiffness.as_ref().map(|s| format!(", stiffness by {}", s.estimator)).unwrap_or_default();
        format!("Model(components={}, frames={}, dim={}{k})", m.components, m.frames, m.dim)
    }
}

/// Reads a model file (the command's RON, or JSON for a `.json` name).
#[pyfunction]
pub(crate) fn load_model(py: Python<'_>, path: PathBuf) -> PyResult<Model> {
    let json = path.extension().is_some_and(|e| e == "json");
    let m =
        py.detach(|| if json { TpGmm::load_json(&path) } else { TpGmm::load(&path) }).map_err(|e| InputError::new_err(e.to_string()))?;
    Model::new(py, m, None)
}

/// Gaussian mixture regression of a model under one situation's frames.
#[pyclass(module = "supple")]
pub(crate) struct Gmr {
    g: std::sync::Mutex<GmrCore>,
    /// The input variables' names.
    #[pyo3(get)]
    inputs: Vec<String>,
    /// The output variables' names, in order.
    #[pyo3(get)]
    outputs: Vec<String>,
}

#[pymethods]
impl Gmr {
    /// The outputs' means and covariances at inputs `x`: (I,) gives (O,) and (O, O); (M, I)
    /// gives (M, O) and (M, O, O).
    fn predict<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let ni = self.inputs.len();
        let no = self.outputs.len();
        let x = read(x, "x")?;
        let one = x.shape.len() == 1;
        if !(one && x.shape[0] == ni || x.shape.len() == 2 && x.shape[1] == ni) {
            return Err(input(format!("x: expected shape ({ni},) or (M, {ni}) for the inputs {:?}, got {:?}", self.inputs, x.shape)));
        }
        let m = x.values.len() / ni.max(1);
        let mut g = self.g.lock().map_err(|_| Error::new_err("the regression was poisoned by an earlier panic"))?;
        let (mut mean, mut cov) = (Vec::with_capacity(m * no), Vec::with_capacity(m * no * no));
        for row in x.values.chunks(ni) {
            g.step(row).map_err(|e| input(e.0))?;
            mean.extend_from_slice(g.mean());
            cov.extend_from_slice(g.cov());
        }
        let (ms, cs): (Vec<usize>, Vec<usize>) = if one { (vec![no], vec![no, no]) } else { (vec![m, no], vec![m, no, no]) };
        Ok((arrays::new(py, mean, &ms)?.into_any(), arrays::new(py, cov, &cs)?.into_any()))
    }
}

/// The impedance policy: each step commands K = Σ h_i KP_i (clamped), F = Σ h_i KP_i
/// (µ̂x_i − x) (bounded) and the damping that goes with K.
#[pyclass(module = "supple")]
pub(crate) struct Policy {
    p: std::sync::Mutex<PolicyCore>,
    dim: usize,
    frames: usize,
}

#[pymethods]
impl Policy {
    /// One control step at ξ (D,) under the frames A (P, D, D), b (P, D): a dict of
    /// `stiffness` (3, 3) N/m, `damping` (3, 3) N·s/m, `force` (3,) N, `activations` (K,)
    /// and `attractors` (K, 3) m.
    #[allow(non_snake_case)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        xi: &Bound<'py, PyAny>,
        A: &Bound<'py, PyAny>,
        b: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (d, p) = (self.dim, self.frames);
        let x = read(xi, "xi")?;
        expect_shape(&x, &[Some(d)], "xi", &format!("(D,) = ({d},)"))?;
        let a = read(A, "A")?;
        expect_shape(&a, &[Some(p), Some(d), Some(d)], "A", &format!("(P, D, D) = ({p}, {d}, {d})"))?;
        let bb = read(b, "b")?;
        expect_shape(&bb, &[Some(p), Some(d)], "b", &format!("(P, D) = ({p}, {d})"))?;
        let mut pol = self.p.lock().map_err(|_| Error::new_err("the policy was poisoned by an earlier panic"))?;
        let c = pol.step(&x.values, &a.values, &bb.values).map_err(|e| input(e.to_string()))?;
        let out = pyo3::types::PyDict::new(py);
        out.set_item("stiffness", arrays::new(py, c.stiffness.to_vec(), &[3, 3])?)?;
        out.set_item("damping", arrays::new(py, c.damping.to_vec(), &[3, 3])?)?;
        out.set_item("force", arrays::new(py, c.force.to_vec(), &[3])?)?;
        out.set_item("activations", arrays::new(py, c.activations.clone(), &[c.activations.len()])?)?;
        let att: Vec<f64> = c.attractors.iter().flatten().copied().collect();
        out.set_item("attractors", arrays::new(py, att, &[c.attractors.len(), 3])?)?;
        Ok(out)
    }
    /// Forgets the filtered activations (a new reproduction).
    fn reset(&self) -> PyResult<()> {
        self.p.lock().map_err(|_| Error::new_err("the policy was poisoned by an earlier panic"))?.reset();
        Ok(())
    }
}
