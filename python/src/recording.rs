//! `supple.read_recording`: a recording's topics as columns of NumPy arrays, read by
//! supple's own MCAP reader (an unfinished `.mcap.tmp` up to its last whole chunk, as
//! `supple replay` and the fit read it).

use crate::arrays;
use crate::errors::RecordingError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use supple_msgs::Msg;

/// One field of a topic: its values, row after row, and each row's shape.
struct Column {
    name: &'static str,
    shape: Vec<usize>,
    values: Vec<f64>,
}

/// A topic's columns as they fill.
#[derive(Default)]
struct Table {
    log_time: Vec<f64>,
    stamp: Vec<f64>,
    columns: Vec<Column>,
    names: Option<Vec<String>>,
}

impl Table {
    /// Appends `values` to column `c` (made on the first row with `shape`); a row of
    /// another shape than the first is an error.
    fn put(&mut self, c: usize, name: &'static str, shape: &[usize], values: &[f64]) -> Result<(), String> {
        if c == self.columns.len() {
            self.columns.push(Column { name, shape: shape.to_vec(), values: vec![] });
        }
        let col = &mut self.columns[c];
        if col.shape != shape {
            return Err(format!("`{name}` has shape {shape:?} in message {}; the first message's is {:?}", self.stamp.len(), col.shape));
        }
        col.values.extend_from_slice(values);
        Ok(())
    }

    fn add(&mut self, log_time_ns: u64, msg: &Msg) -> Result<(), String> {
        self.log_time.push(log_time_ns as f64 * 1e-9);
        self.stamp.push(msg.header().stamp.as_secs_f64());
        match msg {
            Msg::PoseStamped(p) => {
                let (x, q) = (p.pose.position, p.pose.orientation);
                self.put(0, "position", &[3], &[x.x, x.y, x.z])?;
                self.put(1, "orientation", &[4], &[q.x, q.y, q.z, q.w])?;
            }
            Msg::PoseWithCovarianceStamped(p) => {
                let (x, q) = (p.pose.position, p.pose.orientation);
                self.put(0, "position", &[3], &[x.x, x.y, x.z])?;
                self.put(1, "orientation", &[4], &[q.x, q.y, q.z, q.w])?;
                self.put(2, "covariance", &[6, 6], &p.covariance)?;
            }
            Msg::WrenchStamped(w) => {
                let (f, t) = (w.wrench.force, w.wrench.torque);
                self.put(0, "force", &[3], &[f.x, f.y, f.z])?;
                self.put(1, "torque", &[3], &[t.x, t.y, t.z])?;
            }
            Msg::JointState(j) => {
                self.names.get_or_insert_with(|| j.name.clone());
                self.put(0, "position", &[j.position.len()], &j.position)?;
                self.put(1, "velocity", &[j.velocity.len()], &j.velocity)?;
                self.put(2, "effort", &[j.effort.len()], &j.effort)?;
            }
            Msg::Impedance(m) => {
                self.put(0, "stiffness", &[3, 3], &m.stiffness)?;
                self.put(1, "damping", &[3, 3], &m.damping)?;
                self.put(2, "force", &[3], &[m.force.x, m.force.y, m.force.z])?;
                self.put(3, "activations", &[m.activations.len()], &m.activations)?;
                self.put(4, "safe_mode", &[], &[if m.safe_mode { 1.0 } else { 0.0 }])?;
            }
            // a scene is no row of numbers: its times only
            Msg::SceneUpdate(_) | Msg::FrameTransforms(_) => {}
        }
        Ok(())
    }
}

/// The recording at `path` as {topic: {column: array}}, with `None` for every topic or
/// the names in `topics`; and whether it was unfinished (the reason) or not (None).
#[pyfunction]
#[pyo3(signature = (path, topics=None))]
pub(crate) fn read_recording_columns(py: Python<'_>, path: PathBuf, topics: Option<Vec<String>>) -> PyResult<(Py<PyDict>, Option<String>)> {
    let keep: Option<Vec<&str>> = topics.as_ref().map(|t| t.iter().map(String::as_str).collect());
    let (rec, unfinished, tables) = py
        .detach(|| -> Result<_, String> {
            let (rec, unfinished) = supple_recording::read_recording_partial_topics(&path, keep.as_deref()).map_err(|e| e.to_string())?;
            let mut tables: Vec<Table> = rec.topics.iter().map(|_| Table::default()).collect();
            for (ti, log_time, msg) in &rec.messages {
                tables[*ti].add(*log_time, msg).map_err(|e| format!("{}: topic `{}`: {e}", path.display(), rec.topics[*ti].name))?;
            }
            Ok((rec.topics, unfinished, tables))
        })
        .map_err(RecordingError::new_err)?;
    if let Some(wanted) = &topics {
        for t in wanted {
            if !rec.iter().any(|r| &r.name == t) {
                let have: Vec<&str> = rec.iter().map(|r| r.name.as_str()).collect();
                return Err(RecordingError::new_err(format!("{}: no topic `{t}`; the recording has {}", path.display(), have.join(", "))));
            }
        }
    }
    let out = PyDict::new(py);
    for (topic, table) in rec.iter().zip(tables) {
        if keep.as_ref().is_some_and(|k| !k.contains(&topic.name.as_str())) {
            continue;
        }
        let n = table.log_time.len();
        let cols = PyDict::new(py);
        cols.set_item("type", topic.ty.to_string())?;
        cols.set_item("log_time", arrays::new(py, table.log_time, &[n])?)?;
        cols.set_item("stamp", arrays::new(py, table.stamp, &[n])?)?;
        for c in table.columns {
            let mut shape = vec![n];
            shape.extend_from_slice(&c.shape);
            cols.set_item(c.name, arrays::new(py, c.values, &shape)?)?;
        }
        if let Some(names) = table.names {
            cols.set_item("names", names)?;
        }
        out.set_item(&topic.name, cols)?;
    }
    Ok((out.unbind(), unfinished.map(|u| u.to_string())))
}
