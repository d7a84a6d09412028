//! The arm, its controller and its sensor, without the pipeline around them.

use nalgebra::{Isometry3, Matrix3, Matrix6, SMatrix, SVector, UnitQuaternion, Vector3, Vector6};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;
use std::path::Path;
use supple_robot::{Robot, RobotError};

const N: usize = 7;
type Jac = SMatrix<f64, 6, N>;
type Mat7 = SMatrix<f64, N, N>;
type Vec7 = SVector<f64, N>;

/// Where the Cartesian spring of the command pulls to.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Setpoint {
    /// x_d = x: the command's force carries the spring (the learned policy's mode).
    Current,
    /// x_d = the tool position at start.
    Initial,
}

/// What the controller's model compensates.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Compensation {
    /// g(q) only: the passivity-based impedance controller of the LWR (Albu-Schäffer,
    /// Ott, Hirzinger 2007); the closed loop keeps the arm's own Coriolis terms.
    Gravity,
    /// g(q) + C(q, q̇) q̇.
    Full,
}

/// Settings of the simulated arm.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Link of the tool frame (where commands and external wrenches act).
    pub tool_link: String,
    /// Link of the force/torque sensor's measurement frame.
    pub sensor_link: String,
    /// Initial joint positions, rad.
    pub q0: [f64; N],
    /// Initial joint velocities, rad/s.
    pub qd0: [f64; N],
    /// Where the command's spring pulls.
    pub setpoint: Setpoint,
    /// Orientation stiffness, N·m/rad.
    pub rotational_stiffness: f64,
    /// Orientation damping, N·m·s/rad.
    pub rotational_damping: f64,
    /// Posture stiffness in the null space, N·m/rad.
    pub nullspace_stiffness: f64,
    /// Viscous joint damping, N·m·s/rad.
    pub joint_damping: f64,
    /// Gravity on.
    pub gravity: bool,
    /// What the controller compensates.
    pub compensation: Compensation,
    /// Sensor noise, N and N·m (standard deviations).
    pub force_noise: f64,
    /// Torque noise.
    pub torque_noise: f64,
    /// Sensor resolution, N and N·m (0: none).
    pub force_resolution: f64,
    /// Torque resolution.
    pub torque_resolution: f64,
    /// Integration steps per node step.
    pub substeps: usize,
    /// Seed of the sensor noise.
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            tool_link: "tool".into(),
            sensor_link: "ft_sensor".into(),
            q0: [0.0, 0.6, 0.0, -1.3, 0.0, -0.9, 0.0],
            qd0: [0.0; N],
            setpoint: Setpoint::Current,
            rotational_stiffness: 150.0,
            rotational_damping: 3.0,
            nullspace_stiffness: 5.0,
            joint_damping: 0.5,
            gravity: true,
            compensation: Compensation::Gravity,
            force_noise: 0.05,
            torque_noise: 0.002,
            force_resolution: 1.0 / 16.0,
            torque_resolution: 1.0 / 752.0,
            substeps: 1,
            seed: 0,
        }
    }
}

/// One command: translational stiffness and damping (3×3 row-major) and force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CartesianCommand {
    /// K, N/m.
    pub stiffness: [f64; 9],
    /// D, N·s/m.
    pub damping: [f64; 9],
    /// F, N.
    pub force: [f64; 3],
}

impl CartesianCommand {
    /// Zero stiffness, damping and force: gravity compensation.
    pub const FLOAT: CartesianCommand = CartesianCommand { stiffness: [0.0; 9], damping: [0.0; 9], force: [0.0; 3] };

    /// Checks a command: finite, symmetric, K and D positive semi-definite.
    pub fn check(&self) -> Result<(), String> {
        if !self.stiffness.iter().chain(&self.damping).chain(&self.force).all(|v| v.is_finite()) {
            return Err("the command holds a NaN or an infinity".into());
        }
        for (name, m) in [("stiffness", &self.stiffness), ("damping", &self.damping)] {
            let mm = Matrix3::from_row_slice(m);
            let scale = 1.0 + mm.norm();
            if (mm - mm.transpose()).norm() > 1e-9 * scale {
                return Err(format!("the {name} is not symmetric"));
            }
            if mm.symmetric_eigenvalues().min() < -1e-9 * scale {
                return Err(format!("the {name} has a negative eigenvalue"));
            }
        }
        Ok(())
    }
}

/// A joint impedance command, as the KRC's joint impedance controller takes it over FRI:
/// τ = K (q_cmd − q) − D q̇ + τ_add + g(q) (KUKA's FRI 1.x documentation; the KRC adds
/// the gravity of the arm and its payload itself).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointCommand {
    /// q_cmd, rad.
    pub position: [f64; N],
    /// K, N·m/rad a joint.
    pub stiffness: [f64; N],
    /// D, N·m·s/rad a joint.
    pub damping: [f64; N],
    /// τ_add, N·m.
    pub torque: [f64; N],
}

impl JointCommand {
    /// Checks a command: finite, stiffness and damping ≥ 0.
    pub fn check(&self) -> Result<(), String> {
        if !self.position.iter().chain(&self.stiffness).chain(&self.damping).chain(&self.torque).all(|v| v.is_finite()) {
            return Err("the joint command holds a NaN or an infinity".into());
        }
        if self.stiffness.iter().chain(&self.damping).any(|&v| v < 0.0) {
            return Err("the joint command's stiffness and damping must be ≥ 0".into());
        }
        Ok(())
    }
}

/// A Cartesian impedance command as the KRC's Cartesian impedance controller takes it over
/// FRI: a spring and a damper diagonal in the commanded frame, a wrench added at the tool,
/// and the KRC's gravity compensation (KUKA's FRI 1.x documentation: τ = Jᵀ (K_c (x_cmd −
/// x) + F_cmd) + D(d_c) + g(q)). The orientation's spring acts about the commanded frame's
/// orientation, so that frame is also the tool's orientation set-point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameCommand {
    /// The commanded frame in the base frame: the spring's set-point, and the axes its
    /// stiffness and damping are diagonal in.
    pub frame: Isometry3<f64>,
    /// Stiffness along and about the frame's x, y, z axes: N/m ×3, then N·m/rad ×3.
    pub stiffness: [f64; 6],
    /// Damping along and about the same axes: N·s/m ×3, then N·m·s/rad ×3.
    pub damping: [f64; 6],
    /// The wrench added at the tool (force, torque), base frame.
    pub wrench: [f64; 6],
}

impl FrameCommand {
    /// Checks a command: finite, stiffness and damping ≥ 0.
    pub fn check(&self) -> Result<(), String> {
        let f = self.frame.translation.vector.iter().chain(self.frame.rotation.coords.iter());
        if !f.chain(&self.stiffness).chain(&self.damping).chain(&self.wrench).all(|v| v.is_finite()) {
            return Err("the Cartesian command holds a NaN or an infinity".into());
        }
        if self.stiffness.iter().chain(&self.damping).any(|&v| v < 0.0) {
            return Err("the Cartesian command's stiffness and damping must be ≥ 0".into());
        }
        Ok(())
    }
}

/// Which controller drives a step.
#[derive(Clone, Copy, Debug)]
enum Drive<'a> {
    Cartesian(&'a CartesianCommand),
    Joint(&'a JointCommand),
    Frame(&'a FrameCommand),
}

/// What the arm is doing after a step.
#[derive(Clone, Debug, Default)]
pub struct SimState {
    /// Joint positions, rad.
    pub q: [f64; N],
    /// Joint velocities, rad/s.
    pub qd: [f64; N],
    /// Torques applied (after saturation), N·m.
    pub tau: [f64; N],
    /// The tool pose in the base frame.
    pub tool: Isometry3<f64>,
    /// Sensor reading (force, torque) in the sensor frame, with noise and quantisation.
    pub sensor: [f64; 6],
    /// The same without noise and quantisation.
    pub sensor_true: [f64; 6],
    /// Steps whose command torque was saturated.
    pub saturated_steps: u64,
    /// Steps a joint's position or velocity limit stopped it.
    pub limit_steps: u64,
}

/// The simulated arm.
pub struct Sim {
    robot: Robot,
    cfg: SimConfig,
    tool: usize,
    sensor: usize,
    payload_mass: f64,
    payload_com: Vector3<f64>,
    x_d: Vector3<f64>,
    /// Where the arm is held while it stops (the spring's set-point then, whatever the mode).
    hold: Option<Vector3<f64>>,
    r_d: UnitQuaternion<f64>,
    q: Vec7,
    qd: Vec7,
    lower: Vec7,
    upper: Vec7,
    effort: Vec7,
    velocity: Vec7,
    state: SimState,
    rng: rand_pcg::Pcg64Mcg,
    // buffers
    jbuf: Vec<f64>,
    mbuf: Vec<f64>,
    bias: Vec<f64>,
}

impl Sim {
    /// An arm from a URDF, optionally carrying a payload URDF at the tool.
    pub fn new(urdf: &Path, payload: Option<&Path>, cfg: SimConfig) -> Result<Sim, RobotError> {
        let mut robot = Robot::from_urdf(urdf)?;
        if robot.dof() != N {
            return Err(RobotError::Input(format!("{}: the simulated LWR needs 7 joints, the model has {}", urdf.display(), robot.dof())));
        }
        let tool = robot.frame_index(&cfg.tool_link)?;
        let sensor = robot.frame_index(&cfg.sensor_link)?;
        // the payload: in the dynamics, and remembered for the sensor's load
        let (mut pm, mut pc) = (0.0, Vector3::zeros());
        if let Some(p) = payload {
            let before: (f64, Vector3<f64>) = Self::body_load(&robot, tool);
            robot.attach_payload_urdf(&cfg.tool_link, p)?;
            let after = Self::body_load(&robot, tool);
            pm = after.0 - before.0;
            if pm > 0.0 {
                // centre of the payload alone, in the tool frame
                let f = &robot.frames()[tool];
                let h = after.1 * after.0 - before.1 * before.0;
                let c_body = h / pm;
                pc = f.offset.inverse() * nalgebra::Point3::from(c_body).coords;
            }
        }
        if !cfg.gravity {
            robot.set_gravity(Vector3::zeros());
        }
        let j = robot.joints();
        let lower = Vec7::from_fn(|k, _| j[k].lower);
        let upper = Vec7::from_fn(|k, _| j[k].upper);
        let effort = Vec7::from_fn(|k, _| j[k].effort);
        let velocity = Vec7::from_fn(|k, _| j[k].velocity);
        let q = Vec7::from_row_slice(&cfg.q0);
        if (0..N).any(|k| q[k] < lower[k] || q[k] > upper[k]) || !q.iter().all(|v| v.is_finite()) {
            return Err(RobotError::Input(format!("q0 {:?} lies outside the joint limits", cfg.q0)));
        }
        let qd = Vec7::from_row_slice(&cfg.qd0);
        robot.update_kinematics(q.as_slice())?;
        let x0 = robot.frame_pose(tool);
        let mut s = Sim {
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(cfg.seed),
            x_d: x0.translation.vector,
            hold: None,
            r_d: x0.rotation,
            robot,
            tool,
            sensor,
            payload_mass: pm,
            payload_com: pc,
            q,
            qd,
            lower,
            upper,
            effort,
            velocity,
            state: SimState::default(),
            jbuf: vec![0.0; 6 * N],
            mbuf: vec![0.0; N * N],
            bias: vec![0.0; N],
            cfg,
        };
        s.observe(&[0.0; 6]);
        Ok(s)
    }

    fn body_load(robot: &Robot, frame: usize) -> (f64, Vector3<f64>) {
        let b = robot.frames()[frame].body.expect("the tool rides on a moving body");
        let body = &robot.bodies()[b];
        (body.mass, body.com())
    }

    /// The state after the last step.
    pub fn state(&self) -> &SimState {
        &self.state
    }
    /// The model.
    pub fn robot(&mut self) -> &mut Robot {
        &mut self.robot
    }
    /// Holds the command's spring about `at` from now on, in either set-point mode (the
    /// arm stopping: its safe spring pulls towards where it was when the stop began).
    pub fn hold_at(&mut self, at: Vector3<f64>) {
        self.hold = Some(at);
    }
    /// Ends a hold ([`Sim::hold_at`]): the command's spring acts per its set-point mode
    /// again (a controller that came back after its commands were lost).
    pub fn release_hold(&mut self) {
        self.hold = None;
    }

    /// The spring's set-point (for `Setpoint::Initial`).
    pub fn setpoint(&self) -> Vector3<f64> {
        self.x_d
    }
    /// The payload's mass and centre (tool frame).
    pub fn payload(&self) -> (f64, Vector3<f64>) {
        (self.payload_mass, self.payload_com)
    }
    /// Kinetic and potential energy of the arm and payload.
    pub fn energy(&mut self) -> (f64, f64) {
        let q = self.q;
        let qd = self.qd;
        self.robot.energy(q.as_slice(), qd.as_slice()).unwrap_or((f64::NAN, f64::NAN))
    }

    /// Advances by `dt` seconds under `cmd`, with `external` = (force, torque) applied at
    /// the tool in the base frame.
    pub fn step(&mut self, dt: f64, cmd: &CartesianCommand, external: &[f64; 6]) -> Result<&SimState, RobotError> {
        self.step_guided(dt, cmd, external, &[0.0; 6])
    }

    /// As [`Sim::step`], with also a `guide` wrench (base frame, at the tool) that acts on
    /// the robot's side of the wrist sensor, so the sensor does not feel it: a teacher
    /// holding the arm during kinesthetic teaching.
    pub fn step_guided(&mut self, dt: f64, cmd: &CartesianCommand, external: &[f64; 6], guide: &[f64; 6]) -> Result<&SimState, RobotError> {
        let h = dt / self.cfg.substeps.max(1) as f64;
        let mut both = [0.0; 6];
        for i in 0..6 {
            both[i] = external[i] + guide[i];
        }
        for _ in 0..self.cfg.substeps.max(1) {
            self.substep(h, Drive::Cartesian(cmd), &both)?;
        }
        self.observe(external);
        Ok(&self.state)
    }

    /// Advances by `dt` seconds under a joint impedance command (the KRC's controller, as
    /// FRI commands it), with `external` applied at the tool in the base frame.
    pub fn step_joint(&mut self, dt: f64, cmd: &JointCommand, external: &[f64; 6]) -> Result<&SimState, RobotError> {
        self.step_driven(dt, Drive::Joint(cmd), external, &[0.0; 6])
    }

    /// As [`Sim::step_joint`], with a teacher's `guide` wrench on the robot's side of the
    /// wrist sensor (not sensed), as in [`Sim::step_guided`]: kinesthetic teaching on the KRC.
    pub fn step_joint_guided(
        &mut self,
        dt: f64,
        cmd: &JointCommand,
        external: &[f64; 6],
        guide: &[f64; 6],
    ) -> Result<&SimState, RobotError> {
        self.step_driven(dt, Drive::Joint(cmd), external, guide)
    }

    /// Advances by `dt` seconds under the KRC's Cartesian impedance controller
    /// ([`FrameCommand`]), with `external` applied at the tool in the base frame.
    pub fn step_frame(&mut self, dt: f64, cmd: &FrameCommand, external: &[f64; 6]) -> Result<&SimState, RobotError> {
        self.step_driven(dt, Drive::Frame(cmd), external, &[0.0; 6])
    }

    /// As [`Sim::step_frame`], with a teacher's `guide` wrench (not sensed).
    pub fn step_frame_guided(
        &mut self,
        dt: f64,
        cmd: &FrameCommand,
        external: &[f64; 6],
        guide: &[f64; 6],
    ) -> Result<&SimState, RobotError> {
        self.step_driven(dt, Drive::Frame(cmd), external, guide)
    }

    /// `dt` seconds in substeps under one of the KRC's controllers, then the sensor.
    fn step_driven(&mut self, dt: f64, drive: Drive<'_>, external: &[f64; 6], guide: &[f64; 6]) -> Result<&SimState, RobotError> {
        let h = dt / self.cfg.substeps.max(1) as f64;
        let both: [f64; 6] = std::array::from_fn(|i| external[i] + guide[i]);
        for _ in 0..self.cfg.substeps.max(1) {
            self.substep(h, drive, &both)?;
        }
        self.observe(external);
        Ok(&self.state)
    }

    /// The arm's Jacobian at the tool (6×7 row-major: linear rows, then angular; base
    /// frame), its mass matrix (7×7 row-major) and its gravity torques, at the present
    /// joints (what a KRC reports in each measurement).
    pub fn dynamics(&mut self, jacobian: &mut [f64; 6 * N], mass: &mut [f64; N * N], gravity: &mut [f64; N]) -> Result<(), RobotError> {
        let q = self.q;
        self.robot.update_kinematics(q.as_slice())?;
        self.robot.frame_jacobian(self.tool, &mut self.jbuf);
        jacobian.copy_from_slice(&self.jbuf);
        self.robot.mass_matrix_current(&mut self.mbuf);
        mass.copy_from_slice(&self.mbuf);
        self.robot.rnea_current(&[0.0; N], &[0.0; N], &mut self.bias, true);
        gravity.copy_from_slice(&self.bias);
        Ok(())
    }

    fn substep(&mut self, h: f64, drive: Drive<'_>, ext: &[f64; 6]) -> Result<(), RobotError> {
        let q = self.q;
        let qd = self.qd;
        // kinematics, Jacobian, M, b = C q̇ + g
        self.robot.update_kinematics(q.as_slice())?;
        let x = self.robot.frame_pose(self.tool);
        self.robot.frame_jacobian(self.tool, &mut self.jbuf);
        let j = Jac::from_row_slice(&self.jbuf);
        let mut bias = std::mem::take(&mut self.bias);
        self.robot.rnea_current(qd.as_slice(), &[0.0; N], &mut bias, true);
        let mut mbuf = std::mem::take(&mut self.mbuf);
        self.robot.mass_matrix_current(&mut mbuf);
        let m = Mat7::from_row_slice(&mbuf);
        let b = Vec7::from_row_slice(&bias);
        self.bias = bias;
        self.mbuf = mbuf;
        let (tau_cmd, dq) = match drive {
            Drive::Cartesian(cmd) => self.cartesian(cmd, &q, &j, &x, &b),
            Drive::Joint(cmd) => {
                // the KRC's joint impedance: the spring about q_cmd, the added torque, and
                // the gravity it compensates; the damping implicit below
                let gv = self.gravity_now();
                let k = Vec7::from_row_slice(&cmd.stiffness);
                let tau = k.component_mul(&(Vec7::from_row_slice(&cmd.position) - q)) + Vec7::from_row_slice(&cmd.torque) + gv;
                let d = Mat7::from_diagonal(&Vec7::from_row_slice(&cmd.damping)) + Mat7::identity() * self.cfg.joint_damping;
                (tau, d)
            }
            Drive::Frame(cmd) => self.frame_impedance(cmd, &q, &j, &x),
        };
        // damping implicit: (M + h D_q) q̇⁺ = M q̇ + h (τ − b + Jᵀ W_ext)
        let wext = Vector6::from_row_slice(ext);
        let jt_w = j.transpose() * wext;
        let rhs = m * qd + (tau_cmd - b + jt_w) * h;
        let a = m + dq * h;
        let mut qd_new = a.cholesky().ok_or(RobotError::Singular)?.solve(&rhs);
        // the motors deliver τ − D_q q̇⁺; beyond the torque limits they saturate, and the
        // step is redone explicitly with the saturated torque
        let mut applied = tau_cmd - dq * qd_new;
        let mut saturated = false;
        for i in 0..N {
            if applied[i].abs() > self.effort[i] {
                saturated = true;
                applied[i] = applied[i].signum() * self.effort[i];
            }
        }
        if saturated {
            if self.state.saturated_steps == 0 {
                tracing::warn!("lwr-sim: a command exceeded the joint torque limits and was saturated");
            }
            self.state.saturated_steps += 1;
            let acc = m.cholesky().ok_or(RobotError::Singular)?.solve(&(applied - b + jt_w));
            qd_new = qd + acc * h;
        }
        // the joints' velocity limits (the LWR's drives stop there)
        let mut limited = false;
        for i in 0..N {
            if qd_new[i].abs() > self.velocity[i] {
                qd_new[i] = qd_new[i].signum() * self.velocity[i];
                limited = true;
            }
        }
        let mut q_new = q + qd_new * h;
        for i in 0..N {
            if q_new[i] < self.lower[i] {
                q_new[i] = self.lower[i];
                qd_new[i] = qd_new[i].max(0.0);
                limited = true;
            } else if q_new[i] > self.upper[i] {
                q_new[i] = self.upper[i];
                qd_new[i] = qd_new[i].min(0.0);
                limited = true;
            }
        }
        if limited {
            self.state.limit_steps += 1;
        }
        if !(q_new.iter().chain(qd_new.iter()).all(|v| v.is_finite())) {
            return Err(RobotError::Input("the simulation diverged (non-finite state)".into()));
        }
        self.q = q_new;
        self.qd = qd_new;
        self.state.tau.copy_from_slice(applied.as_slice());
        Ok(())
    }

    /// The Cartesian impedance controller's torque and damping matrix at q (see the crate
    /// documentation).
    fn cartesian(&mut self, cmd: &CartesianCommand, q: &Vec7, j: &Jac, x: &Isometry3<f64>, b: &Vec7) -> (Vec7, Mat7) {
        // controller, explicit part: springs and feed-forward force
        let k = Matrix3::from_row_slice(&cmd.stiffness);
        let d = Matrix3::from_row_slice(&cmd.damping);
        let xd = match (self.hold, self.cfg.setpoint) {
            (Some(h), _) => h,
            (None, Setpoint::Current) => x.translation.vector,
            (None, Setpoint::Initial) => self.x_d,
        };
        let f = Vector3::from_row_slice(&cmd.force) + k * (xd - x.translation.vector);
        let e_r = (self.r_d * x.rotation.inverse()).scaled_axis();
        let mrot = e_r * self.cfg.rotational_stiffness;
        let w = Vector6::new(f.x, f.y, f.z, mrot.x, mrot.y, mrot.z);
        let tau_null = self.posture(q, j);
        let comp = match self.cfg.compensation {
            Compensation::Full => *b,
            Compensation::Gravity => self.gravity_now(),
        };
        let tau_cmd = j.transpose() * w + tau_null + comp;
        // damping matrix (implicit)
        let mut dc = Matrix6::<f64>::zeros();
        dc.fixed_view_mut::<3, 3>(0, 0).copy_from(&d);
        dc.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * self.cfg.rotational_damping));
        let dq = j.transpose() * dc * j + Mat7::identity() * self.cfg.joint_damping;
        (tau_cmd, dq)
    }

    /// The KRC's Cartesian impedance controller ([`FrameCommand`]): torque and damping
    /// matrix at q. The posture's null-space spring as in [`Sim::step`]'s controller.
    fn frame_impedance(&mut self, cmd: &FrameCommand, q: &Vec7, j: &Jac, x: &Isometry3<f64>) -> (Vec7, Mat7) {
        let r = cmd.frame.rotation.to_rotation_matrix().into_inner();
        let diag = |v: &[f64]| r * Matrix3::from_diagonal(&Vector3::new(v[0], v[1], v[2])) * r.transpose();
        let (kt, kr) = (diag(&cmd.stiffness[..3]), diag(&cmd.stiffness[3..]));
        let (dt, dr) = (diag(&cmd.damping[..3]), diag(&cmd.damping[3..]));
        let f = kt * (cmd.frame.translation.vector - x.translation.vector) + Vector3::new(cmd.wrench[0], cmd.wrench[1], cmd.wrench[2]);
        let e_r = (cmd.frame.rotation * x.rotation.inverse()).scaled_axis();
        let m = kr * e_r + Vector3::new(cmd.wrench[3], cmd.wrench[4], cmd.wrench[5]);
        let w = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        let tau_null = self.posture(q, j);
        let gv = self.gravity_now();
        let mut dc = Matrix6::<f64>::zeros();
        dc.fixed_view_mut::<3, 3>(0, 0).copy_from(&dt);
        dc.fixed_view_mut::<3, 3>(3, 3).copy_from(&dr);
        (j.transpose() * w + tau_null + gv, j.transpose() * dc * j + Mat7::identity() * self.cfg.joint_damping)
    }

    /// The posture's spring towards q0, projected into the null space of the tool's task:
    /// Nᵀ t0 = t0 − Jᵀ (J Jᵀ)⁻¹ J t0 (N = I − J⁺J, J⁺ = Jᵀ (J Jᵀ)⁻¹); none at a singular
    /// configuration.
    fn posture(&self, q: &Vec7, j: &Jac) -> Vec7 {
        match (j * j.transpose()).cholesky() {
            Some(c) => {
                let t0 = (Vec7::from_row_slice(&self.cfg.q0) - *q) * self.cfg.nullspace_stiffness;
                t0 - j.transpose() * c.solve(&(j * t0))
            }
            None => Vec7::zeros(),
        }
    }

    /// g(q) at the kinematics last updated (in the buffer the bias terms use).
    fn gravity_now(&mut self) -> Vec7 {
        let mut g = std::mem::take(&mut self.bias);
        self.robot.rnea_current(&[0.0; N], &[0.0; N], &mut g, true);
        let gv = Vec7::from_row_slice(&g);
        self.bias = g;
        gv
    }

    fn observe(&mut self, ext: &[f64; 6]) {
        let q = self.q;
        if self.robot.update_kinematics(q.as_slice()).is_err() {
            return;
        }
        let tool = self.robot.frame_pose(self.tool);
        let s = self.robot.frame_pose(self.sensor);
        let g = self.robot.gravity();
        let fe = Vector3::new(ext[0], ext[1], ext[2]);
        let te = Vector3::new(ext[3], ext[4], ext[5]);
        let weight = g * self.payload_mass;
        let cp = tool * nalgebra::Point3::from(self.payload_com);
        let ps = s.translation.vector;
        let f_world = fe + weight;
        let t_world = te + (tool.translation.vector - ps).cross(&fe) + (cp.coords - ps).cross(&weight);
        let rt = s.rotation.inverse();
        let fs = rt * f_world;
        let ts = rt * t_world;
        let truth = [fs.x, fs.y, fs.z, ts.x, ts.y, ts.z];
        self.state.sensor_true = truth;
        for (i, (t, out)) in truth.iter().zip(self.state.sensor.iter_mut()).enumerate() {
            let (noise, res) =
                if i < 3 { (self.cfg.force_noise, self.cfg.force_resolution) } else { (self.cfg.torque_noise, self.cfg.torque_resolution) };
            let z: f64 = StandardNormal.sample(&mut self.rng);
            let v = t + noise * z;
            *out = if res > 0.0 { (v / res).round() * res } else { v };
        }
        self.state.q.copy_from_slice(self.q.as_slice());
        self.state.qd.copy_from_slice(self.qd.as_slice());
        self.state.tool = tool;
    }
}
