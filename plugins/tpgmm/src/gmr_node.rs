//! `tpgmr`: TP-GMR as a pipeline node ([`crate::gmr`]). Every step, the model under the
//! current frames (Eq. 1), conditioned on its inputs, gives the position it retrieves and
//! its covariance, on output `pose` (PoseWithCovarianceStamped: the position block of the
//! 6×6 covariance; the orientation is not modelled, identity, with zero rotational
//! covariance). The inputs (`inputs`, `[Time]` by default) are time since the run started
//! (the model's time variable, `t` by default) and/or the wrench on input `wrench`: the
//! model's force and torque variables, the two 3-D blocks after the position
//! (ξ = [x; F; T], as the policy's), in the base frame.
//!
//! A moving frame's pose (R, p) gives A = I with R on the model's position variables and
//! the 3-D blocks after them (as the policy's frames), b = p on the position, time left
//! untransformed. The frames are set again only when a pose changes. An input that does
//! not arrive, or a frame whose rotation is no rotation, leaves the output unwritten
//! (counted: `no_frames`); the node never writes a NaN.

use crate::gmr::Gmr;
use crate::model::TpGmm;
use crate::node::{rotation, FrameSource};
use serde::Deserialize;
use supple_msgs::{MsgType, PoseStamped, PoseWithCovarianceStamped, Quaternion, WrenchStamped};
use supple_plugin_api::*;

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GmrParams {
    /// a TP-GMM model file with a time variable
    model: String,
    /// the model's frames in order; Pose frames get an input `frame_<name>`
    #[param(ty = "[(String, Fixed | Pose)]")]
    frames: Vec<(String, FrameSource)>,
    /// the model's variable conditioned on
    #[param(default = "t")]
    time_variable: String,
    /// the model's time at the run's start, s
    #[param(default)]
    start_s: f64,
    /// frame id of the output
    #[param(default = "base")]
    frame_id: String,
    /// what the retrieval is conditioned on; Wrench adds an input `wrench`
    #[param(default = vec![Input::Time], ty = "[Time | Wrench]")]
    inputs: Vec<Input>,
}

/// What the retrieval is conditioned on.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
enum Input {
    /// The model's time variable: time since the run started, plus `start_s`.
    Time,
    /// The model's force and torque variables, from input `wrench`.
    Wrench,
}

fn parse(params: &Params) -> Result<GmrParams, ParamError> {
    let p: GmrParams = params.parse()?;
    if p.frames.is_empty() {
        return Err(ParamError::new("frames is empty; expected one (name, Fixed | Pose) per model frame"));
    }
    if p.inputs.is_empty() {
        return Err(ParamError::new("inputs is empty; expected Time, Wrench or both"));
    }
    if p.inputs.len() == 2 && p.inputs[0] == p.inputs[1] || p.inputs.len() > 2 {
        return Err(ParamError::new(format!("inputs is {:?}; expected each of Time and Wrench at most once", p.inputs)));
    }
    if !p.start_s.is_finite() {
        return Err(ParamError::new(format!("start_s is {}; expected a finite number of seconds", p.start_s)));
    }
    Ok(p)
}

/// The `tpgmr` plugin.
pub struct GmrPlugin;

impl Plugin for GmrPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "tpgmr".into(),
            role: Role::Processor,
            doc: "TP-GMR: the position a TP-GMM retrieves for the current frames, and its covariance, given time since the start and/or the wrench".into(),
            params: GmrParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = parse(params)?;
        let mut inputs: Vec<Port> = p
            .frames
            .iter()
            .filter(|f| f.1 == FrameSource::Pose)
            .map(|(name, _)| Port::optional(&format!("frame_{name}"), MsgType::PoseStamped, "pose of a moving frame"))
            .collect();
        if p.inputs.contains(&Input::Wrench) {
            inputs.push(Port::optional("wrench", MsgType::WrenchStamped, "the force and torque conditioned on, base frame"));
        }
        Ok(Ports {
            inputs,
            outputs: vec![Port::new("pose", MsgType::PoseWithCovarianceStamped, "the retrieved position and its covariance")],
        })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        let model = TpGmm::load(&ctx.resolve(&p.model)).map_err(|e| NodeError::new(e.to_string()))?;
        GmrNode::new(model, p, ctx.epoch.as_nanos()).map(|n| Box::new(n) as Box<dyn Node>)
    }
}

struct GmrNode {
    p: GmrParams,
    gmr: Gmr,
    d: usize,
    /// where the model's position variables are among the outputs
    position_out: [usize; 3],
    /// the 3-D blocks of ξ a moving frame rotates (the position first)
    blocks: Vec<[usize; 3]>,
    moving: Vec<bool>,
    a: Vec<f64>,
    b: Vec<f64>,
    /// the poses the frames were last set from
    last: Vec<Option<supple_msgs::Pose>>,
    frames_set: bool,
    no_frames: u64,
    /// steps whose wrench was missing or not finite
    no_input: u64,
    /// the values conditioned on, in the Gmr's input order
    x_in: Vec<f64>,
    /// the wrench's input port, if it is an input
    wrench_port: Option<usize>,
    /// the clock's origin (0 on the sim clock), ns
    epoch_ns: i64,
}

impl GmrNode {
    fn new(model: TpGmm, p: GmrParams, epoch_ns: i64) -> Result<Self, NodeError> {
        model.check_frame_names(p.frames.iter().map(|f| f.0.as_str())).map_err(NodeError::new)?;
        let time = model.variables.iter().position(|v| *v == p.time_variable);
        let ti = match (time, p.inputs.contains(&Input::Time)) {
            (Some(t), _) => Some(t),
            (None, false) => None,
            (None, true) => {
                return Err(NodeError::new(format!(
                    "the model has no variable `{}` (its variables: {}); expected a model of time and position, or `time_variable`",
                    p.time_variable,
                    model.variables.join(", ")
                )))
            }
        };
        if model.position.len() != 3 || ti.is_some_and(|t| model.position.contains(&t)) {
            return Err(NodeError::new("the model does not say which three variables, other than time, are the position"));
        }
        let (d, pp) = (model.dim, model.frames);
        // the 3-D blocks a moving frame rotates: every three variables after the time
        // variable is taken out (as the policy's [x; F; T]), the position first
        let rest: Vec<usize> = (0..d).filter(|&c| Some(c) != ti).collect();
        let blocks: Vec<[usize; 3]> = rest.chunks(3).filter(|c| c.len() == 3).map(|c| [c[0], c[1], c[2]]).collect();
        if blocks.first() != Some(&[model.position[0], model.position[1], model.position[2]]) {
            return Err(NodeError::new(format!(
                "the model's position ({:?}) must be the first three variables after time, for its frames to be poses",
                model.position
            )));
        }
        let mut in_vars = vec![];
        for input in &p.inputs {
            match input {
                Input::Time => in_vars.push(ti.expect("checked above")),
                Input::Wrench => {
                    if blocks.len() < 3 {
                        return Err(NodeError::new(format!(
                            "inputs has Wrench, but the model ({} variables: {}) has no force and torque blocks after the position; expected ξ = [x; F; T]",
                            d,
                            model.variables.join(", ")
                        )));
                    }
                    in_vars.extend(blocks[1]);
                    in_vars.extend(blocks[2]);
                }
            }
        }
        let gmr = Gmr::new(&model, &in_vars).map_err(|e| NodeError::new(e.0))?;
        let at = |c: usize| gmr.outputs().iter().position(|&o| o == c).expect("every variable but time is an output");
        let position_out = [at(model.position[0]), at(model.position[1]), at(model.position[2])];
        let mut a = vec![0.0; pp * d * d];
        for j in 0..pp {
            for r in 0..d {
                a[j * d * d + r * d + r] = 1.0;
            }
        }
        let moving: Vec<bool> = p.frames.iter().map(|f| f.1 == FrameSource::Pose).collect();
        let n_moving = moving.iter().filter(|m| **m).count();
        let wrench_port = p.inputs.contains(&Input::Wrench).then_some(n_moving);
        Ok(GmrNode {
            no_input: 0,
            x_in: vec![0.0; in_vars.len()],
            wrench_port,
            p,
            gmr,
            d,
            position_out,
            blocks,
            moving,
            a,
            b: vec![0.0; pp * d],
            last: vec![None; n_moving],
            frames_set: false,
            no_frames: 0,
            epoch_ns,
        })
    }

    /// Takes the moving frames' poses; false if one is missing or is no rotation.
    fn gather(&mut self, io: &StepIo<'_>) -> Result<bool, NodeError> {
        let d = self.d;
        let mut port = 0;
        let mut changed = !self.frames_set;
        for j in 0..self.moving.len() {
            if !self.moving[j] {
                continue;
            }
            let Some(fp) = io.input::<PoseStamped>(port) else { return Ok(false) };
            if self.last[port].as_ref() != Some(&fp.pose) {
                let Some(r) = rotation(&fp.pose.orientation) else { return Ok(false) };
                let a = &mut self.a[j * d * d..(j + 1) * d * d];
                let b = &mut self.b[j * d..(j + 1) * d];
                a.iter_mut().enumerate().for_each(|(n, v)| *v = if n % (d + 1) == 0 { 1.0 } else { 0.0 });
                b.iter_mut().for_each(|v| *v = 0.0);
                for blk in &self.blocks {
                    for (rr, &row) in blk.iter().enumerate() {
                        for (cc, &col) in blk.iter().enumerate() {
                            a[row * d + col] = r[rr][cc];
                        }
                    }
                }
                let pos = self.blocks[0];
                let pp = fp.pose.position;
                for (k, v) in [pp.x, pp.y, pp.z].into_iter().enumerate() {
                    b[pos[k]] = v;
                }
                self.last[port] = Some(fp.pose);
                changed = true;
            }
            port += 1;
        }
        if changed {
            match self.gmr.set_frames(&self.a, &self.b) {
                Ok(()) => self.frames_set = true,
                Err(_) => {
                    self.frames_set = false;
                    return Ok(false);
                }
            }
        }
        Ok(self.frames_set)
    }
}

impl Node for GmrNode {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if !self.gather(io)? {
            self.no_frames += 1;
            return Ok(());
        }
        let t = (io.now.as_nanos() - self.epoch_ns) as f64 * 1e-9 + self.p.start_s;
        let mut k = 0;
        for input in &self.p.inputs {
            match input {
                Input::Time => {
                    self.x_in[k] = t;
                    k += 1;
                }
                Input::Wrench => {
                    let w = self.wrench_port.and_then(|port| io.input::<WrenchStamped>(port)).map(|w| {
                        let (f, q) = (w.wrench.force, w.wrench.torque);
                        [f.x, f.y, f.z, q.x, q.y, q.z]
                    });
                    let Some(w) = w.filter(|w| w.iter().all(|v| v.is_finite())) else {
                        self.no_input += 1;
                        return Ok(());
                    };
                    self.x_in[k..k + 6].copy_from_slice(&w);
                    k += 6;
                }
            }
        }
        if self.gmr.step(&self.x_in).is_err() {
            self.no_frames += 1;
            return Ok(());
        }
        let (mean, cov, no, po) = (self.gmr.mean(), self.gmr.cov(), self.gmr.outputs().len(), self.position_out);
        let now = io.now;
        let out = io.output::<PoseWithCovarianceStamped>(0)?;
        out.header.stamp = now;
        if out.header.frame_id != self.p.frame_id {
            out.header.frame_id.clone_from(&self.p.frame_id);
        }
        out.pose.position = supple_msgs::Point { x: mean[po[0]], y: mean[po[1]], z: mean[po[2]] };
        out.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };
        out.covariance = [0.0; 36];
        for r in 0..3 {
            for c in 0..3 {
                out.covariance[r * 6 + c] = cov[po[r] * no + po[c]];
            }
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        vec![("no_frames".into(), self.no_frames), ("no_input".into(), self.no_input)]
    }
}
