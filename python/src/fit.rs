//! `supple.fit`: the command's fit (`supple_tpgmm::fit_job`) from arrays or files, run on
//! a thread of its own while the interpreter is released; Ctrl-C raises the stop signal
//! EM looks at between iterations, and the call raises KeyboardInterrupt with nothing
//! written.

use crate::demos::{self, Demos};
use crate::errors::{input, EstimatorError, FitError};
use crate::model::Model;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;
use supple_plugin_api::CheckedEstimator;
use supple_tpgmm::fit_job::{self, FitArgs, FitFailure, Loaded};
use supple_tpgmm::{FitOptions, StopSignal};

/// How a fit on its thread failed.
enum Failure {
    Data(String),
    Fit(String),
    Estimator(String),
}

impl Failure {
    fn into_py(self) -> PyErr {
        match self {
            Failure::Data(m) => crate::errors::DataError::new_err(m),
            Failure::Fit(m) => FitError::new_err(m),
            Failure::Estimator(m) => EstimatorError::new_err(m),
        }
    }
}

/// K as the command takes it: an int, a `range`, a pair (A, B) or a string `A..B`.
fn components_text(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(k) = obj.extract::<usize>() {
        return Ok(k.to_string());
    }
    if let Ok(r) = obj.cast::<pyo3::types::PyRange>() {
        use pyo3::types::PyRangeMethods;
        let (start, stop, step) = (r.start()?, r.stop()?, r.step()?);
        if step != 1 || stop <= start {
            return Err(input(format!("components: range({start}, {stop}, {step}): expected a non-empty range with step 1")));
        }
        return Ok(format!("{start}..{}", stop - 1));
    }
    if let Ok((a, b)) = obj.extract::<(usize, usize)>() {
        return Ok(format!("{a}..{b}"));
    }
    obj.extract::<String>().map_err(|_| input("components: expected K, range(A, B + 1), (A, B) or \"A..B\""))
}

/// Fits a TP-GMM to demonstrations as `supple fit` does: the same model, byte for byte,
/// for the same inputs.
///
/// `demos`: dicts or objects with `t` (N,), `xi` (N, D), `A` (N, P, D, D) or (P, D, D),
/// `b` (N, P, D) or (P, D); or CSV/MCAP files (`frames` then defaults to
/// 1 + len(frame_topics)). `components`: K, or a range chosen by `select` ("bic", "cv").
/// `estimator`: a name (`wls-higham`, `sdp`, `inverse-covariance`, a `load`ed plugin's,
/// `py:module:function`) or a function of a `ComponentData` returning a 3×3 stiffness;
/// `estimator_params` (RON) its parameters. The other options are the command's flags
/// (docs/learning.md). Ctrl-C stops EM at its next iteration: KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (demos, components, *, frames=None, select="bic", init="kmeans", restarts=1, seed=0, reg=1e-6, tol=1e-6,
    min_iter=5, max_iter=200, threads=0, estimator=None, estimator_params="()", max_stiffness=None, force_vars=(3, 4, 5),
    load=Vec::new(), pose_topic="/lwr/tool", wrench_topic="/ft/wrench", frame_topics=Vec::new(), sample_hz=None, max_frame_age=None))]
pub(crate) fn fit(
    py: Python<'_>,
    demos: &Bound<'_, PyAny>,
    components: &Bound<'_, PyAny>,
    frames: Option<usize>,
    select: &str,
    init: &str,
    restarts: usize,
    seed: u64,
    reg: f64,
    tol: f64,
    min_iter: usize,
    max_iter: usize,
    threads: usize,
    estimator: Option<&Bound<'_, PyAny>>,
    estimator_params: &str,
    max_stiffness: Option<f64>,
    force_vars: (usize, usize, usize),
    load: Vec<PathBuf>,
    pose_topic: &str,
    wrench_topic: &str,
    frame_topics: Vec<String>,
    sample_hz: Option<f64>,
    max_frame_age: Option<f64>,
) -> PyResult<Model> {
    let demos = demos::from_python(demos)?;
    let frames = match (&demos, frames) {
        (Demos::Data(d), Some(p)) if p != d.frames => {
            return Err(input(format!("frames={p}, but the demonstrations' frames give P = {}", d.frames)))
        }
        (Demos::Data(d), _) => d.frames,
        (Demos::Files(_), Some(p)) => p,
        (Demos::Files(_), None) => 1 + frame_topics.len(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    let mut args = FitArgs {
        components: components_text(components)?,
        select: fit_job::parse_select(select).map_err(|e| input(format!("select: {e}")))?,
        frames,
        opts: FitOptions {
            components: 1,
            reg,
            tol,
            min_iter,
            max_iter,
            init: fit_job::parse_init(init).map_err(|e| input(e.replace("--init", "init:")))?,
            seed,
            threads,
            restarts: restarts.max(1),
            stop: StopSignal::new(stop.clone()),
        },
        estimator_params: estimator_params.to_string(),
        force_vars: [force_vars.0, force_vars.1, force_vars.2],
        max_stiffness,
        pose_topic: pose_topic.to_string(),
        wrench_topic: wrench_topic.to_string(),
        frame_topics,
        sample_hz,
        max_frame_age_s: max_frame_age,
        ..Default::default()
    };
    let range = fit_job::check_args(&args).map_err(failure)?;
    let estimator = match estimator {
        None => None,
        Some(e) if e.is_instance_of::<pyo3::types::PyString>() => {
            args.estimator = Some(e.extract()?);
            let mut registry = supple::registry();
            for lib in &load {
                registry.load(lib).map_err(|e| input(format!("load {}: {}", lib.display(), e.message)))?;
            }
            // bounded by max_stiffness there
            fit_job::make_estimator(&args, &registry.estimators()).map_err(failure)?
        }
        Some(f) => Some(crate::estimator::checked(f, estimator_params)?.with_max_eigenvalue(max_stiffness.unwrap_or(f64::INFINITY))),
    };
    let (model, summary) = on_own_thread(py, &stop, move || fit_on_thread(demos, args, range, estimator))?;
    Model::new(py, model, Some(summary))
}

fn failure(f: FitFailure) -> PyErr {
    match f {
        FitFailure::Invalid(m) => input(m),
        FitFailure::Failed(m) => FitError::new_err(m),
    }
}

type Fitted = (supple_tpgmm::TpGmm, serde_json::Value);

fn fit_on_thread(
    demos: Demos,
    args: FitArgs,
    range: std::ops::RangeInclusive<usize>,
    estimator: Option<CheckedEstimator>,
) -> Result<Fitted, Failure> {
    let (data, loaded) = match demos {
        Demos::Files(files) => fit_job::load_files(&files, &args, &mut |_, _| {}).map_err(Failure::Data)?,
        Demos::Data(d) => (d, Loaded::default()),
    };
    let (mut model, mut summary) = fit_job::fit_data(&data, &args, range, None, loaded, &mut |_, _, _| {}).map_err(|f| match f {
        FitFailure::Invalid(m) => Failure::Fit(m),
        FitFailure::Failed(m) => Failure::Fit(m),
    })?;
    if let Some(est) = &estimator {
        fit_job::add_stiffness(&mut model, &data, args.force_vars, est, &mut summary).map_err(Failure::Estimator)?;
    }
    Ok((model, summary))
}

/// Runs `work` on a thread of its own with the interpreter released, looking at Python's
/// signals every 50 ms: on Ctrl-C, `stop` is raised, the thread is waited for (EM stops
/// at its next iteration) and KeyboardInterrupt is raised.
fn on_own_thread<T: Send + 'static>(
    py: Python<'_>,
    stop: &AtomicBool,
    work: impl FnOnce() -> Result<T, Failure> + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::Builder::new()
        .name("supple-fit".into())
        .spawn(move || {
            let _ = tx.send(work());
        })
        .map_err(|e| crate::errors::Error::new_err(format!("cannot start the fit's thread: {e}")))?;
    // the receiver goes into each wait and comes back (it is Send, not Sync)
    let mut rx = rx;
    let outcome = loop {
        let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(50)), rx));
        rx = back;
        match got {
            Ok(r) => break r,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(interrupt) = py.check_signals() {
                    stop.store(true, Ordering::Relaxed);
                    py.detach(move || {
                        let _ = rx.recv();
                    });
                    let _ = handle.join();
                    return Err(interrupt);
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(crate::errors::Error::new_err(
                    "the fit's thread stopped without an answer (a panic in supple: please report it)",
                ));
            }
        }
    };
    let _ = handle.join();
    outcome.map_err(Failure::into_py)
}

/// Estimates a stiffness from one component's data with a named estimator (built-in,
/// loaded, or `py:`), held to the contract: for trying an estimator on arrays.
#[pyfunction]
#[pyo3(signature = (estimator, offsets, forces, weights, covariances, *, params="()", max_stiffness=None))]
pub(crate) fn estimate_stiffness(
    py: Python<'_>,
    estimator: &Bound<'_, PyAny>,
    offsets: &Bound<'_, PyAny>,
    forces: &Bound<'_, PyAny>,
    weights: &Bound<'_, PyAny>,
    covariances: &Bound<'_, PyAny>,
    params: &str,
    max_stiffness: Option<f64>,
) -> PyResult<Py<PyAny>> {
    use crate::arrays::{expect_shape, read};
    let o = read(offsets, "offsets")?;
    expect_shape(&o, &[None, Some(3)], "offsets", "(N, 3)")?;
    let n = o.shape[0];
    let f = read(forces, "forces")?;
    expect_shape(&f, &[Some(n), Some(3)], "forces", &format!("(N, 3) = ({n}, 3)"))?;
    let w = read(weights, "weights")?;
    expect_shape(&w, &[Some(n)], "weights", &format!("(N,) = ({n},)"))?;
    let c = read(covariances, "covariances")?;
    expect_shape(&c, &[Some(n), Some(3), Some(3)], "covariances", &format!("(N, 3, 3) = ({n}, 3, 3)"))?;
    let rows3 = |v: &[f64]| v.chunks(3).map(|r| [r[0], r[1], r[2]]).collect::<Vec<[f64; 3]>>();
    let (o, f) = (rows3(&o.values), rows3(&f.values));
    let c: Vec<[f64; 9]> = c.values.chunks(9).map(|r| r.try_into().expect("9 values")).collect();
    let est = if estimator.is_instance_of::<pyo3::types::PyString>() {
        let name: String = estimator.extract()?;
        supple::registry().estimators().create(&name, &supple_plugin_api::Params::from_ron(params)).map_err(input)?
    } else {
        crate::estimator::checked(estimator, params)?
    }
    .with_max_eigenvalue(max_stiffness.unwrap_or(f64::INFINITY));
    let data = supple_plugin_api::ComponentData { offsets: &o, forces: &f, weights: &w.values, covariances: &c };
    let k = est.estimate(0, &data).map_err(EstimatorError::new_err)?;
    Ok(crate::arrays::new(py, k.to_vec(), &[3, 3])?.into_any().unbind())
}
