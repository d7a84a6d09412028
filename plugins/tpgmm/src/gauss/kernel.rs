//! The step kernel of [`crate::gauss`]: Eqs. (1) and (2) for one D known at compile
//! time, the components L at a time (four; eight for D = 9 with K > 4).
//!
//! Every component does the same arithmetic on the same frames with its own Gaussians,
//! so the components are laid side by side in lanes (`[f64; L]` in the innermost place
//! of every array): each operation of the scalar algorithm becomes one operation on L
//! components, which the compiler turns into vector instructions (two per four lanes of
//! SSE2, one of AVX2; the step is compiled for both and picked at run time; eight lanes
//! are two AVX2 registers whose dependent chains interleave). A lane does the scalar
//! algorithm's operations in its order, so a component's results do not depend on its
//! lane or on L; the AVX2 build fuses each multiply-add (as EM's kernels do), within a
//! few ulps of the baseline's. K is padded to a multiple of L with copies of
//! the last component, whose results are dropped.
//!
//! Per frame j, shared by the components: A_j⁻¹ (3 × 3 blocks by their adjugates where A_j
//! is a pose frame, `data::pose_frame`, else Gauss-Jordan), X_j = A_j⁻¹(ξ − b_j) and
//! A_j⁻¹ b_j. Per component and frame, with P = Σ_i,j⁻¹: the activation's
//! z = L⁻¹X_j − L⁻¹µ_i,j; the precision A⁻ᵀ P A⁻¹ (by 3 × 3 block pairs for a pose frame,
//! P itself for the identity) and the information vector A⁻ᵀ(P µ + P A⁻¹ b). Then the
//! summed precision's Cholesky factor (by columns) and µ̂_i.

use super::{StepError, StepKernel};
use crate::kernels::{Arith, Fused, Plain};
use crate::linalg::{cholesky, lower_inverse};
use crate::model::TpGmm;

/// One value of each component of a lane group (L of them: 4, one AVX2 register, or 8
/// for D = 9 with K > 4, two registers whose chains interleave: `kernel_for`).
type Lanes<const L: usize> = [f64; L];

/// One lane group's Gaussians in one frame: the component c of the group in lane c.
struct GroupPair<const D: usize, const L: usize> {
    /// L⁻¹ with Σ = L Lᵀ (lower triangular).
    linv: [[Lanes<L>; D]; D],
    linv_mu: [Lanes<L>; D],
    /// P = Σ⁻¹ and P µ.
    prec: [[Lanes<L>; D]; D],
    prec_mu: [Lanes<L>; D],
    /// −½ (log det Σ + D log 2π).
    cst: Lanes<L>,
}

pub(super) struct Kernel<const D: usize, const L: usize> {
    /// AVX2 and FMA are present (the step's second compilation runs).
    avx2: bool,
    k: usize,
    p: usize,
    groups: usize,
    pairs: Vec<GroupPair<D, L>>,
    log_priors: Vec<Lanes<L>>,
    position: [usize; 3],
    has_position: bool,
    // per step, per frame
    ainv: Vec<[[f64; D]; D]>,
    identity: Vec<bool>,
    /// A is block-diagonal in 3 × 3 blocks (a pose frame): its products take the blocks.
    blocks: Vec<bool>,
    ainv_b: Vec<[f64; D]>,
    x_local: Vec<[f64; D]>,
    // per step, per group: the summed precision's factor (for Σ̂)
    chol: Vec<[[Lanes<L>; D]; D]>,
    chol_inv_diag: Vec<[Lanes<L>; D]>,
    mu_hat: Vec<f64>,
    h: Vec<f64>,
    pos_cov: Vec<f64>,
}

/// Every value finite, without an early exit, so that the check is four values to an
/// instruction (an exit at each value made it a thirteenth of the step).
#[inline(always)]
fn all_finite(v: &[f64]) -> bool {
    let mut ok = [true; 4];
    let mut chunks = v.chunks_exact(4);
    for c in &mut chunks {
        for q in 0..4 {
            ok[q] &= c[q].is_finite();
        }
    }
    chunks.remainder().iter().fold(ok.iter().all(|&o| o), |o, x| o & x.is_finite())
}

#[inline(always)]
fn lanes<const L: usize>(f: impl Fn(usize) -> f64) -> Lanes<L> {
    std::array::from_fn(f)
}

impl<const D: usize, const L: usize> Kernel<D, L> {
    pub(super) fn new(m: &TpGmm) -> Result<Self, String> {
        let (k, p) = (m.components, m.frames);
        let groups = k.div_ceil(L);
        // per (component, frame): L⁻¹, L⁻¹µ, P, Pµ, the constant
        let mut scalar = Vec::with_capacity(k * p);
        let mut l = vec![0.0; D * D];
        let mut li = vec![0.0; D * D];
        for i in 0..k {
            for j in 0..p {
                cholesky(m.sigma(i, j), D, &mut l).map_err(|_| format!("covariance {i},{j} is not positive definite"))?;
                lower_inverse(&l, D, &mut li);
                let mu = m.mu(i, j);
                let linv = |r: usize, c: usize| li[r * D + c];
                let linv_mu: Vec<f64> = (0..D).map(|r| (0..D).map(|c| linv(r, c) * mu[c]).sum()).collect();
                let prec: Vec<f64> = (0..D * D).map(|e| (0..D).map(|t| linv(t, e / D) * linv(t, e % D)).sum()).collect();
                let prec_mu: Vec<f64> = (0..D).map(|r| (0..D).map(|c| prec[r * D + c] * mu[c]).sum()).collect();
                let logdet: f64 = (0..D).map(|r| 2.0 * l[r * D + r].ln()).sum();
                scalar.push((li.clone(), linv_mu, prec, prec_mu, -0.5 * (logdet + D as f64 * 1.8378770664093453)));
            }
        }
        // lane c of group g is component min(g·4 + c, K − 1)
        let comp = |g: usize, c: usize| (g * L + c).min(k - 1);
        let mut pairs = Vec::with_capacity(groups * p);
        for g in 0..groups {
            for j in 0..p {
                let s = |c: usize| &scalar[comp(g, c) * p + j];
                pairs.push(GroupPair {
                    linv: std::array::from_fn(|r| std::array::from_fn(|cc| lanes(|c| s(c).0[r * D + cc]))),
                    linv_mu: std::array::from_fn(|r| lanes(|c| s(c).1[r])),
                    prec: std::array::from_fn(|r| std::array::from_fn(|cc| lanes(|c| s(c).2[r * D + cc]))),
                    prec_mu: std::array::from_fn(|r| lanes(|c| s(c).3[r])),
                    cst: lanes(|c| s(c).4),
                });
            }
        }
        let log_prior = |v: f64| if v > 0.0 { v.ln() } else { f64::NEG_INFINITY };
        let has_position = m.position.len() == 3;
        Ok(Kernel {
            avx2: crate::kernels::fast_path(),
            k,
            p,
            groups,
            pairs,
            log_priors: (0..groups).map(|g| lanes(|c| log_prior(m.priors[comp(g, c)]))).collect(),
            position: if has_position { [m.position[0], m.position[1], m.position[2]] } else { [0, 0, 0] },
            has_position,
            ainv: vec![[[0.0; D]; D]; p],
            identity: vec![false; p],
            blocks: vec![false; p],
            ainv_b: vec![[0.0; D]; p],
            x_local: vec![[0.0; D]; p],
            chol: vec![[[[0.0; L]; D]; D]; groups],
            chol_inv_diag: vec![[[0.0; L]; D]; groups],
            mu_hat: vec![0.0; k * D],
            h: vec![0.0; k],
            pos_cov: vec![0.0; k * 9],
        })
    }

    /// A⁻¹ of a frame that is block-diagonal in 3 × 3 blocks (D a multiple of 3 and every
    /// entry off the blocks exactly 0), each block by its adjugate; false where a block is
    /// near singular (|det| ≤ 1e-9 of its scale cubed), for the general
    /// inversion to decide.
    /// The caller has checked the zeros off the blocks.
    #[inline(always)]
    fn invert_blocks(a: &[f64], inv: &mut [[f64; D]; D]) -> bool {
        *inv = [[0.0; D]; D];
        for o in (0..D).step_by(3) {
            let m = |r: usize, c: usize| a[(o + r) * D + o + c];
            let cof = |r: usize, c: usize| {
                let (r1, r2, c1, c2) = ((r + 1) % 3, (r + 2) % 3, (c + 1) % 3, (c + 2) % 3);
                m(r1, c1) * m(r2, c2) - m(r1, c2) * m(r2, c1)
            };
            let det = m(0, 0) * cof(0, 0) + m(0, 1) * cof(0, 1) + m(0, 2) * cof(0, 2);
            let scale = (0..9).map(|e| m(e / 3, e % 3).abs()).fold(0.0, f64::max);
            if !(det.abs() > 1e-9 * scale * scale * scale) {
                return false;
            }
            let id = 1.0 / det;
            for r in 0..3 {
                for c in 0..3 {
                    // the inverse is the adjugate (the cofactors transposed) over det
                    inv[o + r][o + c] = cof(c, r) * id;
                }
            }
        }
        true
    }

    /// Gauss-Jordan inversion with partial pivoting; false if A is (relatively) singular,
    /// with the same threshold as [`crate::linalg::lu`].
    #[inline(always)]
    fn invert(a: &mut [[f64; D]; D], inv: &mut [[f64; D]; D]) -> bool {
        let mut scale = 0.0f64;
        for r in 0..D {
            for c in 0..D {
                scale = scale.max(a[r][c].abs());
                inv[r][c] = if r == c { 1.0 } else { 0.0 };
            }
        }
        if !(scale > 0.0) {
            return false;
        }
        for c in 0..D {
            let mut best = c;
            for r in c + 1..D {
                if a[r][c].abs() > a[best][c].abs() {
                    best = r;
                }
            }
            if a[best][c].abs() <= 1e-12 * scale {
                return false;
            }
            a.swap(c, best);
            inv.swap(c, best);
            let ip = 1.0 / a[c][c];
            for t in 0..D {
                a[c][t] *= ip;
                inv[c][t] *= ip;
            }
            for r in 0..D {
                if r != c {
                    let f = a[r][c];
                    if f != 0.0 {
                        for t in 0..D {
                            a[r][t] -= f * a[c][t];
                            inv[r][t] -= f * inv[c][t];
                        }
                    }
                }
            }
        }
        true
    }

    /// Λ += A⁻ᵀ P A⁻¹ and η += A⁻ᵀ (P µ + P A⁻¹ b) for one frame, every lane; by 3 × 3
    /// block pairs where A⁻¹ is block-diagonal (a third of the dense product's
    /// multiply-adds), densely otherwise. The block pairs write each entry of Λ once, so
    /// Λ need not hold the sum so far: `onto` gives it (Λ = onto + term, the bits of a
    /// copy and an add, without the 2.6 kB copy), and `fresh` says there is none (Λ =
    /// term).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn add_frame_term<A: Arith>(
        gp: &GroupPair<D, L>,
        ai: &[[f64; D]; D],
        ainv_b: &[f64; D],
        blocks: bool,
        onto: Option<&[[Lanes<L>; D]; D]>,
        fresh: bool,
        lam: &mut [[Lanes<L>; D]; D],
        eta: &mut [Lanes<L>; D],
    ) {
        if !blocks {
            // the dense product sums into Λ
            if let Some(o) = onto {
                *lam = *o;
            } else if fresh {
                *lam = [[[0.0; L]; D]; D];
            }
        }
        let put = |to: &mut Lanes<L>, from: Option<&Lanes<L>>, v: &Lanes<L>| match from {
            Some(f) => *to = lanes(|l| f[l] + v[l]),
            None if fresh => *to = *v,
            None => *to = lanes(|l| to[l] + v[l]),
        };
        if blocks {
            for ra in (0..D).step_by(3) {
                for rb in (ra..D).step_by(3) {
                    // T = P_ab B_b, then B_aᵀ T
                    let mut t = [[[0.0f64; L]; 3]; 3];
                    for r in 0..3 {
                        for c in 0..3 {
                            let (p0, p1, p2) = (&gp.prec[ra + r][rb], &gp.prec[ra + r][rb + 1], &gp.prec[ra + r][rb + 2]);
                            let (b0, b1, b2) = (ai[rb][rb + c], ai[rb + 1][rb + c], ai[rb + 2][rb + c]);
                            t[r][c] = lanes(|l| A::fma(p2[l], b2, A::fma(p1[l], b1, p0[l] * b0)));
                        }
                    }
                    for r in 0..3 {
                        for c in 0..3 {
                            let (b0, b1, b2) = (ai[ra][ra + r], ai[ra + 1][ra + r], ai[ra + 2][ra + r]);
                            let v = lanes(|l| A::fma(b2, t[2][c][l], A::fma(b1, t[1][c][l], b0 * t[0][c][l])));
                            put(&mut lam[ra + r][rb + c], onto.map(|o| &o[ra + r][rb + c]), &v);
                            if rb != ra {
                                put(&mut lam[rb + c][ra + r], onto.map(|o| &o[rb + c][ra + r]), &v);
                            }
                        }
                    }
                }
            }
        } else {
            // T = P A⁻¹, then A⁻ᵀ T
            let mut t = [[[0.0f64; L]; D]; D];
            for r in 0..D {
                for q in 0..D {
                    let pq = &gp.prec[r][q];
                    for c in 0..D {
                        let a = ai[q][c];
                        for l in 0..L {
                            t[r][c][l] = A::fma(pq[l], a, t[r][c][l]);
                        }
                    }
                }
            }
            for q in 0..D {
                for r in 0..D {
                    let a = ai[q][r];
                    for c in 0..D {
                        for l in 0..L {
                            lam[r][c][l] = A::fma(a, t[q][c][l], lam[r][c][l]);
                        }
                    }
                }
            }
        }
        let mut u = gp.prec_mu;
        for r in 0..D {
            let mut s = [0.0f64; L];
            for c in 0..D {
                // a pose frame moves the position only: A⁻¹b is 0 past its first block
                if ainv_b[c] == 0.0 {
                    continue;
                }
                for l in 0..L {
                    s[l] = A::fma(gp.prec[r][c][l], ainv_b[c], s[l]);
                }
            }
            for l in 0..L {
                u[r][l] += s[l];
            }
        }
        for r in 0..D {
            // A⁻ᵀ u, the blocks' zeros skipped where A⁻¹ has them
            let (lo, hi) = if blocks { (r / 3 * 3, r / 3 * 3 + 3) } else { (0, D) };
            for q in lo..hi {
                let a = ai[q][r];
                for l in 0..L {
                    eta[r][l] = A::fma(a, u[q][l], eta[r][l]);
                }
            }
        }
    }

    /// Every lane's Λ (held in `w`) replaced by its Cholesky factor (lower triangle; the
    /// upper is left as it was), with the reciprocals of the diagonal in `inv_diag`. By
    /// columns (right-looking: each entry gets the row form's subtractions in its order,
    /// so the same bits, with each column's trailing update independent multiply-adds);
    /// in place, so that no 9 × 9 × 4 array is copied. False where a lane's Λ is not
    /// positive definite.
    #[inline(always)]
    fn cholesky_lanes<A: Arith>(w: &mut [[Lanes<L>; D]; D], inv_diag: &mut [Lanes<L>; D]) -> bool {
        for c in 0..D {
            let s = w[c][c];
            if !s.iter().all(|v| *v > 0.0) {
                return false;
            }
            let d = lanes(|q| s[q].sqrt());
            let id = lanes(|q| 1.0 / d[q]);
            w[c][c] = d;
            inv_diag[c] = id;
            for r in c + 1..D {
                w[r][c] = lanes(|q| w[r][c][q] * id[q]);
            }
            for r in c + 1..D {
                let lrc = w[r][c];
                for t in c + 1..r + 1 {
                    let ltc = w[t][c];
                    for q in 0..L {
                        w[r][t][q] = A::fma(-lrc[q], ltc[q], w[r][t][q]);
                    }
                }
            }
        }
        true
    }

    /// Solves L Lᵀ x = v in every lane, in place.
    #[inline(always)]
    fn solve_lanes<A: Arith>(l: &[[Lanes<L>; D]; D], inv_diag: &[Lanes<L>; D], v: &mut [Lanes<L>; D]) {
        for c in 0..D {
            // forward by columns: each v[r] gets its subtractions in the row form's order
            for q in 0..L {
                v[c][q] *= inv_diag[c][q];
            }
            let vc = v[c];
            for r in c + 1..D {
                for q in 0..L {
                    v[r][q] = A::fma(-l[r][c][q], vc[q], v[r][q]);
                }
            }
        }
        for i in (0..D).rev() {
            let mut s = v[i];
            for t in i + 1..D {
                for q in 0..L {
                    s[q] = A::fma(-l[t][i][q], v[t][q], s[q]);
                }
            }
            v[i] = lanes(|q| s[q] * inv_diag[i][q]);
        }
    }

    /// L Lᵀ x = v for component `i` alone (Σ̂ on demand).
    fn solve_one(&self, i: usize, v: &mut [f64; D]) {
        let (g, q) = (i / L, i % L);
        let (l, inv) = (&self.chol[g], &self.chol_inv_diag[g]);
        for r in 0..D {
            let mut s = v[r];
            for t in 0..r {
                s -= l[r][t][q] * v[t];
            }
            v[r] = s * inv[r][q];
        }
        for r in (0..D).rev() {
            let mut s = v[r];
            for t in r + 1..D {
                s -= l[t][r][q] * v[t];
            }
            v[r] = s * inv[r][q];
        }
    }

    /// The frames' shared part: A⁻¹, X = A⁻¹(ξ − b), A⁻¹ b.
    #[inline(always)]
    fn set_frames<A: Arith>(&mut self, xi: &[f64], a: &[f64], b: &[f64]) -> Result<(), StepError> {
        let mut lu_buf = [[0.0f64; D]; D];
        for j in 0..self.p {
            let aj = &a[j * D * D..(j + 1) * D * D];
            let bj = &b[j * D..(j + 1) * D];
            let mut is_id = bj.iter().all(|&v| v == 0.0);
            // one pass: the identity, and whether every entry off the 3 × 3 blocks is 0
            let mut off_blocks = !D.is_multiple_of(3);
            for r in 0..D {
                for c in 0..D {
                    let v = aj[r * D + c];
                    lu_buf[r][c] = v;
                    is_id &= v == if r == c { 1.0 } else { 0.0 };
                    off_blocks |= r / 3 != c / 3 && v != 0.0;
                }
            }
            self.identity[j] = is_id;
            if is_id {
                self.x_local[j].copy_from_slice(xi);
                continue;
            }
            self.blocks[j] = !off_blocks && Self::invert_blocks(aj, &mut self.ainv[j]);
            if !self.blocks[j] && !Self::invert(&mut lu_buf, &mut self.ainv[j]) {
                return Err(StepError::SingularFrame(j));
            }
            let ai = &self.ainv[j];
            for r in 0..D {
                let (mut xl, mut ab) = (0.0, 0.0);
                // a block-diagonal A⁻¹'s row r is 0 outside r's block (x + 0·y is x)
                let (lo, hi) = if self.blocks[j] { (r / 3 * 3, r / 3 * 3 + 3) } else { (0, D) };
                for c in lo..hi {
                    xl = A::fma(ai[r][c], xi[c] - bj[c], xl);
                    ab = A::fma(ai[r][c], bj[c], ab);
                }
                self.x_local[j][r] = xl;
                self.ainv_b[j][r] = ab;
            }
        }
        Ok(())
    }

    /// The step compiled for AVX2 + FMA: four lanes to an instruction instead of two, and
    /// each multiply-add fused (one rounding instead of two: results within a few ulps of
    /// the baseline's, as EM's kernels).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn step_avx2(&mut self, xi: &[f64], a: &[f64], b: &[f64], position_cov: bool) -> Result<(), StepError> {
        self.step_body::<Fused>(xi, a, b, position_cov)
    }

    #[inline(always)]
    fn step_body<A: Arith>(&mut self, xi: &[f64], a: &[f64], b: &[f64], position_cov: bool) -> Result<(), StepError> {
        let (k, p) = (self.k, self.p);
        if xi.len() != D || a.len() != p * D * D || b.len() != p * D {
            return Err(StepError::Shape(format!(
                "expected ξ of {D} values and {p} frames of {}+{D} values; got {}, {} and {}",
                D * D,
                xi.len(),
                a.len(),
                b.len()
            )));
        }
        if !(all_finite(xi) & all_finite(a) & all_finite(b)) {
            return Err(StepError::NotFinite);
        }
        self.set_frames::<A>(xi, a, b)?;
        let mut best = f64::NEG_INFINITY;
        for g in 0..self.groups {
            // Λ is built where its factor will be
            let lam = &mut self.chol[g];
            let mut eta = [[0.0f64; L]; D];
            let mut logp = self.log_priors[g];
            // Λ and η start as the first identity frame's term (0 + x is x, to the bit);
            // where a pose frame follows it, that term is added as Λ is written
            let mut fresh = true;
            let mut onto: Option<&[[Lanes<L>; D]; D]> = None;
            for j in 0..p {
                let gp = &self.pairs[g * p + j];
                // the activation's z = L⁻¹X − L⁻¹µ, by columns: independent multiply-adds,
                // each z[r] summed in the row order
                let x = &self.x_local[j];
                let mut z = gp.linv_mu.map(|v| v.map(|e| -e));
                for c in 0..D {
                    let xc = x[c];
                    for r in c..D {
                        for q in 0..L {
                            z[r][q] = A::fma(gp.linv[r][c][q], xc, z[r][q]);
                        }
                    }
                }
                let mut qf = [0.0f64; L];
                for zr in &z {
                    for q in 0..L {
                        qf[q] = A::fma(zr[q], zr[q], qf[q]);
                    }
                }
                for q in 0..L {
                    logp[q] += gp.cst[q] - 0.5 * qf[q];
                }
                if self.identity[j] {
                    if fresh {
                        eta = gp.prec_mu;
                        if j + 1 < p && !self.identity[j + 1] && self.blocks[j + 1] {
                            onto = Some(&gp.prec);
                        } else {
                            *lam = gp.prec;
                        }
                    } else {
                        for r in 0..D {
                            for c in 0..D {
                                for q in 0..L {
                                    lam[r][c][q] += gp.prec[r][c][q];
                                }
                            }
                            for q in 0..L {
                                eta[r][q] += gp.prec_mu[r][q];
                            }
                        }
                    }
                } else {
                    let from = onto.take();
                    let first = fresh;
                    Self::add_frame_term::<A>(gp, &self.ainv[j], &self.ainv_b[j], self.blocks[j], from, first, lam, &mut eta);
                }
                fresh = false;
            }
            if !Self::cholesky_lanes::<A>(lam, &mut self.chol_inv_diag[g]) {
                return Err(StepError::Degenerate);
            }
            Self::solve_lanes::<A>(&self.chol[g], &self.chol_inv_diag[g], &mut eta);
            for q in 0..L.min(k - g * L) {
                let i = g * L + q;
                for r in 0..D {
                    self.mu_hat[i * D + r] = eta[r][q];
                }
                self.h[i] = logp[q];
                best = best.max(logp[q]);
            }
        }
        if !best.is_finite() {
            return Err(StepError::Degenerate);
        }
        let mut sum = 0.0;
        for v in self.h.iter_mut() {
            *v = (*v - best).exp();
            sum += *v;
        }
        for v in self.h.iter_mut() {
            *v /= sum;
        }
        if position_cov && self.has_position {
            for i in 0..k {
                for (c, &pc) in self.position.iter().enumerate() {
                    let mut e = [0.0f64; D];
                    e[pc] = 1.0;
                    self.solve_one(i, &mut e);
                    for (r, &pr) in self.position.iter().enumerate() {
                        self.pos_cov[i * 9 + r * 3 + c] = e[pr];
                    }
                }
            }
        }
        Ok(())
    }
}

impl<const D: usize, const L: usize> StepKernel for Kernel<D, L> {
    fn step(&mut self, xi: &[f64], a: &[f64], b: &[f64], position_cov: bool) -> Result<(), StepError> {
        #[cfg(target_arch = "x86_64")]
        {
            if self.avx2 {
                // SAFETY: AVX2 and FMA are present, detected when the kernel was made.
                return unsafe { self.step_avx2(xi, a, b, position_cov) };
            }
        }
        self.step_body::<Plain>(xi, a, b, position_cov)
    }
    fn mu_hat(&self) -> &[f64] {
        &self.mu_hat
    }
    fn activations(&self) -> &[f64] {
        &self.h
    }
    fn position_cov(&self) -> &[f64] {
        &self.pos_cov
    }
    fn sigma_hat(&self, i: usize) -> Vec<f64> {
        let mut out = vec![0.0; D * D];
        for c in 0..D {
            let mut e = [0.0f64; D];
            e[c] = 1.0;
            self.solve_one(i, &mut e);
            for r in 0..D {
                out[r * D + c] = e[r];
            }
        }
        out
    }
}
