//! The EM kernels over one chunk's frame-local data (laid out per frame and dimension:
//! `x[(j * D + c) * stride + t]` for the chunk's point t: a chunk made by
//! `LocalSource::fill`, stride its length, or the held data themselves, stride N).
//!
//! Both work on chunks of [`CHUNK`] points, so each thread's data stays in its L2 and a
//! result never depends on the thread count (partial sums are reduced in chunk order).
//! Each is compiled twice, for the baseline x86-64 (SSE2, no FMA) and for AVX2 + FMA,
//! and picked once per call by CPU detection.

/// Points per chunk (the unit of work of a thread and of the ordered reduction).
pub const CHUNK: usize = 1024;
/// Points per block inside the E-step (the block's data and solves stay in L1).
const EB: usize = 64;
/// Points per block inside the M-step (lane accumulators of one component stay in L1).
const MB: usize = 16;

/// a·b + c, fused or not, and the M-step's scatter over one sub-block.
pub(crate) trait Arith {
    fn fma(a: f64, b: f64, c: f64) -> f64;
    /// For each row r, with wcen[r] = w·cen[r] (the weighted centred data): Σ wcen[r] into
    /// `s1[r]` and Σ wcen[r]·cen[c] for c ≥ r into `s2[r][c]`, each sum over the
    /// sub-block's points in order, four lanes.
    fn scatter<const D: usize, const SB: usize>(cen: &[[f64; SB]; D], w: &[f64; SB], s1: &mut [[f64; 4]; D], s2: &mut [[[f64; 4]; D]; D]);
}
pub(crate) struct Plain;
pub(crate) struct Fused;
impl Arith for Plain {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
    #[inline(always)]
    fn scatter<const D: usize, const SB: usize>(cen: &[[f64; SB]; D], w: &[f64; SB], s1: &mut [[f64; 4]; D], s2: &mut [[[f64; 4]; D]; D]) {
        scatter_portable::<Self, D, SB>(cen, w, s1, s2)
    }
}

/// [`Arith::scatter`] with the lanes left to the compiler to vectorise.
#[inline(always)]
fn scatter_portable<A: Arith, const D: usize, const SB: usize>(
    cen: &[[f64; SB]; D],
    w: &[f64; SB],
    s1: &mut [[f64; 4]; D],
    s2: &mut [[[f64; 4]; D]; D],
) {
    for r in 0..D {
        let mut acc = [[0.0f64; 4]; D];
        let mut a1 = [0.0f64; 4];
        for g in 0..SB / 4 {
            let wr: [f64; 4] = std::array::from_fn(|u| w[g * 4 + u] * cen[r][g * 4 + u]);
            for u in 0..4 {
                a1[u] += wr[u];
            }
            // all D columns (not just c ≥ r): a constant trip count keeps the D
            // accumulators in registers, which beats skipping the lower triangle
            for c in 0..D {
                for u in 0..4 {
                    acc[c][u] = A::fma(wr[u], cen[c][g * 4 + u], acc[c][u]);
                }
            }
        }
        for u in 0..4 {
            s1[r][u] += a1[u];
        }
        for c in r..D {
            for u in 0..4 {
                s2[r][c][u] += acc[c][u];
            }
        }
    }
}

impl Arith for Fused {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
    #[inline(always)]
    fn scatter<const D: usize, const SB: usize>(cen: &[[f64; SB]; D], w: &[f64; SB], s1: &mut [[f64; 4]; D], s2: &mut [[[f64; 4]; D]; D]) {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: `Fused` runs only where AVX2 and FMA are present (`fast_path`)
            unsafe { scatter_avx2::rows::<D, SB>(cen, w, s1, s2) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        scatter_portable::<Self, D, SB>(cen, w, s1, s2)
    }
}

/// The M-step's scatter in AVX2 registers, the upper triangle only: written with the
/// intrinsics because the compiler, left to vectorise the lanes itself, spilled the
/// sums of a row that skips the lower triangle (and so the portable loop computes all D
/// columns: 81 multiply-adds and 90 loads a four points for D = 9, here 45 and 54).
/// Each sum adds the same products in the same order as the portable loop: bit for bit
/// the same sums.
#[cfg(target_arch = "x86_64")]
mod scatter_avx2 {
    use core::arch::x86_64::*;

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn rows<const D: usize, const SB: usize>(
        cen: &[[f64; SB]; D],
        w: &[f64; SB],
        s1: &mut [[f64; 4]; D],
        s2: &mut [[[f64; 4]; D]; D],
    ) {
        macro_rules! each {
            ($($r:literal)*) => { $(row::<D, SB, $r>(cen, w, s1, s2);)* };
        }
        each!(0 1 2 3 4 5 6 7 8 9 10 11);
    }

    /// Row R (nothing past D): its D − R sums a register each, the row's loop a constant
    /// trip count.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn row<const D: usize, const SB: usize, const R: usize>(
        cen: &[[f64; SB]; D],
        w: &[f64; SB],
        s1: &mut [[f64; 4]; D],
        s2: &mut [[[f64; 4]; D]; D],
    ) {
        if R >= D {
            return;
        }
        const { assert!(SB.is_multiple_of(4)) };
        let mut acc = [_mm256_setzero_pd(); D];
        let mut a1 = _mm256_setzero_pd();
        for g in 0..SB / 4 {
            // SAFETY: g·4 + 4 ≤ SB, the rows' length
            let wr = _mm256_mul_pd(_mm256_loadu_pd(w.as_ptr().add(g * 4)), _mm256_loadu_pd(cen[R].as_ptr().add(g * 4)));
            a1 = _mm256_add_pd(a1, wr);
            for c in R..D {
                acc[c] = _mm256_fmadd_pd(wr, _mm256_loadu_pd(cen[c].as_ptr().add(g * 4)), acc[c]);
            }
        }
        let add = |into: &mut [f64; 4], v: __m256d| {
            let mut lanes = [0.0f64; 4];
            _mm256_storeu_pd(lanes.as_mut_ptr(), v);
            for u in 0..4 {
                into[u] += lanes[u];
            }
        };
        add(&mut s1[R], a1);
        for c in R..D {
            add(&mut s2[R][c], acc[c]);
        }
    }
}

/// True when the AVX2 + FMA versions can run here.
#[inline]
pub(crate) fn fast_path() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// e^x for x ≤ 0, to about 1 ulp, branch-free so that loops over it vectorise:
/// x = n ln 2 + r with |r| ≤ ln2/2, e^r by its Taylor series to r¹², 2ⁿ put into the exponent bits.
/// Results below 2⁻¹⁰²² (x < −708.39) flush to 0, which a responsibility can afford.
#[inline(always)]
pub(crate) fn exp_nonpos<A: Arith>(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52: adding it rounds to an integer
    let xc = x.max(-708.0);
    let t = A::fma(xc, LOG2E, MAGIC);
    let n = t - MAGIC;
    let r = A::fma(-n, LN2_LO, A::fma(-n, LN2_HI, xc));
    let mut p = 1.0 / 479_001_600.0;
    p = A::fma(p, r, 1.0 / 39_916_800.0);
    p = A::fma(p, r, 1.0 / 3_628_800.0);
    p = A::fma(p, r, 1.0 / 362_880.0);
    p = A::fma(p, r, 1.0 / 40_320.0);
    p = A::fma(p, r, 1.0 / 5_040.0);
    p = A::fma(p, r, 1.0 / 720.0);
    p = A::fma(p, r, 1.0 / 120.0);
    p = A::fma(p, r, 1.0 / 24.0);
    p = A::fma(p, r, 1.0 / 6.0);
    p = A::fma(p, r, 0.5);
    p = A::fma(p, r, 1.0);
    p = A::fma(p, r, 1.0);
    let ni = t.to_bits().wrapping_sub(MAGIC.to_bits()) as i64;
    let scale = f64::from_bits(((ni + 1023) as u64) << 52);
    if x < -708.0 {
        0.0
    } else {
        p * scale
    }
}

/// What the E-step needs of the model, prepared per (component, frame) pair.
pub(crate) struct EModel<'a> {
    pub d: usize,
    pub p: usize,
    pub k: usize,
    pub mu: &'a [f64],
    pub chol: &'a [f64],
    pub inv_diag: &'a [f64],
    pub consts: &'a [f64],
    pub log_priors: &'a [f64],
}

/// E-step for one chunk of `ll.len()` points whose frame-local data are `x` (row stride
/// `stride`, see the module): `h[i]` (one
/// slice per component, of the chunk's length) gets the responsibilities, `ll` each
/// point's log-likelihood.
pub(crate) fn estep_chunk(s: &EModel<'_>, x: &[f64], stride: usize, h: &mut [&mut [f64]], ll: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if fast_path() {
            // SAFETY: AVX2 and FMA are present, checked just above.
            unsafe { estep_chunk_avx2(s, x, stride, h, ll) };
            return;
        }
    }
    estep_chunk_body::<Plain>(s, x, stride, h, ll)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn estep_chunk_avx2(s: &EModel<'_>, x: &[f64], stride: usize, h: &mut [&mut [f64]], ll: &mut [f64]) {
    estep_chunk_body::<Fused>(s, x, stride, h, ll)
}

#[inline(always)]
fn estep_chunk_body<A: Arith>(s: &EModel<'_>, xs: &[f64], stride: usize, h: &mut [&mut [f64]], ll: &mut [f64]) {
    let (d, p, k) = (s.d, s.p, s.k);
    let len = ll.len();
    let mut z = [0.0f64; 16 * EB];
    let mut zbig;
    let z: &mut [f64] = if d <= 16 {
        &mut z[..d * EB]
    } else {
        zbig = vec![0.0f64; d * EB];
        &mut zbig
    };
    let mut q = [0.0f64; EB];
    let mut b0 = 0;
    while b0 < len {
        let m = EB.min(len - b0);
        for i in 0..k {
            h[i][b0..b0 + m].fill(s.log_priors[i]);
        }
        for j in 0..p {
            let x = &xs[j * d * stride..];
            for i in 0..k {
                let pair = i * p + j;
                let l = &s.chol[pair * d * d..(pair + 1) * d * d];
                let inv = &s.inv_diag[pair * d..(pair + 1) * d];
                let mu = &s.mu[pair * d..(pair + 1) * d];
                let cst = s.consts[pair];
                let base = b0;
                macro_rules! fixed {
                    ($($dd:literal)*) => {
                        match d {
                            $($dd => {
                                epair_fixed::<A, $dd>(x, stride, base, l, inv, mu, cst, &mut h[i][b0..b0 + m]);
                                continue;
                            })*
                            _ => {}
                        }
                    };
                }
                fixed!(1 2 3 4 5 6 7 8 9 10 11 12);
                q[..m].fill(0.0);
                // forward substitution L z = x − µ, all points of the block at once
                for r in 0..d {
                    let (done, cur) = z.split_at_mut(r * EB);
                    let zr = &mut cur[..m];
                    let xr = &x[r * stride + b0..r * stride + b0 + m];
                    let mr = mu[r];
                    for t in 0..m {
                        zr[t] = xr[t] - mr;
                    }
                    for c in 0..r {
                        let nl = -l[r * d + c];
                        let zc = &done[c * EB..c * EB + m];
                        for t in 0..m {
                            zr[t] = A::fma(nl, zc[t], zr[t]);
                        }
                    }
                    let ir = inv[r];
                    for t in 0..m {
                        zr[t] *= ir;
                        q[t] = A::fma(zr[t], zr[t], q[t]);
                    }
                }
                let out = &mut h[i][b0..b0 + m];
                for t in 0..m {
                    out[t] = A::fma(-0.5, q[t], out[t] + cst);
                }
            }
        }
        // log-sum-exp over the components, one exp per (point, component)
        let mut mx = [f64::NEG_INFINITY; EB];
        for row in h.iter() {
            for t in 0..m {
                // a comparison, one `maxpd`, not `f64::max`, whose NaN rule took a compare
                // and a blend more (a NaN, passed over by both, makes its exp and the
                // log-likelihood NaN)
                let v = row[b0 + t];
                mx[t] = if v > mx[t] { v } else { mx[t] };
            }
        }
        let mut sum = [0.0f64; EB];
        for row in h.iter_mut() {
            let r = &mut row[b0..b0 + m];
            for t in 0..m {
                r[t] = exp_nonpos::<A>(r[t] - mx[t]);
                sum[t] += r[t];
            }
        }
        let mut inv_sum = [0.0f64; EB];
        for t in 0..m {
            inv_sum[t] = 1.0 / sum[t];
            ll[b0 + t] = mx[t] + sum[t].ln();
        }
        for row in h.iter_mut() {
            let r = &mut row[b0..b0 + m];
            for t in 0..m {
                r[t] *= inv_sum[t];
            }
        }
        b0 += m;
    }
}

/// The E-step term of one (component, frame) pair for a block of points, D known at
/// compile time: the solve L z = x − µ runs on four points at a time held in registers.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn epair_fixed<A: Arith, const D: usize>(x: &[f64], n: usize, base: usize, l: &[f64], inv: &[f64], mu: &[f64], cst: f64, out: &mut [f64]) {
    let mut nl = [[0.0f64; D]; D];
    let mut iv = [0.0f64; D];
    let mut mv = [0.0f64; D];
    for r in 0..D {
        for c in 0..r {
            nl[r][c] = -l[r * D + c];
        }
        iv[r] = inv[r];
        mv[r] = mu[r];
    }
    let m = out.len();
    // each row's block sliced once, all of length m: the loop below then indexes it
    // without a bounds check a row, and its four outputs are one vector store
    let rows: [&[f64]; D] = std::array::from_fn(|r| &x[r * n + base..r * n + base + m]);
    let mut t = 0;
    while t + 4 <= m {
        let mut z = [[0.0f64; 4]; D];
        let mut q = [0.0f64; 4];
        for r in 0..D {
            let xr: &[f64; 4] = rows[r][t..t + 4].try_into().expect("four");
            let mut zr = [xr[0] - mv[r], xr[1] - mv[r], xr[2] - mv[r], xr[3] - mv[r]];
            for c in 0..r {
                for u in 0..4 {
                    zr[u] = A::fma(nl[r][c], z[c][u], zr[u]);
                }
            }
            for u in 0..4 {
                zr[u] *= iv[r];
                q[u] = A::fma(zr[u], zr[u], q[u]);
            }
            z[r] = zr;
        }
        let o: &mut [f64; 4] = (&mut out[t..t + 4]).try_into().expect("four");
        for u in 0..4 {
            o[u] = A::fma(-0.5, q[u], o[u] + cst);
        }
        t += 4;
    }
    while t < m {
        let mut z = [0.0f64; D];
        let mut q = 0.0;
        for r in 0..D {
            let mut zr = rows[r][t] - mv[r];
            for c in 0..r {
                zr = A::fma(nl[r][c], z[c], zr);
            }
            zr *= iv[r];
            q = A::fma(zr, zr, q);
            z[r] = zr;
        }
        out[t] = A::fma(-0.5, q, out[t] + cst);
        t += 1;
    }
}

/// The M-step sums of one (component, frame) pair over a chunk, D known at compile time:
/// per sub-block of 64 points the centred data are laid out once, then the scatter's rows
/// are accumulated ([`Arith::scatter`]), a row's sums in registers.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn mpair_fixed<A: Arith, const D: usize>(x: &[f64], stride: usize, hr: &[f64], c0: &[f64], len: usize, o: &mut [f64]) {
    const SB: usize = 64;
    let mut sh = [0.0f64; D];
    sh.copy_from_slice(&c0[..D]);
    let mut s0 = [0.0f64; 4];
    let mut s1 = [[0.0f64; 4]; D];
    let mut s2 = [[[0.0f64; 4]; D]; D];
    let mut cen = [[0.0f64; SB]; D];
    let mut b0 = 0;
    while b0 < len {
        let m = SB.min(len - b0);
        // the weights and the centred data of a sub-block, zero past its end
        let mut wv = [0.0f64; SB];
        wv[..m].copy_from_slice(&hr[b0..b0 + m]);
        for c in 0..D {
            let xc = &x[c * stride + b0..c * stride + b0 + m];
            let ce = &mut cen[c];
            for t in 0..m {
                ce[t] = xc[t] - sh[c];
            }
            ce[m..].fill(0.0);
        }
        for g in 0..SB / 4 {
            for u in 0..4 {
                s0[u] += wv[g * 4 + u];
            }
        }
        A::scatter::<D, SB>(&cen, &wv, &mut s1, &mut s2);
        b0 += m;
    }
    o[0] = s0.iter().sum();
    for c in 0..D {
        o[1 + c] = s1[c].iter().sum();
    }
    let mut e = 1 + D;
    for r in 0..D {
        for c in r..D {
            o[e] = s2[r][c].iter().sum();
            e += 1;
        }
    }
}

/// Length of one pair's partial sums: Σh, Σh(x−c) (D), Σh(x−c)(x−c)ᵀ (upper, D(D+1)/2).
pub(crate) fn partial_len(d: usize) -> usize {
    1 + d + d * (d + 1) / 2
}

/// M-step sums for one chunk of `len` points, whose frame-local data are `x` with row
/// stride `stride` (see the module) and whose responsibilities are `rows[i]` (component i's, `len` values):
/// for each (component i, frame j), with the shift c = `shift[i][j]` (the previous centre,
/// so the one-pass covariance does not cancel digits), into
/// `out[(i * p + j) * partial_len(d) ..]`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn mstep_chunk(
    x: &[f64],
    stride: usize,
    rows: &[&[f64]],
    shift: &[f64],
    d: usize,
    p: usize,
    k: usize,
    len: usize,
    out: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if fast_path() {
            // SAFETY: AVX2 and FMA are present, checked just above.
            unsafe { mstep_chunk_avx2(x, stride, rows, shift, d, p, k, len, out) };
            return;
        }
    }
    mstep_chunk_body::<Plain>(x, stride, rows, shift, d, p, k, len, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn mstep_chunk_avx2(
    x: &[f64],
    stride: usize,
    rows: &[&[f64]],
    shift: &[f64],
    d: usize,
    p: usize,
    k: usize,
    len: usize,
    out: &mut [f64],
) {
    mstep_chunk_body::<Fused>(x, stride, rows, shift, d, p, k, len, out)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn mstep_chunk_body<A: Arith>(
    xs: &[f64],
    stride: usize,
    rows: &[&[f64]],
    shift: &[f64],
    d: usize,
    p: usize,
    k: usize,
    len: usize,
    out: &mut [f64],
) {
    let pl = partial_len(d);
    let mut acc = vec![0.0f64; pl * MB];
    let mut cen = vec![0.0f64; d * MB];
    let mut wcen = vec![0.0f64; d * MB];
    for j in 0..p {
        let x = &xs[j * d * stride..];
        for i in 0..k {
            let c0 = &shift[(i * p + j) * d..(i * p + j + 1) * d];
            let hr = rows[i];
            macro_rules! fixed {
                ($($dd:literal)*) => {
                    match d {
                        $($dd => {
                            mpair_fixed::<A, $dd>(x, stride, hr, c0, len, &mut out[(i * p + j) * pl..(i * p + j + 1) * pl]);
                            continue;
                        })*
                        _ => {}
                    }
                };
            }
            fixed!(1 2 3 4 5 6 7 8 9 10 11 12);
            acc.fill(0.0);
            let mut b0 = 0;
            while b0 < len {
                let m = MB.min(len - b0);
                let w = &hr[b0..b0 + m];
                {
                    let a = &mut acc[..MB];
                    for t in 0..m {
                        a[t] += w[t];
                    }
                }
                for c in 0..d {
                    let xc = &x[c * stride + b0..c * stride + b0 + m];
                    let ce = &mut cen[c * MB..c * MB + m];
                    let wc = &mut wcen[c * MB..c * MB + m];
                    let a = &mut acc[(1 + c) * MB..(1 + c) * MB + m];
                    let sc = c0[c];
                    for t in 0..m {
                        ce[t] = xc[t] - sc;
                        wc[t] = w[t] * ce[t];
                        a[t] += wc[t];
                    }
                }
                let mut e = 1 + d;
                for r in 0..d {
                    let wr = &wcen[r * MB..r * MB + m];
                    for c in r..d {
                        let cc = &cen[c * MB..c * MB + m];
                        let a = &mut acc[e * MB..e * MB + m];
                        for t in 0..m {
                            a[t] = A::fma(wr[t], cc[t], a[t]);
                        }
                        e += 1;
                    }
                }
                b0 += m;
            }
            let o = &mut out[(i * p + j) * pl..(i * p + j + 1) * pl];
            for e in 0..pl {
                o[e] = acc[e * MB..(e + 1) * MB].iter().sum();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scatter_in_avx2_registers_is_the_portable_loop_s_bit_for_bit() {
        if !fast_path() {
            eprintln!("skipped: no AVX2 + FMA here");
            return;
        }
        fn both<const D: usize>() {
            const SB: usize = 64;
            // values of many magnitudes and signs, and the zero padding of a short block
            let mut seed = 0x9e37_79b9_7f4a_7c15u64;
            let mut next = || {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            let mut cen = [[0.0f64; SB]; D];
            let mut w = [0.0f64; SB];
            for t in 0..SB - 5 {
                w[t] = next() + 0.5;
                for c in 0..D {
                    cen[c][t] = next() * 10f64.powi((c % 5) as i32 - 2);
                }
            }
            let (mut s1a, mut s2a) = ([[0.25f64; 4]; D], [[[0.5f64; 4]; D]; D]);
            let (mut s1b, mut s2b) = (s1a, s2a);
            Fused::scatter::<D, SB>(&cen, &w, &mut s1a, &mut s2a);
            scatter_portable::<Fused, D, SB>(&cen, &w, &mut s1b, &mut s2b);
            let bits = |v: &[[f64; 4]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&s1a), bits(&s1b), "D = {D}: the first moments");
            for r in 0..D {
                // the lower triangle is not summed by either
                assert_eq!(bits(&s2a[r][r..]), bits(&s2b[r][r..]), "D = {D}: row {r} of the scatter");
            }
        }
        both::<1>();
        both::<2>();
        both::<5>();
        both::<9>();
        both::<12>();
    }

    #[test]
    fn fast_exp_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = 0.0;
        while x > -708.0 {
            for e in [exp_nonpos::<Plain>(x), exp_nonpos::<Fused>(x)] {
                let want = x.exp();
                worst = worst.max(((e - want) / want).abs());
            }
            x -= 0.0137;
        }
        assert!(worst < 4e-16, "relative error {worst}");
        assert_eq!(exp_nonpos::<Plain>(0.0), 1.0);
        assert_eq!(exp_nonpos::<Plain>(-800.0), 0.0);
        assert_eq!(exp_nonpos::<Plain>(f64::NEG_INFINITY), 0.0);
    }
}
