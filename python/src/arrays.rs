//! Arrays in and out: anything NumPy takes as an array of numbers comes in as a
//! C-contiguous float64 copy with its shape checked and every value finite; what goes out
//! is a NumPy array that owns its data.

use crate::errors::input;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// An array read from Python: its shape and its values in C order.
pub(crate) struct Array {
    pub(crate) shape: Vec<usize>,
    pub(crate) values: Vec<f64>,
}

/// `obj` as float64 values; `what` names it in errors ("demos[2].xi").
pub(crate) fn read(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Array> {
    // a float64 array in C order is read as it is (a call's common case: no conversion)
    if let Ok(arr) = obj.cast::<PyArrayDyn<f64>>() {
        if arr.is_c_contiguous() {
            let shape = arr.shape().to_vec();
            let values = arr.to_vec().map_err(|e| input(format!("{what}: {e}")))?;
            return finite(Array { shape, values }, what);
        }
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("ascontiguousarray", (obj, "float64"))
        .map_err(|e| input(format!("{what}: expected an array of numbers ({})", e.value(py))))?;
    let arr = arr.cast::<PyArrayDyn<f64>>().map_err(|_| input(format!("{what}: expected an array of numbers")))?;
    let shape = arr.shape().to_vec();
    let values = arr.to_vec().map_err(|e| input(format!("{what}: {e}")))?;
    finite(Array { shape, values }, what)
}

/// `a`, or the error naming its first value that is not finite and where it is.
fn finite(a: Array, what: &str) -> PyResult<Array> {
    if let Some(i) = a.values.iter().position(|v| !v.is_finite()) {
        let at = index_of(i, &a.shape);
        return Err(input(format!("{what}{at:?}: {} is not a finite number; expected finite values", a.values[i])));
    }
    Ok(a)
}

/// The multi-index of flat position `i` in C order.
fn index_of(mut i: usize, shape: &[usize]) -> Vec<usize> {
    let mut at = vec![0; shape.len()];
    for (k, &n) in shape.iter().enumerate().rev() {
        if n > 0 {
            at[k] = i % n;
            i /= n;
        }
    }
    at
}

/// Says what shape was expected when `a` has another ("(N, 9)"): `want` gives each
/// dimension, None where any length does.
pub(crate) fn expect_shape(a: &Array, want: &[Option<usize>], what: &str, shape_text: &str) -> PyResult<()> {
    let ok = a.shape.len() == want.len() && a.shape.iter().zip(want).all(|(&n, w)| w.is_none_or(|w| w == n));
    if !ok {
        return Err(input(format!("{what}: expected shape {shape_text}, got {:?}", a.shape)));
    }
    Ok(())
}

/// A NumPy array of `shape` holding `values` (C order).
pub(crate) fn new<'py>(py: Python<'py>, values: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let flat = PyArray1::from_vec(py, values);
    if shape.len() == 1 {
        return Ok(flat.into_any());
    }
    Ok(flat.reshape(shape.to_vec())?.into_any())
}
