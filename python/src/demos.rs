//! Demonstrations from Python: arrays (`t` (N,), `xi` (N, D), frames `A` (N, P, D, D)
//! and `b` (N, P, D), or constant over the demonstration as (P, D, D) and (P, D)), given
//! as dicts or objects with those attributes, or files (CSV, MCAP) read as `supple fit`
//! reads them.

use crate::arrays::{self, expect_shape};
use crate::errors::{input, DataError};
use pyo3::prelude::*;
use std::path::PathBuf;
use supple_tpgmm::TaskData;

/// What the caller handed as demonstrations.
pub(crate) enum Demos {
    /// Files and folders, read by the command's reader.
    Files(Vec<PathBuf>),
    /// Arrays, made into task data here.
    Data(TaskData),
}

/// Reads `demos`: a list of paths, or a list of demonstrations as arrays (one alone is
/// taken as a list of one).
pub(crate) fn from_python(demos: &Bound<'_, PyAny>) -> PyResult<Demos> {
    let py = demos.py();
    let items: Vec<Bound<'_, PyAny>> = if is_demo(demos)? || is_path(demos)? {
        vec![demos.clone()]
    } else {
        demos.try_iter().map_err(|_| input("demos: expected a list of demonstrations or of files"))?.collect::<PyResult<_>>()?
    };
    if items.is_empty() {
        return Err(input("demos: the list is empty; expected at least one demonstration"));
    }
    if is_path(&items[0])? {
        let os = py.import("os")?;
        let mut files = vec![];
        for (m, item) in items.iter().enumerate() {
            if !is_path(item)? {
                return Err(input(format!("demos[{m}]: expected a path like the others")));
            }
            let p: String = os.call_method1("fspath", (item,))?.extract()?;
            files.push(PathBuf::from(p));
        }
        return Ok(Demos::Files(files));
    }
    let mut data: Option<TaskData> = None;
    for (m, item) in items.iter().enumerate() {
        add_demo(item, m, &mut data)?;
    }
    Ok(Demos::Data(data.expect("at least one demonstration")))
}

fn is_path(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    let os = obj.py().import("os")?;
    Ok(obj.is_instance_of::<pyo3::types::PyString>() || obj.is_instance(&os.getattr("PathLike")?)?)
}

fn is_demo(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(field(obj, "xi")?.is_some())
}

/// A demonstration's field: a dict's key or an object's attribute.
fn field<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    if let Ok(d) = obj.cast::<pyo3::types::PyDict>() {
        return d.get_item(name);
    }
    match obj.getattr(name) {
        Ok(v) => Ok(Some(v)),
        Err(_) => Ok(None),
    }
}

/// Adds demonstration `m` (arrays) to `data`, which takes D and P from the first.
fn add_demo(item: &Bound<'_, PyAny>, m: usize, data: &mut Option<TaskData>) -> PyResult<()> {
    let what = |f: &str| format!("demos[{m}].{f}");
    let need = |f: &str| field(item, f)?.ok_or_else(|| input(format!("demos[{m}]: no `{f}`; expected t, xi, A and b")));
    let xi = arrays::read(&need("xi")?, &what("xi"))?;
    expect_shape(&xi, &[None, None], &what("xi"), "(N, D)")?;
    let (n, d) = (xi.shape[0], xi.shape[1]);
    let t = arrays::read(&need("t")?, &what("t"))?;
    expect_shape(&t, &[Some(n)], &what("t"), &format!("(N,) with N = {n}, the rows of xi"))?;
    let a = arrays::read(&need("A")?, &what("A"))?;
    let p = match a.shape.len() {
        3 => a.shape[0],
        _ => a.shape.get(1).copied().unwrap_or(0),
    };
    let per_step = a.shape.len() == 4;
    if per_step {
        expect_shape(&a, &[Some(n), Some(p), Some(d), Some(d)], &what("A"), &format!("(N, P, D, D) = ({n}, P, {d}, {d}) or (P, D, D)"))?;
    } else {
        expect_shape(&a, &[Some(p), Some(d), Some(d)], &what("A"), &format!("(P, D, D) = (P, {d}, {d}) or (N, P, D, D)"))?;
    }
    let b = arrays::read(&need("b")?, &what("b"))?;
    if per_step {
        expect_shape(&b, &[Some(n), Some(p), Some(d)], &what("b"), &format!("(N, P, D) = ({n}, {p}, {d}), as A is per step"))?;
    } else {
        expect_shape(&b, &[Some(p), Some(d)], &what("b"), &format!("(P, D) = ({p}, {d}), as A is constant"))?;
    }
    let name = match field(item, "name")?.filter(|n| !n.is_none()) {
        Some(s) => s.extract::<String>().map_err(|_| input(format!("{}: expected a string", what("name"))))?,
        None => format!("demos[{m}]"),
    };
    let data = data.get_or_insert_with(|| TaskData::new(d, p));
    if data.dim != d || data.frames != p {
        return Err(input(format!(
            "demos[{m}]: D = {d} and P = {p}; the first demonstration has D = {} and P = {}",
            data.dim, data.frames
        )));
    }
    // the step is the row of xi (0-based, as NumPy counts)
    let refused = |e: supple_tpgmm::data::DataError| {
        let step = e.row.map(|k| format!(", step {k}")).unwrap_or_default();
        let column = e.column.map(|c| format!(", `{c}`")).unwrap_or_default();
        DataError::new_err(format!("demos[{m}] ({name}){step}{column}: {}", e.message))
    };
    let mut demo = data.begin_demo(&name);
    let (fa, fb) = (p * d * d, p * d);
    for k in 0..n {
        let (ak, bk) =
            if per_step { (&a.values[k * fa..(k + 1) * fa], &b.values[k * fb..(k + 1) * fb]) } else { (&a.values[..], &b.values[..]) };
        demo.push(t.values[k], &xi.values[k * d..(k + 1) * d], ak, bk, Some(k)).map_err(refused)?;
    }
    demo.finish().map_err(refused)
}
