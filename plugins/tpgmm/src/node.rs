//! `tpgmm-policy`: the learned impedance policy as a pipeline node.
//!
//! Inputs: `pose` (the tool's PoseStamped, giving x), `wrench` (the wrist F/T, giving F
//! and T), and one `frame_<name>` PoseStamped per moving frame; ξ is `[x]`, `[x; F]` or
//! `[x; F; T]` for D = 3, 6, 9, and a moving frame's pose (R, p) gives A = blockdiag(R, …)
//! and b = [p; 0; …]. Output: `cmd`, an Impedance message.
//!
//! Safety (DESIGN.md): an input older than `max_age_s` (or never received), or a step the
//! model cannot evaluate, sends the command to `safe_stiffness` (isotropic) and zero
//! force, ramped linearly over `ramp_s` from the last command, with `safe_mode` set; the
//! event is logged once per episode. When the run stops (Ctrl-C, SIGTERM), the command
//! ramps to the same safe command over `ramp_s`, and the node is ready to stop once it is
//! there. Stiffness stays within [k_min, k_max] and the force below f_max by construction
//! of [`Policy`].

use crate::data::pose_frame;
use crate::model::TpGmm;
use crate::policy::{damping_for, Policy, PolicyConfig};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion};
use serde::Deserialize;
use supple_msgs::{MsgType, PoseStamped, Time};
use supple_plugin_api::*;

supple_plugin_api::ports! {
    inputs {
        pose: PoseStamped => "tool pose: x";
        wrench: WrenchStamped => "wrist wrench: F and T of ξ";
    }
    outputs {
        cmd: Impedance => "stiffness, damping and force command";
    }
}

/// How a model frame is given.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum FrameSource {
    /// The frame is the robot base: A = I, b = 0.
    Fixed,
    /// The frame moves: its pose arrives on input `frame_<name>`.
    Pose,
}

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PolicyParams {
    /// model file (RON) with stiffness, relative to the pipeline
    model: String,
    /// the model's frames in order; Pose frames get an input `frame_<name>`
    #[param(ty = "[(String, Fixed | Pose)]")]
    frames: Vec<(String, FrameSource)>,
    /// smallest stiffness eigenvalue, N/m
    #[param(default = PolicyConfig::default().k_min)]
    k_min: f64,
    /// largest stiffness eigenvalue, N/m
    #[param(default = PolicyConfig::default().k_max)]
    k_max: f64,
    /// largest force command, N
    #[param(default = PolicyConfig::default().f_max)]
    f_max: f64,
    /// ζ of the damping 2ζ√(K m)
    #[param(default = PolicyConfig::default().damping_ratio)]
    damping_ratio: f64,
    /// apparent mass for the damping, kg
    #[param(default = PolicyConfig::default().mass)]
    mass: f64,
    /// isotropic stiffness when an input is stale, N/m
    #[param(default = 200.0)]
    safe_stiffness: f64,
    /// an input older than this is stale, s
    #[param(default = 0.1)]
    max_age_s: f64,
    /// time to ramp to the safe command, s
    #[param(default = 0.5)]
    ramp_s: f64,
    /// frame of the command
    #[param(default = "base")]
    frame_id: String,
    /// low-pass time constant of the activations, s (0: Eq. 2 as is); breaks the loop through the wrench, which holds the last force command
    #[param(default = 0.05)]
    activation_tau_s: f64,
}

impl PolicyParams {
    /// The policy's limits and filter, for a node stepping every `step_s` seconds.
    fn config(&self, step_s: f64) -> PolicyConfig {
        PolicyConfig {
            k_min: self.k_min,
            k_max: self.k_max,
            f_max: self.f_max,
            damping_ratio: self.damping_ratio,
            mass: self.mass,
            activation_tau_s: self.activation_tau_s,
            step_s,
        }
    }
}

fn parse(params: &Params) -> Result<PolicyParams, ParamError> {
    let p: PolicyParams = params.parse()?;
    // the step is the node's rate, known when it is made; the default one checks the rest
    p.config(PolicyConfig::default().step_s).check().map_err(ParamError::new)?;
    if !(p.safe_stiffness.is_finite() && p.safe_stiffness >= p.k_min && p.safe_stiffness <= p.k_max) {
        return Err(ParamError::new(format!(
            "safe_stiffness {} must lie in [k_min, k_max] = [{}, {}]",
            p.safe_stiffness, p.k_min, p.k_max
        )));
    }
    if !(p.max_age_s.is_finite() && p.max_age_s > 0.0 && p.ramp_s.is_finite() && p.ramp_s >= 0.0) {
        return Err(ParamError::new("max_age_s must be > 0 and ramp_s ≥ 0 (seconds)"));
    }
    if p.frames.is_empty() {
        return Err(ParamError::new("frames is empty; expected one (name, Fixed | Pose) per model frame"));
    }
    Ok(p)
}

/// The `tpgmm-policy` plugin.
pub struct PolicyPlugin;

impl Plugin for PolicyPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "tpgmm-policy".into(),
            role: Role::Processor,
            doc: "TP-GMM impedance policy: stiffness and force command from the current ξ and frames (Rozo et al. 2013)".into(),
            params: PolicyParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = parse(params)?;
        // the fixed ports, then an input per moving frame
        let mut ports = declared_ports();
        for (name, src) in &p.frames {
            if *src == FrameSource::Pose {
                ports.inputs.push(Port::new(&format!("frame_{name}"), MsgType::PoseStamped, "pose of a moving frame"));
            }
        }
        Ok(ports)
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        let path = ctx.resolve(&p.model);
        let model = TpGmm::load(&path).map_err(|e| NodeError::new(e.to_string()))?;
        if ![3, 6, 9].contains(&model.dim) {
            return Err(NodeError::new(format!(
                "the model has D = {}; the policy node builds ξ = [x], [x; F] or [x; F; T] (D = 3, 6 or 9)",
                model.dim
            )));
        }
        model.check_frame_names(p.frames.iter().map(|f| f.0.as_str())).map_err(NodeError::new)?;
        let policy = Policy::new(&model, p.config(1.0 / ctx.rate_hz)).map_err(NodeError::new)?;
        let (d, pp) = (model.dim, model.frames);
        let mut a = vec![0.0; pp * d * d];
        for j in 0..pp {
            for r in 0..d {
                a[j * d * d + r * d + r] = 1.0;
            }
        }
        Ok(Box::new(PolicyNode {
            xi: vec![0.0; d],
            a,
            b: vec![0.0; pp * d],
            moving: p.frames.iter().map(|f| f.1 == FrameSource::Pose).collect(),
            last_k: Matrix3::identity() * p.safe_stiffness,
            last_f: [0.0; 3],
            stale_since: None,
            warned: false,
            started: false,
            at_safe: false,
            stop_logged: false,
            dim: d,
            components: model.components,
            policy,
            p,
        }))
    }
}

struct PolicyNode {
    p: PolicyParams,
    policy: Policy,
    dim: usize,
    components: usize,
    xi: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    moving: Vec<bool>,
    last_k: Matrix3<f64>,
    last_f: [f64; 3],
    stale_since: Option<Time>,
    warned: bool,
    /// A command has been computed at least once (before that, missing inputs are the
    /// normal start, not an event).
    started: bool,
    /// The safe command is reached (the ramp is over): the node may be stopped.
    at_safe: bool,
    /// The run's stop has been logged.
    stop_logged: bool,
}

fn age_ok(now: Time, stamp: Time, max: f64) -> bool {
    let age = (now.as_nanos() - stamp.as_nanos()) as f64 * 1e-9;
    age <= max
}

/// The rotation matrix of a (not necessarily normalised) quaternion; `None` for a zero one.
pub fn rotation(q: &supple_msgs::Quaternion) -> Option<[[f64; 3]; 3]> {
    let raw = Quaternion::new(q.w, q.x, q.y, q.z);
    if !(raw.norm() > 1e-6) {
        return None;
    }
    let m = UnitQuaternion::from_quaternion(raw).to_rotation_matrix();
    let m = m.matrix();
    Some([[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]])
}

impl PolicyNode {
    /// Fills ξ and the frames from the inputs; false if any is missing, stale or invalid.
    fn gather(&mut self, io: &StepIo<'_>) -> bool {
        let now = io.now;
        let max = self.p.max_age_s;
        let Some(pose) = io.read(input::pose) else { return false };
        let Some(w) = io.read(input::wrench) else { return false };
        if !age_ok(now, pose.header.stamp, max) || !age_ok(now, w.header.stamp, max) {
            return false;
        }
        let x = pose.pose.position;
        self.xi[0..3].copy_from_slice(&[x.x, x.y, x.z]);
        if self.dim >= 6 {
            let f = w.wrench.force;
            self.xi[3..6].copy_from_slice(&[f.x, f.y, f.z]);
        }
        if self.dim >= 9 {
            let t = w.wrench.torque;
            self.xi[6..9].copy_from_slice(&[t.x, t.y, t.z]);
        }
        let d = self.dim;
        // the moving frames' inputs follow the fixed ones
        let mut port = input::COUNT;
        for j in 0..self.moving.len() {
            if !self.moving[j] {
                continue;
            }
            let Some(fp) = io.input::<PoseStamped>(port) else { return false };
            port += 1;
            if !age_ok(now, fp.header.stamp, max) {
                return false;
            }
            let Some(r) = rotation(&fp.pose.orientation) else { return false };
            let pp = fp.pose.position;
            pose_frame(&r, [pp.x, pp.y, pp.z], d, &mut self.a[j * d * d..(j + 1) * d * d], &mut self.b[j * d..(j + 1) * d]);
        }
        self.xi.iter().chain(&self.a).chain(&self.b).all(|v| v.is_finite())
    }
}

fn write9(dst: &mut [f64; 9], m: &Matrix3<f64>) {
    for r in 0..3 {
        for c in 0..3 {
            dst[r * 3 + c] = m[(r, c)];
        }
    }
}

impl Node for PolicyNode {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let now = io.now;
        // a stopping run ramps to the safe command exactly as stale inputs do
        let stopping = io.stopping;
        let ok = !stopping && self.gather(io);
        let result = if ok { self.policy.step(&self.xi, &self.a, &self.b).ok() } else { None };
        let k = self.components;
        let out = io.write(output::cmd)?;
        out.header.stamp = now;
        if out.header.frame_id != self.p.frame_id {
            out.header.frame_id.clone_from(&self.p.frame_id);
        }
        if out.activations.len() != k {
            out.activations.resize(k, 0.0);
        }
        match result {
            Some(cmd) => {
                out.stiffness = cmd.stiffness;
                out.damping = cmd.damping;
                out.force = supple_msgs::Vector3 { x: cmd.force[0], y: cmd.force[1], z: cmd.force[2] };
                out.activations.copy_from_slice(&cmd.activations);
                out.safe_mode = false;
                self.last_k = Matrix3::from_row_slice(&cmd.stiffness);
                self.last_f = cmd.force;
                self.started = true;
                self.at_safe = false;
                if self.stale_since.take().is_some() {
                    tracing::info!(t = now.as_secs_f64(), "policy inputs fresh again; leaving the safe command");
                }
                self.warned = false;
            }
            None => {
                self.policy.reset();
                let since = *self.stale_since.get_or_insert(now);
                if stopping && !self.stop_logged {
                    tracing::info!(t = now.as_secs_f64(), ramp_s = self.p.ramp_s, "policy stopping: ramping to the safe stiffness");
                    self.stop_logged = true;
                    self.warned = true;
                }
                if !self.warned {
                    if self.started {
                        tracing::warn!(t = now.as_secs_f64(), "policy input missing, stale or invalid; ramping to the safe stiffness");
                    } else {
                        tracing::info!(t = now.as_secs_f64(), "policy waiting for its inputs; holding the safe stiffness");
                    }
                    self.warned = true;
                }
                let elapsed = (now.as_nanos() - since.as_nanos()) as f64 * 1e-9;
                let alpha = if self.p.ramp_s > 0.0 { (elapsed / self.p.ramp_s).min(1.0) } else { 1.0 };
                self.at_safe = alpha >= 1.0;
                let safe = Matrix3::identity() * self.p.safe_stiffness;
                let kk = self.last_k * (1.0 - alpha) + safe * alpha;
                let dd = damping_for(&kk, self.p.damping_ratio, self.p.mass);
                write9(&mut out.stiffness, &kk);
                write9(&mut out.damping, &dd);
                let s = 1.0 - alpha;
                out.force = supple_msgs::Vector3 { x: self.last_f[0] * s, y: self.last_f[1] * s, z: self.last_f[2] * s };
                out.activations.fill(0.0);
                out.safe_mode = true;
            }
        }
        Ok(())
    }
    fn ready_to_stop(&self) -> bool {
        self.at_safe
    }
}
