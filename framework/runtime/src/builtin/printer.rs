//! `printer`: prints each new message on its input as one JSON line on stdout.

use serde::Deserialize;
use std::io::Write;
use supple_msgs::MsgType;
use supple_plugin_api::*;

#[supple_plugin_api::params]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PrinterParams {
    /// message type of port `in`
    #[param(default = MsgType::WrenchStamped, ty = "PoseStamped | WrenchStamped | JointState | Impedance")]
    ty: MsgType,
}

/// The `printer` plugin.
pub struct PrinterPlugin;

impl Plugin for PrinterPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "printer".into(),
            role: Role::Sink,
            doc: "prints each new message on `in` as a JSON line on stdout".into(),
            params: PrinterParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p: PrinterParams = params.parse()?;
        Ok(Ports { inputs: vec![Port::new("in", p.ty, "what to print")], outputs: vec![] })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let _: PrinterParams = params.parse()?;
        Ok(Box::new(Printer { name: ctx.name.clone() }))
    }
}

struct Printer {
    name: String,
}

impl Node for Printer {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if io.is_fresh(0) {
            if let Some(m) = io.input_msg(0) {
                let json = serde_json::to_string(m).map_err(|e| NodeError::new(e.to_string()))?;
                let mut out = std::io::stdout().lock();
                let _ = writeln!(out, "{} {:.6} {}", self.name, io.now.as_secs_f64(), json);
            }
        }
        Ok(())
    }
}
