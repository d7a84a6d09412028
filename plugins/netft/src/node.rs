//! The `netft` source (the sensor's records as WrenchStamped, at the pipeline's rate) and
//! the `netft-sim` node (a simulated sensor on the wire, measuring its input).

use crate::calibration;
use crate::client::RdtClient;
use crate::rdt::{Command, CountsPerUnit, Record};
use crate::simulator::{Drive, SimConfig, Simulator};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use supple_plugin_api::{DeclaredParams, Node, NodeContext, NodeError, ParamError, Params, Plugin, PluginInfo, Ports, Role, StepIo};

/// The `netft` source's ports.
mod source_ports {
    supple_plugin_api::ports! {
        inputs {}
        outputs {
            wrench: WrenchStamped => "force (N) and torque (N·m) in the sensor frame";
        }
    }
}

/// The `netft-sim` node's ports.
mod sim_ports {
    supple_plugin_api::ports! {
        inputs {
            wrench: WrenchStamped => "what the sensor measures, sensor frame";
        }
        outputs {}
    }
}

/// How the records that arrive within one tick (7 at 7 kHz on a 1 kHz clock) are handed on.
#[derive(serde::Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum HandOn {
    /// The newest record: the least delay.
    Latest,
    /// The mean of the tick's records: less noise (√n), half a tick more delay.
    Mean,
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceParams {
    /// the sensor: host (port 49152) or host:port
    sensor: String,
    /// local address for the stream (an ephemeral port by default)
    #[param(default)]
    bind: Option<String>,
    /// counts per N (with counts_per_torque); read from the sensor's page when absent
    #[param(default)]
    counts_per_force: Option<f64>,
    /// counts per N·m
    #[param(default)]
    counts_per_torque: Option<f64>,
    /// host:port of netftapi2.xml (the sensor's host, port 80, by default)
    #[param(default)]
    calibration_page: Option<String>,
    /// tare when streaming starts (software bias, 0x42)
    #[param(default = true)]
    bias_at_start: bool,
    /// what one tick hands on of the records that arrived in it
    #[param(default = HandOn::Latest, ty = "Latest | Mean")]
    hand_on: HandOn,
    /// the header's frame
    #[param(default = "ft_sensor")]
    frame_id: String,
    /// no record for this long: logged once, streaming asked for again
    #[param(default = 0.5)]
    silence_s: f64,
}

fn parse_source(params: &Params) -> Result<SourceParams, ParamError> {
    let p: SourceParams = params.parse()?;
    crate::client::sensor_addr(&p.sensor).map_err(ParamError::new)?;
    match (p.counts_per_force, p.counts_per_torque) {
        (Some(f), Some(t)) => {
            CountsPerUnit::new(f, t).map_err(ParamError::new)?;
            if p.calibration_page.is_some() {
                return Err(ParamError::new("netft: give the counts or a calibration_page, not both"));
            }
        }
        (None, None) => {}
        _ => {
            return Err(ParamError::new(
                "netft: give both counts_per_force and counts_per_torque, or neither (they are read from the sensor's netftapi2.xml)",
            ))
        }
    }
    if !(p.silence_s > 0.0 && p.silence_s.is_finite()) {
        return Err(ParamError::new(format!("netft: silence_s {} must be > 0", p.silence_s)));
    }
    Ok(p)
}

/// The `netft` plugin.
pub struct NetFtPlugin;

impl Plugin for NetFtPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "netft".into(),
            role: Role::Source,
            doc: "ATI Net F/T over RDT (UDP): force and torque in the sensor frame, biased at start, gaps and status errors counted".into(),
            params: SourceParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse_source(params)?;
        Ok(source_ports::declared_ports())
    }
    fn create_node(&self, params: &Params, _ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse_source(params)?;
        Ok(Box::new(NetFtSource {
            p,
            client: None,
            scale: CountsPerUnit { force: 1.0, torque: 1.0 },
            asked: None,
            last_record: None,
            silent: false,
            last_status: 0,
            name: String::new(),
        }))
    }
}

struct NetFtSource {
    p: SourceParams,
    client: Option<RdtClient>,
    scale: CountsPerUnit,
    /// When streaming was last asked for (again, while nothing arrives).
    asked: Option<Instant>,
    last_record: Option<Instant>,
    silent: bool,
    last_status: u32,
    name: String,
}

impl NetFtSource {
    fn ask(&mut self) -> Result<(), NodeError> {
        let c = self.client.as_mut().ok_or("netft: not started")?;
        // the bias is the sensor's own; asked for until the first record proves the
        // sensor heard (after that a tare would take the load on it)
        if self.p.bias_at_start && self.last_record.is_none() {
            c.send(Command::SetSoftwareBias, 0)?;
        }
        c.send(Command::StartRealTime, 0)?;
        self.asked = Some(Instant::now());
        Ok(())
    }
}

impl Node for NetFtSource {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        self.name = ctx.name.clone();
        let client = RdtClient::open(&self.p.sensor, self.p.bind.as_deref())?;
        self.scale = match (self.p.counts_per_force, self.p.counts_per_torque) {
            (Some(f), Some(t)) => CountsPerUnit { force: f, torque: t },
            _ => {
                let page = self.p.calibration_page.clone().unwrap_or_else(|| client.sensor().ip().to_string());
                let s = calibration::fetch(&page, Duration::from_secs(2)).map_err(|e| format!("{}: {e}", ctx.name))?;
                tracing::info!("{}: {} counts per N, {} per N·m from {page}", ctx.name, s.force, s.torque);
                s
            }
        };
        self.client = Some(client);
        self.ask()
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let Some(c) = self.client.as_mut() else { return Ok(()) };
        let (mut n, mut sum, mut latest) = (0usize, [0i64; 6], Record::default());
        c.poll(|r| {
            n += 1;
            for (s, v) in sum.iter_mut().zip(r.counts) {
                *s += i64::from(v);
            }
            latest = *r;
        });
        if c.last_status != self.last_status {
            if c.last_status != 0 {
                tracing::warn!(
                    "{}: the sensor reports status {:#010x} (bit 31: an error; see the Net F/T manual's status word)",
                    self.name,
                    c.last_status
                );
            } else {
                tracing::info!("{}: the sensor's status is clear again", self.name);
            }
            self.last_status = c.last_status;
        }
        let now = Instant::now();
        if n == 0 {
            let since = self.last_record.or(self.asked).map_or(Duration::ZERO, |t| now - t);
            if since.as_secs_f64() > self.p.silence_s {
                if !self.silent {
                    tracing::warn!(
                        "{}: no record from the Net F/T at {} for {:.1} s; asking it to stream again",
                        self.name,
                        c.sensor(),
                        since.as_secs_f64()
                    );
                    self.silent = true;
                }
                if self.asked.is_none_or(|a| (now - a).as_secs_f64() > self.p.silence_s) {
                    self.ask()?;
                }
            }
            return Ok(());
        }
        if self.silent {
            tracing::info!("{}: records from the Net F/T again", self.name);
            self.silent = false;
        }
        self.last_record = Some(now);
        let v = match self.p.hand_on {
            HandOn::Latest => latest.scaled(&self.scale),
            HandOn::Mean => {
                let mut v = [0.0; 6];
                for i in 0..6 {
                    v[i] = sum[i] as f64 / n as f64 / if i < 3 { self.scale.force } else { self.scale.torque };
                }
                v
            }
        };
        let stamp = io.now;
        let out = io.write(source_ports::output::wrench)?;
        out.header.stamp = stamp;
        if out.header.frame_id != self.p.frame_id {
            out.header.frame_id.clone_from(&self.p.frame_id);
        }
        out.wrench.force = supple_msgs::Vector3 { x: v[0], y: v[1], z: v[2] };
        out.wrench.torque = supple_msgs::Vector3 { x: v[3], y: v[4], z: v[5] };
        Ok(())
    }

    fn stop(&mut self) -> Result<(), NodeError> {
        if let Some(c) = self.client.as_mut() {
            let s = c.stats;
            let _ = c.send(Command::Stop, 0);
            tracing::info!(
                "{}: {} records in {} datagrams, {} lost by sequence, {} out of order, {} with a status error, {} refused, {} from elsewhere",
                self.name, s.records, s.datagrams, s.lost, s.out_of_order, s.status_errors, s.malformed, s.foreign
            );
        }
        Ok(())
    }

    fn live(&self) -> bool {
        true
    }

    fn counters(&self) -> Vec<(String, u64)> {
        // zeros before the first start, as the source's counters always have
        supple_plugin_api::counters_of(Some(&self.client.as_ref().map(|c| c.stats).unwrap_or_default()))
    }
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SimParams {
    /// the RDT port
    #[param(default = "127.0.0.1:49152")]
    listen: String,
    /// where netftapi2.xml is served (ip:port)
    #[param(default)]
    page: Option<String>,
    /// internal samples a second (1 to 7000)
    #[param(default = 7000.0)]
    rate_hz: f64,
    /// counts per N
    #[param(default = 1e6)]
    counts_per_force: f64,
    /// counts per N·m
    #[param(default = 1e6)]
    counts_per_torque: f64,
    #[serde(deserialize_with = "supple_plugin_api::numbers")]
    /// the sensor's zero offset (a tare removes it)
    #[param(default)]
    offset: [f64; 6],
    #[serde(deserialize_with = "supple_plugin_api::numbers")]
    /// noise, N and N·m (one standard deviation)
    #[param(default)]
    noise: [f64; 2],
    /// skip a sequence number every N records
    #[param(default)]
    gap_every: Option<u64>,
    /// an error status every N records
    #[param(default)]
    status_every: Option<u64>,
}

fn parse_sim(params: &Params) -> Result<SimConfig, ParamError> {
    let p: SimParams = params.parse()?;
    let addr =
        |s: &str, what: &str| s.parse::<SocketAddr>().map_err(|_| ParamError::new(format!("netft-sim: {what} {s:?}: expected ip:port")));
    let mut c = SimConfig::new(addr(&p.listen, "listen")?);
    c.page = p.page.as_deref().map(|s| addr(s, "page")).transpose()?;
    c.rate_hz = p.rate_hz;
    c.scale = CountsPerUnit::new(p.counts_per_force, p.counts_per_torque).map_err(ParamError::new)?;
    c.offset = p.offset;
    c.noise = p.noise;
    c.gap_every = p.gap_every;
    c.status_every = p.status_every;
    c.check().map_err(|e| ParamError::new(format!("netft-sim: {e}")))?;
    Ok(c)
}

/// The `netft-sim` plugin.
pub struct NetFtSimPlugin;

impl Plugin for NetFtSimPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "netft-sim".into(),
            role: Role::Sink,
            doc: "a simulated Net F/T on the wire (RDT over UDP, netftapi2.xml over HTTP), measuring its input".into(),
            params: SimParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse_sim(params)?;
        Ok(sim_ports::declared_ports())
    }
    fn create_node(&self, params: &Params, _ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(NetFtSim { cfg: Some(parse_sim(params)?), sim: None }))
    }
}

struct NetFtSim {
    cfg: Option<SimConfig>,
    sim: Option<Simulator>,
}

impl Node for NetFtSim {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        let mut cfg = self.cfg.take().ok_or("netft-sim: started twice")?;
        cfg.seed = ctx.seed;
        let sim = Simulator::start(cfg, Drive::Shared).map_err(|e| format!("{}: {e}", ctx.name))?;
        tracing::info!("{}: a simulated Net F/T on {}", ctx.name, sim.local_addr());
        self.sim = Some(sim);
        Ok(())
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if let (Some(sim), Some(w)) = (self.sim.as_ref(), io.read(sim_ports::input::wrench)) {
            let (f, t) = (&w.wrench.force, &w.wrench.torque);
            sim.set([f.x, f.y, f.z, t.x, t.y, t.z]);
        }
        Ok(())
    }
    fn stop(&mut self) -> Result<(), NodeError> {
        // stopped in place: its counts are asked for after this
        if let Some(s) = self.sim.as_mut() {
            s.stop();
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        supple_plugin_api::counters_of(self.sim.as_ref().map(|s| &*s.stats))
    }
}
