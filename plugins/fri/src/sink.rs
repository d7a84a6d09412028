//! The `fri` sink: the remote side of FRI. The KRC owns the cycle: the pipeline runs on
//! `Wall(driven_by: Some("lwr"))` (the node named as `lwr-sim` is), each tick started by a
//! measurement's arrival (`wait_cycle`); the step answers it at once.
//!
//! It commands the learned impedance the paper's way (Rozo et al. 2013: τ = Jᵀ F +
//! damping + dynamics): joint impedance with zero joint stiffness and the additional joint
//! torque τ = Jᵀ [F − D ẋ; K_rot e_R − D_rot ω], J the KRC's Jacobian from the
//! measurement, ẋ = J q̇ with q̇ differenced from the measured joints; the policy's spring
//! K (x̂ − x) is in its F. The KRC adds the gravity of the arm and its payload. Outside
//! command mode, and for a measurement it cannot use, it answers with the KRC's joint
//! spring about the joints last measured whole; when command mode starts it ramps from its
//! safe spring to the command over `ramp_s`, and back to it (about where the tool is then)
//! when the command is older than `max_command_age_s` or the run stops. Every datagram it
//! sends is checked: finite, torques within the LWR's limits.

use crate::cartesian::{self, Jac, Mat7, MAX_ROTATIONAL_STIFFNESS, MAX_TRANSLATIONAL_STIFFNESS};
use crate::packet::{pose_to_fri, Command, Measurement, State, Strategy, COMMAND_LEN, FRI_ORDER, JOINTS, MEASUREMENT_LEN, REMOTE_PORT};
use crate::packet::{MAX_JOINT_STIFFNESS, TORQUE_LIMITS};
use nalgebra::{Isometry3, Matrix3, Rotation3, SVector, Translation3, UnitQuaternion, Vector3, Vector6};
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};
use supple_msgs::{Impedance, Time};
use supple_plugin_api::{DeclaredParams, Node, NodeContext, NodeError, ParamError, Params, Plugin, PluginInfo, Ports, Role, StepIo};

supple_plugin_api::ports! {
    inputs {
        cmd: Impedance, optional => "stiffness, damping and force command";
    }
    outputs {
        joints: JointState => "measured positions, velocities (differenced), torques";
        tool: PoseStamped => "measured tool pose, base frame";
        wrench: WrenchStamped => "the KRC's estimate of the external wrench at the tool";
    }
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
struct SinkParams {
    /// the remote side's UDP address, where the KRC sends
    #[param(default = format!("0.0.0.0:{REMOTE_PORT}"))]
    listen: String,
    /// ramp from the safe spring to the command (and back), s
    #[param(default = 0.5)]
    ramp_s: f64,
    /// a command older than this is lost: the safe spring
    #[param(default = 0.1)]
    max_command_age_s: f64,
    /// the safe spring, N/m (about where the tool is)
    #[param(default = 300.0)]
    safe_stiffness: f64,
    /// its damping, N·s/m
    #[param(default = 60.0)]
    safe_damping: f64,
    /// holds the tool's orientation, N·m/rad
    #[param(default = 150.0)]
    rotational_stiffness: f64,
    /// N·m·s/rad
    #[param(default = 10.0)]
    rotational_damping: f64,
    /// the paper's joint torques Jᵀ F, or FRI's Cartesian impedance in the stiffness's eigenbasis (set KRL's strategy to match)
    #[param(default, ty = "JointImpedance | CartesianImpedance")]
    strategy: Strategy,
    /// the KRC's Jacobian from each measurement, or supple-robot's from a URDF at the measured joints
    #[param(default, ty = "Krc | Model(urdf, tool_link)")]
    jacobian: JacobianSource,
    /// kinesthetic teaching: no command taken; in command mode it ramps from the safe spring to the KRC's gravity compensation (zero stiffness, the payload the KRC's load data names), the tool's orientation held, and back when the run stops
    #[param(default = false)]
    gravity_compensation: bool,
}

/// Where the sink's Jacobian comes from.
#[derive(serde::Deserialize, Clone, Debug, Default, PartialEq)]
#[serde(deny_unknown_fields)]
enum JacobianSource {
    /// The KRC's, from the measurement (it includes the tool the KRC was told of).
    #[default]
    Krc,
    /// supple-robot's, from a URDF at the measured joints, at the link `tool_link`.
    Model {
        urdf: String,
        #[serde(default = "d_tool_link")]
        tool_link: String,
    },
}
fn d_tool_link() -> String {
    "tool".into()
}

fn parse(params: &Params) -> Result<(SinkParams, SocketAddr), ParamError> {
    let p: SinkParams = params.parse()?;
    let addr = p.listen.parse::<SocketAddr>().map_err(|_| ParamError::new(format!("fri: listen {:?}: expected ip:port", p.listen)))?;
    for (name, v) in [
        ("ramp_s", p.ramp_s),
        ("max_command_age_s", p.max_command_age_s),
        ("safe_stiffness", p.safe_stiffness),
        ("safe_damping", p.safe_damping),
        ("rotational_stiffness", p.rotational_stiffness),
        ("rotational_damping", p.rotational_damping),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ParamError::new(format!("fri: {name} is {v}; expected a finite value > 0")));
        }
    }
    if p.safe_stiffness > 5000.0 || p.rotational_stiffness > 300.0 {
        return Err(ParamError::new("fri: the LWR's Cartesian stiffness is at most 5000 N/m and 300 N·m/rad"));
    }
    Ok((p, addr))
}

/// The `fri` plugin.
pub struct FriPlugin;

impl Plugin for FriPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "fri".into(),
            role: Role::Sink,
            doc: "the KUKA LWR 4 over FRI 1.x: the learned impedance as joint torques Jᵀ F (the paper's law); drives the clock".into(),
            params: SinkParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse(params)?;
        Ok(declared_ports())
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let (p, addr) = parse(params)?;
        let model = match &p.jacobian {
            JacobianSource::Krc => None,
            JacobianSource::Model { urdf, tool_link } => {
                let path = ctx.resolve(urdf);
                let robot = supple_robot::Robot::from_urdf(&path).map_err(|e| format!("fri: jacobian's urdf {}: {e}", path.display()))?;
                if robot.dof() != JOINTS {
                    return Err(format!("fri: jacobian's urdf {}: {} joints; the LWR has 7", path.display(), robot.dof()).into());
                }
                let frame = robot.frame_index(tool_link).map_err(|e| format!("fri: jacobian's tool_link {tool_link:?}: {e}"))?;
                Some(Model { robot, frame, buf: vec![0.0; 6 * JOINTS] })
            }
        };
        let mut sink = FriSink::new(p, addr);
        sink.model = model;
        Ok(Box::new(sink))
    }
}

/// A pose from FRI's 3×4 row-major matrix (rotation at 0, 1, 2, 4, 5, 6, 8, 9, 10; the
/// position at 3, 7, 11).
fn pose_of(c: &[f32; 12]) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let e = |i: usize| c[i] as f64;
    let r = Rotation3::from_matrix(&Matrix3::new(e(0), e(1), e(2), e(4), e(5), e(6), e(8), e(9), e(10)));
    (Vector3::new(e(3), e(7), e(11)), UnitQuaternion::from_rotation_matrix(&r))
}
type Vec7 = SVector<f64, JOINTS>;

/// What the sink counted.
#[derive(Clone, Copy, Debug, Default)]
pub struct SinkStats {
    /// Measurements answered.
    pub answered: u64,
    /// Datagrams that were no measurement, or from another host than the KRC's: dropped.
    pub refused: u64,
    /// Measurements with a non-finite value: answered with no torque.
    pub invalid: u64,
    /// Torques clamped to the LWR's limits.
    pub clamped: u64,
    /// Cycles with the safe spring because the command was old or absent.
    pub stale_cycles: u64,
    /// Cycles in command mode.
    pub command_cycles: u64,
    /// Measurements passed over for a newer one queued behind them (the tick came late).
    pub skipped: u64,
    /// Command-mode cycles with the KRC in another control strategy than the sink's: held.
    pub wrong_strategy: u64,
    /// Cycles the model's tool was more than 1 cm from the KRC's (`jacobian: Model`).
    pub model_mismatch: u64,
}

/// The model the Jacobian comes from (`jacobian: Model`), with its buffer.
struct Model {
    robot: supple_robot::Robot,
    frame: usize,
    buf: Vec<f64>,
}

/// Below this, N/m, an axis is too soft to carry the command's force as a spring's pull.
const MIN_PULLING_STIFFNESS: f64 = 1.0;
/// The farthest the commanded frame is put from the tool to pull with the force, m (the
/// rest of the force goes in the TCP wrench).
const MAX_OFFSET_M: f64 = 0.05;
/// The rotational stiffness commanded with the eigenbasis as the frame, N·m/rad: KUKA's
/// lowest (0.01).
const ROTATIONAL_FLOOR: f64 = 0.01;

/// The time from a measurement's arrival to its answer's sending, in microsecond bins
/// (fixed: nothing allocated per cycle), with the largest seen.
struct AnswerTimes {
    bins: Box<[u32; 5000]>,
    over: u64,
    max_ns: u64,
    n: u64,
}

impl AnswerTimes {
    fn add(&mut self, ns: u64) {
        self.n += 1;
        self.max_ns = self.max_ns.max(ns);
        match self.bins.get_mut((ns / 1000) as usize) {
            Some(b) => *b += 1,
            None => self.over += 1,
        }
    }
    /// The quantile q (0..1), in ns (the bin's upper edge); `u64::MAX` past 5 ms.
    fn quantile(&self, q: f64) -> u64 {
        let want = (q * self.n as f64).ceil() as u64;
        let mut seen = 0u64;
        for (i, b) in self.bins.iter().enumerate() {
            seen += u64::from(*b);
            if seen >= want.max(1) {
                return (i as u64 + 1) * 1000;
            }
        }
        if self.n == 0 {
            0
        } else {
            u64::MAX
        }
    }
}

struct FriSink {
    p: SinkParams,
    arrived: Option<Instant>,
    answer_times: AnswerTimes,
    addr: SocketAddr,
    socket: Option<UdpSocket>,
    krc: Option<SocketAddr>,
    m: Measurement,
    fresh: bool,
    buf: [u8; 2048],
    out: [u8; COMMAND_LEN],
    cmd: Command,
    counter: u16,
    /// The previous cycle's joints, for q̇.
    q_prev: Option<Vec7>,
    qd: Vec7,
    /// 0 at the safe spring, 1 at the command.
    blend: f64,
    /// Where the safe spring pulls, and the orientation held.
    hold: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    state: State,
    stopping: bool,
    /// The last cycle ramped towards the command (not the safe spring).
    was_live: bool,
    /// The last joints measured whole (finite), once there were any.
    last_joints: Option<[f32; JOINTS]>,
    /// The last tool pose measured whole.
    last_pose: Option<[f32; 12]>,
    /// The stamp of the command in use, and where the tool was when it came.
    seen: Option<(Time, Vector3<f64>)>,
    model: Option<Model>,
    stats: SinkStats,
    name: String,
}

impl FriSink {
    fn new(p: SinkParams, addr: SocketAddr) -> FriSink {
        FriSink {
            p,
            arrived: None,
            answer_times: AnswerTimes { bins: Box::new([0; 5000]), over: 0, max_ns: 0, n: 0 },
            addr,
            socket: None,
            krc: None,
            m: Measurement::default(),
            fresh: false,
            buf: [0; 2048],
            out: [0; COMMAND_LEN],
            cmd: Command::default(),
            counter: 0,
            q_prev: None,
            qd: Vec7::zeros(),
            blend: 0.0,
            hold: None,
            state: State::Off,
            stopping: false,
            was_live: false,
            last_joints: None,
            last_pose: None,
            seen: None,
            model: None,
            stats: SinkStats::default(),
            name: String::new(),
        }
    }

    /// The command for the present measurement (the paper's law, or its Cartesian
    /// impedance form, blended with the safe spring); fills `self.cmd`.
    fn law(&mut self, impedance: Option<&Impedance>, now: Time) -> Option<Jac> {
        let m = &self.m;
        let q = Vec7::from_iterator(m.msr_jnt_pos.iter().map(|&v| v as f64));
        let dt = (m.interface.desired_msr_sample_time as f64).clamp(0.001, 0.1);
        // q̇ by the difference over the cycle, smoothed (half from the new difference)
        if let Some(qp) = self.q_prev {
            self.qd = self.qd * 0.5 + (q - qp) / dt * 0.5;
        }
        self.q_prev = Some(q);
        let (x, rot) = pose_of(&m.msr_cart_pos);
        let j = match self.jacobian(&q, &x) {
            Some(j) => j,
            None => {
                // the model could not say (joints outside it): nothing safe to add
                self.stats.invalid += 1;
                self.hold_answer();
                return None;
            }
        };
        let v = j * self.qd;
        let (xd, w) = (Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]));
        let (hold_x, hold_r) = *self.hold.get_or_insert((x, rot));
        // the command, if fresh: K, D, F as the policy sends them (its spring in F)
        let age_ok = |i: &Impedance| (now.as_secs_f64() - i.header.stamp.as_secs_f64()) <= self.p.max_command_age_s;
        let live = impedance.filter(|i| {
            age_ok(i)
                && !i.safe_mode
                && i.stiffness.iter().chain(&i.damping).chain(&[i.force.x, i.force.y, i.force.z]).all(|v| v.is_finite())
        });
        // gravity compensation needs no command: the KRC's own, the sink adding nothing
        let commanded = live.is_some() || self.p.gravity_compensation;
        let target = if commanded && !self.stopping { 1.0 } else { 0.0 };
        if !commanded {
            self.stats.stale_cycles += 1;
        }
        // the command lost (or the run stopping): the safe spring holds about where the
        // tool is now, not where command mode began (the table may have travelled since)
        let (hold_x, hold_r) = if target == 0.0 && self.was_live {
            let h = (x, hold_r);
            self.hold = Some(h);
            h
        } else {
            (hold_x, hold_r)
        };
        self.was_live = target == 1.0;
        // ramp towards the target
        let step = dt / self.p.ramp_s;
        self.blend = if target > self.blend { (self.blend + step).min(1.0) } else { (self.blend - step).max(0.0) };
        // the safe spring and the command, blended: K, D and F (the spring's pull in F)
        let (ks, ds) = (self.p.safe_stiffness, self.p.safe_damping);
        let safe = (Matrix3::identity() * ks, Matrix3::identity() * ds, (hold_x - x) * ks);
        // the policy's mode (lwr-sim's `setpoint: Current`): its spring is in F, made at
        // the tool's place when the command came, F = K (x̂ − x_then). Until the next one
        // the spring is closed here, F + K (x_then − x) = K (x̂ − x), so K is rendered at the
        // KRC's rate whatever the policy's
        let learned = match live {
            Some(i) => {
                let stamp = i.header.stamp;
                let x_then = match self.seen {
                    Some((t, at)) if t == stamp => at,
                    _ => {
                        self.seen = Some((stamp, x));
                        x
                    }
                };
                let k = Matrix3::from_row_slice(&i.stiffness);
                (k, Matrix3::from_row_slice(&i.damping), Vector3::new(i.force.x, i.force.y, i.force.z) + k * (x_then - x))
            }
            None if self.p.gravity_compensation => (Matrix3::zeros(), Matrix3::zeros(), Vector3::zeros()),
            None => safe,
        };
        let b = self.blend;
        let (k, d, f) = (safe.0 * (1.0 - b) + learned.0 * b, safe.1 * (1.0 - b) + learned.1 * b, safe.2 * (1.0 - b) + learned.2 * b);
        let e_r = (hold_r * rot.inverse()).scaled_axis();
        let moment = e_r * self.p.rotational_stiffness - w * self.p.rotational_damping;
        match self.p.strategy {
            Strategy::JointImpedance => {
                let force = f - d * xd;
                let wrench = Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
                let mut tau = j.transpose() * wrench;
                for (i, t) in tau.iter_mut().enumerate() {
                    if t.abs() > TORQUE_LIMITS[i] {
                        *t = t.signum() * TORQUE_LIMITS[i];
                        self.stats.clamped += 1;
                    }
                }
                self.cmd.cmd_flags = Strategy::JointImpedance.flags();
                for i in 0..JOINTS {
                    self.cmd.jnt_pos[i] = self.m.msr_jnt_pos[i];
                    self.cmd.jnt_stiffness[i] = 0.0;
                    self.cmd.jnt_damping[i] = 0.0;
                    self.cmd.add_jnt_trq[i] = tau[i] as f32;
                }
            }
            Strategy::CartesianImpedance => self.cartesian(&j, (k, d, f), (x, rot), xd, moment),
        }
        Some(j)
    }

    /// FRI's Cartesian impedance for a blended (K, D, F): the commanded frame is K's
    /// eigenbasis V, its diagonal stiffness the eigenvalues λ; F is the spring's pull, so
    /// the frame's origin sits at x + V Λ⁺ Vᵀ F (the KRC's spring then pulls with F and
    /// renders K about it at the KRC's own rate). What FRI's diagonals cannot carry goes
    /// in the TCP wrench: the force along axes too soft to pull with (λ < 1 N/m) or beyond
    /// the offset's bound, the damping's part off the axes or beyond d = 1. The frame's
    /// orientation is also the KRC's orientation set-point, so its rotational spring is at
    /// the floor (and cancelled), and the tool's orientation is held by the sink's moment.
    fn cartesian(
        &mut self,
        j: &Jac,
        (k, d, f): (Matrix3<f64>, Matrix3<f64>, Vector3<f64>),
        (x, rot): (Vector3<f64>, UnitQuaternion<f64>),
        xd: Vector3<f64>,
        moment: Vector3<f64>,
    ) {
        let (v, lam) = cartesian::eigenbasis(&k);
        let vm = *v.matrix();
        let lam = lam.map(|l| l.min(MAX_TRANSLATIONAL_STIFFNESS));
        let fv = vm.transpose() * f;
        let mut offset = Vector3::zeros();
        let mut rest = Vector3::zeros();
        for i in 0..3 {
            if lam[i] >= MIN_PULLING_STIFFNESS {
                offset[i] = (fv[i] / lam[i]).clamp(-MAX_OFFSET_M, MAX_OFFSET_M);
            }
            rest[i] = fv[i] - lam[i] * offset[i];
        }
        // the damping: normalised along each axis, by the tool's inertia there
        let mass = Mat7::from_iterator(self.m.mass_matrix.iter().map(|&v| v as f64)).transpose();
        let lambda = cartesian::operational_inertia(j, &mass);
        let along = cartesian::inertia_along(lambda.as_ref(), &vm);
        let dv = vm.transpose() * d * vm;
        let mut normalised = [0.0f64; 3];
        let mut realised = Vector3::zeros();
        for i in 0..3 {
            let critical = cartesian::damping_of(1.0, lam[i], along[i]);
            if critical > 0.0 {
                normalised[i] = (dv[(i, i)] / critical).clamp(0.0, 1.0);
                realised[i] = normalised[i] * critical;
            }
        }
        let d_rest = d - vm * Matrix3::from_diagonal(&realised) * vm.transpose();
        let force = vm * rest - d_rest * xd;
        // the KRC's rotational spring at the floor pulls towards V: cancelled here
        let frame_r = UnitQuaternion::from_rotation_matrix(&v);
        let moment = moment - (frame_r * rot.inverse()).scaled_axis() * ROTATIONAL_FLOOR;
        let mut wrench = Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
        // the wrench's joint torques within the LWR's: scaled down as a whole if not
        let tau = j.transpose() * wrench;
        let over = tau.iter().zip(TORQUE_LIMITS).map(|(t, l)| t.abs() / l).fold(0.0, f64::max);
        if over > 1.0 {
            wrench /= over * (1.0 + 1e-6);
            self.stats.clamped += 1;
        }
        let frame = Isometry3::from_parts(Translation3::from(x + vm * offset), frame_r);
        let stiffness = [lam[0], lam[1], lam[2], ROTATIONAL_FLOOR, ROTATIONAL_FLOOR, ROTATIONAL_FLOOR];
        let damping = [normalised[0], normalised[1], normalised[2], 0.0, 0.0, 0.0];
        self.cmd.cmd_flags = Strategy::CartesianImpedance.flags();
        self.cmd.cart_pos = pose_to_fri(&frame);
        self.cmd.cart_stiffness = FRI_ORDER.map(|i| stiffness[i] as f32);
        self.cmd.cart_damping = FRI_ORDER.map(|i| damping[i] as f32);
        self.cmd.add_tcp_ft = FRI_ORDER.map(|i| wrench[i] as f32);
        self.cmd.jnt_pos = self.m.msr_jnt_pos;
        self.cmd.add_jnt_trq = [0.0; JOINTS];
        self.cmd.jnt_stiffness = [0.0; JOINTS];
        self.cmd.jnt_damping = [0.0; JOINTS];
    }

    /// The Jacobian at the measured joints, model row order: the KRC's, or the model's
    /// (whose tool, when it strays more than 1 cm from the KRC's, is counted and warned of
    /// once: the URDF or the tool link is not the KRC's).
    fn jacobian(&mut self, q: &Vec7, x: &Vector3<f64>) -> Option<Jac> {
        match self.model.as_mut() {
            None => {
                let mut j = Jac::zeros();
                for (model_row, fri_row) in FRI_ORDER.iter().enumerate() {
                    for k in 0..JOINTS {
                        j[(model_row, k)] = self.m.jacobian[fri_row * JOINTS + k] as f64;
                    }
                }
                Some(j)
            }
            Some(model) => {
                model.robot.update_kinematics(q.as_slice()).ok()?;
                model.robot.frame_jacobian(model.frame, &mut model.buf);
                let at = model.robot.frame_pose(model.frame).translation.vector;
                if (at - x).norm() > 0.01 {
                    if self.stats.model_mismatch == 0 {
                        tracing::warn!(
                            "{}: the model's tool is {:.1} mm from the KRC's measured pose: is the URDF or tool_link the KRC's tool?",
                            self.name,
                            (at - x).norm() * 1e3
                        );
                    }
                    self.stats.model_mismatch += 1;
                }
                Some(Jac::from_row_slice(&model.buf))
            }
        }
    }

    /// The answer when the KRC is not in command mode (it ignores the command then), or
    /// when a measurement cannot be used, in the KRC's control strategy: joint impedance's
    /// spring about the last joints measured whole (1000 N·m/rad, damping 0.7), or Cartesian
    /// impedance's safe spring about the last pose measured whole; no torque or wrench
    /// added, so the payload is never left without a spring. Before anything was measured
    /// whole there is nothing to hold to: no spring then (the KRC compensates the gravity).
    fn hold_answer(&mut self) {
        let strategy = Strategy::from_wire(self.m.robot.control).unwrap_or(self.p.strategy);
        let (ks, kr) = (self.p.safe_stiffness as f32, self.p.rotational_stiffness as f32);
        self.cmd.hold(strategy, self.last_joints, self.last_pose, [ks, ks, ks, kr, kr, kr]);
    }

    /// Whether a command is within the LWR's limits, whatever the strategy: joint
    /// stiffness, damping and torques; Cartesian stiffness, damping, and the TCP wrench's
    /// joint torques (by the Jacobian the command was made with).
    fn within_limits(&self, j: Option<&Jac>) -> bool {
        let c = &self.cmd;
        let joint = (0..JOINTS).all(|i| {
            (0.0..=MAX_JOINT_STIFFNESS as f32).contains(&c.jnt_stiffness[i])
                && (0.0..=1.0).contains(&c.jnt_damping[i])
                && (c.add_jnt_trq[i].abs() as f64) <= TORQUE_LIMITS[i]
        });
        let cart = (0..6).all(|i| {
            // FRI's order: x y z, then Rz Ry Rx
            let max = if i < 3 { MAX_TRANSLATIONAL_STIFFNESS } else { MAX_ROTATIONAL_STIFFNESS };
            (0.0..=max as f32).contains(&c.cart_stiffness[i]) && (0.0..=1.0).contains(&c.cart_damping[i])
        });
        let wrench = match j {
            Some(j) => {
                let w = Vector6::from_iterator(FRI_ORDER.iter().map(|&i| c.add_tcp_ft[i] as f64));
                (j.transpose() * w).iter().zip(TORQUE_LIMITS).all(|(t, l)| t.abs() <= l)
            }
            None => c.add_tcp_ft.iter().all(|v| *v == 0.0),
        };
        joint && cart && wrench
    }
}

impl Node for FriSink {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        self.name = ctx.name.clone();
        let s = UdpSocket::bind(self.addr).map_err(|e| format!("{}: the FRI port {}: {e}", ctx.name, self.addr))?;
        tracing::info!("{}: waiting for the KRC's measurements on {}", ctx.name, s.local_addr().map(|a| a.to_string()).unwrap_or_default());
        self.socket = Some(s);
        Ok(())
    }

    fn wait_cycle(&mut self, timeout: Duration) -> Result<bool, NodeError> {
        let Some(s) = self.socket.as_ref() else { return Err("fri: not started".into()) };
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            let _ = s.set_read_timeout(Some(left));
            let (n, from) = match s.recv_from(&mut self.buf) {
                Ok(x) => x,
                Err(_) => return Ok(false),
            };
            // the first KRC heard is the KRC; another sender is not
            if self.krc.is_some_and(|k| k != from) || n != MEASUREMENT_LEN {
                self.stats.refused += 1;
                continue;
            }
            match Measurement::decode(&self.buf[..n]) {
                Ok(m) => {
                    self.arrived = Some(Instant::now());
                    self.krc = Some(from);
                    self.m = m;
                    self.fresh = true;
                    // a tick that came late finds the next measurement queued behind this
                    // one: answer the newest, or every answer after would be a cycle late
                    let _ = s.set_nonblocking(true);
                    while let Ok((n, from)) = s.recv_from(&mut self.buf) {
                        match Measurement::decode(&self.buf[..n]) {
                            Ok(m) if Some(from) == self.krc => {
                                self.m = m;
                                self.arrived = Some(Instant::now());
                                self.stats.skipped += 1;
                            }
                            _ => self.stats.refused += 1,
                        }
                    }
                    let _ = s.set_nonblocking(false);
                    return Ok(true);
                }
                Err(_) => self.stats.refused += 1,
            }
        }
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        self.stopping |= io.stopping;
        if !std::mem::take(&mut self.fresh) {
            return Ok(());
        }
        let state = self.m.interface.state;
        if state != self.state {
            tracing::info!("{}: the KRC is in {state:?} mode (quality {:?})", self.name, self.m.interface.quality);
            if state == State::Command {
                // command mode begins at the safe spring about where the tool is
                self.blend = 0.0;
                self.hold = None;
            }
            self.state = state;
        }
        // what the law reads must be whole: the joints, the pose, the Jacobian, and for
        // Cartesian impedance's damping the mass matrix
        let mass_ok = self.p.strategy == Strategy::JointImpedance || self.m.mass_matrix.iter().all(|v| v.is_finite());
        let finite = self.m.msr_jnt_pos.iter().chain(&self.m.msr_cart_pos).chain(&self.m.jacobian).all(|v| v.is_finite()) && mass_ok;
        if self.m.msr_jnt_pos.iter().all(|v| v.is_finite()) {
            self.last_joints = Some(self.m.msr_jnt_pos);
        }
        if crate::packet::pose_from_fri(&self.m.msr_cart_pos).is_some() {
            self.last_pose = Some(self.m.msr_cart_pos);
        }
        let mut jac = None;
        if !finite {
            self.stats.invalid += 1;
            self.hold_answer();
        } else if state == State::Command && Strategy::from_wire(self.m.robot.control) != Some(self.p.strategy) {
            // KRL chose another strategy than this sink's: its commands would be refused
            if self.stats.wrong_strategy == 0 {
                tracing::warn!(
                    "{}: the KRC is in control strategy {} but this sink commands {:?}: holding (set the strategy in KRL before friStart)",
                    self.name,
                    self.m.robot.control,
                    self.p.strategy
                );
            }
            self.stats.wrong_strategy += 1;
            self.hold_answer();
            self.blend = 0.0;
            self.hold = None;
        } else if state == State::Command {
            self.stats.command_cycles += 1;
            let now = io.now;
            jac = self.law(io.read(input::cmd), now);
        } else {
            self.hold_answer();
            self.blend = 0.0;
            self.hold = None;
        }
        if !self.cmd.all_finite() || !self.within_limits(jac.as_ref()) {
            self.stats.invalid += 1;
            self.hold_answer();
        }
        self.cmd.answering(&self.m, &mut self.counter);
        self.cmd.encode(&mut self.out);
        if let (Some(s), Some(k)) = (self.socket.as_ref(), self.krc) {
            let _ = s.send_to(&self.out, k);
            self.stats.answered += 1;
            if let Some(t) = self.arrived.take() {
                self.answer_times.add(t.elapsed().as_nanos() as u64);
            }
        }
        // the outputs, as lwr-sim gives them
        let now = io.now;
        let m = self.m;
        if finite {
            let joints = io.write(output::joints)?;
            joints.header.stamp = now;
            if joints.position.len() != JOINTS {
                joints.position.resize(JOINTS, 0.0);
                joints.velocity.resize(JOINTS, 0.0);
                joints.effort.resize(JOINTS, 0.0);
            }
            for i in 0..JOINTS {
                joints.position[i] = m.msr_jnt_pos[i] as f64;
                joints.velocity[i] = self.qd[i];
                joints.effort[i] = m.msr_jnt_trq[i] as f64;
            }
            let (p, q) = pose_of(&m.msr_cart_pos);
            let tool = io.write(output::tool)?;
            tool.header.stamp = now;
            tool.pose.position = supple_msgs::Point { x: p.x, y: p.y, z: p.z };
            tool.pose.orientation = supple_msgs::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w };
            let f = &m.est_ext_tcp_ft;
            if f.iter().all(|v| v.is_finite()) {
                let w = io.write(output::wrench)?;
                w.header.stamp = now;
                let v = FRI_ORDER.map(|i| f[i] as f64);
                w.wrench.force = supple_msgs::Vector3 { x: v[0], y: v[1], z: v[2] };
                w.wrench.torque = supple_msgs::Vector3 { x: v[3], y: v[4], z: v[5] };
            }
        }
        Ok(())
    }

    fn ready_to_stop(&self) -> bool {
        // at the safe spring, or the KRC not commanding
        self.blend <= 0.0 || self.state != State::Command
    }

    fn stop(&mut self) -> Result<(), NodeError> {
        let s = self.stats;
        tracing::info!(
            "{}: {} measurements answered ({} in command mode), {} refused, {} invalid, {} torques clamped, {} cycles at the safe spring",
            self.name,
            s.answered,
            s.command_cycles,
            s.refused,
            s.invalid,
            s.clamped,
            s.stale_cycles
        );
        Ok(())
    }

    fn counters(&self) -> Vec<(String, u64)> {
        let s = self.stats;
        vec![
            ("answered".into(), s.answered),
            ("command_cycles".into(), s.command_cycles),
            ("refused".into(), s.refused),
            ("invalid".into(), s.invalid),
            ("clamped".into(), s.clamped),
            ("stale_cycles".into(), s.stale_cycles),
            ("skipped".into(), s.skipped),
            ("wrong_strategy".into(), s.wrong_strategy),
            ("model_mismatch".into(), s.model_mismatch),
            // from a measurement's arrival to its answer sent, ns
            ("answer_p50_ns".into(), self.answer_times.quantile(0.5)),
            ("answer_p99_ns".into(), self.answer_times.quantile(0.99)),
            ("answer_max_ns".into(), self.answer_times.max_ns),
        ]
    }
}
