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
#[derive(Clone, Debug, Default)]
pub struct TaskData {
    /// D, the dimension of ξ.
    pub dim: usize,
    /// P, the number of frames.
    pub frames: usize,
    /// ξ, n × D row-major.
    pub xi: Vec<f64>,
    /// A, n × P × D × D row-major.
    pub a: Vec<f64>,
    /// b, n × P × D.
    pub b: Vec<f64>,
    /// Time of each step, s.
    pub t: Vec<f64>,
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
    /// A of frame j at step n.
    pub fn a_at(&self, n: usize, j: usize) -> &[f64] {
        let dd = self.dim * self.dim;
        let o = (n * self.frames + j) * dd;
        &self.a[o..o + dd]
    }
    /// b of frame j at step n.
    pub fn b_at(&self, n: usize, j: usize) -> &[f64] {
        let o = (n * self.frames + j) * self.dim;
        &self.b[o..o + self.dim]
    }

    /// Appends a demonstration; `rows` gives each step's 1-based file line for errors.
    /// Checks sizes, finiteness and that every A is invertible.
    pub fn push_demo(&mut self, name: &str, t: &[f64], xi: &[f64], a: &[f64], b: &[f64], rows: Option<&[usize]>) -> Result<(), DataError> {
        let (d, p, n) = (self.dim, self.frames, t.len());
        let err = |row: Option<usize>, column: Option<String>, message: String| DataError { file: name.into(), row, column, message };
        if xi.len() != n * d || a.len() != n * p * d * d || b.len() != n * p * d {
            return Err(err(None, None, format!("sizes do not agree with D = {d}, P = {p} and {n} time steps")));
        }
        if n == 0 {
            return Err(err(None, None, "the demonstration has no time steps".into()));
        }
        let row_of = |k: usize| rows.map(|r| r[k]);
        let mut lu_buf = vec![0.0; d * d];
        let mut perm = vec![0; d];
        for k in 0..n {
            for j in 0..p {
                lu_buf.copy_from_slice(&a[(k * p + j) * d * d..(k * p + j + 1) * d * d]);
                if lu(&mut lu_buf, d, &mut perm).is_err() {
                    return Err(err(
                        row_of(k),
                        Some(format!("A{j}_*")),
                        format!("the A of frame {j} is singular; expected an invertible D×D matrix (the data is mapped into the frame by A⁻¹(ξ − b))"),
                    ));
                }
            }
        }
        self.demos.push(Demo { name: name.into(), start: self.t.len(), len: n });
        self.t.extend_from_slice(t);
        self.xi.extend_from_slice(xi);
        self.a.extend_from_slice(a);
        self.b.extend_from_slice(b);
        Ok(())
    }

    /// The data seen from each frame, X_n,j = A_n,j⁻¹ (ξ_n − b_n,j) (a general solve: A
    /// need not be orthonormal), laid out per frame and per dimension: `out[j][c * n + i]`.
    pub fn local(&self) -> Vec<Vec<f64>> {
        let (d, p, n) = (self.dim, self.frames, self.len());
        let mut out = vec![vec![0.0; d * n]; p];
        let mut lu_buf = vec![0.0; d * d];
        let mut perm = vec![0; d];
        let mut rhs = vec![0.0; d];
        let mut x = vec![0.0; d];
        for i in 0..n {
            for (j, frame) in out.iter_mut().enumerate() {
                lu_buf.copy_from_slice(self.a_at(i, j));
                lu(&mut lu_buf, d, &mut perm).expect("A checked invertible when the demonstration was added");
                let xi = self.xi_at(i);
                let b = self.b_at(i, j);
                for c in 0..d {
                    rhs[c] = xi[c] - b[c];
                }
                lu_solve(&lu_buf, d, &perm, &rhs, &mut x);
                for c in 0..d {
                    frame[c * n + i] = x[c];
                }
            }
        }
        out
    }
}

/// Reads one CSV demonstration into `data` (whose D and P it must match; a `data` with
/// D = 0 takes D from the file's `xi_*` columns).
pub fn read_csv(path: &Path, data: &mut TaskData) -> Result<(), DataError> {
    let name = path.display().to_string();
    let err = |row: Option<usize>, column: Option<String>, message: String| DataError { file: name.clone(), row, column, message };
    let text = std::fs::read_to_string(path).map_err(|e| err(None, None, format!("cannot read: {e}")))?;
    let mut rdr = csv::ReaderBuilder::new().has_headers(true).flexible(false).trim(csv::Trim::All).from_reader(text.as_bytes());
    let headers = rdr.headers().map_err(|e| err(Some(1), None, format!("cannot read the header row: {e}")))?.clone();
    let mut index: HashMap<String, usize> = HashMap::new();
    for (i, h) in headers.iter().enumerate() {
        if let Some(first) = index.insert(h.to_string(), i) {
            return Err(err(Some(1), Some(h.into()), format!("the column appears twice (fields {} and {})", first + 1, i + 1)));
        }
    }
    // D from the highest xi_ column; gaps are reported as missing columns below
    let d = headers.iter().filter_map(|h| h.strip_prefix("xi_").and_then(|n| n.parse::<usize>().ok())).max().map_or(0, |m| m + 1);
    if d == 0 {
        return Err(err(Some(1), Some("xi_0".into()), "missing; expected columns xi_0 … xi_{D-1}".into()));
    }
    if data.dim == 0 {
        data.dim = d;
    } else if data.dim != d {
        return Err(err(Some(1), None, format!("the file has D = {d} (xi_0 … xi_{}), other demonstrations have D = {}", d - 1, data.dim)));
    }
    let p = data.frames;
    let mut wanted: Vec<String> = vec!["t".into()];
    wanted.extend((0..d).map(|c| format!("xi_{c}")));
    for j in 0..p {
        for r in 0..d {
            for c in 0..d {
                wanted.push(format!("A{j}_{r}_{c}"));
            }
        }
        for r in 0..d {
            wanted.push(format!("b{j}_{r}"));
        }
    }
    let missing: Vec<&String> = wanted.iter().filter(|w| !index.contains_key(*w)).collect();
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
    for h in headers.iter() {
        if !wanted.iter().any(|w| w == h) {
            return Err(err(Some(1), Some(h.into()), format!("unexpected column for D = {d} and P = {p} frames (see --frames)")));
        }
    }
    let cols: Vec<usize> = wanted.iter().map(|w| index[w]).collect();
    let (mut t, mut xi, mut a, mut b, mut rows) = (vec![], vec![], vec![], vec![], vec![]);
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let vals = row_values(rec, &wanted, &cols, line, &name)?;
        t.push(vals[0]);
        xi.extend_from_slice(&vals[1..1 + d]);
        let mut o = 1 + d;
        for _ in 0..p {
            a.extend_from_slice(&vals[o..o + d * d]);
            o += d * d;
            b.extend_from_slice(&vals[o..o + d]);
            o += d;
        }
        rows.push(line);
    }
    if t.is_empty() {
        return Err(err(Some(2), None, "no data rows after the header".into()));
    }
    data.push_demo(&name, &t, &xi, &a, &b, Some(&rows))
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
