//! `replay`: feeds an MCAP recording back into a pipeline, at the recorded speed or
//! faster. The recording is read and checked when the node is made, before the run
//! starts: a missing file, a missing topic or a type mismatch stops it there.
//!
//! A message recorded at log time t (relative to the first message) is published at the
//! first tick whose time is ≥ t / speed. Each output holds the latest value, so if several
//! messages of one topic fall into one tick, the last one is what consumers see.

use serde::Deserialize;
use supple_msgs::{Msg, MsgType};
use supple_plugin_api::*;
use supple_recording::read_recording;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReplayOutput {
    port: String,
    ty: MsgType,
    topic: String,
}

#[supple_plugin_api::params]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReplayParams {
    /// MCAP file, relative to the pipeline file
    file: String,
    /// one output per replayed topic
    #[param(ty = "[(port: String, ty: MsgType, topic: String)]")]
    outputs: Vec<ReplayOutput>,
    /// time factor: 2 replays twice as fast
    #[param(default = 1.0)]
    speed: f64,
    /// stamp headers with the pipeline clock instead of the recorded stamps
    #[param(default)]
    restamp: bool,
}

fn parse(params: &Params) -> Result<ReplayParams, ParamError> {
    let p: ReplayParams = params.parse()?;
    if !(p.speed.is_finite() && p.speed > 0.0) {
        return Err(ParamError::new(format!("speed is {}; expected a factor > 0 (1 = as recorded)", p.speed)));
    }
    Ok(p)
}

/// The `replay` plugin.
pub struct ReplayPlugin;

impl Plugin for ReplayPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "replay".into(),
            role: Role::Source,
            doc: "publishes the messages of an MCAP recording on its outputs, at recorded or accelerated speed".into(),
            params: ReplayParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = parse(params)?;
        Ok(Ports {
            inputs: vec![],
            outputs: p.outputs.iter().map(|o| Port::new(&o.port, o.ty, &format!("replayed from {}", o.topic))).collect(),
        })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        let path = ctx.resolve(&p.file);
        let rec = read_recording(&path).map_err(|e| NodeError::new(e.to_string()))?;
        let mut streams = vec![];
        for (k, o) in p.outputs.iter().enumerate() {
            let Some(ti) = rec.topic(&o.topic) else {
                let have: Vec<String> = rec.topics.iter().map(|t| format!("`{}` ({})", t.name, t.ty)).collect();
                return Err(NodeError::new(format!(
                    "recording {} has no messages on topic `{}`; it has {}",
                    path.display(),
                    o.topic,
                    if have.is_empty() { "none".into() } else { have.join(", ") }
                )));
            };
            if rec.topics[ti].ty != o.ty {
                return Err(NodeError::new(format!(
                    "topic `{}` of {} carries {}, output `{}` is declared {}",
                    o.topic,
                    path.display(),
                    rec.topics[ti].ty,
                    o.port,
                    o.ty
                )));
            }
            streams.push((ti, k));
        }
        let t0 = rec.messages.first().map(|m| m.1).unwrap_or(0);
        let queue: Vec<(u64, usize, Msg)> = rec
            .messages
            .into_iter()
            .filter_map(|(ti, t, m)| streams.iter().find(|s| s.0 == ti).map(|s| (((t - t0) as f64 / p.speed) as u64, s.1, m)))
            .collect();
        Ok(Box::new(Replay { queue, next: 0, restamp: p.restamp, epoch: ctx.epoch.as_nanos() }))
    }
}

struct Replay {
    queue: Vec<(u64, usize, Msg)>,
    next: usize,
    restamp: bool,
    /// The clock's origin: the recording's first message plays there.
    epoch: i64,
}

impl Node for Replay {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let stamp = io.now;
        let now = (stamp.as_nanos() - self.epoch).max(0) as u64;
        while let Some((t, port, msg)) = self.queue.get(self.next) {
            if *t > now {
                break;
            }
            let slot = io.output_msg(*port)?;
            slot.assign(msg);
            if self.restamp {
                slot.header_mut().stamp = stamp;
            }
            self.next += 1;
        }
        Ok(())
    }
    fn finished(&self) -> bool {
        self.next >= self.queue.len()
    }
}
