//! `supple._supple`, the extension module of the Python package `supple`: a thin binding
//! over the workspace's crates (the TP-GMM's EM, GMR and policy, the stiffness
//! estimators, the recordings, the runtime and the command). Nothing here computes what a
//! crate already does; this crate turns arrays into the crates' types and back, releases
//! the interpreter for long calls and raises the crates' errors as Python exceptions.
#![deny(missing_docs)]
// Python's calls take their options as keyword arguments, as `supple fit` takes flags:
// the functions behind them have as many parameters.
#![allow(clippy::too_many_arguments)]

mod arrays;
mod command;
mod demos;
mod errors;
mod estimator;
mod fit;
mod model;
mod recording;

use pyo3::prelude::*;

/// The module: its functions, classes and exceptions.
#[pymodule]
fn _supple(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // the command run by `supple.main` and `supple.run` inside this interpreter knows the
    // `py:` estimators
    supple::set_front_end_registration(estimator::register_py_family);
    errors::add(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(fit::fit, m)?)?;
    m.add_function(wrap_pyfunction!(fit::estimate_stiffness, m)?)?;
    m.add_function(wrap_pyfunction!(model::load_model, m)?)?;
    m.add_function(wrap_pyfunction!(recording::read_recording_columns, m)?)?;
    m.add_function(wrap_pyfunction!(command::run, m)?)?;
    m.add_function(wrap_pyfunction!(command::validate, m)?)?;
    m.add_function(wrap_pyfunction!(command::main, m)?)?;
    m.add_function(wrap_pyfunction!(command::estimators, m)?)?;
    m.add_class::<model::Model>()?;
    m.add_class::<model::Gmr>()?;
    m.add_class::<model::Policy>()?;
    m.add_class::<estimator::ComponentData>()?;
    Ok(())
}
