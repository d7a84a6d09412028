//! Demonstration data: ξ_n ∈ R^D at every time step n, with P frames {A_n,j, b_n,j}
//! (frames may change at every step), and the CSV format it is read from.
//!
//! CSV: one file per demonstration, comma-separated, one header row, one row per time
//! step; columns `t`, `xi_0` … `xi_{D-1}`, and for each frame j the columns `A{j}_{r}_{c}`
//! (row r, column c, 0-based) and `b{j}_{r}`. Columns are found by name, in any order.

use crate::linalg::{lu, lu_solve};
use std::collections::HashMap;
use std::fmt;
use std::path::Path;

/// One demonstration inside a [`TaskData`].
#[derive(Clone, Debug, PartialEq)]
pub struct Demo {
    /// Where it came from.
    pub name: String,
    /// Index of its first time step.
    pub start: usize,
    /// Number of time steps.
    pub len: usize,
}

/// A problem in the demonstration data, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    /// The file (or demonstration name).
    pub file: String,
    /// 1-based line in the file (the header is line 1), where known.
    pub row: Option<usize>,
    /// The column name, where known.
    pub column: Option<String>,
    /// What is wrong, and what was expected.
    pub message: String,
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(r) = self.row {
            write!(f, ", row {r}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ", column `{c}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}

/// Demonstrations of a task: every time step of every demonstration, in order.
///
/// The frames are stored once for each run of consecutive steps that share them: a
/// table of distinct frame sets (`frame_a`, `frame_b`, all P frames of a set together)
/// and, per step, the index of its set (`frame_of`). Frames constant within a
/// demonstration (a table's place, the PbDlib data) take one entry per demonstration;
/// frames that move take one per step, as a per-step layout would. Nothing has to be
/// marked: [`DemoBuilder::push`] compares each step's frames with the last set stored.
#[derive(Clone, Debug, Default)]
pub struct TaskData {
    /// D, the dimension of ξ.
    pub dim: usize,
    /// P, the number of frames.
    pub frames: usize,
    /// ξ, n × D row-major.
    pub xi: Vec<f64>,
    /// Time of each step, s.
    pub t: Vec<f64>,
    /// The distinct frame sets' A, m × P × D × D row-major.
    pub frame_a: Vec<f64>,
    /// The distinct frame sets' b, m × P × D.
    pub frame_b: Vec<f64>,
    /// Each step's frame set, an index into `frame_a` and `frame_b`.
    pub frame_of: Vec<u32>,
    /// The demonstrations.
    pub demos: Vec<Demo>,
}

impl TaskData {
    /// Empty data of this shape.
    pub fn new(dim: usize, frames: usize) -> Self {
        TaskData { dim, frames, ..Default::default() }
    }
    /// Number of time steps.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// True without data.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// ξ of step n.
    pub fn xi_at(&self, n: usize) -> &[f64] {
        &self.xi[n * self.dim..(n + 1) * self.dim]
    }
    /// The distinct frame sets stored.
    pub fn frame_sets(&self) -> usize {
        self.frame_b.len().checked_div(self.frames * self.dim).unwrap_or(0)
    }
    /// All P frames of step n: A (P × D × D) and b (P × D), as the kernels take them.
    pub fn frames_at(&self, n: usize) -> (&[f64], &[f64]) {
        self.frame_set(self.frame_of[n] as usize)
    }
    /// Frame set m: A (P × D × D) and b (P × D).
    pub fn frame_set(&self, m: usize) -> (&[f64], &[f64]) {
        let (pdd, pd) = (self.frames * self.dim * self.dim, self.frames * self.dim);
        (&self.frame_a[m * pdd..(m + 1) * pdd], &self.frame_b[m * pd..(m + 1) * pd])
    }
    /// A of frame j at step n.
    pub fn a_at(&self, n: usize, j: usize) -> &[f64] {
        let dd = self.dim * self.dim;
        &self.frames_at(n).0[j * dd..(j + 1) * dd]
    }
    /// b of frame j at step n.
    pub fn b_at(&self, n: usize, j: usize) -> &[f64] {
        &self.frames_at(n).1[j * self.dim..(j + 1) * self.dim]
    }
    /// The bytes the data holds: ξ, t, the frame index and the frame table.
    pub fn bytes(&self) -> usize {
        8 * (self.xi.len() + self.t.len() + self.frame_a.len() + self.frame_b.len()) + 4 * self.frame_of.len()
    }

    /// Starts a demonstration; its steps are added with [`DemoBuilder::push`], and it
    /// is kept by [`DemoBuilder::finish`] (dropped unfinished, it leaves no trace).
    pub fn begin_demo(&mut self, name: &str) -> DemoBuilder<'_> {
        let mark = (self.t.len(), self.frame_b.len(), self.frame_a.len());
        DemoBuilder { data: self, name: name.into(), mark, lu: vec![], perm: vec![], finished: false }
    }

    /// Appends a demonstration given per step (A: n × P × D × D, b: n × P × D); `rows`
    /// gives each step's 1-based file line for errors. Checks sizes, finiteness and that
    /// every A is invertible; consecutive steps with the same frames share one entry.
    pub fn push_demo(&mut self, name: &str, t: &[f64], xi: &[f64], a: &[f64], b: &[f64], rows: Option<&[usize]>) -> Result<(), DataError> {
        let (d, p, n) = (self.dim, self.frames, t.len());
        if xi.len() != n * d || a.len() != n * p * d * d || b.len() != n * p * d {
            return Err(DataError {
                file: name.into(),
                row: None,
                column: None,
                message: format!("sizes do not agree with D = {d}, P = {p} and {n} time steps"),
            });
        }
        let mut demo = self.begin_demo(name);
        for k in 0..n {
            demo.push(
                t[k],
                &xi[k * d..(k + 1) * d],
                &a[k * p * d * d..(k + 1) * p * d * d],
                &b[k * p * d..(k + 1) * p * d],
                rows.map(|r| r[k]),
            )?;
        }
        demo.finish()
    }

    /// Appends all of `other` (of the same D and P) after this data's demonstrations.
    pub fn append(&mut self, other: TaskData) -> Result<(), DataError> {
        if self.dim == 0 && self.is_empty() {
            self.dim = other.dim;
        }
        if other.dim != self.dim || other.frames != self.frames {
            let file = other.demos.first().map_or(String::new(), |d| d.name.clone());
            return Err(DataError {
                file,
                row: None,
                column: None,
                message: format!(
                    "D = {}, P = {}; other demonstrations have D = {}, P = {}",
                    other.dim, other.frames, self.dim, self.frames
                ),
            });
        }
        let (offset, sets) = (self.t.len(), self.frame_sets() as u32);
        self.demos.extend(other.demos.into_iter().map(|d| Demo { start: d.start + offset, ..d }));
        self.t.extend_from_slice(&other.t);
        self.xi.extend_from_slice(&other.xi);
        self.frame_of.extend(other.frame_of.iter().map(|m| m + sets));
        self.frame_a.extend_from_slice(&other.frame_a);
        self.frame_b.extend_from_slice(&other.frame_b);
        Ok(())
    }

    /// The data seen from each frame, X_n,j = A_n,j⁻¹ (ξ_n − b_n,j) (a general solve: A
    /// need not be orthonormal), laid out per frame and per dimension: `out[j][c * n + i]`.
    /// Each frame set is factorised once.
    pub fn local(&self) -> Vec<Vec<f64>> {
        let flat = self.local_flat();
        let per_frame = self.dim * self.len();
        (0..self.frames).map(|j| flat[j * per_frame..(j + 1) * per_frame].to_vec()).collect()
    }

    /// [`TaskData::local`] in one buffer, `out[(j * D + c) * n + i]`.
    pub fn local_flat(&self) -> Vec<f64> {
        let (d, p, n) = (self.dim, self.frames, self.len());
        let mut flat = vec![0.0; p * d * n];
        let mut out: Vec<&mut [f64]> = flat.chunks_mut((d * n).max(1)).collect();
        let mut lu_buf = vec![0.0; p * d * d];
        let mut perm = vec![0; p * d];
        let mut rhs = vec![0.0; d];
        let mut x = vec![0.0; d];
        let mut factored = u32::MAX;
        for i in 0..n {
            let (a, b) = self.frames_at(i);
            if self.frame_of[i] != factored {
                lu_buf.copy_from_slice(a);
                for j in 0..p {
                    lu(&mut lu_buf[j * d * d..(j + 1) * d * d], d, &mut perm[j * d..(j + 1) * d])
                        .expect("A checked invertible when the demonstration was added");
                }
                factored = self.frame_of[i];
            }
            let xi = self.xi_at(i);
            for (j, frame) in out.iter_mut().enumerate() {
                for c in 0..d {
                    rhs[c] = xi[c] - b[j * d + c];
                }
                lu_solve(&lu_buf[j * d * d..(j + 1) * d * d], d, &perm[j * d..(j + 1) * d], &rhs, &mut x);
                for c in 0..d {
                    frame[c * n + i] = x[c];
                }
            }
        }
        flat
    }
}

/// A demonstration being added to a [`TaskData`], step by step.
pub struct DemoBuilder<'a> {
    data: &'a mut TaskData,
    name: String,
    /// The data's lengths (steps, b, A) before this demonstration.
    mark: (usize, usize, usize),
    lu: Vec<f64>,
    perm: Vec<usize>,
    finished: bool,
}

impl DemoBuilder<'_> {
    fn err(&self, row: Option<usize>, column: Option<String>, message: String) -> DataError {
        DataError { file: self.name.clone(), row, column, message }
    }

    /// The steps added so far.
    pub fn len(&self) -> usize {
        self.data.t.len() - self.mark.0
    }

    /// True before the first step.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Adds a step: t, ξ (D), and its P frames (A: P × D × D, b: P × D); `row` is its
    /// 1-based file line, for errors. Refuses a value that is not finite and a singular A.
    pub fn push(&mut self, t: f64, xi: &[f64], a: &[f64], b: &[f64], row: Option<usize>) -> Result<(), DataError> {
        let (d, p) = (self.data.dim, self.data.frames);
        if d == 0 || p == 0 {
            return Err(self.err(row, None, format!("D = {d} and P = {p}; expected at least one variable and one frame")));
        }
        if xi.len() != d || a.len() != p * d * d || b.len() != p * d {
            return Err(self.err(row, None, format!("sizes do not agree with D = {d} and P = {p}")));
        }
        if !t.is_finite() || !xi.iter().all(|v| v.is_finite()) {
            return Err(self.err(row, None, "a value of t or ξ is not finite; expected finite numbers".into()));
        }
        let same = self.data.frame_sets() > 0 && {
            let (la, lb) = self.data.frame_set(self.data.frame_sets() - 1);
            la == a && lb == b
        };
        if !same {
            if !a.iter().chain(b).all(|v| v.is_finite()) {
                return Err(self.err(row, None, "a frame value is not finite; expected finite numbers".into()));
            }
            self.lu.resize(d * d, 0.0);
            self.perm.resize(d, 0);
            for j in 0..p {
                self.lu.copy_from_slice(&a[j * d * d..(j + 1) * d * d]);
                if lu(&mut self.lu, d, &mut self.perm).is_err() {
                    return Err(self.err(
                        row,
                        Some(format!("A{j}_*")),
                        format!("the A of frame {j} is singular; expected an invertible D×D matrix (the data is mapped into the frame by A⁻¹(ξ − b))"),
                    ));
                }
            }
            self.data.frame_a.extend_from_slice(a);
            self.data.frame_b.extend_from_slice(b);
        }
        // the step's set is the last one stored: the one it equals, or the one just added
        let set = self.data.frame_sets() - 1;
        self.data.frame_of.push(u32::try_from(set).map_err(|_| self.err(row, None, "more than 2³² distinct frame sets".into()))?);
        self.data.t.push(t);
        self.data.xi.extend_from_slice(xi);
        Ok(())
    }

    /// Adds a step whose frames are the last step's (the caller knows they did not
    /// change: a CSV row whose frame fields are the previous row's bytes).
    pub fn push_same_frames(&mut self, t: f64, xi: &[f64], row: Option<usize>) -> Result<(), DataError> {
        if self.is_empty() {
            return Err(self.err(row, None, "the first step of a demonstration needs its frames".into()));
        }
        if xi.len() != self.data.dim {
            return Err(self.err(row, None, format!("ξ has {} values; expected D = {}", xi.len(), self.data.dim)));
        }
        if !t.is_finite() || !xi.iter().all(|v| v.is_finite()) {
            return Err(self.err(row, None, "a value of t or ξ is not finite; expected finite numbers".into()));
        }
        let last = *self.data.frame_of.last().expect("a step was added");
        self.data.frame_of.push(last);
        self.data.t.push(t);
        self.data.xi.extend_from_slice(xi);
        Ok(())
    }

    /// Keeps the demonstration; one without steps is refused.
    pub fn finish(mut self) -> Result<(), DataError> {
        if self.is_empty() {
            return Err(self.err(None, None, "the demonstration has no time steps".into()));
        }
        self.finished = true;
        let (start, len) = (self.mark.0, self.len());
        let name = std::mem::take(&mut self.name);
        self.data.demos.push(Demo { name, start, len });
        Ok(())
    }
}

impl Drop for DemoBuilder<'_> {
    fn drop(&mut self) {
        if !self.finished {
            // an unfinished demonstration (an error on the way) leaves the data as it was
            let (steps, b, a) = self.mark;
            let d = self.data.dim;
            self.data.t.truncate(steps);
            self.data.xi.truncate(steps * d);
            self.data.frame_of.truncate(steps);
            self.data.frame_b.truncate(b);
            self.data.frame_a.truncate(a);
        }
    }
}

/// Reads one CSV demonstration into `data` (whose D and P it must match; a `data` with
/// D = 0 takes D from the file's `xi_*` columns).
pub fn read_csv(path: &Path, data: &mut TaskData) -> Result<(), DataError> {
    read_csv_with_progress(path, data, &mut |_| {})
}

/// [`read_csv`], calling `progress` with the bytes read since its last call (about every
/// mebibyte, and at the end).
///
/// The file is read in one pass through a buffer, without a string per field: each row
/// is split at its commas in place, and a frame field whose bytes are the previous row's
/// is not parsed again (a demonstration's constant frames cost a comparison per row).
pub fn read_csv_with_progress(path: &Path, data: &mut TaskData, progress: &mut dyn FnMut(u64)) -> Result<(), DataError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| DataError {
        file: name.clone(),
        row: None,
        column: None,
        message: format!("cannot read: {e}"),
    })?;
    read_csv_from(&name, &mut std::io::BufReader::with_capacity(1 << 20, file), data, progress)
}

/// [`read_csv_with_progress`] of a demonstration from any reader (a file, bytes in memory,
/// a fuzzer's input); `name` is what its errors call it.
pub fn read_csv_from(
    name: &str,
    input: &mut dyn std::io::BufRead,
    data: &mut TaskData,
    progress: &mut dyn FnMut(u64),
) -> Result<(), DataError> {
    let err = |row: Option<usize>, column: Option<String>, message: String| DataError { file: name.to_string(), row, column, message };
    let mut line: Vec<u8> = Vec::with_capacity(4096);
    let mut read_line = |buf: &mut Vec<u8>| -> Result<usize, DataError> {
        buf.clear();
        input.read_until(b'\n', buf).map_err(|e| err(None, None, format!("cannot read: {e}")))
    };
    let mut unreported = read_line(&mut line)? as u64;
    let headers: Vec<String> = {
        let mut rdr = csv::ReaderBuilder::new().has_headers(false).trim(csv::Trim::All).from_reader(line.as_slice());
        match rdr.records().next() {
            Some(Ok(r)) => r.iter().map(str::to_string).collect(),
            Some(Err(e)) => return Err(err(Some(1), None, format!("cannot read the header row: {e}"))),
            None => return Err(err(Some(1), None, "the file is empty; expected a header row".into())),
        }
    };
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (i, h) in headers.iter().enumerate() {
        if let Some(first) = index.insert(h, i) {
            return Err(err(Some(1), Some(h.clone()), format!("the column appears twice (fields {} and {})", first + 1, i + 1)));
        }
    }
    // D from the highest xi_ column; gaps are reported as missing columns below
    let d = headers.iter().filter_map(|h| h.strip_prefix("xi_").and_then(|n| n.parse::<usize>().ok())).max().map_or(0, |m| m + 1);
    if d == 0 {
        return Err(err(Some(1), Some("xi_0".into()), "missing; expected columns xi_0 … xi_{D-1}".into()));
    }
    if data.dim == 0 && data.is_empty() {
        data.dim = d;
    } else if data.dim != d {
        return Err(err(Some(1), None, format!("the file has D = {d} (xi_0 … xi_{}), other demonstrations have D = {}", d - 1, data.dim)));
    }
    let p = data.frames;
    let wanted = demo_columns(d, p);
    let missing: Vec<&String> = wanted.iter().filter(|w| !index.contains_key(w.as_str())).collect();
    if let Some(first) = missing.first() {
        return Err(err(
            Some(1),
            Some((*first).clone()),
            format!(
                "missing ({} column{} missing in all); expected t, xi_0..xi_{}, and A{{j}}_{{r}}_{{c}}, b{{j}}_{{r}} for {p} frame{}",
                missing.len(),
                if missing.len() == 1 { "" } else { "s" },
                d - 1,
                if p == 1 { "" } else { "s" }
            ),
        ));
    }
    for h in &headers {
        if !wanted.iter().any(|w| w == h) {
            return Err(err(Some(1), Some(h.clone()), format!("unexpected column for D = {d} and P = {p} frames (see --frames)")));
        }
    }
    let cols: Vec<usize> = wanted.iter().map(|w| index[w.as_str()]).collect();
    let nf = headers.len();
    // this row's and the last row's field ranges, and the last row's bytes
    let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(nf);
    let mut last_line: Vec<u8> = Vec::with_capacity(4096);
    let mut last_ranges: Vec<(usize, usize)> = Vec::with_capacity(nf);
    let mut vals = vec![0.0; wanted.len()];
    let (mut frame_a, mut frame_b) = (Vec::with_capacity(p * d * d), Vec::with_capacity(p * d));
    let mut demo = data.begin_demo(name);
    let mut lineno = 1;
    let mut have_frames = false;
    loop {
        let got = read_line(&mut line)?;
        if got == 0 {
            break;
        }
        lineno += 1;
        unreported += got as u64;
        if unreported >= 1 << 20 {
            progress(unreported);
            unreported = 0;
        }
        let body = trim_eol(&line);
        if body.iter().all(|c| c.is_ascii_whitespace()) {
            continue;
        }
        ranges.clear();
        let mut from = 0;
        for comma in memchr::memchr_iter(b',', body) {
            ranges.push((from, comma));
            from = comma + 1;
        }
        ranges.push((from, body.len()));
        if ranges.len() != nf {
            return Err(err(
                Some(lineno),
                None,
                format!("not a valid CSV row: found {} fields, expected {nf} as in the header", ranges.len()),
            ));
        }
        let field = |i: usize| -> &[u8] { trim_field(&body[ranges[i].0..ranges[i].1]) };
        let parse = |w: usize| -> Result<f64, DataError> { parse_field(field(cols[w]), &wanted[w], lineno, name) };
        for (w, v) in vals.iter_mut().enumerate().take(1 + d) {
            *v = parse(w)?;
        }
        // the frame fields: parsed only where their bytes differ from the last row's
        let same = have_frames && {
            let last_body = trim_eol(&last_line);
            (1 + d..wanted.len()).all(|w| {
                let (a, b) = last_ranges[cols[w]];
                field(cols[w]) == trim_field(&last_body[a..b])
            })
        };
        if same {
            demo.push_same_frames(vals[0], &vals[1..1 + d], Some(lineno))?;
        } else {
            for (w, v) in vals.iter_mut().enumerate().skip(1 + d) {
                *v = parse(w)?;
            }
            // per frame: A, then b
            frame_a.clear();
            frame_b.clear();
            for j in 0..p {
                let o = 1 + d + j * (d * d + d);
                frame_a.extend_from_slice(&vals[o..o + d * d]);
                frame_b.extend_from_slice(&vals[o + d * d..o + d * d + d]);
            }
            demo.push(vals[0], &vals[1..1 + d], &frame_a, &frame_b, Some(lineno))?;
            have_frames = true;
        }
        std::mem::swap(&mut line, &mut last_line);
        std::mem::swap(&mut ranges, &mut last_ranges);
    }
    progress(unreported);
    if demo.is_empty() {
        return Err(err(Some(2), None, "no data rows after the header".into()));
    }
    demo.finish()
}

/// The columns of a demonstration file, in the order its values are taken: t, ξ, then
/// [`frame_columns`].
pub fn demo_columns(d: usize, p: usize) -> Vec<String> {
    let mut wanted: Vec<String> = vec!["t".into()];
    wanted.extend((0..d).map(|c| format!("xi_{c}")));
    wanted.extend(frame_columns(d, p));
    wanted
}

/// The frame columns of a demonstration or frames file: each frame's A (row-major), then its b.
pub fn frame_columns(d: usize, p: usize) -> Vec<String> {
    let mut cols = Vec::with_capacity(p * (d * d + d));
    for j in 0..p {
        for r in 0..d {
            for c in 0..d {
                cols.push(format!("A{j}_{r}_{c}"));
            }
        }
        for r in 0..d {
            cols.push(format!("b{j}_{r}"));
        }
    }
    cols
}

fn trim_eol(line: &[u8]) -> &[u8] {
    let mut end = line.len();
    while end > 0 && (line[end - 1] == b'\n' || line[end - 1] == b'\r') {
        end -= 1;
    }
    &line[..end]
}

/// A field without the blanks around it and the quotes, if it is quoted.
fn trim_field(f: &[u8]) -> &[u8] {
    let f = f.trim_ascii();
    match f {
        [b'"', inner @ .., b'"'] => inner.trim_ascii(),
        _ => f,
    }
}

/// A field as a finite number, or the error naming the file, line and column.
fn parse_field(f: &[u8], column: &str, line: usize, file: &str) -> Result<f64, DataError> {
    let err = |message: String| DataError { file: file.into(), row: Some(line), column: Some(column.into()), message };
    let text = || String::from_utf8_lossy(f);
    let v: f64 = std::str::from_utf8(f).ok().and_then(|s| s.parse().ok()).ok_or_else(|| err(format!("`{}` is not a number", text())))?;
    if !v.is_finite() {
        return Err(err(format!("`{}` is not finite; expected a finite number", text())));
    }
    Ok(v)
}

/// One CSV row's `wanted` columns (at `cols`) as finite numbers, or the error naming the
/// file, line and column (what demonstration and frames files share).
pub(crate) fn row_values(
    rec: Result<csv::StringRecord, csv::Error>,
    wanted: &[String],
    cols: &[usize],
    line: usize,
    file: &str,
) -> Result<Vec<f64>, DataError> {
    let err = |column: Option<String>, message: String| DataError { file: file.into(), row: Some(line), column, message };
    let rec = rec.map_err(|e| err(None, format!("not a valid CSV row: {e}")))?;
    let mut vals = Vec::with_capacity(cols.len());
    for (w, &ci) in wanted.iter().zip(cols) {
        let s = rec.get(ci).unwrap_or("");
        let v: f64 = s.parse().map_err(|_| err(Some(w.clone()), format!("`{s}` is not a number")))?;
        if !v.is_finite() {
            return Err(err(Some(w.clone()), format!("`{s}` is not finite; expected a finite number")));
        }
        vals.push(v);
    }
    Ok(vals)
}

/// The frame of a pose for a ξ laid out as 3-D blocks (`[x]`, `[x; F]`, `[x; F; T]`):
/// A = blockdiag(R, …, R), b = [p; 0; …] (DESIGN.md, "Frames").
pub fn pose_frame(r: &[[f64; 3]; 3], p: [f64; 3], dim: usize, a: &mut [f64], b: &mut [f64]) {
    for v in a.iter_mut() {
        *v = 0.0;
    }
    for v in b.iter_mut() {
        *v = 0.0;
    }
    for blk in 0..dim / 3 {
        for rr in 0..3 {
            for cc in 0..3 {
                a[(blk * 3 + rr) * dim + blk * 3 + cc] = r[rr][cc];
            }
        }
    }
    // dimensions beyond the 3-D blocks stay untransformed
    for extra in (dim / 3) * 3..dim {
        a[extra * dim + extra] = 1.0;
    }
    b[..3.min(dim)].copy_from_slice(&p[..3.min(dim)]);
}
