//! Stiffness estimators written in Python: a callable that takes one component's data
//! ([`ComponentData`], the fields of Eq. (5) as arrays) and returns its 3×3 stiffness KP_i,
//! held to the same contract as a library plugin's (finite, symmetric, positive
//! semi-definite, under the arm's limit where one is set). Handed to `supple.fit` as a
//! function, or named `py:module:function` (`py:path/to/file.py:function`) by the
//! command's `--estimator` and a staged file's `estimators`, when the command runs in
//! Python (`supple.main`, the package's `supple` script).

use crate::arrays;
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use supple_plugin_api::{ComponentData as Data, Estimator, EstimatorError, EstimatorSource, Params, Provenance};

/// One component's data for a Python estimator (Rozo et al. 2013, Eq. 5: F_n ≈ KP_i
/// (µ̂x_n,i − x_n), each step weighed by h_n,i). N is the number of time steps.
#[pyclass(frozen, module = "supple")]
pub(crate) struct ComponentData {
    /// The component's index i (0-based).
    #[pyo3(get)]
    component: usize,
    /// (N, 3), m: µ̂x_n,i − x_n, from the tool to component i's centre under step n's frames.
    #[pyo3(get)]
    offsets: Py<PyAny>,
    /// (N, 3), N: the force variables of ξ, along the offset for a spring that pulls the
    /// tool to its attractor.
    #[pyo3(get)]
    forces: Py<PyAny>,
    /// (N,): the activations h_n,i (Eq. 2), in [0, 1].
    #[pyo3(get)]
    weights: Py<PyAny>,
    /// (N, 3, 3), m²: the positional covariance Σ̂x_n,i under step n's frames (Eq. 1).
    #[pyo3(get)]
    covariances: Py<PyAny>,
}

#[pymethods]
impl ComponentData {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let n = self.weights.bind(py).len()?;
        Ok(format!("ComponentData(component={}, N={n})", self.component))
    }
}

impl ComponentData {
    fn new(py: Python<'_>, component: usize, d: &Data<'_>) -> PyResult<Self> {
        let n = d.weights.len();
        let flat = |rows: &[[f64; 3]]| rows.iter().flatten().copied().collect::<Vec<f64>>();
        Ok(ComponentData {
            component,
            offsets: arrays::new(py, flat(d.offsets), &[n, 3])?.into_any().unbind(),
            forces: arrays::new(py, flat(d.forces), &[n, 3])?.into_any().unbind(),
            weights: arrays::new(py, d.weights.to_vec(), &[n])?.into_any().unbind(),
            covariances: arrays::new(py, d.covariances.iter().flatten().copied().collect(), &[n, 3, 3])?.into_any().unbind(),
        })
    }
}

/// A Python callable as an [`Estimator`]; `kwargs` are the estimator's parameters.
pub(crate) struct PyEstimator {
    callable: Py<PyAny>,
    kwargs: Option<Py<PyDict>>,
    /// The component the next call estimates (the contract's caller goes in order).
    next: std::sync::atomic::AtomicUsize,
}

impl PyEstimator {
    pub(crate) fn new(callable: Py<PyAny>, kwargs: Option<Py<PyDict>>) -> Self {
        PyEstimator { callable, kwargs, next: 0.into() }
    }
}

impl Estimator for PyEstimator {
    fn estimate(&self, data: &Data<'_>) -> Result<[f64; 9], EstimatorError> {
        data.check()?;
        let component = self.next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Python::attach(|py| {
            let arg = Py::new(py, ComponentData::new(py, component, data).map_err(|e| describe(py, e))?).map_err(|e| describe(py, e))?;
            let kwargs = self.kwargs.as_ref().map(|k| k.bind(py).clone());
            let k = self.callable.bind(py).call((arg,), kwargs.as_ref()).map_err(|e| describe(py, e))?;
            stiffness_from(&k)
        })
    }
}

/// What the callable returned as a row-major 3×3 (an array-like of shape (3, 3) or (9,));
/// the contract checks the values.
fn stiffness_from(k: &Bound<'_, PyAny>) -> Result<[f64; 9], EstimatorError> {
    let py = k.py();
    if k.is_none() {
        return Err(EstimatorError("returned None; expected a 3×3 stiffness (does the function return its result?)".into()));
    }
    let np = py.import("numpy").map_err(|e| describe(py, e))?;
    let arr = np
        .call_method1("asarray", (k, "float64"))
        .map_err(|e| EstimatorError(format!("returned {}, not an array of numbers ({})", type_name(k), e.value(py))))?;
    let arr = arr.cast::<PyArrayDyn<f64>>().map_err(|_| EstimatorError(format!("returned {}; expected a 3×3 array", type_name(k))))?;
    let shape = arr.shape().to_vec();
    if shape != [3, 3] && shape != [9] {
        return Err(EstimatorError(format!("returned an array of shape {shape:?}; expected a 3×3 stiffness (shape (3, 3))")));
    }
    let v = arr.to_vec().map_err(|e| EstimatorError(e.to_string()))?;
    let mut out = [0.0; 9];
    out.copy_from_slice(&v);
    Ok(out)
}

fn type_name(o: &Bound<'_, PyAny>) -> String {
    o.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an object".into())
}

/// A Python exception as an estimator error: its type, message and where it was raised.
fn describe(py: Python<'_>, e: PyErr) -> EstimatorError {
    let mut text = format!("raised {}", e.value(py).repr().map(|r| r.to_string()).unwrap_or_else(|_| "an exception".into()));
    if let Some(tb) = e.traceback(py) {
        if let Ok(lines) = tb.format() {
            if let Some(last) = lines.lines().rev().find(|l| l.trim_start().starts_with("File ")) {
                text += &format!(" at {}", last.trim());
            }
        }
    }
    EstimatorError(text)
}

/// Where a callable comes from: `module:qualname`, its module's file and that file's
/// SHA-256 (what a model records of its estimator).
pub(crate) fn source_of(callable: &Bound<'_, PyAny>) -> EstimatorSource {
    let py = callable.py();
    let get = |o: &Bound<'_, PyAny>, a: &str| o.getattr(a).ok().and_then(|v| v.extract::<String>().ok());
    let module = get(callable, "__module__").unwrap_or_else(|| "?".into());
    let name = get(callable, "__qualname__").or_else(|| get(callable, "__name__")).unwrap_or_else(|| type_name(callable));
    let file = py.import("sys").ok().and_then(|sys| sys.getattr("modules").ok()?.get_item(&module).ok()).and_then(|m| get(&m, "__file__"));
    python_source(format!("{module}:{name}"), file)
}

/// What a model records of a Python estimator: `module:function`, its module's file and
/// that file's SHA-256 (empty where there is no file to read).
fn python_source(callable: String, file: Option<String>) -> EstimatorSource {
    let sha256 = file.as_deref().and_then(|f| supple_runtime::loader::file_sha256(std::path::Path::new(f)).ok()).unwrap_or_default();
    EstimatorSource::Python { callable, file, sha256 }
}

/// The estimator `py:` + `rest`: `module:function` imported from `sys.path` (which
/// PYTHONPATH extends), or `path/to/file.py:function` loaded from that file; `params`
/// (RON, a struct of named values) become keyword arguments.
pub(crate) fn from_name(rest: &str, params: &Params) -> Result<(Box<dyn Estimator>, EstimatorSource), String> {
    let (module, function) = rest
        .rsplit_once(':')
        .filter(|(m, f)| !m.is_empty() && !f.is_empty())
        .ok_or_else(|| format!("`{rest}`: expected py:MODULE:FUNCTION or py:path/to/file.py:FUNCTION"))?;
    Python::attach(|py| {
        let shown = |e: PyErr| e.value(py).to_string();
        let m = if module.ends_with(".py") || module.contains('/') {
            load_file(py, module).map_err(|e| format!("cannot load {module}: {}", shown(e)))?
        } else {
            py.import("importlib")
                .and_then(|il| il.call_method1("import_module", (module,)))
                .map_err(|e| format!("cannot import module `{module}` (searched sys.path, which PYTHONPATH extends): {}", shown(e)))?
        };
        let mut f = m.clone();
        for part in function.split('.') {
            f = f.getattr(part).map_err(|_| format!("module `{module}` has no `{function}`"))?;
        }
        if !f.is_callable() {
            return Err(format!("`{module}:{function}` is {}, not a function", type_name(&f)));
        }
        let kwargs = kwargs_of(py, params)?;
        let file = m.getattr("__file__").ok().and_then(|v| v.extract::<String>().ok());
        let source = python_source(format!("{module}:{function}"), file);
        Ok((Box::new(PyEstimator::new(f.unbind(), kwargs)) as Box<dyn Estimator>, source))
    })
}

fn load_file<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
    let util = py.import("importlib.util")?;
    let stem = std::path::Path::new(path).file_stem().and_then(|s| s.to_str()).unwrap_or("estimator").to_string();
    let spec = util.call_method1("spec_from_file_location", (&stem, path))?;
    if spec.is_none() {
        return Err(crate::errors::input(format!("{path}: not a Python file")));
    }
    let m = util.call_method1("module_from_spec", (&spec,))?;
    py.import("sys")?.getattr("modules")?.set_item(&stem, &m)?;
    spec.getattr("loader")?.call_method1("exec_module", (&m,))?;
    Ok(m)
}

/// The parameters (RON: `(gain: 0.02, axes: [0, 1])`) as keyword arguments, None for `()`.
pub(crate) fn kwargs_of(py: Python<'_>, params: &Params) -> Result<Option<Py<PyDict>>, String> {
    let text = params.text().trim();
    if text.is_empty() || text == "()" {
        return Ok(None);
    }
    let v: serde_json::Value =
        ron::from_str(text).map_err(|e| format!("parameters `{text}`: {e}; expected named values like (gain: 0.02)"))?;
    let serde_json::Value::Object(_) = v else {
        return Err(format!("parameters `{text}`: expected named values like (gain: 0.02), which become keyword arguments"));
    };
    let json = py.import("json").map_err(|e| e.to_string())?;
    let d = json.call_method1("loads", (v.to_string(),)).map_err(|e| e.to_string())?;
    d.cast_into::<PyDict>().map(|d| Some(d.unbind())).map_err(|_| "parameters: expected named values".to_string())
}

/// The `py:` estimators, for every registry the command makes inside this interpreter.
pub(crate) fn register_py_family(r: &mut supple_runtime::Registry) {
    r.register_estimator_family("py:", "MODULE:FUNCTION", std::sync::Arc::new(from_name));
}

/// A callable handed to `supple.fit` as a checked estimator, with its provenance.
pub(crate) fn checked(callable: &Bound<'_, PyAny>, params: &str) -> PyResult<supple_plugin_api::CheckedEstimator> {
    if !callable.is_callable() {
        return Err(crate::errors::input(format!("estimator: {} is neither a name nor a function", type_name(callable))));
    }
    let kwargs = kwargs_of(callable.py(), &Params::from_ron(params)).map_err(crate::errors::input)?;
    let source = source_of(callable);
    let name = match &source {
        EstimatorSource::Python { callable, .. } => format!("py:{callable}"),
        _ => "py:?".into(),
    };
    let provenance = Provenance { estimator: name, params: params.to_string(), source };
    Ok(supple_plugin_api::CheckedEstimator::new(Box::new(PyEstimator::new(callable.clone().unbind(), kwargs)), provenance))
}
