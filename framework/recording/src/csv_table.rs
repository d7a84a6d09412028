//! CSV recordings: one table per recording, for the spreadsheet, pandas or NumPy side of a
//! lab. Column `t` is the step's time in seconds; then every recorded topic's numeric
//! fields, named `<topic>.<field>` with the topic's leading `/` dropped (for instance
//! `lwr/tool.position.x`, `load/spring.force.z`, `policy/cmd.stiffness.4`).
//!
//! A row is written at every step at which some recorded stream has a new message, and
//! holds the latest message of every stream (sample and hold), from the first step at
//! which every stream has one: a table has no holes, and its columns are known then
//! (joint names and the number of activations come from the first message). Like MCAP
//! recordings, the table is written to `NAME.tmp` and renamed when complete; a thread
//! writes it in blocks of whole rows (64 KiB or a second of the table's time), so the
//! `.tmp` of a killed process ends after a whole row.

use std::fmt::Write as _;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use supple_msgs::{Msg, MsgType};

use crate::{create_partial, Backpressure, RecordingError};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// The column names of one message, after `prefix.` (fixed for a stream once its first
/// message is seen).
fn columns(prefix: &str, msg: &Msg, out: &mut Vec<String>) {
    let xyz = |out: &mut Vec<String>, f: &str| {
        for a in ["x", "y", "z"] {
            out.push(format!("{prefix}.{f}.{a}"));
        }
    };
    match msg {
        Msg::PoseStamped(_) => {
            xyz(out, "position");
            for a in ["x", "y", "z", "w"] {
                out.push(format!("{prefix}.orientation.{a}"));
            }
        }
        Msg::WrenchStamped(_) => {
            xyz(out, "force");
            xyz(out, "torque");
        }
        Msg::JointState(j) => {
            for (field, n) in [("position", j.position.len()), ("velocity", j.velocity.len()), ("effort", j.effort.len())] {
                for i in 0..n {
                    // a joint's name where it has one, its index otherwise
                    match j.name.get(i).filter(|s| !s.is_empty()) {
                        Some(name) => out.push(format!("{prefix}.{field}.{name}")),
                        None => out.push(format!("{prefix}.{field}.{i}")),
                    }
                }
            }
        }
        Msg::Impedance(m) => {
            for i in 0..9 {
                out.push(format!("{prefix}.stiffness.{i}"));
            }
            for i in 0..9 {
                out.push(format!("{prefix}.damping.{i}"));
            }
            xyz(out, "force");
            for i in 0..m.activations.len() {
                out.push(format!("{prefix}.activations.{i}"));
            }
            out.push(format!("{prefix}.safe_mode"));
        }
        Msg::PoseWithCovarianceStamped(_) => {
            xyz(out, "position");
            for a in ["x", "y", "z", "w"] {
                out.push(format!("{prefix}.orientation.{a}"));
            }
            for i in 0..36 {
                out.push(format!("{prefix}.covariance.{i}"));
            }
        }
        // not tabular: refused by `CsvRecorder::create`
        Msg::SceneUpdate(_) | Msg::FrameTransforms(_) => {}
    }
}

/// The numeric fields of one message, in the order of [`columns`].
fn values(msg: &Msg, out: &mut Vec<f64>) {
    out.clear();
    match msg {
        Msg::PoseStamped(p) => {
            let (x, q) = (p.pose.position, p.pose.orientation);
            out.extend_from_slice(&[x.x, x.y, x.z, q.x, q.y, q.z, q.w]);
        }
        Msg::WrenchStamped(w) => {
            let (f, t) = (w.wrench.force, w.wrench.torque);
            out.extend_from_slice(&[f.x, f.y, f.z, t.x, t.y, t.z]);
        }
        Msg::JointState(j) => {
            out.extend_from_slice(&j.position);
            out.extend_from_slice(&j.velocity);
            out.extend_from_slice(&j.effort);
        }
        Msg::Impedance(m) => {
            out.extend_from_slice(&m.stiffness);
            out.extend_from_slice(&m.damping);
            out.extend_from_slice(&[m.force.x, m.force.y, m.force.z]);
            out.extend_from_slice(&m.activations);
            out.push(if m.safe_mode { 1.0 } else { 0.0 });
        }
        Msg::PoseWithCovarianceStamped(p) => {
            let (x, q) = (p.pose.position, p.pose.orientation);
            out.extend_from_slice(&[x.x, x.y, x.z, q.x, q.y, q.z, q.w]);
            out.extend_from_slice(&p.covariance);
        }
        Msg::SceneUpdate(_) | Msg::FrameTransforms(_) => {}
    }
}

/// Whether a table can hold a message type: a scene is no row of numbers.
pub fn tabular(ty: MsgType) -> bool {
    !matches!(ty, MsgType::SceneUpdate | MsgType::FrameTransforms)
}

/// Whole rows handed to a thread that writes them, so that a step makes no system call
/// and the file only ever ends after a whole row: rows gather in a buffer that goes to
/// the thread at [`CSV_BLOCK_BYTES`] or after a second of the table's time.
struct RowWriter {
    tx: Option<SyncSender<Vec<u8>>>,
    back: Receiver<Vec<u8>>,
    thread: Option<JoinHandle<std::io::Result<()>>>,
    pending: Vec<u8>,
    since_ns: Option<i64>,
    mode: Backpressure,
}

/// See [`RowWriter`].
const CSV_BLOCK_BYTES: usize = 64 * 1024;
/// Blocks in flight between a table and its writer thread.
const CSV_BLOCKS: usize = 4;
/// Where a table whose disk does not keep up starts dropping rows (wall clock only).
const CSV_MAX_PENDING: usize = 8 << 20;

impl RowWriter {
    fn new(file: File, mode: Backpressure) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel::<Vec<u8>>(CSV_BLOCKS);
        let (back_tx, back) = sync_channel::<Vec<u8>>(CSV_BLOCKS + 1);
        for _ in 0..CSV_BLOCKS {
            let _ = back_tx.try_send(Vec::with_capacity(2 * CSV_BLOCK_BYTES));
        }
        let thread = std::thread::Builder::new().name("supple-csv".into()).spawn(move || {
            crate::background();
            let mut file = file;
            for mut block in rx {
                file.write_all(&block)?;
                block.clear();
                let _ = back_tx.try_send(block);
            }
            file.sync_all()
        })?;
        Ok(RowWriter { tx: Some(tx), back, thread: Some(thread), pending: Vec::with_capacity(2 * CSV_BLOCK_BYTES), since_ns: None, mode })
    }

    /// Adds one whole row (or the header) at table time `t_ns`; false when the row was
    /// dropped because the disk has not kept up.
    fn push(&mut self, row: &[u8], t_ns: i64) -> Result<bool, String> {
        if self.mode == Backpressure::Drop && self.pending.len() + row.len() > CSV_MAX_PENDING {
            return Ok(false);
        }
        self.pending.extend_from_slice(row);
        let since = *self.since_ns.get_or_insert(t_ns);
        if self.pending.len() >= CSV_BLOCK_BYTES || t_ns.saturating_sub(since) >= 1_000_000_000 {
            self.hand_off(false)?;
        }
        Ok(true)
    }

    /// Sends the pending rows to the thread (waiting for a free block when `wait`, or on
    /// the sim clock; otherwise keeping them for the next time).
    fn hand_off(&mut self, wait: bool) -> Result<(), String> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let next = if wait || self.mode == Backpressure::Block { self.back.recv().ok() } else { self.back.try_recv().ok() };
        let Some(next) = next else {
            return match self.thread.as_ref().map(|t| t.is_finished()) {
                Some(true) | None => Err(self.failure()),
                Some(false) => Ok(()), // the thread is busy: the rows wait in `pending`
            };
        };
        let block = std::mem::replace(&mut self.pending, next);
        self.since_ns = None;
        let tx = self.tx.as_ref().ok_or("already finished")?;
        tx.send(block).map_err(|_| self.failure())
    }

    fn failure(&mut self) -> String {
        self.tx = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(Err(e))) => e.to_string(),
            Some(Err(_)) => "the writer thread panicked".into(),
            _ => "the writer thread stopped".into(),
        }
    }

    /// Writes what is pending and waits for the thread to have written and synced it all.
    fn finish(&mut self) -> Result<(), String> {
        self.hand_off(true)?;
        self.tx = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r.map_err(|e| e.to_string()),
            Some(Err(_)) => Err("the writer thread panicked".into()),
            None => Err("already finished".into()),
        }
    }
}

/// A CSV table being written.
pub struct CsvRecorder {
    out: Option<RowWriter>,
    dropped: u64,
    tmp: PathBuf,
    path: PathBuf,
    topics: Vec<(String, MsgType)>,
    /// The latest values of each stream, and their count when the header was written.
    latest: Vec<Option<Vec<f64>>>,
    width: Vec<usize>,
    names: Vec<String>,
    header: bool,
    fresh: bool,
    line: String,
}

impl CsvRecorder {
    /// Starts a table of these topics (name, type) at `path`.
    pub fn create(path: &Path, topics: &[(String, MsgType)], mode: Backpressure) -> Result<Self, RecordingError> {
        if let Some((t, ty)) = topics.iter().find(|(_, ty)| !tabular(*ty)) {
            return Err(RecordingError {
                path: path.to_path_buf(),
                message: format!("topic `{t}` carries {}, which is no row of numbers; record it to an .mcap file", ty.ros_name()),
            });
        }
        let (file, tmp) = create_partial(path, "csv")?;
        let out = RowWriter::new(file, mode)
            .map_err(|e| RecordingError { path: path.to_path_buf(), message: format!("cannot start the writer thread: {e}") })?;
        Ok(CsvRecorder {
            out: Some(out),
            dropped: 0,
            tmp,
            path: path.to_path_buf(),
            topics: topics.to_vec(),
            latest: vec![None; topics.len()],
            width: vec![0; topics.len()],
            names: vec![],
            header: false,
            fresh: false,
            line: String::with_capacity(4096),
        })
    }

    fn fail(&self, m: String) -> RecordingError {
        RecordingError { path: self.path.clone(), message: m }
    }

    /// Takes the message of stream `index` for this step's row.
    pub fn write(&mut self, index: usize, msg: &Msg) -> Result<(), RecordingError> {
        if msg.msg_type() != self.topics[index].1 {
            return Err(self.fail(format!(
                "topic `{}` carries {}, not {}",
                self.topics[index].0,
                self.topics[index].1.ros_name(),
                msg.msg_type().ros_name()
            )));
        }
        let v = self.latest[index].get_or_insert_with(Vec::new);
        values(msg, v);
        if self.header && v.len() != self.width[index] {
            let n = v.len();
            return Err(self.fail(format!(
                "topic `{}` had {} values per message when the table began and has {n} now; a CSV table needs a fixed number (joints, activations)",
                self.topics[index].0, self.width[index]
            )));
        }
        if !self.header {
            // the column names of this stream, from its first message
            let prefix = self.topics[index].0.trim_start_matches('/').to_string();
            let mut cols = vec![];
            columns(&prefix, msg, &mut cols);
            self.width[index] = cols.len();
            if self.names.len() <= index {
                self.names.resize(self.topics.len(), String::new());
            }
            self.names[index] = cols.join(",");
        }
        self.fresh = true;
        Ok(())
    }

    /// Ends the step at `t_ns`: writes a row if some stream had a new message and every
    /// stream has one.
    pub fn end_step(&mut self, t_ns: i64) -> Result<(), RecordingError> {
        if !std::mem::take(&mut self.fresh) || self.latest.iter().any(|l| l.is_none()) {
            return Ok(());
        }
        self.line.clear();
        if !self.header {
            self.header = true;
            self.line.push('t');
            for n in &self.names {
                if !n.is_empty() {
                    self.line.push(',');
                    self.line.push_str(n);
                }
            }
            self.line.push('\n');
        }
        // shortest round-trip formatting: the table holds the recorded numbers exactly
        let _ = write!(self.line, "{}", t_ns as f64 * 1e-9);
        for v in self.latest.iter().flatten().flatten() {
            let _ = write!(self.line, ",{v}");
        }
        self.line.push('\n');
        let r = match self.out.as_mut() {
            Some(o) => o.push(self.line.as_bytes(), t_ns),
            None => Err("already finished".into()),
        };
        match r {
            Ok(true) => Ok(()),
            Ok(false) => {
                self.dropped += 1;
                Ok(())
            }
            Err(m) => Err(self.fail(m)),
        }
    }

    /// Rows dropped because the disk had not kept up (wall clock only).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Completes the table and moves it to its name. A recording in which some stream
    /// never had a message holds the header of the streams that had one.
    pub fn finish(&mut self) -> Result<PathBuf, RecordingError> {
        let Some(mut o) = self.out.take() else { return Ok(self.path.clone()) };
        let res = (|| -> Result<(), String> {
            if !self.header {
                let mut h = String::from("t");
                for n in self.names.iter().filter(|n| !n.is_empty()) {
                    h.push(',');
                    h.push_str(n);
                }
                h.push('\n');
                o.push(h.as_bytes(), 0)?;
            }
            o.finish()
        })();
        drop(o);
        if let Err(e) = res {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(self.fail(e));
        }
        std::fs::rename(&self.tmp, &self.path).map_err(|e| self.fail(format!("cannot move into place: {e}")))?;
        Ok(self.path.clone())
    }
}

impl Drop for CsvRecorder {
    fn drop(&mut self) {
        if let Some(mut o) = self.out.take() {
            o.tx = None;
            if let Some(t) = o.thread.take() {
                let _ = t.join();
            }
            // never finished: leave no partial file behind
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use supple_msgs::{Impedance, PoseStamped, WrenchStamped};

    fn pose(x: f64) -> Msg {
        let mut p = PoseStamped::default();
        p.pose.position.x = x;
        Msg::PoseStamped(p)
    }

    #[test]
    fn rows_start_when_every_stream_has_a_message_and_hold_the_latest() {
        let dir = supple_testing::Scratch::new("csv", "rows");
        let path = dir.join("t.csv");
        let topics = vec![("/lwr/tool".to_string(), MsgType::PoseStamped), ("/load/spring".to_string(), MsgType::WrenchStamped)];
        let mut r = CsvRecorder::create(&path, &topics, Backpressure::Block).unwrap();
        r.write(0, &pose(0.1)).unwrap();
        r.end_step(1_000_000).unwrap(); // no wrench yet: no row
        let mut w = WrenchStamped::default();
        w.wrench.force.z = -2.5;
        r.write(1, &Msg::WrenchStamped(w)).unwrap();
        r.write(0, &pose(0.2)).unwrap();
        r.end_step(2_000_000).unwrap();
        r.end_step(3_000_000).unwrap(); // nothing new: no row
        r.write(0, &pose(0.3)).unwrap();
        r.end_step(4_000_000).unwrap();
        assert!(!path.exists(), "the table appears only when complete");
        r.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "t,lwr/tool.position.x,lwr/tool.position.y,lwr/tool.position.z,lwr/tool.orientation.x,lwr/tool.orientation.y,\
             lwr/tool.orientation.z,lwr/tool.orientation.w,load/spring.force.x,load/spring.force.y,load/spring.force.z,\
             load/spring.torque.x,load/spring.torque.y,load/spring.torque.z"
        );
        assert_eq!(lines[1], "0.002,0.2,0,0,0,0,0,1,0,0,-2.5,0,0,0");
        assert_eq!(lines[2], "0.004,0.3,0,0,0,0,0,1,0,0,-2.5,0,0,0");
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn a_stream_that_changes_width_is_refused_and_no_file_is_left() {
        let dir = supple_testing::Scratch::new("csv", "width");
        let path = dir.join("cmd.csv");
        let mut r = CsvRecorder::create(&path, &[("/policy/cmd".to_string(), MsgType::Impedance)], Backpressure::Block).unwrap();
        let m = Impedance { activations: vec![0.5, 0.5], ..Default::default() };
        r.write(0, &Msg::Impedance(m.clone())).unwrap();
        r.end_step(1).unwrap();
        let e = r.write(0, &Msg::Impedance(Impedance { activations: vec![1.0], ..m })).unwrap_err();
        assert!(e.to_string().contains("`/policy/cmd` had 24 values per message when the table began and has 23 now"), "{e}");
        drop(r);
        assert!(!path.exists() && !path.with_extension("csv.tmp").exists());
    }
}
