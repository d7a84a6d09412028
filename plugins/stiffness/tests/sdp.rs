//! The convex estimate (Rozo et al. 2016) on synthetic springs of known stiffness: where
//! the unconstrained optimum is above k_min it agrees with WLS + Higham; a direction the
//! offsets never excite gets k_min; the bounds hold; the KKT conditions of the
//! semidefinite problem hold at the solution, checked from the gradient written out here.

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use supple_plugin_api::{ComponentData, Params, Role};
use supple_stiffness::sdp::{sdp, Moments, Objective, SdpOptions};
use supple_stiffness::{mat3, wls_higham};

struct Springs {
    offsets: Vec<[f64; 3]>,
    forces: Vec<[f64; 3]>,
    weights: Vec<f64>,
    covariances: Vec<[f64; 9]>,
}

impl Springs {
    /// F = K d + ε with d ~ N(0, σ_d² diag(excite)), ε ~ N(0, noise² I), weights in (0, 1].
    fn new(k: &Matrix3<f64>, n: usize, excite: Vector3<f64>, noise: f64, seed: u64) -> Springs {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let off = Normal::new(0.0, 0.02).unwrap();
        let eps = Normal::new(0.0, noise.max(1e-300)).unwrap();
        let mut s = Springs { offsets: vec![], forces: vec![], weights: vec![], covariances: vec![[0.0; 9]; n] };
        for i in 0..n {
            let d = Vector3::from_fn(|r, _| off.sample(&mut rng) * excite[r]);
            let f = k * d + Vector3::from_fn(|_, _| if noise > 0.0 { eps.sample(&mut rng) } else { 0.0 });
            s.offsets.push([d.x, d.y, d.z]);
            s.forces.push([f.x, f.y, f.z]);
            s.weights.push(0.2 + 0.8 * ((i * 7919) % 101) as f64 / 100.0);
        }
        s
    }
    fn data(&self) -> ComponentData<'_> {
        ComponentData { offsets: &self.offsets, forces: &self.forces, weights: &self.weights, covariances: &self.covariances }
    }
}

fn spring(eig: [f64; 3]) -> Matrix3<f64> {
    let r = Rotation3::from_euler_angles(0.3, -0.5, 1.1);
    r * Matrix3::from_diagonal(&Vector3::from(eig)) * r.transpose()
}

fn eigenvalues(k: &Matrix3<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = SymmetricEigen::new(*k).eigenvalues.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The KKT conditions of min ½‖(K X̃ − Y)W‖²_F s.t. k_min I ⪯ K ⪯ k_max I, from the
/// gradient G = ½(Sdd K + K Sdd) − sym(Sdf): G = Λ₁ − Λ₂ with Λ₁ ⪰ 0 on K − k_min I's
/// null space and Λ₂ ⪰ 0 on k_max I − K's. Checked without the solver's duals: G's
/// eigen-decomposition is split by K's, and the residuals are relative to ‖Sdd‖‖K‖.
fn kkt_residual(m: &Moments, k: &Matrix3<f64>, k_min: f64, k_max: Option<f64>) -> f64 {
    let g = m.frobenius_gradient(k);
    let scale = m.dd.norm() * k.norm() + m.df.norm();
    let e = SymmetricEigen::new(*k);
    let mut worst: f64 = 0.0;
    // in K's eigenbasis: an eigenvector strictly inside the bounds must see no gradient;
    // one at k_min a non-negative curvature of G, one at k_max a non-positive one
    for i in 0..3 {
        let v = e.eigenvectors.column(i);
        let l = e.eigenvalues[i];
        let gv = (v.transpose() * g * v)[(0, 0)];
        let gv_vec = g * v;
        let at_min = (l - k_min).abs() <= 1e-6 * k.norm().max(1.0);
        let at_max = k_max.is_some_and(|h| (h - l).abs() <= 1e-6 * k.norm().max(1.0));
        if at_min {
            worst = worst.max((-gv).max(0.0) / scale);
        } else if at_max {
            worst = worst.max(gv.max(0.0) / scale);
        } else {
            // stationary along every direction that moves this eigenvalue or its vector
            worst = worst.max(gv_vec.norm() / scale);
        }
        // primal feasibility
        worst = worst.max((k_min - l).max(0.0) / k.norm().max(1.0));
        if let Some(h) = k_max {
            worst = worst.max((l - h).max(0.0) / k.norm().max(1.0));
        }
    }
    worst
}

#[test]
fn agrees_with_wls_higham_where_the_optimum_is_above_k_min() {
    for (seed, noise) in [(1, 0.0), (2, 0.5), (3, 2.0)] {
        let truth = spring([2000.0, 800.0, 300.0]);
        let s = Springs::new(&truth, 2000, Vector3::new(1.0, 1.0, 1.0), noise, seed);
        let w = mat3(&wls_higham(&s.data()).unwrap());
        let c = sdp(&s.data(), &SdpOptions::default()).unwrap();
        let diff = (c.stiffness - w).norm() / w.norm();
        let err = (c.stiffness - truth).norm() / truth.norm();
        eprintln!(
            "noise {noise} N: sdp vs wls-higham {diff:.2e}, sdp vs truth {err:.2e}, {} rounds, {} cuts, {} iterations, {:?}",
            c.rounds, c.cuts, c.iterations, c.status
        );
        // WLS's optimum is over all 3×3 K and sdp's over symmetric K: with noise they differ
        // by the noise's asymmetric part, far below the error against the truth
        assert!(diff < if noise == 0.0 { 1e-6 } else { 2e-3 }, "noise {noise}: relative difference {diff}");
        assert!(err < if noise == 0.0 { 1e-6 } else { 1e-2 }, "noise {noise}: relative error {err}");
        assert!(c.dual_min.norm() < 1e-6 * c.stiffness.norm() * c.stiffness.norm(), "no bound is active: {}", c.dual_min);
    }
}

#[test]
fn an_unexcited_direction_gets_k_min() {
    // offsets only in the x-y plane: K_zz is not observable (K_zx and K_zy are, through F_z),
    // WLS refuses, sdp gives k_min there
    let truth = Matrix3::from_diagonal(&Vector3::new(1500.0, 600.0, 900.0));
    for noise in [0.0, 0.3] {
        let s = Springs::new(&truth, 1500, Vector3::new(1.0, 1.0, 0.0), noise, 4);
        assert!(wls_higham(&s.data()).unwrap_err().0.contains("not observable"));
        for k_min in [1.0, 50.0] {
            let c = sdp(&s.data(), &SdpOptions { k_min, ..SdpOptions::default() }).unwrap();
            let k = c.stiffness;
            eprintln!(
                "noise {noise}, k_min {k_min}: K_zz {:.6}, K_xz {:.2e}, K_yz {:.2e}, {} rounds",
                k[(2, 2)],
                k[(0, 2)],
                k[(1, 2)],
                c.rounds
            );
            let l = eigenvalues(&k);
            assert!((l[0] / k_min - 1.0).abs() < 1e-7, "{l:?}");
            if noise == 0.0 {
                let z: Vector3<f64> = Vector3::z();
                assert!((k * z - z * k_min).norm() < 1e-6 * k.norm(), "K z = {}", k * z);
            } else {
                // the cross terms are the noise's; K_zz is held to the least the bound allows
                assert!(k[(2, 2)] - k_min < 1e-3 * k_min.max(1.0), "K_zz = {}", k[(2, 2)]);
            }
            // the excited block is the spring's
            assert!((k[(0, 0)] / 1500.0 - 1.0).abs() < 0.01 && (k[(1, 1)] / 600.0 - 1.0).abs() < 0.01, "{k}");
            if noise == 0.0 {
                // with noise, holding K_zz at k_min shrinks the fitted cross terms into z
                // (an eigenvalue k_min along z needs K z = k_min z): a tie-break that costs
                // the fit a little, so the unpenalised KKT conditions hold only without it
                assert!(kkt_residual(&Moments::of(&s.data()).unwrap(), &k, k_min, None) < 1e-6);
            }
        }
    }
}

#[test]
fn the_kkt_conditions_hold_with_bounds_active() {
    // a spring with a negative direction (the force pulls the wrong way along one axis):
    // the unconstrained optimum has an eigenvalue below k_min; and one above k_max
    let mut worst: f64 = 0.0;
    for (seed, eig, k_min, k_max) in [
        (5, [2000.0, 800.0, -200.0], 1.0, None),
        (6, [2000.0, 800.0, 300.0], 10.0, Some(1200.0)),
        (7, [2000.0, -50.0, -30.0], 5.0, Some(1500.0)),
        (8, [400.0, 400.0, 400.0], 450.0, Some(460.0)),
    ] {
        let truth = spring(eig);
        let s = Springs::new(&truth, 800, Vector3::new(1.0, 0.6, 0.3), 0.5, seed);
        let c = sdp(&s.data(), &SdpOptions { k_min, k_max, ..SdpOptions::default() }).unwrap();
        let l = eigenvalues(&c.stiffness);
        let m = Moments::of(&s.data()).unwrap();
        let r = kkt_residual(&m, &c.stiffness, k_min, k_max);
        eprintln!("{eig:?} in [{k_min}, {k_max:?}]: eigenvalues {l:.4?}, KKT residual {r:.2e}, {} rounds, {} cuts", c.rounds, c.cuts);
        assert!(l[0] >= k_min * (1.0 - 1e-9) && k_max.is_none_or(|h| l[2] <= h * (1.0 + 1e-9)), "{l:?}");
        worst = worst.max(r);
        // the solver's own duals: the gradient is Λ_min − Λ_max
        let g = m.frobenius_gradient(&c.stiffness);
        let d = (g - (c.dual_min - c.dual_max)).norm() / (m.dd.norm() * c.stiffness.norm());
        assert!(d < 1e-5, "gradient against the duals: {d:.2e}");
        assert!(eigenvalues(&c.dual_min)[0] >= -1e-9 * c.dual_min.norm().max(1.0));
        // and no feasible point nearby is better: random feasible perturbations
        let f0 = m.objective(&c.stiffness, Objective::Frobenius);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let n = Normal::new(0.0, 5.0).unwrap();
        let mut least = f64::INFINITY;
        for _ in 0..200 {
            let p = Matrix3::from_fn(|_, _| n.sample(&mut rng));
            let e = SymmetricEigen::new(c.stiffness + (p + p.transpose()) * 0.5);
            let clamped = e.eigenvalues.map(|v| v.clamp(k_min, k_max.unwrap_or(f64::INFINITY)));
            let other = e.eigenvectors * Matrix3::from_diagonal(&clamped) * e.eigenvectors.transpose();
            least = least.min(m.objective(&other, Objective::Frobenius) / f0 - 1.0);
        }
        eprintln!("  the best of 200 feasible perturbations is {least:.2e} above the estimate");
        assert!(least >= -1e-8, "a feasible point {least:.2e} below the estimate");
    }
    assert!(worst < 1e-6, "KKT residual {worst:.2e}");
}

#[test]
fn the_spectral_objective_minimises_the_largest_singular_value() {
    let truth = spring([2000.0, 800.0, 300.0]);
    // noise-free: every norm is zero at the truth
    let s = Springs::new(&truth, 500, Vector3::new(1.0, 1.0, 1.0), 0.0, 9);
    let c = sdp(&s.data(), &SdpOptions { objective: Objective::Spectral, ..SdpOptions::default() }).unwrap();
    assert!((c.stiffness - truth).norm() / truth.norm() < 1e-5, "{}", c.stiffness);
    // noisy: its σ_max is the least of the three estimates', its Frobenius norm not
    let s = Springs::new(&truth, 500, Vector3::new(1.0, 0.7, 0.4), 3.0, 10);
    let m = Moments::of(&s.data()).unwrap();
    let spec = sdp(&s.data(), &SdpOptions { objective: Objective::Spectral, ..SdpOptions::default() }).unwrap();
    let frob = sdp(&s.data(), &SdpOptions::default()).unwrap();
    let wls = mat3(&wls_higham(&s.data()).unwrap());
    let sp = |k: &Matrix3<f64>| m.objective(k, Objective::Spectral);
    let fr = |k: &Matrix3<f64>| m.objective(k, Objective::Frobenius);
    eprintln!(
        "σ_max: spectral {:.4}, frobenius {:.4}, wls {:.4}; ‖·‖_F: spectral {:.4}, frobenius {:.4}; {} rounds, {} cuts",
        sp(&spec.stiffness),
        sp(&frob.stiffness),
        sp(&wls),
        fr(&spec.stiffness),
        fr(&frob.stiffness),
        spec.rounds,
        spec.cuts
    );
    assert!(sp(&spec.stiffness) <= sp(&frob.stiffness) * (1.0 + 1e-6) && sp(&spec.stiffness) <= sp(&wls) * (1.0 + 1e-6));
    assert!(fr(&frob.stiffness) <= fr(&spec.stiffness) * (1.0 + 1e-9));
    assert!((spec.objective - sp(&spec.stiffness)).abs() < 1e-12 * spec.objective);
    // random symmetric perturbations above k_min do not lower σ_max
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
    let n = Normal::new(0.0, 2.0).unwrap();
    for _ in 0..300 {
        let p = Matrix3::from_fn(|_, _| n.sample(&mut rng));
        let other = spec.stiffness + (p + p.transpose()) * 0.5;
        if eigenvalues(&other)[0] >= 1.0 {
            assert!(sp(&other) >= sp(&spec.stiffness) * (1.0 - 1e-6));
        }
    }
}

#[test]
fn bad_problems_are_refused_with_the_reason() {
    let truth = spring([2000.0, 800.0, 300.0]);
    let s = Springs::new(&truth, 200, Vector3::new(1.0, 1.0, 1.0), 0.5, 12);
    let err = |o: SdpOptions| sdp(&s.data(), &o).unwrap_err().0;
    assert!(err(SdpOptions { k_min: 100.0, k_max: Some(50.0), ..SdpOptions::default() }).contains("below k_min"));
    assert!(err(SdpOptions { k_min: f64::NAN, ..SdpOptions::default() }).contains("k_min is NaN"));
    assert!(err(SdpOptions { k_min: -1.0, ..SdpOptions::default() }).contains("≥ 0"));
    assert!(err(SdpOptions { k_max: Some(f64::INFINITY), ..SdpOptions::default() }).contains("k_max is inf"));
    // the solver's status is said when it stops short
    let e = err(SdpOptions { solver_max_iter: 1, ..SdpOptions::default() });
    assert!(e.contains("MaxIterations") && e.contains("round 1"), "{e}");
    // cuts that cannot meet the bound in one round
    let bent = spring([2000.0, 800.0, -300.0]);
    let b = Springs::new(&bent, 200, Vector3::new(1.0, 1.0, 1.0), 0.5, 13);
    let e = sdp(&b.data(), &SdpOptions { max_rounds: 1, ..SdpOptions::default() }).unwrap_err().0;
    assert!(e.contains("within 1 rounds"), "{e}");
    // bad data
    let nan = ComponentData { offsets: &[[f64::NAN; 3]], forces: &[[0.0; 3]], weights: &[1.0], covariances: &[[0.0; 9]] };
    assert!(sdp(&nan, &SdpOptions::default()).unwrap_err().0.contains("finite"));
    let zero = ComponentData { offsets: &s.offsets, forces: &s.forces, weights: &vec![0.0; 200], covariances: &s.covariances };
    assert!(sdp(&zero, &SdpOptions::default()).unwrap_err().0.contains("every weight is zero"));
    let still = ComponentData { offsets: &[[0.0; 3]; 3], forces: &[[1.0; 3]; 3], weights: &[1.0; 3], covariances: &[[0.0; 9]; 3] };
    assert!(sdp(&still, &SdpOptions::default()).unwrap_err().0.contains("not observable"));
}

#[test]
fn the_plugin_takes_its_parameters_and_refuses_bad_ones() {
    let mut plugins = vec![];
    supple_stiffness::register(|p| plugins.push(p));
    let p = plugins.iter().find(|p| p.info().name == "sdp").expect("sdp is registered");
    assert_eq!(p.info().role, Role::Estimator);
    let truth = spring([2000.0, 800.0, 300.0]);
    let s = Springs::new(&truth, 500, Vector3::new(1.0, 1.0, 1.0), 0.5, 14);
    let k = |ron: &str| mat3(&p.create_estimator(&Params::from_ron(ron)).unwrap().estimate(&s.data()).unwrap());
    assert!((k("()") - truth).norm() / truth.norm() < 0.01);
    assert!(eigenvalues(&k("(k_max: Some(1000.0))"))[2] <= 1000.0 * (1.0 + 1e-9));
    for spectral in
        ["(objective: Spectral)", "(k_min: 500.0, objective: Spectral)", "(k_min: 500.0, k_max: Some(1500.0), objective: Spectral)"]
    {
        let l = eigenvalues(&k(spectral));
        eprintln!("{spectral}: eigenvalues {l:.3?}");
        assert!(l[0] >= 1.0_f64.max(if spectral.contains("500") { 500.0 } else { 0.0 }) * (1.0 - 1e-9));
        assert!(!spectral.contains("1500") || l[2] <= 1500.0 * (1.0 + 1e-9));
    }
    let refuse = |ron: &str| match p.create_estimator(&Params::from_ron(ron)) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("{ron} was taken"),
    };
    assert!(refuse("(k_min: 10.0, k_max: Some(5.0))").contains("below k_min"), "{}", refuse("(k_min: 10.0, k_max: Some(5.0))"));
    assert!(refuse("(objective: Nuclear)").contains("Nuclear"));
    assert!(refuse("(kmin: 1.0)").contains("kmin"));
}
