//! The `krc-sim` node: the simulated KRC in a pipeline, with the scene's wrench on the
//! arm as its input and the arm's wrist sensor as its output (for a simulated Net F/T), so
//! the lab's pipeline runs against it on one machine.

use crate::krc::{Krc, KrcConfig};
use crate::packet::{Quality, Strategy};
use std::net::SocketAddr;
use supple_msgs::{MsgType, WrenchStamped};
use supple_plugin_api::{Node, NodeContext, NodeError, ParamError, ParamSpec, Params, Plugin, PluginInfo, Port, Ports, Role, StepIo};

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct KrcParams {
    #[serde(default = "d_bind")]
    bind: String,
    #[serde(default = "d_remote")]
    remote: String,
    #[serde(default = "d_cycle")]
    cycle_ms: f64,
    urdf: String,
    #[serde(default)]
    payload: Option<String>,
    #[serde(default = "yes")]
    start: bool,
    #[serde(default = "d_fnoise")]
    force_noise: f64,
    #[serde(default = "d_tnoise")]
    torque_noise: f64,
    #[serde(default)]
    strategy: Strategy,
    #[serde(default)]
    realtime: Option<u8>,
    #[serde(default = "d_leave")]
    leave_below: Quality,
}
fn d_leave() -> Quality {
    Quality::Ok
}
fn d_bind() -> String {
    "127.0.0.1:49937".into()
}
fn d_remote() -> String {
    "127.0.0.1:49938".into()
}
fn d_cycle() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}
fn d_fnoise() -> f64 {
    0.06
}
fn d_tnoise() -> f64 {
    0.002
}

fn parse(params: &Params) -> Result<(KrcParams, SocketAddr, SocketAddr), ParamError> {
    let p: KrcParams = params.parse()?;
    let a = |s: &str, w: &str| s.parse::<SocketAddr>().map_err(|_| ParamError::new(format!("krc-sim: {w} {s:?}: expected ip:port")));
    let (bind, remote) = (a(&p.bind, "bind")?, a(&p.remote, "remote")?);
    if !(1.0..=100.0).contains(&p.cycle_ms) {
        return Err(ParamError::new(format!("krc-sim: cycle_ms {}: the FRI cycle is 1 to 100 ms", p.cycle_ms)));
    }
    if !(p.force_noise >= 0.0 && p.torque_noise >= 0.0) {
        return Err(ParamError::new("krc-sim: the sensor's noise is ≥ 0"));
    }
    if !matches!(p.leave_below, Quality::Ok | Quality::Bad) {
        return Err(ParamError::new(format!("krc-sim: leave_below {:?}: expected Ok (the KRC's) or Bad", p.leave_below)));
    }
    Ok((p, bind, remote))
}

/// The `krc-sim` plugin.
pub struct KrcSimPlugin;

impl Plugin for KrcSimPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "krc-sim".into(),
            role: Role::Processor,
            doc: "a simulated KUKA KRC speaking FRI 1.x over UDP, running the LWR 4+ physics of lwr-sim".into(),
            params: vec![
                ParamSpec::optional("bind", "String", "\"127.0.0.1:49937\"", "the KRC's socket"),
                ParamSpec::optional("remote", "String", "\"127.0.0.1:49938\"", "the remote side (the fri sink)"),
                ParamSpec::optional("cycle_ms", "f64", "1", "the FRI cycle, 1 to 100 ms"),
                ParamSpec::required("urdf", "String", "the arm's URDF"),
                ParamSpec::optional("payload", "Option<String>", "None", "a payload URDF at the tool"),
                ParamSpec::optional("start", "bool", "true", "friStart: command mode once the link is perfect"),
                ParamSpec::optional("force_noise", "f64", "0.06", "the wrist sensor's noise, N"),
                ParamSpec::optional("torque_noise", "f64", "0.002", "N·m"),
                ParamSpec::optional(
                    "strategy",
                    "JointImpedance | CartesianImpedance",
                    "JointImpedance",
                    "the control strategy KRL set: the commands the KRC takes",
                ),
                ParamSpec::optional("realtime", "Option<u8>", "None", "run the KRC's cycle under SCHED_FIFO at this priority (1 to 99)"),
                ParamSpec::optional(
                    "leave_below",
                    "Ok | Bad",
                    "Ok",
                    "command mode left below this quality: Ok (98 of 100 answers, the KRC's) or Bad (90: a shared machine's stalls ridden out)",
                ),
            ],
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse(params)?;
        Ok(Ports {
            inputs: vec![Port::optional("external", MsgType::WrenchStamped, "the wrench on the arm at the tool (the person), base frame")],
            outputs: vec![Port::new("sensor", MsgType::WrenchStamped, "the wrist F/T sensor, sensor frame")],
        })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let (p, bind, remote) = parse(params)?;
        let mut cfg = KrcConfig::new(bind, remote, ctx.resolve(&p.urdf));
        cfg.payload = p.payload.as_deref().map(|f| ctx.resolve(f));
        cfg.cycle_s = p.cycle_ms / 1000.0;
        cfg.start = p.start;
        cfg.strategy = p.strategy;
        cfg.realtime_priority = p.realtime;
        cfg.leave_below = p.leave_below;
        cfg.sim.force_noise = p.force_noise;
        cfg.sim.torque_noise = p.torque_noise;
        cfg.sim.seed = ctx.seed;
        Ok(Box::new(KrcSim { cfg: Some(cfg), krc: None }))
    }
}

struct KrcSim {
    cfg: Option<KrcConfig>,
    krc: Option<Krc>,
}

impl Node for KrcSim {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        let cfg = self.cfg.take().ok_or("krc-sim: started twice")?;
        let k = Krc::start(cfg).map_err(|e| format!("{}: {e}", ctx.name))?;
        tracing::info!("{}: a simulated KRC on {}", ctx.name, k.local_addr());
        self.krc = Some(k);
        Ok(())
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let Some(k) = self.krc.as_ref() else { return Ok(()) };
        if let Some(w) = io.input::<WrenchStamped>(0) {
            let (f, t) = (&w.wrench.force, &w.wrench.torque);
            k.set_external([f.x, f.y, f.z, t.x, t.y, t.z]);
        }
        let s = k.arm().sensor;
        let now = io.now;
        let out = io.output::<WrenchStamped>(0)?;
        out.header.stamp = now;
        if out.header.frame_id.is_empty() {
            out.header.frame_id = "sensor".into();
        }
        out.wrench.force = supple_msgs::Vector3 { x: s[0], y: s[1], z: s[2] };
        out.wrench.torque = supple_msgs::Vector3 { x: s[3], y: s[4], z: s[5] };
        Ok(())
    }
    fn stop(&mut self) -> Result<(), NodeError> {
        // stopped in place: its counts are asked for after this
        if let Some(k) = self.krc.as_mut() {
            k.stop();
            tracing::info!("krc-sim: {:?}", k.stats.counts());
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        self.krc.as_ref().map(|k| k.stats.counts().into_iter().map(|(a, b)| (a.to_string(), b)).collect()).unwrap_or_default()
    }
}
