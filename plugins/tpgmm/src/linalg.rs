//! Small dense linear algebra on row-major slices of runtime size, for covariances and
//! frames of any dimension D. Nothing here allocates.

/// Why a factorisation failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinalgError {
    /// A Cholesky pivot was not positive: the matrix is not positive definite.
    NotPositiveDefinite,
    /// An LU pivot was (relatively) zero: the matrix is singular.
    Singular,
}

/// Cholesky factor: `l` (n×n, lower, row-major) with L Lᵀ = A. The upper triangle of `l`
/// is set to zero.
pub fn cholesky(a: &[f64], n: usize, l: &mut [f64]) -> Result<(), LinalgError> {
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if !(s > 0.0) || !s.is_finite() {
                    return Err(LinalgError::NotPositiveDefinite);
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
        for j in i + 1..n {
            l[i * n + j] = 0.0;
        }
    }
    Ok(())
}

/// log det A from its Cholesky factor: 2 Σ log L_ii.
pub fn chol_logdet(l: &[f64], n: usize) -> f64 {
    (0..n).map(|i| l[i * n + i].ln()).sum::<f64>() * 2.0
}

/// Solves L z = b in place (forward substitution).
pub fn forward_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves Lᵀ z = b in place (back substitution with the transpose).
pub fn backward_solve_t(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// LU factorisation with partial pivoting, in place; `perm` gets the row order.
/// A pivot smaller than `1e-12 ×` the largest entry of A counts as singular.
pub fn lu(a: &mut [f64], n: usize, perm: &mut [usize]) -> Result<(), LinalgError> {
    let scale = a[..n * n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(scale > 0.0) || !scale.is_finite() {
        return Err(LinalgError::Singular);
    }
    for (i, p) in perm.iter_mut().enumerate().take(n) {
        *p = i;
    }
    for c in 0..n {
        let mut best = c;
        for r in c + 1..n {
            if a[r * n + c].abs() > a[best * n + c].abs() {
                best = r;
            }
        }
        if a[best * n + c].abs() <= 1e-12 * scale {
            return Err(LinalgError::Singular);
        }
        if best != c {
            for k in 0..n {
                a.swap(c * n + k, best * n + k);
            }
            perm.swap(c, best);
        }
        let piv = a[c * n + c];
        for r in c + 1..n {
            let f = a[r * n + c] / piv;
            a[r * n + c] = f;
            for k in c + 1..n {
                a[r * n + k] -= f * a[c * n + k];
            }
        }
    }
    Ok(())
}

/// Solves A x = b with the LU factors from [`lu`]; `x` receives the answer.
pub fn lu_solve(lu: &[f64], n: usize, perm: &[usize], b: &[f64], x: &mut [f64]) {
    for i in 0..n {
        let mut s = b[perm[i]];
        for k in 0..i {
            s -= lu[i * n + k] * x[k];
        }
        x[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= lu[i * n + k] * x[k];
        }
        x[i] = s / lu[i * n + i];
    }
}

/// The inverse of a lower-triangular L (lower-triangular too), into `out`.
pub fn lower_inverse(l: &[f64], n: usize, out: &mut [f64]) {
    for v in out[..n * n].iter_mut() {
        *v = 0.0;
    }
    for c in 0..n {
        // column c of L⁻¹: solve L x = e_c
        for i in c..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                s -= l[i * n + k] * out[k * n + c];
            }
            out[i * n + c] = s / l[i * n + i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factorisations_agree_with_their_definitions() {
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let mut l = [0.0; 9];
        cholesky(&a, 3, &mut l).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| l[i * 3 + k] * l[j * 3 + k]).sum();
                assert!((s - a[i * 3 + j]).abs() < 1e-12);
            }
        }
        let mut b = [1.0, 2.0, 3.0];
        forward_solve(&l, 3, &mut b);
        backward_solve_t(&l, 3, &mut b);
        let back: Vec<f64> = (0..3).map(|i| (0..3).map(|k| a[i * 3 + k] * b[k]).sum()).collect();
        assert!((back[0] - 1.0).abs() < 1e-12 && (back[2] - 3.0).abs() < 1e-12);
        let mut li = [0.0; 9];
        lower_inverse(&l, 3, &mut li);
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| li[i * 3 + k] * l[k * 3 + j]).sum();
                assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        assert_eq!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2, &mut [0.0; 4]), Err(LinalgError::NotPositiveDefinite));
        let mut m = [0.0, 2.0, 1.0, 1.0];
        let mut p = [0; 2];
        lu(&mut m, 2, &mut p).unwrap();
        let mut x = [0.0; 2];
        lu_solve(&m, 2, &p, &[4.0, 3.0], &mut x);
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12);
        let mut s = [1.0, 2.0, 2.0, 4.0];
        assert_eq!(lu(&mut s, 2, &mut p), Err(LinalgError::Singular));
    }
}
