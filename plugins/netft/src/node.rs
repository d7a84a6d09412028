//! The `netft` source (the sensor's records as WrenchStamped, at the pipeline's rate) and
//! the `netft-sim` node (a simulated sensor on the wire, measuring its input).

use crate::calibration;
use crate::client::RdtClient;
use crate::rdt::{Command, CountsPerUnit, Record};
use crate::simulator::{Drive, SimConfig, Simulator};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use supple_msgs::{MsgType, WrenchStamped};
use supple_plugin_api::{Node, NodeContext, NodeError, ParamError, ParamSpec, Params, Plugin, PluginInfo, Port, Ports, Role, StepIo};

/// How the records that arrive within one tick (7 at 7 kHz on a 1 kHz clock) are handed on.
#[derive(serde::Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum HandOn {
    /// The newest record: the least delay.
    Latest,
    /// The mean of the tick's records: less noise (√n), half a tick more delay.
    Mean,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceParams {
    sensor: String,
    #[serde(default)]
    bind: Option<String>,
    #[serde(default)]
    counts_per_force: Option<f64>,
    #[serde(default)]
    counts_per_torque: Option<f64>,
    #[serde(default)]
    calibration_page: Option<String>,
    #[serde(default = "yes")]
    bias_at_start: bool,
    #[serde(default = "latest")]
    hand_on: HandOn,
    #[serde(default = "d_frame")]
    frame_id: String,
    #[serde(default = "d_silence")]
    silence_s: f64,
}
fn yes() -> bool {
    true
}
fn latest() -> HandOn {
    HandOn::Latest
}
fn d_frame() -> String {
    "ft_sensor".into()
}
fn d_silence() -> f64 {
    0.5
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
            params: vec![
                ParamSpec::required("sensor", "String", "the sensor: host (port 49152) or host:port"),
                ParamSpec::optional("bind", "Option<String>", "None", "local address for the stream (an ephemeral port by default)"),
                ParamSpec::optional(
                    "counts_per_force",
                    "Option<f64>",
                    "None",
                    "counts per N (with counts_per_torque); read from the sensor's page when absent",
                ),
                ParamSpec::optional("counts_per_torque", "Option<f64>", "None", "counts per N·m"),
                ParamSpec::optional(
                    "calibration_page",
                    "Option<String>",
                    "None",
                    "host:port of netftapi2.xml (the sensor's host, port 80, by default)",
                ),
                ParamSpec::optional("bias_at_start", "bool", "true", "tare when streaming starts (software bias, 0x42)"),
                ParamSpec::optional("hand_on", "Latest | Mean", "Latest", "what one tick hands on of the records that arrived in it"),
                ParamSpec::optional("frame_id", "String", "\"ft_sensor\"", "the header's frame"),
                ParamSpec::optional("silence_s", "f64", "0.5", "no record for this long: logged once, streaming asked for again"),
            ],
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse_source(params)?;
        Ok(Ports {
            inputs: vec![],
            outputs: vec![Port::new("wrench", MsgType::WrenchStamped, "force (N) and torque (N·m) in the sensor frame")],
        })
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
        let out = io.output::<WrenchStamped>(0)?;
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
        let s = self.client.as_ref().map(|c| c.stats).unwrap_or_default();
        vec![
            ("records".into(), s.records),
            ("datagrams".into(), s.datagrams),
            ("lost".into(), s.lost),
            ("out_of_order".into(), s.out_of_order),
            ("status_errors".into(), s.status_errors),
            ("malformed".into(), s.malformed),
            ("foreign".into(), s.foreign),
        ]
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SimParams {
    #[serde(default = "d_listen")]
    listen: String,
    #[serde(default)]
    page: Option<String>,
    #[serde(default = "d_rate")]
    rate_hz: f64,
    #[serde(default = "d_counts")]
    counts_per_force: f64,
    #[serde(default = "d_counts")]
    counts_per_torque: f64,
    #[serde(default, deserialize_with = "supple_plugin_api::numbers")]
    offset: [f64; 6],
    #[serde(default, deserialize_with = "supple_plugin_api::numbers")]
    noise: [f64; 2],
    #[serde(default)]
    gap_every: Option<u64>,
    #[serde(default)]
    status_every: Option<u64>,
}
fn d_listen() -> String {
    "127.0.0.1:49152".into()
}
fn d_rate() -> f64 {
    7000.0
}
fn d_counts() -> f64 {
    1e6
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
            params: vec![
                ParamSpec::optional("listen", "String", "\"127.0.0.1:49152\"", "the RDT port"),
                ParamSpec::optional("page", "Option<String>", "None", "where netftapi2.xml is served (ip:port)"),
                ParamSpec::optional("rate_hz", "f64", "7000", "internal samples a second (1 to 7000)"),
                ParamSpec::optional("counts_per_force", "f64", "1e6", "counts per N"),
                ParamSpec::optional("counts_per_torque", "f64", "1e6", "counts per N·m"),
                ParamSpec::optional("offset", "[f64; 6]", "zeros", "the sensor's zero offset (a tare removes it)"),
                ParamSpec::optional("noise", "[f64; 2]", "[0, 0]", "noise, N and N·m (one standard deviation)"),
                ParamSpec::optional("gap_every", "Option<u64>", "None", "skip a sequence number every N records"),
                ParamSpec::optional("status_every", "Option<u64>", "None", "an error status every N records"),
            ],
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        parse_sim(params)?;
        Ok(Ports { inputs: vec![Port::new("wrench", MsgType::WrenchStamped, "what the sensor measures, sensor frame")], outputs: vec![] })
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
        if let (Some(sim), Some(w)) = (self.sim.as_ref(), io.input::<WrenchStamped>(0)) {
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
        self.sim.as_ref().map(|s| s.stats.counts().into_iter().map(|(k, v)| (k.to_string(), v)).collect()).unwrap_or_default()
    }
}
