//! `lwr-sim`: the simulated arm as a pipeline node.
//!
//! Inputs: `cmd` (Impedance; until one arrives, the arm floats in gravity compensation,
//! or, with `before_command: SafeSpring`, holds its safe spring about where it starts,
//! as the real arm's FRI sink does; a command that is not finite, symmetric and
//! positive semi-definite is rejected, keeping the last good one) and `external` (the
//! wrench the scene applies at the tool, base frame) and `guide` (a teacher's wrench on
//! the arm, which the sensor does not feel). Outputs: `joints` (JointState with the applied torques), `tool`
//! (PoseStamped, base frame), `wrench` (the wrist sensor, its frame), `truth` (the
//! noise-free sensor wrench).
//!
//! The arm does not trust a silent controller: a command whose stamp is older than
//! `max_command_age_s` (a controller on another host that died, or a cut link) is lost.
//! The arm then ramps, over `stop_ramp_s`, to `safe_stiffness` about where the tool is,
//! with no force, and holds there (safe mode, logged) until a fresh command arrives; as
//! when the run stops, never the last stiff command forever, never zero stiffness.
//! An `external` or `guide` wrench as old is no longer applied (the scene that pushed
//! is gone).

use crate::sim::{CartesianCommand, Compensation, Setpoint, Sim, SimConfig};
use serde::Deserialize;
use supple_msgs::{Vector3, WrenchStamped};
use supple_plugin_api::*;

supple_plugin_api::ports! {
    inputs {
        cmd: Impedance, optional => "stiffness, damping and force command";
        external: WrenchStamped, optional => "wrench applied at the tool by the scene, base frame";
        guide: WrenchStamped, optional => "wrench of a teacher holding the arm (robot side of the sensor: not sensed), base frame, at the tool";
    }
    outputs {
        joints: JointState => "positions, velocities, applied torques";
        tool: PoseStamped => "tool pose, base frame";
        wrench: WrenchStamped => "wrist F/T sensor, sensor frame";
        truth: WrenchStamped => "the sensor wrench without noise";
    }
}

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SimParams {
    /// the arm's URDF, relative to the pipeline
    urdf: String,
    /// a payload URDF held at the tool
    #[param(default)]
    payload: Option<String>,
    /// where commands and external wrenches act
    #[param(default = "tool")]
    tool_link: String,
    /// the F/T sensor's frame
    #[param(default = "ft_sensor")]
    sensor_link: String,
    /// initial joints, rad
    #[param(default = SimConfig::default().q0.to_vec(), ty = "[f64; 7]")]
    q0: Vec<f64>,
    /// initial joint velocities, rad/s
    #[param(default = SimConfig::default().qd0.to_vec(), ty = "[f64; 7]")]
    qd0: Vec<f64>,
    /// where the command's spring pulls
    #[param(default = Setpoint::Current, ty = "Current | Initial")]
    setpoint: Setpoint,
    /// orientation hold, N·m/rad
    #[param(default = SimConfig::default().rotational_stiffness)]
    rotational_stiffness: f64,
    /// N·m·s/rad
    #[param(default = SimConfig::default().rotational_damping)]
    rotational_damping: f64,
    /// posture in the null space, N·m/rad
    #[param(default = SimConfig::default().nullspace_stiffness)]
    nullspace_stiffness: f64,
    /// viscous joint friction, N·m·s/rad
    #[param(default = SimConfig::default().joint_damping)]
    joint_damping: f64,
    /// gravity on
    #[param(default = true)]
    gravity: bool,
    /// what the controller's model compensates
    #[param(default = Compensation::Gravity, ty = "Gravity | Full")]
    compensation: Compensation,
    /// sensor force noise, N
    #[param(default = SimConfig::default().force_noise)]
    force_noise: f64,
    /// sensor torque noise, N·m
    #[param(default = SimConfig::default().torque_noise)]
    torque_noise: f64,
    /// sensor force resolution, N
    #[param(default = SimConfig::default().force_resolution)]
    force_resolution: f64,
    /// sensor torque resolution, N·m
    #[param(default = SimConfig::default().torque_resolution)]
    torque_resolution: f64,
    /// integration steps per tick
    #[param(default = 1)]
    substeps: usize,
    /// isotropic stiffness the arm holds about where it is when the run stops, N/m
    #[param(default = 200.0)]
    safe_stiffness: f64,
    /// damping with it, N·s/m
    #[param(default = 50.0)]
    safe_damping: f64,
    /// time to ramp from the last command to that safe spring, s
    #[param(default = 0.5)]
    stop_ramp_s: f64,
    /// a command older than this (by its stamp) is lost: the arm goes to its safe stiffness about where it is
    #[param(default = 0.1)]
    max_command_age_s: f64,
    /// until the first command: float in gravity compensation (a teacher guides the arm) or hold the safe spring about where the arm starts (a controller on another host, perhaps not there yet)
    #[param(default = BeforeCommand::Float, ty = "Float | SafeSpring")]
    before_command: BeforeCommand,
}

/// What the arm does until its first command.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
enum BeforeCommand {
    /// Gravity compensation: the arm goes where it is pushed (kinesthetic teaching).
    Float,
    /// The safe spring (`safe_stiffness`, `safe_damping`) about the tool's first pose: a
    /// robot host restarted while its controller runs starts held, never from a command
    /// of before (nor adrift while the first one is on its way).
    SafeSpring,
}

fn config(p: &SimParams, seed: u64) -> Result<SimConfig, ParamError> {
    let mut c = SimConfig {
        tool_link: p.tool_link.clone(),
        sensor_link: p.sensor_link.clone(),
        setpoint: p.setpoint,
        gravity: p.gravity,
        compensation: p.compensation,
        seed,
        ..Default::default()
    };
    let seven = |name: &str, v: &[f64], into: &mut [f64; 7]| -> Result<(), ParamError> {
        if v.len() != 7 || !v.iter().all(|x| x.is_finite()) {
            return Err(ParamError::new(format!("{name} has {} values; expected 7 finite joint values", v.len())));
        }
        into.copy_from_slice(v);
        Ok(())
    };
    seven("q0", &p.q0, &mut c.q0)?;
    seven("qd0", &p.qd0, &mut c.qd0)?;
    for (name, v, into) in [
        ("rotational_stiffness", p.rotational_stiffness, &mut c.rotational_stiffness),
        ("rotational_damping", p.rotational_damping, &mut c.rotational_damping),
        ("nullspace_stiffness", p.nullspace_stiffness, &mut c.nullspace_stiffness),
        ("joint_damping", p.joint_damping, &mut c.joint_damping),
        ("force_noise", p.force_noise, &mut c.force_noise),
        ("torque_noise", p.torque_noise, &mut c.torque_noise),
        ("force_resolution", p.force_resolution, &mut c.force_resolution),
        ("torque_resolution", p.torque_resolution, &mut c.torque_resolution),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ParamError::new(format!("{name} is {v}; expected a finite value ≥ 0")));
        }
        *into = v;
    }
    if !(p.max_command_age_s.is_finite() && p.max_command_age_s > 0.0) {
        return Err(ParamError::new(format!("max_command_age_s is {}; expected a finite age > 0 s", p.max_command_age_s)));
    }
    for (name, v) in [("safe_stiffness", p.safe_stiffness), ("safe_damping", p.safe_damping), ("stop_ramp_s", p.stop_ramp_s)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ParamError::new(format!("{name} is {v}; expected a finite value ≥ 0")));
        }
    }
    if p.safe_stiffness <= 0.0 {
        // zero stiffness with a payload held lets it sink: never the safe state
        return Err(ParamError::new("safe_stiffness is 0; expected a stiffness > 0 N/m that holds the payload where it is"));
    }
    if p.substeps == 0 || p.substeps > 100 {
        return Err(ParamError::new(format!("substeps is {}; expected 1 to 100", p.substeps)));
    }
    c.substeps = p.substeps;
    Ok(c)
}

/// The `lwr-sim` plugin.
pub struct LwrSimPlugin;

impl Plugin for LwrSimPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "lwr-sim".into(),
            role: Role::Sink,
            doc: "simulated KUKA LWR 4+ under a Cartesian impedance controller, with a wrist F/T sensor".into(),
            params: SimParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p: SimParams = params.parse()?;
        config(&p, 0)?;
        Ok(declared_ports())
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p: SimParams = params.parse()?;
        let cfg = config(&p, ctx.seed)?;
        let urdf = ctx.resolve(&p.urdf);
        let payload = p.payload.as_ref().map(|f| ctx.resolve(f));
        let sim = Sim::new(&urdf, payload.as_deref(), cfg).map_err(|e| NodeError::new(e.to_string()))?;
        let names = sim_joint_names(&urdf)?;
        let safe = SafeStop { stiffness: p.safe_stiffness, damping: p.safe_damping, ramp_s: p.stop_ramp_s, since: None, done: false };
        Ok(Box::new(LwrSimNode {
            sim,
            dt: 1.0 / ctx.rate_hz,
            cmd: CartesianCommand::FLOAT,
            cmd_stamp: None,
            max_cmd_age_ns: (p.max_command_age_s * 1e9).round() as i64,
            lost: None,
            names,
            rejected: 0,
            lost_events: 0,
            safe,
            setpoint: p.setpoint,
            before_command: p.before_command,
            held_before_command: false,
        }))
    }
}

fn sim_joint_names(urdf: &std::path::Path) -> Result<Vec<String>, NodeError> {
    let r = supple_robot::Robot::from_urdf(urdf).map_err(|e| NodeError::new(e.to_string()))?;
    Ok(r.joints().iter().map(|j| j.name.clone()).collect())
}

struct LwrSimNode {
    sim: Sim,
    dt: f64,
    cmd: CartesianCommand,
    /// The stamp of the command in `cmd` (None while the arm floats, before any).
    cmd_stamp: Option<i64>,
    max_cmd_age_ns: i64,
    /// While the commands are lost: the safe ramp from the last one.
    lost: Option<SafeStop>,
    names: Vec<String>,
    rejected: u64,
    /// Times the commands were lost.
    lost_events: u64,
    safe: SafeStop,
    setpoint: Setpoint,
    before_command: BeforeCommand,
    /// The safe spring holds the arm until its first command (`BeforeCommand::SafeSpring`).
    held_before_command: bool,
}

/// The arm's own stop: whatever the controller last sent, the arm ramps over `ramp_s` to
/// an isotropic safe spring about where the tool was when the stop began, with no force
/// command, and stays there (never the last stiff command forever, never zero stiffness
/// with a payload held).
#[derive(Clone, Copy)]
struct SafeStop {
    stiffness: f64,
    damping: f64,
    ramp_s: f64,
    /// When the stop began (pipeline time, s).
    since: Option<f64>,
    done: bool,
}

impl SafeStop {
    /// The command to apply at time `t` of a stopping run, given the controller's `cmd`.
    /// With `hold` (the `Current` set-point, where the command's force carries the spring)
    /// the safe spring acts about the hold point and the force fades; in `Initial` mode the
    /// spring keeps its set-point and its stiffness blends to the safe one.
    fn blend(&mut self, t: f64, cmd: &CartesianCommand, hold: bool) -> CartesianCommand {
        let since = *self.since.get_or_insert(t);
        let a = if self.ramp_s > 0.0 { ((t - since) / self.ramp_s).clamp(0.0, 1.0) } else { 1.0 };
        self.done = a >= 1.0;
        let mut out = CartesianCommand::FLOAT;
        for i in 0..9 {
            let eye = if i % 4 == 0 { 1.0 } else { 0.0 };
            let k_from = if hold { 0.0 } else { cmd.stiffness[i] };
            out.stiffness[i] = (1.0 - a) * k_from + a * self.stiffness * eye;
            out.damping[i] = (1.0 - a) * cmd.damping[i] + a * self.damping * eye;
        }
        for i in 0..3 {
            out.force[i] = (1.0 - a) * cmd.force[i];
        }
        out
    }
}

impl Node for LwrSimNode {
    fn ready_to_stop(&self) -> bool {
        self.safe.done
    }
    fn counters(&self) -> Vec<(String, u64)> {
        vec![("commands_rejected".into(), self.rejected), ("commands_lost".into(), self.lost_events)]
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if io.fresh(input::cmd) {
            if let Some(c) = io.read(input::cmd) {
                let cand = CartesianCommand { stiffness: c.stiffness, damping: c.damping, force: [c.force.x, c.force.y, c.force.z] };
                match cand.check() {
                    Ok(()) => {
                        self.cmd = cand;
                        self.cmd_stamp = Some(c.header.stamp.as_nanos());
                    }
                    Err(why) => {
                        if self.rejected == 0 {
                            tracing::warn!("lwr-sim: command rejected ({why}); keeping the last good one");
                        }
                        self.rejected += 1;
                    }
                }
            }
        }
        let max_age = self.max_cmd_age_ns;
        let wrench_of = |port: In<WrenchStamped>, what: &str| -> Result<[f64; 6], NodeError> {
            let v = match io.read(port) {
                // a wrench older than the command age is from a scene that stopped (its
                // host died): nobody pushes any more, rather than a push frozen forever
                Some(w) if io.now.as_nanos() - w.header.stamp.as_nanos() > max_age => [0.0; 6],
                Some(w) => {
                    let (f, t) = (w.wrench.force, w.wrench.torque);
                    [f.x, f.y, f.z, t.x, t.y, t.z]
                }
                None => [0.0; 6],
            };
            if v.iter().all(|x| x.is_finite()) {
                Ok(v)
            } else {
                Err(NodeError::new(format!("the {what} wrench is not finite")))
            }
        };
        let ext = wrench_of(input::external, "external")?;
        let guide = wrench_of(input::guide, "guide")?;
        // a command older than its age is lost (its controller or link failed): safe mode
        let now_ns = io.now.as_nanos();
        let lost = self.cmd_stamp.is_some_and(|s| now_ns - s > self.max_cmd_age_ns);
        let hold = self.setpoint == Setpoint::Current;
        if lost && self.lost.is_none() {
            let age = (now_ns - self.cmd_stamp.unwrap_or(now_ns)) as f64 * 1e-9;
            tracing::warn!(
                t = io.now.as_secs_f64(),
                age_s = age,
                "lwr-sim: the command is {age:.3} s old (max {:.3} s): lost; safe mode, ramping to the safe stiffness about the tool's pose",
                self.max_cmd_age_ns as f64 * 1e-9
            );
            self.sim.hold_at(self.sim.state().tool.translation.vector);
            self.lost = Some(SafeStop { since: None, done: false, ..self.safe });
            self.lost_events += 1;
        } else if !lost && self.lost.is_some() {
            tracing::info!(t = io.now.as_secs_f64(), "lwr-sim: commands fresh again; leaving safe mode");
            self.lost = None;
            if !io.stopping {
                self.sim.release_hold();
            }
        }
        let waiting = self.cmd_stamp.is_none() && self.before_command == BeforeCommand::SafeSpring;
        if waiting && !self.held_before_command {
            tracing::info!(
                t = io.now.as_secs_f64(),
                "lwr-sim: holding the safe spring, {} N/m, about where the arm starts, until the first command",
                self.safe.stiffness
            );
            self.sim.hold_at(self.sim.state().tool.translation.vector);
            self.held_before_command = true;
        } else if !waiting && self.held_before_command {
            tracing::info!(t = io.now.as_secs_f64(), "lwr-sim: the first command; leaving the safe spring");
            self.held_before_command = false;
            self.safe.done = false;
            if !io.stopping {
                self.sim.release_hold();
            }
        }
        let applied = if self.held_before_command {
            // on the safe spring from the first tick (no ramp: from nothing to hold)
            self.safe.done = true;
            SafeStop { since: Some(f64::NEG_INFINITY), ..self.safe }.blend(io.now.as_secs_f64(), &self.cmd, hold)
        } else if let Some(l) = self.lost.as_mut() {
            // lost commands, and perhaps stopping too: the one safe ramp goes on
            let was_done = l.done;
            let c = l.blend(io.now.as_secs_f64(), &self.cmd, hold);
            if l.done && !was_done {
                tracing::info!(
                    t = io.now.as_secs_f64(),
                    "lwr-sim: at the safe stiffness, {} N/m, holding until a fresh command",
                    l.stiffness
                );
            }
            self.safe.done = l.done;
            c
        } else if io.stopping {
            if self.safe.since.is_none() {
                let x = self.sim.state().tool.translation.vector;
                if hold {
                    self.sim.hold_at(x);
                }
                tracing::info!(t = io.now.as_secs_f64(), "lwr-sim stopping: ramping to the safe stiffness about the tool's pose");
            }
            self.safe.blend(io.now.as_secs_f64(), &self.cmd, hold)
        } else {
            self.cmd
        };
        let st = self.sim.step_guided(self.dt, &applied, &ext, &guide).map_err(|e| NodeError::new(e.to_string()))?;
        let now = io.now;
        {
            let js = io.write(output::joints)?;
            js.header.stamp = now;
            if js.name.len() != self.names.len() {
                js.name.clone_from(&self.names);
                js.header.frame_id = "base".into();
            }
            js.position.clear();
            js.position.extend_from_slice(&st.q);
            js.velocity.clear();
            js.velocity.extend_from_slice(&st.qd);
            js.effort.clear();
            js.effort.extend_from_slice(&st.tau);
        }
        {
            let tp = io.write(output::tool)?;
            tp.header.stamp = now;
            if tp.header.frame_id.is_empty() {
                tp.header.frame_id = "base".into();
            }
            let t = st.tool.translation.vector;
            let r = st.tool.rotation;
            tp.pose.position = supple_msgs::Point { x: t.x, y: t.y, z: t.z };
            tp.pose.orientation = supple_msgs::Quaternion { x: r.i, y: r.j, z: r.k, w: r.w };
        }
        for (port, v) in [(output::wrench, st.sensor), (output::truth, st.sensor_true)] {
            let w = io.write(port)?;
            w.header.stamp = now;
            if w.header.frame_id.is_empty() {
                w.header.frame_id = "ft_sensor".into();
            }
            w.wrench.force = Vector3 { x: v[0], y: v[1], z: v[2] };
            w.wrench.torque = Vector3 { x: v[3], y: v[4], z: v[5] };
        }
        Ok(())
    }
}
