//! The `krc-sim` node: the simulated KRC in a pipeline, with the scene's wrench on the
//! arm as its input and the arm's wrist sensor as its output (for a simulated Net F/T), so
//! the lab's pipeline runs against it on one machine.

use crate::krc::{Krc, KrcConfig};
use std::net::SocketAddr;
use supple_fri::packet::{Quality, Strategy};

use supple_plugin_api::Counts;
use supple_plugin_api::{DeclaredParams, Node, NodeContext, NodeError, ParamError, Params, Plugin, PluginInfo, Ports, Role, StepIo};

supple_plugin_api::ports! {
    inputs {
        external: WrenchStamped, optional => "the wrench on the arm at the tool (the person), base frame";
        guide: WrenchStamped, optional => "a teacher's wrench on the arm (robot side of the wrist sensor: not sensed), base frame, at the tool";
    }
    outputs {
        sensor: WrenchStamped => "the wrist F/T sensor, sensor frame";
    }
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct KrcParams {
    /// the KRC's socket
    #[param(default = "127.0.0.1:49937")]
    bind: String,
    /// the remote side (the fri sink)
    #[param(default = "127.0.0.1:49938")]
    remote: String,
    /// the FRI cycle, 1 to 100 ms
    #[param(default = 1.0)]
    cycle_ms: f64,
    /// the arm's URDF
    urdf: String,
    /// a payload URDF at the tool
    #[param(default)]
    payload: Option<String>,
    /// friStart: command mode once the link is perfect
    #[param(default = true)]
    start: bool,
    /// the wrist sensor's noise, N
    #[param(default = 0.06)]
    force_noise: f64,
    /// N·m
    #[param(default = 0.002)]
    torque_noise: f64,
    /// the control strategy KRL set: the commands the KRC takes
    #[param(default, ty = "JointImpedance | CartesianImpedance")]
    strategy: Strategy,
    /// run the KRC's cycle under SCHED_FIFO at this priority (1 to 99)
    #[param(default)]
    realtime: Option<u8>,
    /// command mode left below this quality: Ok (98 of 100 answers, the KRC's) or Bad (90: a shared machine's stalls ridden out)
    #[param(default = Quality::Ok, ty = "Ok | Bad")]
    leave_below: Quality,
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
            params: KrcParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse(params)?;
        Ok(declared_ports())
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
        let wrench = |w: &supple_msgs::WrenchStamped| {
            let (f, t) = (&w.wrench.force, &w.wrench.torque);
            [f.x, f.y, f.z, t.x, t.y, t.z]
        };
        if let Some(w) = io.read(input::external) {
            k.set_external(wrench(w));
        }
        if let Some(w) = io.read(input::guide) {
            k.set_guide(wrench(w));
        }
        let s = k.arm().sensor;
        let now = io.now;
        let out = io.write(output::sensor)?;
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
        supple_plugin_api::counters_of(self.krc.as_ref().map(|k| &*k.stats))
    }
}
