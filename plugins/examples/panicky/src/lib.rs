//! A test plugin that panics: in `step` after `after_steps` steps, or when made with
//! `panic_in_create: true`. The runtime must turn each panic into an error and live on.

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

export_plugin!(roles: [Processor], plugins: [PanickyPlugin]);
