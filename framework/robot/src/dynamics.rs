//! Kinematics and dynamics of a chain, with preallocated work buffers.
//!
//! Conventions: body k's frame is the frame of the link after joint k; its pose in its
//! parent body is T_k(q) = origin_k · Rot(axis_k, q_k). Spatial quantities are split into
//! angular and linear 3-vectors; a body's inertia is (m, h = m·c, I_O) about its origin.

use crate::chain::{Body, Chain, Frame, RobotError};
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use std::path::Path;

/// A robot model with its work buffers.
#[derive(Clone, Debug)]
pub struct Robot {
    chain: Chain,
    gravity: Vector3<f64>,
    // work buffers, one entry per body
    local: Vec<Isometry3<f64>>,
    world: Vec<Isometry3<f64>>,
    omega: Vec<Vector3<f64>>,
    omega_dot: Vec<Vector3<f64>>,
    acc: Vec<Vector3<f64>>,
    force: Vec<Vector3<f64>>,
    moment: Vec<Vector3<f64>>,
    comp: Vec<Body>,
    chol: Vec<f64>,
    tmp: Vec<f64>,
}

impl Robot {
    /// Loads a URDF file.
    pub fn from_urdf(path: &Path) -> Result<Robot, RobotError> {
        Ok(Robot::new(Chain::from_file(path)?))
    }

    /// Reads URDF text.
    pub fn from_urdf_str(text: &str, name: &str) -> Result<Robot, RobotError> {
        Ok(Robot::new(Chain::from_str(text, name)?))
    }

    fn new(chain: Chain) -> Robot {
        let n = chain.joints.len();
        Robot {
            local: vec![Isometry3::identity(); n],
            world: vec![Isometry3::identity(); n],
            omega: vec![Vector3::zeros(); n],
            omega_dot: vec![Vector3::zeros(); n],
            acc: vec![Vector3::zeros(); n],
            force: vec![Vector3::zeros(); n],
            moment: vec![Vector3::zeros(); n],
            comp: chain.bodies.clone(),
            chol: vec![0.0; n * n],
            tmp: vec![0.0; n],
            gravity: Vector3::new(0.0, 0.0, -9.81),
            chain,
        }
    }

    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.chain.joints.len()
    }
    /// The model's name (URDF `robot name`).
    pub fn name(&self) -> &str {
        &self.chain.name
    }
    /// The file the model was read from.
    pub fn file(&self) -> &str {
        &self.chain.file
    }
    /// The moving joints, in chain order.
    pub fn joints(&self) -> &[crate::ChainJoint] {
        &self.chain.joints
    }
    /// The moving bodies, in chain order.
    pub fn bodies(&self) -> &[Body] {
        &self.chain.bodies
    }
    /// Every named frame (URDF links).
    pub fn frames(&self) -> &[Frame] {
        &self.chain.frames
    }
    /// Gravity in the base frame, m/s² (default (0, 0, −9.81)).
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }
    /// Sets gravity (zero for a free arm).
    pub fn set_gravity(&mut self, g: Vector3<f64>) {
        self.gravity = g;
    }
    /// The index of a URDF link's frame.
    pub fn frame_index(&self, link: &str) -> Result<usize, RobotError> {
        self.chain.frames.iter().position(|f| f.name == link).ok_or_else(|| RobotError::UnknownLink(link.into()))
    }

    /// Adds a rigid payload (mass, centre and inertia about the centre, in `link`'s frame)
    /// to the body that carries `link`.
    pub fn attach_payload(&mut self, link: &str, mass: f64, com: Vector3<f64>, inertia: Matrix3<f64>) -> Result<(), RobotError> {
        let f = self.chain.frames[self.frame_index(link)?].clone();
        if !(mass >= 0.0 && mass.is_finite()) {
            return Err(RobotError::Input(format!("payload mass {mass}; expected a finite mass ≥ 0")));
        }
        let r = f.offset.rotation.to_rotation_matrix();
        let c = f.offset * nalgebra::Point3::from(com);
        let target = match f.body {
            Some(b) => &mut self.chain.bodies[b],
            None => &mut self.chain.base_inertia,
        };
        target.add(mass, c.coords, r * inertia * r.transpose());
        self.comp = self.chain.bodies.clone();
        Ok(())
    }

    /// Adds the inertia of every link of a payload URDF, its root placed at `link`.
    pub fn attach_payload_urdf(&mut self, link: &str, path: &Path) -> Result<(), RobotError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|e| RobotError::Parse { file: file.clone(), message: format!("cannot read: {e}") })?;
        let robot = urdf_rs::read_from_string(&text).map_err(|e| RobotError::Parse { file: file.clone(), message: e.to_string() })?;
        if !robot.joints.is_empty() {
            return Err(RobotError::Unsupported {
                file,
                joint: robot.joints[0].name.clone(),
                message: "a payload is one rigid link, without joints".into(),
            });
        }
        for l in &robot.links {
            let i = &l.inertial.inertia;
            let ic = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
            let p = crate::chain::pose(&l.inertial.origin);
            let r = p.rotation.to_rotation_matrix();
            self.attach_payload(link, l.inertial.mass.value, p.translation.vector, r * ic * r.transpose())?;
        }
        Ok(())
    }

    fn check(&self, what: &str, v: &[f64]) -> Result<(), RobotError> {
        let n = self.dof();
        if v.len() != n {
            return Err(RobotError::Input(format!("{what} has {} values; the model `{}` has {n} joints", v.len(), self.chain.name)));
        }
        if !v.iter().all(|x| x.is_finite()) {
            return Err(RobotError::Input(format!("{what} holds a NaN or an infinity")));
        }
        Ok(())
    }

    /// Forward kinematics of every body at q (kept for the calls that follow).
    pub fn update_kinematics(&mut self, q: &[f64]) -> Result<(), RobotError> {
        self.check("q", q)?;
        let mut parent = Isometry3::identity();
        for (k, j) in self.chain.joints.iter().enumerate() {
            let t = j.origin * UnitQuaternion::from_axis_angle(&j.axis, q[k]);
            self.local[k] = t;
            parent *= t;
            self.world[k] = parent;
        }
        Ok(())
    }

    /// The pose of a frame in the base frame, from the last [`Robot::update_kinematics`].
    pub fn frame_pose(&self, frame: usize) -> Isometry3<f64> {
        let f = &self.chain.frames[frame];
        match f.body {
            Some(b) => self.world[b] * f.offset,
            None => f.offset,
        }
    }

    /// The pose of a link at q.
    pub fn link_pose(&mut self, q: &[f64], link: &str) -> Result<Isometry3<f64>, RobotError> {
        let f = self.frame_index(link)?;
        self.update_kinematics(q)?;
        Ok(self.frame_pose(f))
    }

    /// The geometric Jacobian of a frame's origin (6 × n, row-major, linear rows first),
    /// from the last [`Robot::update_kinematics`]: columns of joints beyond the frame's
    /// body are zero.
    pub fn frame_jacobian(&self, frame: usize, out: &mut [f64]) {
        let n = self.dof();
        let f = &self.chain.frames[frame];
        let p = self.frame_pose(frame).translation.vector;
        let last = f.body.map_or(0, |b| b + 1);
        for k in 0..n {
            let (lin, ang) = if k < last {
                // joint k's axis in the world, through the origin of body k's frame
                let w = &self.world[k];
                let z = w.rotation * self.chain.joints[k].axis.into_inner();
                (z.cross(&(p - w.translation.vector)), z)
            } else {
                (Vector3::zeros(), Vector3::zeros())
            };
            for r in 0..3 {
                out[r * n + k] = lin[r];
                out[(r + 3) * n + k] = ang[r];
            }
        }
    }

    /// The Jacobian of a link at q.
    pub fn jacobian(&mut self, q: &[f64], link: &str, out: &mut [f64]) -> Result<(), RobotError> {
        let f = self.frame_index(link)?;
        if out.len() != 6 * self.dof() {
            return Err(RobotError::Input(format!("the Jacobian needs 6 × {} values", self.dof())));
        }
        self.update_kinematics(q)?;
        self.frame_jacobian(f, out);
        Ok(())
    }

    /// Inverse dynamics by recursive Newton–Euler: τ = M(q) q̈ + C(q, q̇) q̇ + g(q).
    pub fn rnea(&mut self, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) -> Result<(), RobotError> {
        self.update_kinematics(q)?;
        self.check("q̇", qd)?;
        self.check("q̈", qdd)?;
        if tau.len() != self.dof() {
            return Err(RobotError::Input(format!("τ needs {} values", self.dof())));
        }
        self.rnea_at(qd, qdd, tau, true);
        Ok(())
    }

    /// RNEA at the q of the last [`Robot::update_kinematics`] (no checks: for control
    /// loops that already hold valid, finite vectors of the right size); `with_gravity`
    /// adds g(q).
    pub fn rnea_current(&mut self, qd: &[f64], qdd: &[f64], tau: &mut [f64], with_gravity: bool) {
        self.rnea_at(qd, qdd, tau, with_gravity)
    }

    /// The mass matrix at the q of the last [`Robot::update_kinematics`].
    pub fn mass_matrix_current(&mut self, m: &mut [f64]) {
        self.mass_matrix_at(m)
    }

    /// RNEA on the kinematics already computed; `with_gravity` adds g(q).
    pub(crate) fn rnea_at(&mut self, qd: &[f64], qdd: &[f64], tau: &mut [f64], with_gravity: bool) {
        let n = self.dof();
        // the base accelerates upwards at g: gravity acts on every body
        let mut w = Vector3::zeros();
        let mut wd = Vector3::zeros();
        let mut a = if with_gravity { -self.gravity } else { Vector3::zeros() };
        for k in 0..n {
            let t = &self.local[k];
            let rt = t.rotation.inverse();
            let p = t.translation.vector;
            let z = self.chain.joints[k].axis.into_inner();
            // linear acceleration of body k's origin, in the parent frame, then rotated in
            let a_here = a + wd.cross(&p) + w.cross(&w.cross(&p));
            let w_in = rt * w;
            let wk = w_in + z * qd[k];
            let wdk = rt * wd + z * qdd[k] + w_in.cross(&(z * qd[k]));
            let ak = rt * a_here;
            let b = &self.chain.bodies[k];
            // Newton-Euler about the body origin with (m, h, I_O)
            let f = ak * b.mass + wdk.cross(&b.first_moment) + wk.cross(&wk.cross(&b.first_moment));
            let nm = b.inertia_origin * wdk + wk.cross(&(b.inertia_origin * wk)) + b.first_moment.cross(&ak);
            self.omega[k] = wk;
            self.omega_dot[k] = wdk;
            self.acc[k] = ak;
            self.force[k] = f;
            self.moment[k] = nm;
            w = wk;
            wd = wdk;
            a = ak;
        }
        for k in (0..n).rev() {
            if k + 1 < n {
                let t = &self.local[k + 1];
                let fc = t.rotation * self.force[k + 1];
                let nc = t.rotation * self.moment[k + 1] + t.translation.vector.cross(&fc);
                self.force[k] += fc;
                self.moment[k] += nc;
            }
            tau[k] = self.chain.joints[k].axis.dot(&self.moment[k]);
        }
    }

    /// The gravity torque g(q).
    pub fn gravity_torque(&mut self, q: &[f64], tau: &mut [f64]) -> Result<(), RobotError> {
        self.update_kinematics(q)?;
        if tau.len() != self.dof() {
            return Err(RobotError::Input(format!("τ needs {} values", self.dof())));
        }
        let z = [0.0; 32];
        let n = self.dof();
        if n <= 32 {
            self.rnea_at(&z[..n], &z[..n], tau, true);
        } else {
            let zv = vec![0.0; n];
            self.rnea_at(&zv, &zv, tau, true);
        }
        Ok(())
    }

    /// The joint-space mass matrix (n × n, row-major) by the composite-rigid-body algorithm.
    pub fn mass_matrix(&mut self, q: &[f64], m: &mut [f64]) -> Result<(), RobotError> {
        self.update_kinematics(q)?;
        if m.len() != self.dof() * self.dof() {
            return Err(RobotError::Input(format!("M needs {} values", self.dof() * self.dof())));
        }
        self.mass_matrix_at(m);
        Ok(())
    }

    pub(crate) fn mass_matrix_at(&mut self, m: &mut [f64]) {
        let n = self.dof();
        // composite inertias, tip to base, each in its own body frame
        for k in 0..n {
            let b = &self.chain.bodies[k];
            self.comp[k].mass = b.mass;
            self.comp[k].first_moment = b.first_moment;
            self.comp[k].inertia_origin = b.inertia_origin;
        }
        for k in (1..n).rev() {
            let t = self.local[k];
            let r = t.rotation.to_rotation_matrix();
            let p = t.translation.vector;
            let c = &self.comp[k];
            let (mk, h, io) = (c.mass, r * c.first_moment, r * c.inertia_origin * r.transpose());
            // parallel axis from body k's origin to the parent's origin
            let sp = p.cross_matrix();
            let sh = h.cross_matrix();
            let add = io - (sp * sh + sh * sp) - sp * sp * mk;
            let parent = &mut self.comp[k - 1];
            parent.mass += mk;
            parent.first_moment += h + p * mk;
            parent.inertia_origin += add;
        }
        for k in 0..n {
            let z = self.chain.joints[k].axis.into_inner();
            let c = &self.comp[k];
            // spatial force of a unit rate of joint k on the composite body k
            let mut nn = c.inertia_origin * z;
            let mut ff = z.cross(&c.first_moment);
            m[k * n + k] = z.dot(&nn);
            for j in (0..k).rev() {
                let t = &self.local[j + 1];
                let fp = t.rotation * ff;
                nn = t.rotation * nn + t.translation.vector.cross(&fp);
                ff = fp;
                let v = self.chain.joints[j].axis.dot(&nn);
                m[j * n + k] = v;
                m[k * n + j] = v;
            }
        }
    }

    /// Forward dynamics: q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q)).
    pub fn forward_dynamics(&mut self, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> Result<(), RobotError> {
        self.update_kinematics(q)?;
        self.check("q̇", qd)?;
        self.check("τ", tau)?;
        let n = self.dof();
        if qdd.len() != n {
            return Err(RobotError::Input(format!("q̈ needs {n} values")));
        }
        let mut bias = std::mem::take(&mut self.tmp);
        let zero = [0.0; 32];
        if n <= 32 {
            self.rnea_at(qd, &zero[..n], &mut bias, true);
        } else {
            let z = vec![0.0; n];
            self.rnea_at(qd, &z, &mut bias, true);
        }
        let mut mm = std::mem::take(&mut self.chol);
        self.mass_matrix_at(&mut mm);
        for k in 0..n {
            qdd[k] = tau[k] - bias[k];
        }
        let ok = cholesky_in_place(&mut mm, n) && {
            chol_solve(&mm, n, qdd);
            true
        };
        self.tmp = bias;
        self.chol = mm;
        if ok {
            Ok(())
        } else {
            Err(RobotError::Singular)
        }
    }

    /// Kinetic energy ½ q̇ᵀ M q̇ and potential energy −Σ m gᵀ c at (q, q̇).
    pub fn energy(&mut self, q: &[f64], qd: &[f64]) -> Result<(f64, f64), RobotError> {
        let n = self.dof();
        let mut m = vec![0.0; n * n];
        self.mass_matrix(q, &mut m)?;
        self.check("q̇", qd)?;
        let mut kin = 0.0;
        for r in 0..n {
            for c in 0..n {
                kin += 0.5 * qd[r] * m[r * n + c] * qd[c];
            }
        }
        let mut pot = 0.0;
        for (k, b) in self.chain.bodies.iter().enumerate() {
            let c = self.world[k] * nalgebra::Point3::from(b.com());
            pot -= b.mass * self.gravity.dot(&c.coords);
        }
        Ok((kin, pot))
    }
}

/// In-place Cholesky (lower, row-major); false if not positive definite.
pub(crate) fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            if i == j {
                if !(s > 0.0) {
                    return false;
                }
                a[i * n + i] = s.sqrt();
            } else {
                a[i * n + j] = s / a[j * n + j];
            }
        }
    }
    true
}

/// Solves L Lᵀ x = b in place with the factor from [`cholesky_in_place`].
pub(crate) fn chol_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves (A) x = b for a symmetric positive definite A (n × n, row-major), using `work`
/// (n × n) for the factor; false if A is not positive definite.
pub fn solve_spd(a: &[f64], n: usize, b: &mut [f64], work: &mut [f64]) -> bool {
    work[..n * n].copy_from_slice(&a[..n * n]);
    if !cholesky_in_place(work, n) {
        return false;
    }
    chol_solve(work, n, b);
    true
}
