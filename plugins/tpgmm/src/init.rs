//! Where EM starts (Rozo et al. 2013, "task-parameterized k-means"): hard labels from one
//! k-means clustering of the stacked frame-local data with each variable in units of its
//! own spread (ξ mixes m, N and N·m; raw distances let the forces alone decide), or
//! equal-width bins along t, turned into a first model by the M-step of 0/1
//! responsibilities.

use crate::data::TaskData;
use crate::em_state::Em;
use crate::kernels::CHUNK;
use crate::model::TpGmm;
use rand::{Rng, SeedableRng};

/// The model that the hard assignment `labels` gives: a mean and a covariance per
/// cluster and frame (the M-step of 0/1 responsibilities), from which EM starts.
pub(crate) fn model_from_labels(em: &mut Em<'_>, data: &TaskData, labels: &[usize], k: usize, reg: f64) -> TpGmm {
    let (d, p, n) = (data.dim, data.frames, data.len());
    let (vars, frames, pos) = TpGmm::default_names(d, p);
    let mut m = TpGmm {
        dim: d,
        frames: p,
        components: k,
        priors: vec![0.0; k],
        mu: vec![0.0; k * p * d],
        sigma: vec![0.0; k * p * d * d],
        variables: vars,
        frame_names: frames,
        position: pos,
        stiffness: None,
        training: None,
    };
    for i in 0..k {
        for j in 0..p {
            for r in 0..d {
                m.sigma[(i * p + j) * d * d + r * d + r] = reg.max(1e-12);
            }
        }
    }
    // the M-step of hard responsibilities: a mean and a covariance per cluster
    for (i, row) in em.h.chunks_mut(n).enumerate() {
        for (t, v) in row.iter_mut().enumerate() {
            *v = if labels[t] == i { 1.0 } else { 0.0 };
        }
    }
    em.m_step(&mut m, reg);
    // the shifted one-pass covariance is exact only near the shift: once more from the means
    em.m_step(&mut m, reg);
    m
}

/// Calls `f(i, x_i)` for every point in order, x_i its stacked frame-local data (P·D,
/// frame-major) times `scale`, made a chunk at a time.
fn for_each_point(em: &Em<'_>, scale: &[f64], chunk: &mut [f64], mut f: impl FnMut(usize, &[f64])) {
    let (dim, n) = (em.d * em.p, em.n);
    let mut x = vec![0.0; dim];
    let mut start = 0;
    while start < n {
        let len = CHUNK.min(n - start);
        em.src.fill(start, len, chunk);
        for t in 0..len {
            for e in 0..dim {
                x[e] = chunk[e * len + t] * scale[e];
            }
            f(start + t, &x);
        }
        start += len;
    }
}

/// Task-parameterized k-means labels: one clustering of the stacked frame-local data, each
/// variable standardised.
pub(crate) fn kmeans_labels(em: &Em<'_>, k: usize, seed: u64, stop: &crate::StopSignal) -> Vec<usize> {
    let (d, p, n) = (em.d, em.p, em.n);
    let dim = d * p;
    let mut chunk = vec![0.0; dim * CHUNK];
    // Each variable in units of its own spread: ξ mixes metres, newtons and newton-metres,
    // and raw distances would let the variable with the largest numbers alone decide.
    // (Sums in point order, as one pass over a column would make them.)
    let ones = vec![1.0; dim];
    let mut sum = vec![0.0; dim];
    for_each_point(em, &ones, &mut chunk, |_, x| {
        for e in 0..dim {
            sum[e] += x[e];
        }
    });
    let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
    let mut sq = vec![0.0; dim];
    for_each_point(em, &ones, &mut chunk, |_, x| {
        for e in 0..dim {
            sq[e] += (x[e] - mean[e]) * (x[e] - mean[e]);
        }
    });
    let scale: Vec<f64> = sq.iter().map(|s| (s / n as f64).sqrt()).map(|sd| if sd > 1e-12 { 1.0 / sd } else { 1.0 }).collect();
    // one point, scaled
    let point = |i: usize, out: &mut [f64]| {
        let mut one = vec![0.0; dim];
        em.src.fill(i, 1, &mut one);
        for e in 0..dim {
            out[e] = one[e] * scale[e];
        }
    };
    let dist2 = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut centres = vec![0.0; k * dim];
    // k-means++ seeding
    let first = rng.random_range(0..n);
    point(first, &mut centres[..dim]);
    let mut best = vec![f64::INFINITY; n];
    for c in 1..k {
        let prev = centres[(c - 1) * dim..c * dim].to_vec();
        let mut total = 0.0;
        for_each_point(em, &scale, &mut chunk, |i, x| {
            best[i] = best[i].min(dist2(x, &prev));
            total += best[i];
        });
        let pick = if total > 0.0 {
            let mut r = rng.random::<f64>() * total;
            let mut idx = n - 1;
            for (i, &b) in best.iter().enumerate() {
                r -= b;
                if r <= 0.0 {
                    idx = i;
                    break;
                }
            }
            idx
        } else {
            rng.random_range(0..n)
        };
        point(pick, &mut centres[c * dim..(c + 1) * dim]);
    }
    // Lloyd iterations
    let mut labels = vec![usize::MAX; n];
    let mut sums = vec![0.0; k * dim];
    let mut counts = vec![0usize; k];
    for _ in 0..100 {
        // a stopped fit needs no labels (the caller looks at the signal next)
        if stop.raised() {
            break;
        }
        let mut changed = false;
        for_each_point(em, &scale, &mut chunk, |i, x| {
            let mut bi = 0;
            let mut bd = f64::INFINITY;
            for c in 0..k {
                let dd = dist2(x, &centres[c * dim..(c + 1) * dim]);
                if dd < bd {
                    bd = dd;
                    bi = c;
                }
            }
            if labels[i] != bi {
                labels[i] = bi;
                changed = true;
            }
        });
        if !changed {
            break;
        }
        sums.fill(0.0);
        counts.fill(0);
        for_each_point(em, &scale, &mut chunk, |i, x| {
            let lab = labels[i];
            counts[lab] += 1;
            for e in 0..dim {
                sums[lab * dim + e] += x[e];
            }
        });
        for c in 0..k {
            if counts[c] == 0 {
                // an empty cluster takes the point farthest from its centre
                let mut far = 0;
                let mut fd = -1.0;
                for_each_point(em, &scale, &mut chunk, |i, x| {
                    let lab = labels[i];
                    let dd = dist2(x, &centres[lab * dim..(lab + 1) * dim]);
                    if dd > fd {
                        fd = dd;
                        far = i;
                    }
                });
                point(far, &mut centres[c * dim..(c + 1) * dim]);
            } else {
                for e in 0..dim {
                    centres[c * dim + e] = sums[c * dim + e] / counts[c] as f64;
                }
            }
        }
    }
    labels
}

/// Equal-width bins along t.
pub(crate) fn time_labels(data: &TaskData, k: usize) -> Vec<usize> {
    let (lo, hi) = data.t.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| (a.min(t), b.max(t)));
    let w = (hi - lo) / k as f64;
    data.t.iter().map(|&t| if w > 0.0 { (((t - lo) / w) as usize).min(k - 1) } else { 0 }).collect()
}
