//! The stiffness contract: what an estimator's KP_i must be before supple writes it into a
//! model, checked where the result crosses into supple (every estimator, built in or
//! loaded). An author calls [`check_stiffness`] in a unit test to hold an estimator to the
//! same contract the fit enforces.

/// The KUKA LWR 4+'s largest Cartesian translational stiffness, N/m (KUKA FRI's Cartesian
/// impedance range; PROTOCOLS.md): the default bound on KP_i's eigenvalues.
pub const LWR_MAX_TRANSLATIONAL_STIFFNESS: f64 = 5000.0;

/// How far KP_i may be from symmetric, relative to its largest entry: rounding in an
/// estimator's own arithmetic passes, a matrix that is not symmetric does not.
pub const SYMMETRY_TOLERANCE: f64 = 1e-6;

/// How far below zero KP_i's smallest eigenvalue may be, relative to its largest
/// eigenvalue's magnitude (the closed form below loses about √ε near repeated eigenvalues).
pub const DEFINITENESS_TOLERANCE: f64 = 1e-6;

/// A stiffness refused by the contract, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ContractError(pub String);

impl std::fmt::Display for ContractError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ContractError {}

/// Checks that `k` (3×3 row-major, N/m) is a stiffness supple can command: every entry
/// finite, symmetric within [`SYMMETRY_TOLERANCE`], positive semi-definite within
/// [`DEFINITENESS_TOLERANCE`], and no eigenvalue above `max_eigenvalue` (N/m; the arm's
/// limit, [`LWR_MAX_TRANSLATIONAL_STIFFNESS`] for the LWR). Returns `k` made exactly
/// symmetric, (K + Kᵀ)/2.
pub fn check_stiffness(k: &[f64; 9], max_eigenvalue: f64) -> Result<[f64; 9], ContractError> {
    check_finite(k)?;
    let largest = k.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (r, c) in [(0, 1), (0, 2), (1, 2)] {
        let (a, b) = (k[r * 3 + c], k[c * 3 + r]);
        if (a - b).abs() > SYMMETRY_TOLERANCE * largest {
            return Err(ContractError(format!(
                "it is not symmetric: K[{r}][{c}] = {a} but K[{c}][{r}] = {b} N/m (they may differ by {SYMMETRY_TOLERANCE} of the largest entry, {largest} N/m)"
            )));
        }
    }
    let mut s = *k;
    for (r, c) in [(0, 1), (0, 2), (1, 2)] {
        let m = 0.5 * (k[r * 3 + c] + k[c * 3 + r]);
        (s[r * 3 + c], s[c * 3 + r]) = (m, m);
    }
    let [low, _, high] = symmetric_eigenvalues(&s);
    let scale = low.abs().max(high.abs());
    if low < -DEFINITENESS_TOLERANCE * scale {
        return Err(ContractError(format!(
            "it is not positive semi-definite: its smallest eigenvalue is {low:.6} N/m (a spring that pushes away from its attractor)"
        )));
    }
    if high > max_eigenvalue {
        return Err(ContractError(format!("its largest eigenvalue, {high:.3} N/m, is above the arm's limit of {max_eigenvalue} N/m")));
    }
    Ok(s)
}

/// The contract's first clause alone: every entry of `k` finite (a loader holds an answer
/// to it before anything else reads it).
pub fn check_finite(k: &[f64; 9]) -> Result<(), ContractError> {
    match k.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(ContractError(format!("K[{}][{}] is {}; expected a finite stiffness, N/m", i / 3, i % 3, k[i]))),
        None => Ok(()),
    }
}

/// The eigenvalues of a symmetric 3×3 matrix, ascending, in closed form (O. K. Smith,
/// "Eigenvalues of a symmetric 3 × 3 matrix", Communications of the ACM 4(4), 1961):
/// three dozen flops and no iteration, where this crate has no linear algebra to lean on.
pub fn symmetric_eigenvalues(a: &[f64; 9]) -> [f64; 3] {
    let off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
    let q = (a[0] + a[4] + a[8]) / 3.0;
    let mut e = if off == 0.0 {
        [a[0], a[4], a[8]]
    } else {
        let (d0, d1, d2) = (a[0] - q, a[4] - q, a[8] - q);
        let p = ((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) / 6.0).sqrt();
        // B = (A − qI)/p; r = det(B)/2 lies in [−1, 1] but for rounding
        let (b0, b1, b2, b01, b02, b12) = (d0 / p, d1 / p, d2 / p, a[1] / p, a[2] / p, a[5] / p);
        let det = b0 * (b1 * b2 - b12 * b12) - b01 * (b01 * b2 - b12 * b02) + b02 * (b01 * b12 - b1 * b02);
        let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
        let high = q + 2.0 * p * phi.cos();
        let low = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        [low, 3.0 * q - high - low, high]
    };
    e.sort_by(f64::total_cmp);
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eigenvalues_of_a_rotated_diagonal_are_its_diagonal() {
        // R diag(100, 300, 800) Rᵀ with R a rotation of 0.7 rad about z, then 0.3 about x
        let (cz, sz, cx, sx) = (0.7f64.cos(), 0.7f64.sin(), 0.3f64.cos(), 0.3f64.sin());
        let r = [cz, -sz * cx, sz * sx, sz, cz * cx, -cz * sx, 0.0, sx, cx];
        let d = [100.0, 300.0, 800.0];
        let mut k = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                k[i * 3 + j] = (0..3).map(|m| r[i * 3 + m] * d[m] * r[j * 3 + m]).sum();
            }
        }
        let e = symmetric_eigenvalues(&k);
        for (got, want) in e.iter().zip(d) {
            assert!((got - want).abs() < 1e-9, "{e:?}");
        }
        assert_eq!(symmetric_eigenvalues(&[5.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 2.0]), [-1.0, 2.0, 5.0]);
        // a repeated eigenvalue (the acos argument at its end)
        let e = symmetric_eigenvalues(&[2.0, 1.0, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0, 2.0]);
        assert!((e[0] - 1.0).abs() < 1e-7 && (e[1] - 1.0).abs() < 1e-7 && (e[2] - 4.0).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn the_contract_refuses_what_supple_cannot_command_and_symmetrises_the_rest() {
        let wrong = [-500.0, 300.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 100.0];
        let e = check_stiffness(&wrong, LWR_MAX_TRANSLATIONAL_STIFFNESS).unwrap_err().0;
        assert!(e.contains("not symmetric: K[0][1] = 300 but K[1][0] = 0"), "{e}");
        let indefinite = [-500.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 100.0];
        let e = check_stiffness(&indefinite, 5000.0).unwrap_err().0;
        assert!(e.contains("not positive semi-definite: its smallest eigenvalue is -500"), "{e}");
        let e = check_stiffness(&[9000.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 100.0], 5000.0).unwrap_err().0;
        assert!(e.contains("largest eigenvalue, 9000.000 N/m, is above the arm's limit of 5000 N/m"), "{e}");
        let e = check_stiffness(&[1.0, f64::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], 5000.0).unwrap_err().0;
        assert!(e.contains("K[0][1] is NaN"), "{e}");
        // rounding passes, made exactly symmetric; a zero eigenvalue (Eq. 6's clip) passes
        let nearly = [800.0, 100.0 + 1e-7, 0.0, 100.0, 400.0, 0.0, 0.0, 0.0, 0.0];
        let s = check_stiffness(&nearly, 5000.0).unwrap();
        assert_eq!(s[1], s[3]);
        assert_eq!(check_stiffness(&[0.0; 9], 5000.0).unwrap(), [0.0; 9]);
    }
}
