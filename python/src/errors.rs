//! The exceptions: `supple.Error` and one subclass per kind of refusal, each carrying the
//! command's own message (file, line:col, what was expected).

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(supple, Error, PyException, "Every error supple raises: the command's message, as it prints it.");
create_exception!(
    supple,
    InputError,
    Error,
    "Input supple refuses (the command's exit code 2): a shape, a NaN, an unknown variable, a bad option."
);
create_exception!(
    supple,
    DataError,
    InputError,
    "A demonstration file or array that cannot be read: the file, row and column where known."
);
create_exception!(
    supple,
    EstimatorError,
    Error,
    "An estimator failed or its stiffness broke the contract: the estimator and the component."
);
create_exception!(supple, FitError, Error, "EM could not fit the data.");
create_exception!(supple, PipelineError, InputError, "A pipeline or staged file refused, with the positions of its diagnostics.");
create_exception!(supple, RecordingError, Error, "A recording that cannot be read.");
create_exception!(supple, RunError, Error, "A run that failed or was interrupted (the command's exit code).");

/// Adds the exceptions to the module.
pub(crate) fn add(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("DataError", py.get_type::<DataError>())?;
    m.add("EstimatorError", py.get_type::<EstimatorError>())?;
    m.add("FitError", py.get_type::<FitError>())?;
    m.add("PipelineError", py.get_type::<PipelineError>())?;
    m.add("RecordingError", py.get_type::<RecordingError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    Ok(())
}

/// The input error `message`.
pub(crate) fn input(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}
