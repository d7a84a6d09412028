//! The EM state over one data set and its two steps (Rozo et al. 2013, Eqs. 2-3), apart
//! from the fit that drives them (`em.rs`) so that the initialisations (`init.rs`), which
//! also work on this state, and the fit both build on it.

use crate::data::TaskData;
use crate::kernels::{estep_chunk, mstep_chunk, partial_len, EModel, CHUNK};
use crate::linalg::{chol_logdet, cholesky};
use crate::local::LocalSource;
use crate::model::TpGmm;

const LN_2PI: f64 = 1.8378770664093453;

/// Why a fit failed.
#[derive(Clone, Debug, PartialEq)]
pub struct FitError(pub String);

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FitError {}

/// One chunk of the data for the E-step: its first index, its slice of every component's
/// row of h, its slice of the log-likelihoods, and where its M-step sums go (when the
/// pass makes them).
type ChunkRows<'a> = (usize, Vec<&'a mut [f64]>, &'a mut [f64], Option<&'a mut [f64]>);

/// The EM state over one data set: where its frame-local data come from, and reusable
/// buffers. The frame-local data are made chunk by chunk in each step
/// (from each frame set's LU factors), so EM holds the responsibilities and little else.
pub struct Em<'a> {
    pub(crate) d: usize,
    pub(crate) p: usize,
    k: usize,
    pub(crate) n: usize,
    pub(crate) src: LocalSource<'a>,
    /// log π_i + Σ_j log N(...), `[i * n + idx]`; then h (the initialisation writes its
    /// hard labels here before the first M-step).
    pub(crate) h: Vec<f64>,
    ll: Vec<f64>,
    chol: Vec<f64>,
    inv_diag: Vec<f64>,
    consts: Vec<f64>,
    threads: usize,
    /// The centres the last pass shifted its sums by, and its sums per chunk.
    shift: Vec<f64>,
    partials: Vec<f64>,
}

impl<'a> Em<'a> {
    /// Prepares EM over `data` (each frame set factorised once).
    pub fn new(data: &'a TaskData, k: usize, threads: usize) -> Self {
        let (d, p, n) = (data.dim, data.frames, data.len());
        let threads = if threads == 0 { std::thread::available_parallelism().map(|t| t.get()).unwrap_or(1) } else { threads };
        Em {
            d,
            p,
            k,
            n,
            src: LocalSource::new(data),
            h: vec![0.0; k * n],
            ll: vec![0.0; n],
            chol: vec![0.0; k * p * d * d],
            inv_diag: vec![0.0; k * p * d],
            consts: vec![0.0; k * p],
            threads: threads.max(1),
            shift: vec![],
            partials: vec![],
        }
    }

    /// The frame-local data of points `start .. start + len`, `out[(j * D + c) * len + t]`
    /// (P·D·len values).
    pub fn local_range(&self, start: usize, len: usize, out: &mut [f64]) {
        self.src.fill(start, len, out)
    }

    /// E-step: responsibilities into the internal buffer; returns the mean log-likelihood.
    pub fn e_step(&mut self, m: &TpGmm) -> Result<f64, FitError> {
        self.pass(m, false)
    }

    /// The E-step and, in the same pass over the data (each chunk's frame-local data and
    /// responsibilities still in cache), the M-step's sums of the responsibilities it
    /// makes; [`Em::m_step_from_sums`] then finishes the M-step. The same values, to the
    /// bit, as [`Em::e_step`] then [`Em::m_step`]: the same kernels on the same chunks,
    /// reduced in the same order.
    pub fn e_step_with_sums(&mut self, m: &TpGmm) -> Result<f64, FitError> {
        self.pass(m, true)
    }

    fn pass(&mut self, m: &TpGmm, sums: bool) -> Result<f64, FitError> {
        let (d, p, k, n) = (self.d, self.p, self.k, self.n);
        for i in 0..k {
            for j in 0..p {
                let pair = i * p + j;
                let l = &mut self.chol[pair * d * d..(pair + 1) * d * d];
                cholesky(m.sigma(i, j), d, l)
                    .map_err(|_| FitError(format!("the covariance of component {i} in frame {j} is not positive definite; raise --reg")))?;
                for r in 0..d {
                    self.inv_diag[pair * d + r] = 1.0 / l[r * d + r];
                }
                self.consts[pair] = -0.5 * (chol_logdet(l, d) + d as f64 * LN_2PI);
            }
        }
        let log_priors: Vec<f64> = m.priors.iter().map(|&v| if v > 0.0 { v.ln() } else { f64::NEG_INFINITY }).collect();
        let model =
            EModel { d, p, k, mu: &m.mu, chol: &self.chol, inv_diag: &self.inv_diag, consts: &self.consts, log_priors: &log_priors };
        let pl = partial_len(d);
        let nc = n.div_ceil(CHUNK);
        if sums {
            self.shift.clone_from(&m.mu);
        }
        self.partials.resize(if sums { nc * k * p * pl } else { 0 }, 0.0);
        // Per chunk: its slice of every component's row of h, of ll, and of the sums.
        let mut parts: Vec<ChunkRows<'_>> = Vec::with_capacity(nc);
        let mut rows: Vec<std::slice::ChunksMut<'_, f64>> = self.h.chunks_mut(n).map(|r| r.chunks_mut(CHUNK)).collect();
        let mut outs = self.partials.chunks_mut(k * p * pl);
        for (c, llc) in self.ll.chunks_mut(CHUNK).enumerate() {
            let hs: Vec<&mut [f64]> = rows.iter_mut().map(|r| r.next().expect("same chunking")).collect();
            parts.push((c * CHUNK, hs, llc, outs.next()));
        }
        let t = self.threads.min(nc).max(1);
        let (src, shift) = (&self.src, &self.shift);
        // each thread's chunk of frame-local data, made once per chunk
        let run = |g: &mut dyn Iterator<Item = ChunkRows<'_>>| {
            let mut x = vec![0.0; p * d * CHUNK];
            for (start, mut hs, llc, out) in g {
                let len = llc.len();
                let (xc, stride) = src.chunk(start, len, &mut x);
                estep_chunk(&model, xc, stride, &mut hs, llc);
                if let Some(out) = out {
                    let hr: Vec<&[f64]> = hs.iter().map(|h| &**h).collect();
                    mstep_chunk(xc, stride, &hr, shift, d, p, k, len, out);
                }
            }
        };
        run_shared(parts, t, &run);
        // summed in index order, so the value does not depend on the thread count
        let total: f64 = self.ll.iter().sum();
        if !total.is_finite() {
            return Err(FitError("the log-likelihood is not finite (a component collapsed); raise --reg".into()));
        }
        Ok(total / n as f64)
    }

    /// M-step from the responsibilities of the last E-step, into `m`.
    pub fn m_step(&self, m: &mut TpGmm, reg: f64) {
        let (d, p, k, n) = (self.d, self.p, self.k, self.n);
        let pl = partial_len(d);
        let nc = n.div_ceil(CHUNK);
        let shift = m.mu.clone();
        let mut partials = vec![0.0f64; nc * k * p * pl];
        let t = self.threads.min(nc).max(1);
        // per chunk: its first point and where its partial sums go
        let parts: Vec<(usize, &mut [f64])> = partials.chunks_mut(k * p * pl).enumerate().map(|(c, o)| (c * CHUNK, o)).collect();
        // the chunks a thread takes, with one buffer of frame-local data
        let work = |g: &mut dyn Iterator<Item = (usize, &mut [f64])>| {
            let mut x = vec![0.0; p * d * CHUNK];
            for (start, out) in g {
                let len = CHUNK.min(n - start);
                let (xc, stride) = self.src.chunk(start, len, &mut x);
                let hr: Vec<&[f64]> = (0..k).map(|i| &self.h[i * n + start..i * n + start + len]).collect();
                mstep_chunk(xc, stride, &hr, &shift, d, p, k, len, out);
            }
        };
        run_shared(parts, t, &work);
        finish_m_step(&partials, &shift, d, p, k, m, reg);
    }

    /// The M-step from the sums [`Em::e_step_with_sums`] made, into `m` (the model that
    /// E-step ran on).
    ///
    /// # Panics
    ///
    /// Where the last pass made no sums (no [`Em::e_step_with_sums`] since the last
    /// [`Em::e_step`]): a caller's mistake, not the data's.
    pub fn m_step_from_sums(&self, m: &mut TpGmm, reg: f64) {
        assert!(!self.partials.is_empty(), "m_step_from_sums after an e_step_with_sums");
        finish_m_step(&self.partials, &self.shift, self.d, self.p, self.k, m, reg);
    }

    /// The responsibilities of the last E-step, `[i * N + n]`.
    pub fn responsibilities(&self) -> &[f64] {
        &self.h
    }
}

/// The chunks' sums reduced in chunk order, then Eq. (3) into `m`.
fn finish_m_step(partials: &[f64], shift: &[f64], d: usize, p: usize, k: usize, m: &mut TpGmm, reg: f64) {
    let pl = partial_len(d);
    let mut sums = vec![0.0f64; k * p * pl];
    for chunk in partials.chunks(k * p * pl) {
        for (a, b) in sums.iter_mut().zip(chunk) {
            *a += b;
        }
    }
    let nk: Vec<f64> = (0..k).map(|i| sums[(i * p) * pl]).collect();
    let total: f64 = nk.iter().sum();
    for i in 0..k {
        m.priors[i] = nk[i] / total;
        if nk[i] <= 1e-12 {
            // an empty component keeps its Gaussians; its prior goes to zero
            continue;
        }
        for j in 0..p {
            let sm = &sums[(i * p + j) * pl..(i * p + j + 1) * pl];
            let w = sm[0];
            let mo = (i * p + j) * d;
            let so = (i * p + j) * d * d;
            let mean: Vec<f64> = (0..d).map(|c| sm[1 + c] / w).collect();
            let mut e = 1 + d;
            for r in 0..d {
                for c in r..d {
                    let v = sm[e] / w - mean[r] * mean[c];
                    m.sigma[so + r * d + c] = v;
                    m.sigma[so + c * d + r] = v;
                    e += 1;
                }
                m.sigma[so + r * d + r] += reg;
            }
            for c in 0..d {
                m.mu[mo + c] = shift[mo + c] + mean[c];
            }
        }
    }
}

/// Runs `run` on `t` threads (the calling thread one of them, alone when `t` is 1), each
/// taking the next chunk in order until none is left. Taken so, not split in fixed
/// halves: on a shared machine one core is often slower than the other, and a fixed half
/// made the whole pass wait for it (with a busy loop on the second core, an iteration's
/// median 6.0 ms in halves, 5.0 ms taken in turn; BENCHMARKS.md, session 35). Each chunk
/// writes only its own rows and sums, so no value depends on which thread took it.
fn run_shared<T: Send>(parts: Vec<T>, t: usize, run: &(dyn Fn(&mut dyn Iterator<Item = T>) + Sync)) {
    if t == 1 {
        run(&mut parts.into_iter());
        return;
    }
    let queue = std::sync::Mutex::new(parts.into_iter());
    // a thread that panicked holding the lock leaves the queue whole: the scope
    // re-raises its panic once the others are done
    let next = || queue.lock().unwrap_or_else(|e| e.into_inner()).next();
    std::thread::scope(|s| {
        for _ in 1..t {
            s.spawn(|| run(&mut std::iter::from_fn(next)));
        }
        run(&mut std::iter::from_fn(next));
    });
}
