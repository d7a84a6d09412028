//! A test plugin that misbehaves: `panicky` panics in `step` after `after_steps` steps, or
//! when made with `panic_in_create: true`; the `wrong-stiffness` estimator answers a
//! stiffness of its parameters (asymmetric and indefinite by default), or panics, or fails.
//! The runtime must turn each panic into an error and live on, and the fit must refuse a
//! stiffness that breaks the contract.

use serde::Deserialize;
use supple_plugin_api::msgs::{MsgType, WrenchStamped};
use supple_plugin_api::*;

#[supple_plugin_api::params]
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PanickyParams {
    /// steps before the panic
    #[param(default)]
    after_steps: u64,
    /// panic when made instead
    #[param(default)]
    panic_in_create: bool,
}

/// The panicking plugin.
pub struct PanickyPlugin;

impl Plugin for PanickyPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "panicky".into(),
            role: Role::Processor,
            doc: "panics on purpose (tests the ABI's panic guard)".into(),
            params: PanickyParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let _: PanickyParams = params.parse()?;
        Ok(Ports {
            inputs: vec![Port::new("in", MsgType::WrenchStamped, "ignored")],
            outputs: vec![Port::new("out", MsgType::WrenchStamped, "a copy of `in`")],
        })
    }
    fn create_node(&self, params: &Params, _ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p: PanickyParams = params.parse()?;
        if p.panic_in_create {
            panic!("panicky was asked to panic when made");
        }
        Ok(Box::new(Panicky { left: p.after_steps }))
    }
}

struct Panicky {
    left: u64,
}

impl Node for Panicky {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if self.left == 0 {
            panic!("panicky panics at tick {}", io.tick);
        }
        self.left -= 1;
        if let Some(w) = io.input::<WrenchStamped>(0).cloned() {
            io.publish(0, &w)?;
        }
        Ok(())
    }
}

// no derive of its own: `#[params]` derives Deserialize through supple-plugin-api
#[supple_plugin_api::params]
struct WrongParams {
    /// what `estimate` answers, 3×3 row-major, N/m
    #[param(default = [-500.0, 300.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 100.0])]
    #[serde(deserialize_with = "supple_plugin_api::numbers")]
    stiffness: [f64; 9],
    /// panic in `estimate` instead
    #[param(default)]
    panic: bool,
    /// fail in `estimate` instead (an error of its own)
    #[param(default)]
    fail: bool,
}

/// An estimator that answers whatever it is told to.
pub struct WrongStiffnessPlugin;

impl Plugin for WrongStiffnessPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "wrong-stiffness".into(),
            role: Role::Estimator,
            doc: "answers its parameters' stiffness, or panics, or fails (tests the stiffness contract)".into(),
            params: WrongParams::specs(),
        }
    }
    fn create_estimator(&self, params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        Ok(Box::new(Wrong(params.parse()?)))
    }
}

struct Wrong(WrongParams);

impl Estimator for Wrong {
    fn estimate(&self, _: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
        if self.0.panic {
            panic!("wrong-stiffness was asked to panic");
        }
        if self.0.fail {
            return Err(EstimatorError("wrong-stiffness was asked to fail".into()));
        }
        Ok(self.0.stiffness)
    }
}

export_plugin!(roles: [Processor, Estimator], plugins: [PanickyPlugin, WrongStiffnessPlugin]);
