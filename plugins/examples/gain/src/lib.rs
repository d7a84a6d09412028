//! An example third-party plugin, built against supple-plugin-api alone: a `gain`
//! processor (scales a wrench; when the run stops it fades its output out over
//! `fade_steps` steps, as a node that drives hardware ramps down) and an `isotropic-ls`
//! estimator (the least-squares scalar stiffness k·I). Build it with `cargo build -p supple-example-gain` and list it
//! with `supple plugins --load target/debug/libsupple_example_gain.so`.
#![forbid(unsafe_code)]

use supple_plugin_api::msgs::{MsgType, Vector3, WrenchStamped};
use supple_plugin_api::*;

// `#[params]` derives Deserialize (unknown fields refused): no serde dependency
#[supple_plugin_api::params]
struct GainParams {
    /// the factor
    gain: f64,
    /// steps over which the output fades to zero when the run stops
    #[param(default)]
    fade_steps: u32,
}

/// Multiplies force and torque by `gain`.
pub struct GainPlugin;

impl Plugin for GainPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "gain".into(),
            role: Role::Processor,
            doc: "multiplies a wrench by a constant".into(),
            params: GainParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let _: GainParams = params.parse()?;
        // `in` and `out` are Rust keywords, so not names for `ports!`'s handles
        Ok(Ports {
            inputs: vec![Port::new("in", MsgType::WrenchStamped, "wrench in")],
            outputs: vec![Port::new("out", MsgType::WrenchStamped, "wrench × gain")],
        })
    }
    fn create_node(&self, params: &Params, _ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p: GainParams = params.parse()?;
        Ok(Box::new(Gain { gain: p.gain, fade_steps: p.fade_steps, faded: 0, frame: String::new() }))
    }
}

struct Gain {
    gain: f64,
    fade_steps: u32,
    /// Steps taken since the run began to stop.
    faded: u32,
    /// The input's frame, kept while the output is written (its allocation reused).
    frame: String,
}

impl Node for Gain {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        // a stopping run: the factor goes linearly to zero over `fade_steps`
        let fade = if io.stopping && self.fade_steps > 0 {
            self.faded = (self.faded + 1).min(self.fade_steps);
            1.0 - self.faded as f64 / self.fade_steps as f64
        } else {
            1.0
        };
        let Some(w) = io.input::<WrenchStamped>(0) else { return Ok(()) };
        // the input's values are copied out (nothing allocated) before the output is written
        let (stamp, f, t) = (w.header.stamp, w.wrench.force, w.wrench.torque);
        self.frame.clone_from(&w.header.frame_id);
        let g = self.gain * fade;
        let out = io.output::<WrenchStamped>(0)?;
        out.header.stamp = stamp;
        out.header.frame_id.clone_from(&self.frame);
        out.wrench.force = Vector3 { x: f.x * g, y: f.y * g, z: f.z * g };
        out.wrench.torque = Vector3 { x: t.x * g, y: t.y * g, z: t.z * g };
        Ok(())
    }
    fn ready_to_stop(&self) -> bool {
        self.faded >= self.fade_steps
    }
}

/// k = Σ h dᵀF / Σ h dᵀd: the best isotropic stiffness k·I in weighted least squares.
pub struct IsotropicPlugin;

impl Plugin for IsotropicPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "isotropic-ls".into(),
            role: Role::Estimator,
            doc: "weighted least-squares isotropic stiffness k·I (k clipped at 0)".into(),
            params: vec![],
        }
    }
    fn create_estimator(&self, _params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        Ok(Box::new(Isotropic))
    }
}

struct Isotropic;

impl Estimator for Isotropic {
    fn estimate(&self, d: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
        d.check()?;
        let (mut num, mut den) = (0.0, 0.0);
        for ((o, f), h) in d.offsets.iter().zip(d.forces).zip(d.weights) {
            num += h * (o[0] * f[0] + o[1] * f[1] + o[2] * f[2]);
            den += h * (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
        }
        if den <= 0.0 {
            return Err(EstimatorError("all offsets are zero: the stiffness is not observable".into()));
        }
        let k = (num / den).max(0.0);
        Ok([k, 0.0, 0.0, 0.0, k, 0.0, 0.0, 0.0, k])
    }
}

export_plugin!(roles: [Processor, Estimator], plugins: [GainPlugin, IsotropicPlugin]);
