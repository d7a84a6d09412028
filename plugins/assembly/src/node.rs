//! The scene and load compensation as pipeline nodes.
//!
//! `assembly-scene` (source): input `tool` (the arm's tool pose, through a delayed link)
//! and, optional, `robot` (the arm's impedance command, through a delayed link: the
//! person feels when the arm holds the table);
//! outputs `partner` (the person's wrench at the tool → `lwr-sim.external`), `teacher`
//! (the teacher's wrench on the arm → `lwr-sim.guide`; zero when reproducing), `leg` (the
//! leg's motion capture, 30 Hz, noisy, with dropouts) and `truth` (Impedance: the teacher's
//! stiffness and damping, its force, and activations [compliant, stiff] = [1 − w, w]).
//! It finishes when its episode is over.
//!
//! `load-compensation` (processor): inputs `wrench` (the wrist sensor, its frame) and
//! `tool` (the tool pose); output `spring`: the wrench of the arm's virtual spring in the
//! base frame about the tool origin, −(R_s F_s − m g) and the matching torque (see the
//! crate's sign convention).

use crate::scene::{Episode, Mocap, SceneConfig, Situation};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use supple_msgs::{Point, PoseStamped, Time, WrenchStamped};
use supple_plugin_api::*;

/// The `assembly-scene` node's ports.
mod scene_ports {
    supple_plugin_api::ports! {
        inputs {
            tool: PoseStamped => "the arm's tool pose";
            robot: Impedance, optional => "the arm's impedance command, felt by the person (reproducing)";
        }
        outputs {
            partner: WrenchStamped => "the person's wrench on the table, base frame, at the tool";
            teacher: WrenchStamped => "the teacher's wrench on the arm, base frame, at the tool";
            leg: PoseStamped => "motion capture of the leg";
            truth: Impedance => "the teacher's stiffness (ground truth) and the phase";
        }
    }
}

/// The `load-compensation` node's ports.
mod load_ports {
    supple_plugin_api::ports! {
        inputs {
            wrench: WrenchStamped => "the wrist sensor, sensor frame";
            tool: PoseStamped => "the tool pose, base frame";
        }
        outputs {
            spring: WrenchStamped => "the arm's spring wrench, base frame, about the tool";
        }
    }
}

/// Demonstrating (the teacher guides the arm) or reproducing (the policy does).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Mode {
    /// Kinesthetic teaching: the teacher's wrench is applied.
    Demonstrate,
    /// The learned policy holds the table: no teacher.
    Reproduce,
}

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneParams {
    /// with the teacher guiding the arm, or under the policy
    #[param(ty = "Demonstrate | Reproduce")]
    mode: Mode,
    /// which leg, or one of the two situations never demonstrated
    #[param(ty = "Leg(i) | Center | UpsideDown(i)")]
    situation: Situation,
    /// timing, force ranges, teacher stiffness, motion capture (see the assembly crate); `()`: its defaults
    #[param(default, text = "()")]
    scene: SceneConfig,
    /// draws the episode (same seed, same person); None: the node's seed
    #[param(default)]
    episode_seed: Option<u64>,
    /// when an episode ends, the next begins where the table is, drawn from the next seed (long runs); false: the run's sources end with it
    #[param(default = false)]
    repeat: bool,
}

fn parse(params: &Params) -> Result<SceneParams, ParamError> {
    let p: SceneParams = params.parse()?;
    p.scene.check().map_err(|e| ParamError::new(format!("scene: {e}")))?;
    if let Situation::Leg(i) | Situation::UpsideDown(i) = p.situation {
        if i > 3 {
            return Err(ParamError::new(format!("leg {i}; the table has legs 0 to 3")));
        }
    }
    Ok(p)
}

/// The `assembly-scene` plugin.
pub struct ScenePlugin;

impl Plugin for ScenePlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "assembly-scene".into(),
            role: Role::Source,
            doc: "the table assembly: a randomised person moving the table and screwing a leg, the teacher, motion capture".into(),
            params: SceneParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse(params)?;
        Ok(scene_ports::declared_ports())
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        let seed = p.episode_seed.unwrap_or(ctx.seed);
        Ok(Box::new(SceneNode {
            mocap: Mocap::new(&p.scene, seed),
            p,
            seed,
            epoch: ctx.epoch.as_nanos(),
            episode: None,
            started: 0.0,
            last: None,
            done: false,
        }))
    }
}

struct SceneNode {
    p: SceneParams,
    seed: u64,
    /// The clock's origin (Unix time on the wall clock): the episode's time starts there.
    epoch: i64,
    episode: Option<Episode>,
    /// When the episode began, s after the clock's origin (0 for the first; later ones
    /// with `repeat`).
    started: f64,
    mocap: Mocap,
    last: Option<(f64, Vector3<f64>)>,
    done: bool,
}

fn iso(p: &PoseStamped) -> Isometry3<f64> {
    let q = p.pose.orientation;
    let pp = p.pose.position;
    Isometry3::from_parts(Translation3::new(pp.x, pp.y, pp.z), UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)))
}

fn set_wrench(w: &mut WrenchStamped, now: Time, v: &[f64; 6]) {
    w.header.stamp = now;
    if w.header.frame_id.is_empty() {
        w.header.frame_id = "base".into();
    }
    w.wrench.force = supple_msgs::Vector3 { x: v[0], y: v[1], z: v[2] };
    w.wrench.torque = supple_msgs::Vector3 { x: v[3], y: v[4], z: v[5] };
}

impl Node for SceneNode {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let now = io.now;
        let t = (now.as_nanos() - self.epoch) as f64 * 1e-9;
        // the episode starts around the first tool pose seen (the arm's home)
        let Some(tool) = io.read(scene_ports::input::tool).map(iso) else { return Ok(()) };
        if self.p.repeat && self.episode.as_ref().is_some_and(|ep| t - self.started >= ep.duration()) {
            // the next person, from where this one left the table
            self.episode = None;
            self.started = t;
            self.seed = self.seed.wrapping_add(1);
        }
        if self.episode.is_none() {
            // (the first episode's time is the clock's, from its origin)
            self.episode = Some(Episode::new(&self.p.scene, self.p.situation, tool, self.seed));
        }
        let ep = self.episode.as_mut().expect("made above");
        // the episode's own time (the motion capture keeps the clock's)
        let (t_clock, t) = (t, t - self.started);
        if self.p.mode == Mode::Reproduce {
            if let Some(cmd) = io.read(scene_ports::input::robot) {
                ep.feel(&nalgebra::Matrix3::from_row_slice(&cmd.stiffness));
            }
        }
        let x = tool.translation.vector;
        let v = match self.last {
            Some((t0, x0)) if t_clock > t0 => (x - x0) / (t_clock - t0),
            _ => Vector3::zeros(),
        };
        self.last = Some((t_clock, x));
        let partner = ep.partner_wrench(t, &tool);
        let teacher = match self.p.mode {
            Mode::Demonstrate => ep.teacher_wrench(t, &tool, &v),
            Mode::Reproduce => [0.0; 6],
        };
        let leg = ep.leg_pose(t, &tool);
        let k = ep.teacher_stiffness(t);
        let d = ep.teacher_damping(t);
        let w = ep.blend(t);
        self.done = !self.p.repeat && t >= ep.duration();
        set_wrench(io.write(scene_ports::output::partner)?, now, &partner);
        set_wrench(io.write(scene_ports::output::teacher)?, now, &teacher);
        if let Some((stamp, seen)) = self.mocap.sample(t_clock, &leg) {
            let out = io.write(scene_ports::output::leg)?;
            out.header.stamp = Time::from_nanos(self.epoch + (stamp * 1e9).round() as i64);
            if out.header.frame_id.is_empty() {
                out.header.frame_id = "base".into();
            }
            let p = seen.translation.vector;
            let r = seen.rotation;
            out.pose.position = Point { x: p.x, y: p.y, z: p.z };
            out.pose.orientation = supple_msgs::Quaternion { x: r.i, y: r.j, z: r.k, w: r.w };
        }
        let truth = io.write(scene_ports::output::truth)?;
        truth.header.stamp = now;
        for r in 0..3 {
            for c in 0..3 {
                truth.stiffness[r * 3 + c] = k[(r, c)];
                truth.damping[r * 3 + c] = d[(r, c)];
            }
        }
        truth.force = supple_msgs::Vector3 { x: teacher[0], y: teacher[1], z: teacher[2] };
        if truth.activations.len() != 2 {
            truth.activations.resize(2, 0.0);
        }
        truth.activations[0] = 1.0 - w;
        truth.activations[1] = w;
        Ok(())
    }
    fn finished(&self) -> bool {
        self.done
    }
}

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LoadParams {
    /// kg (the table)
    #[param(default = 3.5)]
    payload_mass: f64,
    /// payload centre in the tool frame, m
    #[serde(deserialize_with = "supple_plugin_api::numbers")]
    #[param(default = [0.0, 0.0, 0.009])]
    payload_com: [f64; 3],
    /// tool origin in the sensor frame, m (same orientation)
    #[serde(deserialize_with = "supple_plugin_api::numbers")]
    #[param(default = [0.0, 0.0, 0.05])]
    tool_in_sensor: [f64; 3],
    /// m/s², along −z of the base
    #[param(default = 9.81)]
    gravity: f64,
}

fn parse_load(params: &Params) -> Result<LoadParams, ParamError> {
    let p: LoadParams = params.parse()?;
    let all = [p.payload_mass, p.gravity].into_iter().chain(p.payload_com).chain(p.tool_in_sensor);
    if !all.into_iter().all(|v| v.is_finite()) || p.payload_mass < 0.0 || p.gravity < 0.0 {
        return Err(ParamError::new("load compensation: expected finite values, a mass ≥ 0 and gravity ≥ 0"));
    }
    Ok(p)
}

/// The `load-compensation` plugin.
pub struct LoadCompensationPlugin;

impl Plugin for LoadCompensationPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "load-compensation".into(),
            role: Role::Processor,
            doc: "wrist sensor → the arm's spring wrench in the base frame, the payload's weight removed (sign of Eq. 5)".into(),
            params: LoadParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse_load(params)?;
        Ok(load_ports::declared_ports())
    }
    fn create_node(&self, params: &Params, _ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(LoadCompensation(parse_load(params)?)))
    }
}

struct LoadCompensation(LoadParams);

/// The spring wrench from a sensor reading: see the crate documentation.
pub fn spring_wrench(
    sensor: &[f64; 6],
    tool: &Isometry3<f64>,
    mass: f64,
    com: Vector3<f64>,
    tool_in_sensor: Vector3<f64>,
    g: f64,
) -> [f64; 6] {
    let r = tool.rotation; // the sensor frame has the tool's orientation
    let fs = r * Vector3::new(sensor[0], sensor[1], sensor[2]);
    let ts = r * Vector3::new(sensor[3], sensor[4], sensor[5]);
    let weight = Vector3::new(0.0, 0.0, -g * mass);
    let f_ext = fs - weight;
    let p_tool = tool.translation.vector;
    let p_s = p_tool - r * tool_in_sensor;
    let c = p_tool + r * com;
    let t_ext = ts - (p_tool - p_s).cross(&f_ext) - (c - p_s).cross(&weight);
    [-f_ext.x, -f_ext.y, -f_ext.z, -t_ext.x, -t_ext.y, -t_ext.z]
}

impl Node for LoadCompensation {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let (Some(w), Some(p)) = (io.read(load_ports::input::wrench), io.read(load_ports::input::tool)) else { return Ok(()) };
        let s = [w.wrench.force.x, w.wrench.force.y, w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z];
        let stamp = w.header.stamp;
        let lp = &self.0;
        let v = spring_wrench(&s, &iso(p), lp.payload_mass, Vector3::from(lp.payload_com), Vector3::from(lp.tool_in_sensor), lp.gravity);
        let out = io.write(load_ports::output::spring)?;
        set_wrench(out, stamp, &v);
        Ok(())
    }
}
