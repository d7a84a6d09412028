//! The convex stiffness estimate of Rozo, Calinon, Caldwell, Jiménez and Torras, "Learning
//! Physical Collaborative Robot Behaviors from Human Demonstrations" (IEEE T-RO 2016):
//! per component, the K that minimises the activation-weighted residual of Eq. (5),
//! ‖(K X̃ − Y) W‖, subject to K symmetric and k_min·I ⪯ K (⪯ k_max·I when given).
//!
//! Here X̃ = [d_1 … d_N] are the offsets µx_n − x_n, Y = [F_1 … F_N] the forces and
//! W = diag(√h_n), so that the Frobenius objective squared is Σ h_n ‖F_n − K d_n‖², the
//! objective [`crate::weighted_least_squares`] minimises without constraints: where that
//! optimum is symmetric and above k_min, both agree. `Spectral` minimises the largest
//! singular value of the residual instead, as the authors' published code does.
//!
//! **How it is solved.** Both objectives depend on the data only through the weighted
//! second moments S = Σ h [d; F][d; F]ᵀ (6×6), so the problem has 6 unknowns (7 with the
//! spectral bound t) whatever N is. The constraint λ_min(K) ≥ k_min is the intersection of
//! the half-spaces vᵀKv ≥ k_min over unit v (and vᵀKv ≤ k_max likewise), and σ_max(M) ≤ t
//! that of the second-order cones ‖Mᵀu‖ ≤ t over unit u. Each round solves the problem
//! under a finite set of these cuts with the interior-point solver `clarabel` (a quadratic
//! program, or a second-order-cone program for `Spectral`), then adds a cut at the
//! eigenvector the solution violates most: the supporting half-spaces of the PSD cone
//! (Kelley's cutting planes). The relaxation contains the true feasible set, so its optimum
//! is a lower bound; the rounds stop when the solution is feasible to `tolerance`, and its
//! eigenvalues are then clamped into [k_min, k_max] (a move of at most the tolerance).
//! The duals of the active cuts, Λ = Σ z_j v_j v_jᵀ, are the SDP's dual matrix.
//!
//! Why not clarabel's own PSD cone: its `sdp` feature links a system BLAS and LAPACK,
//! which a fresh machine does not have, and the project builds with `cargo` alone. The
//! cuts solve the same convex problem to the same tolerance; for a 3×3 K they converge in
//! a handful of rounds (BENCHMARKS.md).
//!
//! Among equally good fits the least stiff is taken: where the offsets never excite a
//! direction (a scatter eigenvalue below 10⁻¹⁰ of the largest), the data say nothing of
//! K's block in those directions, and a penalty on that block alone (tr(P K P), P the
//! projector on them) takes it to its least feasible value: k_min, not an arbitrary one.
//! The penalty is linear so that its pull does not fade as the block nears k_min, and
//! excited directions see none, so the fit there is the data's.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{Matrix3, Matrix6, SMatrix, SymmetricEigen, Vector3};
use supple_plugin_api::{ComponentData, EstimatorError};

/// Which norm of the weighted residual (K X̃ − Y) W is minimised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
pub enum Objective {
    /// ‖·‖_F: the weighted least-squares objective of Eq. (5) (the default).
    Frobenius,
    /// ‖·‖₂, the largest singular value, as the T-RO 2016 authors' code.
    Spectral,
}

/// The problem's parameters.
#[derive(Clone, Debug)]
pub struct SdpOptions {
    /// N/m: the least eigenvalue K may have (the T-RO paper's 1 N/m by default).
    pub k_min: f64,
    /// N/m: the largest, if bounded.
    pub k_max: Option<f64>,
    /// The norm minimised.
    pub objective: Objective,
    /// Relative feasibility the rounds stop at: an eigenvalue below k_min by at most
    /// `tolerance` × the stiffness scale, a spectral bound exceeded by at most that share.
    pub tolerance: f64,
    /// Cutting-plane rounds (one solve each) before the estimate is refused.
    pub max_rounds: usize,
    /// Interior-point iterations per solve (clarabel's `max_iter`).
    pub solver_max_iter: u32,
}

/// The T-RO paper's lower bound, N/m.
pub const DEFAULT_K_MIN: f64 = 1.0;

impl Default for SdpOptions {
    fn default() -> Self {
        SdpOptions {
            k_min: DEFAULT_K_MIN,
            k_max: None,
            objective: Objective::Frobenius,
            tolerance: 1e-10,
            max_rounds: 100,
            solver_max_iter: 200,
        }
    }
}

impl SdpOptions {
    /// Refuses bounds that admit no stiffness or are not numbers.
    pub fn check(&self) -> Result<(), String> {
        if !(self.k_min.is_finite() && self.k_min >= 0.0) {
            return Err(format!("k_min is {}; expected a finite stiffness ≥ 0 N/m", self.k_min));
        }
        if let Some(k_max) = self.k_max {
            if !k_max.is_finite() {
                return Err(format!("k_max is {k_max}; expected a finite stiffness in N/m"));
            }
            if k_max < self.k_min {
                return Err(format!(
                    "k_max ({k_max} N/m) is below k_min ({} N/m): no stiffness satisfies k_min·I ⪯ K ⪯ k_max·I",
                    self.k_min
                ));
            }
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1e-2) {
            return Err(format!("tolerance is {}; expected a number in (0, 0.01)", self.tolerance));
        }
        if self.max_rounds == 0 || self.solver_max_iter == 0 {
            return Err("max_rounds and solver_max_iter must be at least 1".into());
        }
        Ok(())
    }
}

/// The estimate and how it was reached.
#[derive(Clone, Debug)]
pub struct SdpSolution {
    /// K, N/m, symmetric with eigenvalues in [k_min, k_max].
    pub stiffness: Matrix3<f64>,
    /// The last solve's status (`Solved` or `AlmostSolved`).
    pub status: SolverStatus,
    /// Solves made (cutting-plane rounds).
    pub rounds: usize,
    /// Cuts in the last solve: half-spaces of the eigenvalue bounds and, for `Spectral`,
    /// cones of the residual's bound.
    pub cuts: usize,
    /// Interior-point iterations over all rounds.
    pub iterations: u32,
    /// The objective at the estimate: ‖(K X̃ − Y) W‖_F or ‖·‖₂, in N (√weight).
    pub objective: f64,
    /// The lower bound's dual matrix Λ_min = Σ z_j v_j v_jᵀ over the lower cuts, in the
    /// units of ½‖(K X̃ − Y) W‖²_F's gradient (N·m): for `Frobenius`, the KKT conditions
    /// say ∇ = Λ_min − Λ_max, Λ ⪰ 0, Λ_min (K − k_min I) = 0.
    pub dual_min: Matrix3<f64>,
    /// The same for the upper bound (zero without k_max).
    pub dual_max: Matrix3<f64>,
}

/// The weighted second moments of a component: everything either objective needs, and
/// the normal equations of [`crate::weighted_least_squares`].
#[derive(Clone, Copy, Debug)]
pub struct Moments {
    /// Σ h d dᵀ, m².
    pub dd: Matrix3<f64>,
    /// Σ h d Fᵀ, N·m.
    pub df: Matrix3<f64>,
    /// Σ h F Fᵀ, N².
    pub ff: Matrix3<f64>,
}

impl Moments {
    /// Checks the data (lengths, finite values, non-negative weights, a weight that is
    /// not zero) and sums the moments.
    pub fn of(data: &ComponentData<'_>) -> Result<Moments, EstimatorError> {
        data.check()?;
        let mut m = Moments { dd: Matrix3::zeros(), df: Matrix3::zeros(), ff: Matrix3::zeros() };
        let mut wsum = 0.0;
        for ((o, f), &h) in data.offsets.iter().zip(data.forces).zip(data.weights) {
            let d = Vector3::from_row_slice(o);
            let fv = Vector3::from_row_slice(f);
            m.dd += d * d.transpose() * h;
            m.df += d * fv.transpose() * h;
            m.ff += fv * fv.transpose() * h;
            wsum += h;
        }
        if wsum <= 0.0 {
            return Err(EstimatorError("every weight is zero: no data for this component".into()));
        }
        Ok(m)
    }

    /// M Mᵀ with M = (K X̃ − Y) W: K Sdd K − K Sdf − Sfd K + Sff for a symmetric K. Its
    /// trace is the Frobenius objective squared, its largest eigenvalue the spectral one's.
    pub fn residual_gram(&self, k: &Matrix3<f64>) -> Matrix3<f64> {
        let r = k * self.dd * k - k * self.df - self.df.transpose() * k + self.ff;
        (r + r.transpose()) * 0.5
    }

    /// The objective's value at K.
    pub fn objective(&self, k: &Matrix3<f64>, objective: Objective) -> f64 {
        let g = self.residual_gram(k);
        match objective {
            Objective::Frobenius => g.trace().max(0.0).sqrt(),
            Objective::Spectral => SymmetricEigen::new(g).eigenvalues.max().max(0.0).sqrt(),
        }
    }

    /// The gradient of ½‖(K X̃ − Y) W‖²_F over symmetric K: ½(Sdd K + K Sdd) − sym(Sdf).
    pub fn frobenius_gradient(&self, k: &Matrix3<f64>) -> Matrix3<f64> {
        (self.dd * k + k * self.dd) * 0.5 - (self.df + self.df.transpose()) * 0.5
    }
}

/// The six unknowns of a symmetric K: (k00, k01, k02, k11, k12, k22).
const PAIRS: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// The symmetric basis matrix of unknown j.
fn basis(j: usize) -> Matrix3<f64> {
    let (a, b) = PAIRS[j];
    let mut e = Matrix3::zeros();
    e[(a, b)] = 1.0;
    e[(b, a)] = 1.0;
    e
}

fn k_of(x: &[f64]) -> Matrix3<f64> {
    let mut k = Matrix3::zeros();
    for (j, &(a, b)) in PAIRS.iter().enumerate() {
        k[(a, b)] = x[j];
        k[(b, a)] = x[j];
    }
    k
}

/// vᵀKv = a · x.
fn quadratic_form_row(v: &Vector3<f64>) -> [f64; 6] {
    [v.x * v.x, 2.0 * v.x * v.y, 2.0 * v.x * v.z, v.y * v.y, 2.0 * v.y * v.z, v.z * v.z]
}

/// ∂(K u)/∂x, 3×6.
fn k_times_u_jacobian(u: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
    let mut j = SMatrix::<f64, 3, 6>::zeros();
    for (c, &(a, b)) in PAIRS.iter().enumerate() {
        j[(a, c)] += u[b];
        if a != b {
            j[(b, c)] += u[a];
        }
    }
    j
}

/// The nine starting directions: the axes and the diagonals of their planes.
fn start_directions() -> Vec<Vector3<f64>> {
    let s = std::f64::consts::FRAC_1_SQRT_2;
    vec![
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        Vector3::new(s, s, 0.0),
        Vector3::new(s, -s, 0.0),
        Vector3::new(s, 0.0, s),
        Vector3::new(s, 0.0, -s),
        Vector3::new(0.0, s, s),
        Vector3::new(0.0, s, -s),
    ]
}

/// The extreme eigenpairs of a symmetric 3×3: (λ_min, v_min, λ_max, v_max).
fn extremes(m: &Matrix3<f64>) -> (f64, Vector3<f64>, f64, Vector3<f64>) {
    let e = SymmetricEigen::new((m + m.transpose()) * 0.5);
    let (imin, imax) = (e.eigenvalues.imin(), e.eigenvalues.imax());
    (e.eigenvalues[imin], e.eigenvectors.column(imin).into_owned(), e.eigenvalues[imax], e.eigenvectors.column(imax).into_owned())
}

/// The estimate of one component (see the module's documentation).
pub fn sdp(data: &ComponentData<'_>, options: &SdpOptions) -> Result<SdpSolution, EstimatorError> {
    options.check().map_err(EstimatorError)?;
    let m = Moments::of(data)?;
    let tr_dd = m.dd.trace();
    if !(tr_dd > 0.0) {
        return Err(EstimatorError("every weighted position offset is zero: the stiffness is not observable in any direction".into()));
    }
    // Units: K = ks·K̂ with ks the ratio of the force spread to the offset spread, and the
    // moments divided so that tr(Ŝdd) = 1; the solver then sees numbers of order one.
    let mut ks = (m.ff.trace() / tr_dd).sqrt();
    if !(ks.is_finite() && ks > 0.0) {
        ks = options.k_max.unwrap_or(options.k_min).max(options.k_min).max(1.0);
    }
    let n = Moments { dd: m.dd / tr_dd, df: m.df / (tr_dd * ks), ff: m.ff / (tr_dd * ks * ks) };
    let lo = options.k_min / ks;
    let hi = options.k_max.map(|k| k / ks);
    let spectral = options.objective == Objective::Spectral;
    // The square root L of the normalised 6×6 moment matrix: ‖L [K̂u; −u]‖² = uᵀ M̂M̂ᵀ u.
    let l = if spectral {
        let mut g = Matrix6::<f64>::zeros();
        g.fixed_view_mut::<3, 3>(0, 0).copy_from(&n.dd);
        g.fixed_view_mut::<3, 3>(0, 3).copy_from(&n.df);
        g.fixed_view_mut::<3, 3>(3, 0).copy_from(&n.df.transpose());
        g.fixed_view_mut::<3, 3>(3, 3).copy_from(&n.ff);
        let e = SymmetricEigen::new((g + g.transpose()) * 0.5);
        Matrix6::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt())) * e.eigenvectors.transpose()
    } else {
        Matrix6::zeros()
    };
    // The quadratic objective: ½ tr(K̂ Ŝdd K̂) − tr(K̂ Ŝdf) (Frobenius, or 10⁻⁶ of it as the
    // spectral problem's tie-break among equal largest singular values) plus the penalty
    // tr(P K̂ P) on the block of the unexcited directions.
    let weight = if spectral { 1e-6 } else { 1.0 };
    let unexcited = {
        let e = SymmetricEigen::new(n.dd);
        let top = e.eigenvalues.max();
        (0..3).filter(|&i| e.eigenvalues[i] <= 1e-10 * top).fold(Matrix3::zeros(), |p, i| {
            let u = e.eigenvectors.column(i);
            p + u * u.transpose()
        })
    };
    let nv = if spectral { 7 } else { 6 };
    let mut p_dense = vec![vec![0.0; nv]; nv];
    let mut q = vec![0.0; nv];
    for j in 0..6 {
        let ej = basis(j);
        q[j] = -weight * (ej * n.df).trace() + (unexcited * ej * unexcited).trace();
        for (c, pc) in p_dense[j].iter_mut().enumerate().take(6).skip(j) {
            *pc = weight * (ej * n.dd * basis(c)).trace();
        }
    }
    if spectral {
        q[6] = 1.0;
    }
    let p = CscMatrix::from(&p_dense);

    let mut lower = start_directions();
    let mut upper = if hi.is_some() { start_directions() } else { vec![] };
    let mut cones_u = if spectral { start_directions() } else { vec![] };
    // The quadratic programs are solved tighter than clarabel's default 1e-8 (they are
    // tiny and well scaled); the cone programs at the default, where tighter stalls.
    let solver_tol = if spectral { 1e-8 } else { 1e-10 };
    let settings = DefaultSettings::<f64> {
        verbose: false,
        max_iter: options.solver_max_iter,
        tol_gap_abs: solver_tol,
        tol_gap_rel: solver_tol,
        tol_feas: solver_tol,
        ..DefaultSettings::default()
    };
    let mut iterations = 0;
    for round in 1..=options.max_rounds {
        // A x + s = b, s in the cones: the half-spaces, then one 7-cone per spectral cut
        let mut a_rows: Vec<Vec<f64>> = vec![];
        let mut b = vec![];
        for v in &lower {
            let r = quadratic_form_row(v);
            a_rows.push(r.iter().map(|x| -x).chain((nv > 6).then_some(0.0)).collect());
            b.push(-lo);
        }
        for v in &upper {
            let r = quadratic_form_row(v);
            a_rows.push(r.iter().copied().chain((nv > 6).then_some(0.0)).collect());
            b.push(hi.unwrap_or(0.0));
        }
        let mut cones = vec![SupportedConeT::NonnegativeConeT(lower.len() + upper.len())];
        for u in &cones_u {
            let mut t_row = vec![0.0; nv];
            t_row[6] = -1.0;
            a_rows.push(t_row);
            b.push(0.0);
            let lk = l.fixed_view::<6, 3>(0, 0) * k_times_u_jacobian(u);
            let lf = l.fixed_view::<6, 3>(0, 3) * u;
            for r in 0..6 {
                let mut row: Vec<f64> = (0..6).map(|c| -lk[(r, c)]).collect();
                row.push(0.0);
                a_rows.push(row);
                b.push(-lf[r]);
            }
            cones.push(SupportedConeT::SecondOrderConeT(7));
        }
        let a = CscMatrix::from(&a_rows);
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings.clone())
            .map_err(|e| EstimatorError(format!("the convex problem was refused by the solver: {e}")))?;
        solver.solve();
        let s = &solver.solution;
        iterations += s.iterations;
        match s.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(EstimatorError(format!(
                    "the solver (clarabel) reports the problem infeasible ({:?}) in round {round}: no symmetric K with eigenvalues in [{}, {}] N/m",
                    s.status,
                    options.k_min,
                    options.k_max.map_or("∞".to_string(), |k| k.to_string())
                )))
            }
            status => {
                return Err(EstimatorError(format!(
                    "the solver (clarabel) did not solve the problem: {status:?} in round {round} after {} iterations",
                    s.iterations
                )))
            }
        }
        let k_hat = k_of(&s.x);
        if !k_hat.iter().all(|v| v.is_finite()) {
            return Err(EstimatorError(format!("the solver (clarabel) returned a stiffness that is not finite in round {round}")));
        }
        // the most violated cut of each family, if any violates beyond the tolerance
        let scale = lo.max(k_hat.norm()).max(1e-300);
        let tol = options.tolerance * scale;
        let (lmin, vmin, lmax, vmax) = extremes(&k_hat);
        let mut violated = false;
        if lmin < lo - tol {
            lower.push(vmin);
            violated = true;
        }
        if let Some(hi) = hi {
            if lmax > hi + tol {
                upper.push(vmax);
                violated = true;
            }
        }
        if spectral {
            let t = s.x[6];
            let (_, _, sig2, u) = extremes(&n.residual_gram(&k_hat));
            if sig2.max(0.0).sqrt() > t * (1.0 + options.tolerance) + options.tolerance {
                cones_u.push(u);
                violated = true;
            }
        }
        if violated {
            continue;
        }
        // feasible to the tolerance: clamp the eigenvalues into the bounds and go back to N/m
        let e = SymmetricEigen::new(k_hat);
        let clamped = e.eigenvalues.map(|v| v.clamp(lo, hi.unwrap_or(f64::INFINITY)));
        let k = e.eigenvectors * Matrix3::from_diagonal(&clamped) * e.eigenvectors.transpose() * ks;
        let k = (k + k.transpose()) * 0.5;
        // the duals of the half-spaces, in N·m: ẑ is in the normalised objective's units
        let dual_scale = tr_dd * ks / weight;
        let dual = |dirs: &[Vector3<f64>], z: &[f64]| -> Matrix3<f64> {
            dirs.iter().zip(z).fold(Matrix3::zeros(), |acc, (v, &zj)| acc + v * v.transpose() * (zj * dual_scale))
        };
        let dual_min = dual(&lower, &s.z[..lower.len()]);
        let dual_max = dual(&upper, &s.z[lower.len()..lower.len() + upper.len()]);
        return Ok(SdpSolution {
            stiffness: k,
            status: s.status,
            rounds: round,
            cuts: lower.len() + upper.len() + cones_u.len(),
            iterations,
            objective: m.objective(&k, options.objective),
            dual_min,
            dual_max,
        });
    }
    Err(EstimatorError(format!(
        "the cutting planes did not meet the bounds to a tolerance of {:e} within {} rounds",
        options.tolerance, options.max_rounds
    )))
}
