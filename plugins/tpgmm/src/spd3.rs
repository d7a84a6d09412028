//! A symmetric 3 × 3 matrix's eigenvalues and a positive definite one's square root in
//! closed form, for the policy's step: its commanded stiffness K = Σ h_i KP_i needs its
//! eigenvalues checked against the limits and its damping D = 2ζ√m · K^½, and an
//! iterative eigendecomposition was an eighth of the step (BENCHMARKS.md, issue 30).
//!
//! The eigenvalues by the trigonometric solution of the characteristic cubic (Smith,
//! "Eigenvalues of a symmetric 3 × 3 matrix", Comm. ACM 4(4), 1961); the square root from
//! them by Franca's formula (Franca, "An algorithm to compute the square root of a 3 × 3
//! positive definite matrix", Computers Math. Applic. 18(5), 1989): with s_i = √λ_i,
//! I = Σ s_i, II = Σ_{i<j} s_i s_j and III = s₁s₂s₃,
//!
//!   K^½ = [I·III·Id + (I² − II) K − K²] / (I·II − III),
//!
//! a polynomial in K (Cayley–Hamilton), so no eigenvectors are needed and equal
//! eigenvalues are no special case; its denominator is (s₁+s₂)(s₁+s₃)(s₂+s₃) > 0.

use nalgebra::Matrix3;

/// The eigenvalues of a symmetric K (its lower triangle is read), largest first. Each is
/// within about 1e-14 of K's scale, but for a double (or nearly double) eigenvalue,
/// where the pair is within √ε ≈ 1.5e-8 of the scale (acos is steep there) and their
/// sum exact.
pub fn symmetric_eigenvalues(k: &Matrix3<f64>) -> [f64; 3] {
    let (a, b, c) = (k[(0, 0)], k[(1, 1)], k[(2, 2)]);
    let (d, e, f) = (k[(1, 0)], k[(2, 0)], k[(2, 1)]);
    let off = d * d + e * e + f * f;
    let q = (a + b + c) / 3.0;
    let (a, b, c) = (a - q, b - q, c - q);
    let p = ((a * a + b * b + c * c + 2.0 * off) / 6.0).sqrt();
    if p == 0.0 {
        return [q; 3];
    }
    // B = (K − qI)/p has eigenvalues 2cos(φ + 2πk/3), det B = 2cos 3φ
    let det = a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e);
    let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [largest, 3.0 * q - largest - smallest, smallest]
}

/// K^½ of a symmetric K whose eigenvalues are `lambda` (all > 0), by Franca's formula;
/// `None` where an eigenvalue is not positive and finite.
pub fn spd_sqrt(k: &Matrix3<f64>, lambda: &[f64; 3]) -> Option<Matrix3<f64>> {
    if !lambda.iter().all(|&l| l > 0.0 && l.is_finite()) {
        return None;
    }
    let [s1, s2, s3] = lambda.map(f64::sqrt);
    let i1 = s1 + s2 + s3;
    let i2 = s1 * s2 + s1 * s3 + s2 * s3;
    let i3 = s1 * s2 * s3;
    let den = (s1 + s2) * (s1 + s3) * (s2 + s3);
    let m = Matrix3::identity() * (i1 * i3) + k * (i1 * i1 - i2) - k * k;
    Some(m / den)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, SymmetricEigen, Vector3};

    /// R diag(λ) Rᵀ for a rotation about an awkward axis.
    fn with_eigenvalues(l: [f64; 3], angle: f64) -> Matrix3<f64> {
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.8, 0.52)), angle).into_inner();
        let k = r * Matrix3::from_diagonal(&Vector3::from(l)) * r.transpose();
        (k + k.transpose()) * 0.5
    }

    #[test]
    fn eigenvalues_and_square_root_agree_with_the_iterative_decomposition() {
        // spread as the policy meets them (10 to 3000 N/m), equal pairs and triples, and
        // pairs equal to a part in 10⁸
        let cases = [
            [200.0, 400.0, 1000.0],
            [10.0, 10.0, 3000.0],
            [3000.0, 3000.0, 3000.0],
            [500.0, 500.0 * (1.0 + 1e-8), 20.0],
            [10.0, 2999.0, 3000.0],
            [1e-3, 1.0, 1e3],
        ];
        for (n, l) in cases.iter().enumerate() {
            let k = with_eigenvalues(*l, 0.7 + n as f64);
            let got = symmetric_eigenvalues(&k);
            let mut want = SymmetricEigen::new(k).eigenvalues.as_slice().to_vec();
            want.sort_by(|a, b| b.partial_cmp(a).unwrap());
            let scale = l.iter().cloned().fold(0.0, f64::max);
            // a double eigenvalue is where acos is steep: the pair loses half its digits
            // (their sum keeps them), √K does not (Franca's formula is symmetric in them)
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 2e-8 * scale, "case {n}: eigenvalues {got:?}, iterative {want:?}");
            }
            let root = spd_sqrt(&k, &got).unwrap();
            let e = SymmetricEigen::new(k);
            let want = e.eigenvectors * Matrix3::from_diagonal(&e.eigenvalues.map(f64::sqrt)) * e.eigenvectors.transpose();
            let err = (root - want).abs().max();
            assert!(err <= 1e-10 * want.abs().max(), "case {n}: √K off by {err:e}");
            assert!((root * root - k).abs().max() <= 1e-10 * scale, "case {n}: (√K)² is not K");
        }
        assert_eq!(symmetric_eigenvalues(&Matrix3::from_diagonal_element(7.0)), [7.0; 3]);
        assert!(spd_sqrt(&Matrix3::zeros(), &[0.0; 3]).is_none());
        assert!(spd_sqrt(&Matrix3::identity(), &[1.0, f64::NAN, 1.0]).is_none());
    }
}
