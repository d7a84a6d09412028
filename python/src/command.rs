//! The command from Python: `supple.main` runs a command line (what the package's
//! `supple` script does, with the `py:` estimators known), `supple.validate` checks a
//! pipeline or staged file and returns its plan, and `supple.run` runs one and returns
//! its statistics and outputs folder.

use crate::errors::{input, Error, PipelineError, RunError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use supple_runtime::pipeline::{load_any, PipelineFile};
use supple_runtime::Override;

/// Runs the command line `argv` (argv[0] is the program's name) and returns its exit
/// code; the interpreter is released while it runs.
#[pyfunction]
pub(crate) fn main(py: Python<'_>, argv: Vec<String>) -> i32 {
    let args: Vec<std::ffi::OsString> = argv.into_iter().map(Into::into).collect();
    py.detach(|| supple::commands::main(args))
}

/// The names of the estimators a fit can use here (built-in, and the `py:` form).
#[pyfunction]
pub(crate) fn estimators() -> Vec<String> {
    supple::registry().estimators().names()
}

fn overrides(set: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let mut out = vec![];
    if let Some(set) = set {
        for (k, v) in set.iter() {
            let k: String = k.extract().map_err(|_| input("set: expected names (strings) as keys"))?;
            // a string is taken as RON as written (`Leg(2)`, `"path"`); numbers and bools as themselves
            let v: String = if let Ok(s) = v.extract::<String>() {
                s
            } else if let Ok(b) = v.extract::<bool>() {
                b.to_string()
            } else {
                v.str()?.to_string()
            };
            out.push(format!("{k}={v}"));
        }
    }
    Ok(out)
}

fn parse_overrides(set: &[String]) -> PyResult<Vec<Override>> {
    set.iter().map(|s| Override::parse(s).map_err(|e| input(format!("set: {e}")))).collect()
}

/// What `validate` returns: the plan's shape, as a dict.
fn plan_of(py: Python<'_>, file: &Path, set: &[String]) -> PyResult<Py<PyDict>> {
    let ov = parse_overrides(set)?;
    let mut r = supple::registry();
    let out = PyDict::new(py);
    match load_any(file, &ov).map_err(|d| PipelineError::new_err(d.render(false)))? {
        PipelineFile::Stages(decl) => {
            supple_runtime::stages::check(&decl, &mut r, &PathBuf::from("out").join(&decl.name))
                .map_err(|d| PipelineError::new_err(d.render(false)))?;
            out.set_item("kind", "stages")?;
            out.set_item("name", &decl.name)?;
            out.set_item("stages", decl.stages.iter().map(|s| s.name.clone()).collect::<Vec<_>>())?;
        }
        PipelineFile::Single(p) => {
            let plan = supple_runtime::plan(p, &mut r).map_err(|d| PipelineError::new_err(d.render(false)))?;
            let pl = &plan.pipeline;
            out.set_item("kind", "pipeline")?;
            out.set_item("name", &pl.name)?;
            let nodes = PyDict::new(py);
            for n in &pl.nodes {
                nodes.set_item(&n.name, &n.plugin)?;
            }
            out.set_item("nodes", nodes)?;
            let link = |l: &supple_runtime::pipeline::LinkDecl| {
                format!("{}.{} {} {}.{}", l.from.node, l.from.port, if l.delayed { "~>" } else { "->" }, l.to.node, l.to.port)
            };
            out.set_item("links", pl.links.iter().map(link).collect::<Vec<_>>())?;
            out.set_item("rate_hz", pl.clock.rate_hz())?;
            out.set_item("hosts", plan.hosts().into_iter().map(str::to_string).collect::<Vec<_>>())?;
        }
    }
    Ok(out.unbind())
}

/// Checks a pipeline or staged file with its overrides; returns its plan, or raises
/// PipelineError with the command's positioned diagnostics.
#[pyfunction]
#[pyo3(signature = (pipeline, set=None))]
pub(crate) fn validate(py: Python<'_>, pipeline: PathBuf, set: Option<&Bound<'_, PyDict>>) -> PyResult<Py<PyDict>> {
    plan_of(py, &pipeline, &overrides(set)?)
}

/// Runs a pipeline or staged file as `supple run` does (quiet), after `validate`; returns
/// {"out": folder, "stats": the run's stats.json, or for a staged file its stages.json}.
#[pyfunction]
#[pyo3(signature = (pipeline, set=None, out=None))]
pub(crate) fn run(py: Python<'_>, pipeline: PathBuf, set: Option<&Bound<'_, PyDict>>, out: Option<PathBuf>) -> PyResult<Py<PyDict>> {
    let set = overrides(set)?;
    let plan = plan_of(py, &pipeline, &set)?;
    let name: String = plan.bind(py).get_item("name")?.map(|n| n.extract()).transpose()?.unwrap_or_default();
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&name));
    let mut argv: Vec<std::ffi::OsString> = vec!["supple".into(), "run".into(), pipeline.into_os_string(), "--quiet".into()];
    for s in &set {
        argv.push("--set".into());
        argv.push(s.into());
    }
    argv.push("--out".into());
    argv.push(out_dir.clone().into_os_string());
    let code = py.detach(|| supple::commands::main(argv));
    if code != 0 {
        return Err(RunError::new_err(format!(
            "the run of {name} ended with exit code {code} ({}); its messages are on standard error",
            match code {
                1 => "a failure while running",
                2 => "invalid input",
                130 => "interrupted by SIGINT",
                143 => "interrupted by SIGTERM",
                _ => "see docs/pipelines.md",
            }
        )));
    }
    let result = PyDict::new(py);
    result.set_item("out", out_dir.display().to_string())?;
    let kind: String = plan.bind(py).get_item("kind")?.map(|k| k.extract()).transpose()?.unwrap_or_default();
    let stats_file = out_dir.join(if kind == "stages" { "stages.json" } else { "stats.json" });
    let stats = match std::fs::read_to_string(&stats_file) {
        Ok(text) => py.import("json")?.call_method1("loads", (text,))?.unbind(),
        Err(e) => return Err(Error::new_err(format!("{}: cannot read the run's statistics: {e}", stats_file.display()))),
    };
    result.set_item("stats", stats)?;
    Ok(result.unbind())
}
