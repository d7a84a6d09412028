//! `signal`: a source of constant, sine or step signals, as wrenches or poses, with
//! optional seeded Gaussian noise (so that a seed visibly matters).

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;
use supple_msgs::{MsgType, Point, PoseStamped, WrenchStamped};
use supple_plugin_api::*;

/// The signal's shape.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Shape {
    /// offset + amplitude
    Constant,
    /// offset + amplitude · sin(2π f t)
    Sine,
    /// offset, then offset + amplitude from `step_time_s` on
    Step,
}

/// What the output carries.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Output {
    /// A WrenchStamped: channels are Fx Fy Fz Tx Ty Tz.
    Wrench,
    /// A PoseStamped: channels 0..3 are x y z (orientation stays the identity).
    Pose,
}

#[supple_plugin_api::params]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SignalParams {
    /// the signal's shape
    #[param(ty = "Constant | Sine | Step")]
    shape: Shape,
    /// message type of port `out`
    #[param(default = Output::Wrench, ty = "Wrench | Pose")]
    output: Output,
    /// per channel (Fx..Tz, or x y z)
    #[param(ty = "[f64; 6]")]
    amplitude: Vec<f64>,
    /// added to every channel
    #[param(default = vec![0.0; 6], ty = "[f64; 6]")]
    offset: Vec<f64>,
    /// sine frequency, Hz
    #[param(default = 1.0)]
    frequency_hz: f64,
    /// when the step happens, s
    #[param(default = 0.0)]
    step_time_s: f64,
    /// Gaussian noise per channel (seeded)
    #[param(default = 0.0)]
    noise_std: f64,
    /// header frame
    #[param(default)]
    frame_id: String,
}

/// The `signal` plugin.
pub struct SignalPlugin;

fn parse(params: &Params) -> Result<SignalParams, ParamError> {
    let p: SignalParams = params.parse()?;
    for (name, v) in [("amplitude", &p.amplitude), ("offset", &p.offset)] {
        if v.len() != 6 {
            return Err(ParamError::new(format!(
                "{name} has {} values; expected 6 (Fx Fy Fz Tx Ty Tz, or x y z and three unused)",
                v.len()
            )));
        }
    }
    let all = p.amplitude.iter().chain(&p.offset).chain([&p.frequency_hz, &p.step_time_s, &p.noise_std]);
    if !all.into_iter().all(|v| v.is_finite()) {
        return Err(ParamError::new("signal parameters must be finite numbers"));
    }
    if p.noise_std < 0.0 {
        return Err(ParamError::new(format!("noise_std is {}; expected a standard deviation ≥ 0", p.noise_std)));
    }
    Ok(p)
}

impl Plugin for SignalPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "signal".into(),
            role: Role::Source,
            doc: "constant, sine or step signal as a wrench or a pose, with optional seeded noise".into(),
            params: SignalParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = parse(params)?;
        let ty = match p.output {
            Output::Wrench => MsgType::WrenchStamped,
            Output::Pose => MsgType::PoseStamped,
        };
        Ok(Ports { inputs: vec![], outputs: vec![Port::new("out", ty, "the signal")] })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        Ok(Box::new(Signal { rng: rand_pcg::Pcg64Mcg::seed_from_u64(ctx.seed), p, epoch: ctx.epoch.as_nanos() }))
    }
}

struct Signal {
    p: SignalParams,
    rng: rand_pcg::Pcg64Mcg,
    /// The clock's origin: the signal's time starts there (Unix time on the wall clock).
    epoch: i64,
}

impl Node for Signal {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let t = (io.now.as_nanos() - self.epoch) as f64 * 1e-9;
        let s = match self.p.shape {
            Shape::Constant => 1.0,
            Shape::Sine => (std::f64::consts::TAU * self.p.frequency_hz * t).sin(),
            Shape::Step => {
                if t >= self.p.step_time_s {
                    1.0
                } else {
                    0.0
                }
            }
        };
        let mut v = [0.0; 6];
        for (k, x) in v.iter_mut().enumerate() {
            let noise: f64 = if self.p.noise_std > 0.0 {
                self.p.noise_std * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut self.rng)
            } else {
                0.0
            };
            *x = self.p.offset[k] + self.p.amplitude[k] * s + noise;
        }
        let now = io.now;
        match self.p.output {
            Output::Wrench => {
                let m = io.output::<WrenchStamped>(0)?;
                m.header.stamp = now;
                if m.header.frame_id != self.p.frame_id {
                    m.header.frame_id.clone_from(&self.p.frame_id);
                }
                m.wrench.force = supple_msgs::Vector3 { x: v[0], y: v[1], z: v[2] };
                m.wrench.torque = supple_msgs::Vector3 { x: v[3], y: v[4], z: v[5] };
            }
            Output::Pose => {
                let m = io.output::<PoseStamped>(0)?;
                m.header.stamp = now;
                if m.header.frame_id != self.p.frame_id {
                    m.header.frame_id.clone_from(&self.p.frame_id);
                }
                m.pose.position = Point { x: v[0], y: v[1], z: v[2] };
            }
        }
        Ok(())
    }
}
