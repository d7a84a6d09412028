//! FRI's Cartesian impedance, for a full stiffness matrix: FRI's Cartesian stiffness is
//! diagonal in the commanded frame, so a symmetric K = V diag(λ) Vᵀ is commanded with its
//! eigenbasis V as that frame and its eigenvalues λ as the diagonal (PROTOCOLS.md, "Quirks").
//! Damping goes over FRI normalised: the KRC's d in 0..1 along an axis means D = 2 d √(k Λ)
//! there, Λ the tool's inertia along it (the damping ratio's convention; KUKA does not
//! publish its exact formula, and the simulated KRC and the sink use this one both).

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3};

/// The KRC's Jacobian or the model's, 6×7, model row order (linear rows, then angular).
pub type Jac = SMatrix<f64, 6, 7>;
/// A joint-space matrix.
pub type Mat7 = SMatrix<f64, 7, 7>;

/// The LWR's Cartesian stiffness limits: N/m along an axis, N·m/rad about one (PROTOCOLS.md).
pub const MAX_TRANSLATIONAL_STIFFNESS: f64 = 5000.0;
/// See [`MAX_TRANSLATIONAL_STIFFNESS`].
pub const MAX_ROTATIONAL_STIFFNESS: f64 = 300.0;

/// The tool's operational-space inertia Λ = (J M⁻¹ Jᵀ)⁻¹ (Khatib 1987), or `None` at a
/// singular configuration or with a mass matrix that is not positive definite.
pub fn operational_inertia(j: &Jac, m: &Mat7) -> Option<Matrix6<f64>> {
    let minv_jt = m.cholesky()?.solve(&j.transpose());
    (j * minv_jt).try_inverse()
}

/// The translational inertia along each axis of the frame `r` (the diagonal of Rᵀ Λ_tt R),
/// kg; 0 where Λ is unknown.
pub fn inertia_along(lambda: Option<&Matrix6<f64>>, r: &Matrix3<f64>) -> Vector3<f64> {
    axes_diagonal(lambda, r, 0)
}

/// The rotational inertia about each axis of the frame `r` (the diagonal of Rᵀ Λ_rr R),
/// kg·m²; 0 where Λ is unknown.
pub fn inertia_about(lambda: Option<&Matrix6<f64>>, r: &Matrix3<f64>) -> Vector3<f64> {
    axes_diagonal(lambda, r, 3)
}

/// The diagonal of Rᵀ B R for the 3×3 block B of Λ at (`at`, `at`), each ≥ 0.
fn axes_diagonal(lambda: Option<&Matrix6<f64>>, r: &Matrix3<f64>, at: usize) -> Vector3<f64> {
    match lambda {
        Some(l) => {
            let block: Matrix3<f64> = l.fixed_view::<3, 3>(at, at).into_owned();
            let a = r.transpose() * block * r;
            Vector3::new(a[(0, 0)], a[(1, 1)], a[(2, 2)]).map(|v| v.max(0.0))
        }
        None => Vector3::zeros(),
    }
}

/// The damping, N·s/m, of a normalised damping `d` at stiffness `k` and inertia `mass`.
pub fn damping_of(d: f64, k: f64, mass: f64) -> f64 {
    d * 2.0 * (k.max(0.0) * mass.max(0.0)).sqrt()
}

/// The eigenbasis of a symmetric 3×3 stiffness (supple-stiffness's, where the scene's
/// ellipsoid takes it too).
pub use supple_stiffness::eigenbasis;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn eigenbasis_rebuilds_the_stiffness_with_a_proper_rotation() {
        let r = Rotation3::from_euler_angles(0.3, -0.7, 1.1);
        let k = r.matrix() * Matrix3::from_diagonal(&Vector3::new(2000.0, 300.0, 900.0)) * r.matrix().transpose();
        let (v, l) = eigenbasis(&k);
        assert!((v.matrix().determinant() - 1.0).abs() < 1e-9);
        let back = v.matrix() * Matrix3::from_diagonal(&l) * v.matrix().transpose();
        assert!((back - k).norm() < 1e-6 * k.norm(), "{back} against {k}");
        let mut sorted: Vec<f64> = l.iter().copied().collect();
        sorted.sort_by(f64::total_cmp);
        assert!((sorted[0] - 300.0).abs() < 1e-6 && (sorted[2] - 2000.0).abs() < 1e-6);
    }

    #[test]
    fn a_repeated_eigenvalue_and_a_zero_one_still_give_a_rotation() {
        for k in [Matrix3::identity() * 500.0, Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 800.0)), Matrix3::zeros()] {
            let (v, l) = eigenbasis(&k);
            assert!((v.matrix().determinant() - 1.0).abs() < 1e-9);
            assert!(l.iter().all(|x| *x >= 0.0));
            let back = v.matrix() * Matrix3::from_diagonal(&l) * v.matrix().transpose();
            assert!((back - k).norm() < 1e-9 * (1.0 + k.norm()));
        }
    }

    #[test]
    fn damping_is_the_damping_ratio_convention() {
        // d = 1: critical damping of a 2 kg mass on 800 N/m, 2 √(k m) = 80 N·s/m
        assert!((damping_of(1.0, 800.0, 2.0) - 80.0).abs() < 1e-12);
        assert_eq!(damping_of(0.7, 0.0, 2.0), 0.0);
    }
}
