//! The data seen from each frame, X_n,j = A_n,j⁻¹ (ξ_n − b_n,j), made chunk by chunk
//! where EM needs it instead of held for every point: P·D numbers a point (144 bytes for
//! D = 9, P = 2) would be more than ξ and the frames take (`TaskData`), and they cost
//! little to remake from each frame set's LU factors.
//!
//! The solve runs on all points of a run of equal frames at once, with the operations of
//! [`crate::linalg::lu_solve`] in its order, so every value is the one a per-point solve
//! gives, to the bit. It skips the factors that are exactly zero (and an identity frame's
//! solve altogether): subtracting 0·v changes no value, only, at most, the sign of a zero,
//! which no later step of EM can tell.

use crate::data::TaskData;
use crate::linalg::lu;

/// ξ and each frame set's factors: the frame-local data of any range of points.
pub(crate) struct LocalSource<'a> {
    pub d: usize,
    pub p: usize,
    xi: &'a [f64],
    frame_of: &'a [u32],
    frame_b: &'a [f64],
    /// Per frame set and frame: the LU factors of A (D × D) and the row order (D).
    lu: Vec<f64>,
    perm: Vec<usize>,
    /// Per frame set and frame: A is the identity (X = ξ − b, no solve).
    identity: Vec<bool>,
    /// Where the frames move at (nearly) every step, the data already hold P·D·D numbers
    /// a step for them, and the frame-local data are a small share more: then they are
    /// made once, `[(j * D + c) * N + n]`, and copied out.
    stored: Option<Vec<f64>>,
}

impl<'a> LocalSource<'a> {
    /// Factorises every frame set of `data` once, or, where the frames move at most
    /// steps, makes the frame-local data once and keeps no factors.
    pub fn new(data: &'a TaskData) -> Self {
        let (d, p, n) = (data.dim, data.frames, data.len());
        let src = |lu, perm, identity, stored| LocalSource {
            d,
            p,
            xi: &data.xi,
            frame_of: &data.frame_of,
            frame_b: &data.frame_b,
            lu,
            perm,
            identity,
            stored,
        };
        // held when they add at most half of what the data take (the fit's peak stays
        // within 1.5× its data): frames that move at most steps, whose factors would
        // take as much again as the frames themselves
        if 2 * 8 * p * d * n <= data.bytes() {
            return src(vec![], vec![], vec![], Some(data.local_flat()));
        }
        let sets = data.frame_sets();
        let mut lu_all = data.frame_a.clone();
        let mut perm = vec![0; sets * p * d];
        for f in 0..sets * p {
            lu(&mut lu_all[f * d * d..(f + 1) * d * d], d, &mut perm[f * d..(f + 1) * d])
                .expect("A checked invertible when the demonstration was added");
        }
        let identity = (0..sets * p)
            .map(|f| data.frame_a[f * d * d..(f + 1) * d * d].iter().enumerate().all(|(e, &v)| v == if e / d == e % d { 1.0 } else { 0.0 }))
            .collect();
        src(lu_all, perm, identity, None)
    }

    /// True when the frame-local data are held, not made per chunk.
    #[cfg(test)]
    pub fn is_stored(&self) -> bool {
        self.stored.is_some()
    }

    /// The frame-local data of points `start .. start + len` as the kernels read them, with
    /// their row stride: where they are held, in place (stride N); else made into `buf`
    /// (at least P·D·len values, stride `len`).
    pub fn chunk<'s>(&'s self, start: usize, len: usize, buf: &'s mut [f64]) -> (&'s [f64], usize) {
        match &self.stored {
            Some(all) => (&all[start..], self.frame_of.len()),
            None => {
                self.fill(start, len, buf);
                (&buf[..self.p * self.d * len], len)
            }
        }
    }

    /// The frame-local data of points `start .. start + len` into `out`, laid out
    /// `out[(j * D + c) * len + t]` (t counted from `start`).
    pub fn fill(&self, start: usize, len: usize, out: &mut [f64]) {
        let (d, p) = (self.d, self.p);
        let out = &mut out[..p * d * len];
        if let Some(all) = &self.stored {
            let n = self.frame_of.len();
            for (row, o) in out.chunks_mut(len).enumerate() {
                o.copy_from_slice(&all[row * n + start..row * n + start + len]);
            }
            return;
        }
        // ξ of the range by variable (one strided pass, shared by the frames)
        let mut xs = vec![0.0; d * len];
        for t in 0..len {
            let row = &self.xi[(start + t) * d..(start + t + 1) * d];
            for c in 0..d {
                xs[c * len + t] = row[c];
            }
        }
        let mut r0 = start;
        while r0 < start + len {
            // a run of points that share their frames
            let set = self.frame_of[r0] as usize;
            let mut r1 = r0 + 1;
            while r1 < start + len && self.frame_of[r1] as usize == set {
                r1 += 1;
            }
            let (t0, m) = (r0 - start, r1 - r0);
            for j in 0..p {
                let f = set * p + j;
                let lu = &self.lu[f * d * d..(f + 1) * d * d];
                let perm = &self.perm[f * d..(f + 1) * d];
                let b = &self.frame_b[f * d..(f + 1) * d];
                let x = &mut out[j * d * len..(j + 1) * d * len];
                if self.identity[f] {
                    // X = ξ − b: what the solve gives with L = U = I (its subtractions of
                    // 0·y leave every value as it is, up to the sign of a zero)
                    for c in 0..d {
                        let row = &mut x[c * len + t0..c * len + t0 + m];
                        let bc = b[c];
                        for (v, &xi) in row.iter_mut().zip(&xs[c * len + t0..c * len + t0 + m]) {
                            *v = xi - bc;
                        }
                    }
                    continue;
                }
                // forward: y_i = (ξ − b)_perm(i) − Σ_{k<i} L_ik y_k
                for i in 0..d {
                    let (done, cur) = x.split_at_mut(i * len);
                    let yi = &mut cur[t0..t0 + m];
                    let (pi, bp) = (perm[i], b[perm[i]]);
                    for (y, &xi) in yi.iter_mut().zip(&xs[pi * len + t0..pi * len + t0 + m]) {
                        *y = xi - bp;
                    }
                    for k in 0..i {
                        let lik = lu[i * d + k];
                        if lik == 0.0 {
                            // y − 0·v is y (up to the sign of a zero): a frame of 3-D
                            // rotations leaves three quarters of the factors zero
                            continue;
                        }
                        let yk = &done[k * len + t0..k * len + t0 + m];
                        for (y, &v) in yi.iter_mut().zip(yk) {
                            *y -= lik * v;
                        }
                    }
                }
                // back: x_i = (y_i − Σ_{k>i} U_ik x_k) / U_ii
                for i in (0..d).rev() {
                    let (head, after) = x.split_at_mut((i + 1) * len);
                    let xi_row = &mut head[i * len + t0..i * len + t0 + m];
                    for k in i + 1..d {
                        let uik = lu[i * d + k];
                        if uik == 0.0 {
                            continue;
                        }
                        let xk = &after[(k - i - 1) * len + t0..(k - i - 1) * len + t0 + m];
                        for (v, &w) in xi_row.iter_mut().zip(xk) {
                            *v -= uik * w;
                        }
                    }
                    let uii = lu[i * d + i];
                    for v in xi_row.iter_mut() {
                        *v /= uii;
                    }
                }
            }
            r0 = r1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs of shared frames (an identity frame among them) and, with `moving`, a
    /// demonstration whose frames move at every step; no frame is orthonormal but the
    /// identity.
    fn data(moving: bool) -> TaskData {
        let (d, p) = (4, 2);
        let mut data = TaskData::new(d, p);
        let mut x: u64 = 0x2545F4914F6CDD1D;
        let mut rnd = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for demo in 0..3 {
            let mut b = data.begin_demo(&format!("d{demo}"));
            let mut a = vec![0.0; p * d * d];
            let mut off = vec![0.0; p * d];
            for step in 0..1500 {
                // demo 0: constant frames; demo 1: frame 1 changes every 7 steps; demo 2: every step
                if step == 0 || (demo == 1 && step % 7 == 0) || (demo == 2 && moving) {
                    for (i, v) in a.iter_mut().enumerate() {
                        let (r, c) = ((i % (d * d)) / d, i % d);
                        // demo 0's frame 0 is the identity, at an offset
                        *v = if demo == 0 && i < d * d {
                            if r == c {
                                1.0
                            } else {
                                0.0
                            }
                        } else if r == c {
                            2.0 + rnd()
                        } else {
                            rnd()
                        };
                    }
                    off.iter_mut().for_each(|v| *v = rnd());
                }
                let xi: Vec<f64> = (0..d).map(|_| rnd() * 3.0).collect();
                b.push(step as f64, &xi, &a, &off, None).unwrap();
            }
            b.finish().unwrap();
        }
        data
    }

    #[test]
    fn the_chunks_are_the_per_point_solves_to_the_bit() {
        for moving in [false, true] {
            let data = data(moving);
            let (d, p, n) = (data.dim, data.frames, data.len());
            let whole = data.local();
            let src = LocalSource::new(&data);
            // shared frames are solved per chunk; frames moving at most steps are held
            assert_eq!(src.is_stored(), moving, "{} frame sets for {n} steps", data.frame_sets());
            // ranges across demonstrations and runs, of odd lengths
            for (start, len) in [(0, n), (0, 1), (1499, 3), (1700, 1024), (n - 5, 5), (3000, 777)] {
                let mut out = vec![f64::NAN; p * d * len];
                src.fill(start, len, &mut out);
                for j in 0..p {
                    for c in 0..d {
                        for t in 0..len {
                            let (got, want) = (out[(j * d + c) * len + t], whole[j][c * n + start + t]);
                            // bit for bit (an identity frame's zeros may differ in sign only)
                            assert!(
                                got.to_bits() == want.to_bits() || (got == 0.0 && want == 0.0),
                                "frame {j}, variable {c}, point {}: {got} against {want}",
                                start + t
                            );
                        }
                    }
                }
            }
        }
    }
}
