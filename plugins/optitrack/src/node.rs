//! The `optitrack` source (one PoseStamped port per rigid body, in the robot's base frame)
//! and the `natnet-server` node (a simulated Motive streaming its inputs).

use crate::calibration::CalibrationParam;
use crate::client::{parse_version, server_addr, ClientConfig, DataChannel, MotiveClient};
use crate::server::{Motion, Server, ServerConfig, ServerData};
use nalgebra::{Isometry3, Point3, Quaternion, UnitQuaternion};
use std::net::{Ipv4Addr, SocketAddrV4};
use std::time::Instant;
use supple_msgs::{MsgType, PoseStamped, Time};
use supple_plugin_api::{DeclaredParams, Node, NodeContext, NodeError, ParamError, Params, Plugin, PluginInfo, Port, Ports, Role, StepIo};

/// Where the source reads frames from.
#[derive(serde::Deserialize, Clone, Debug, PartialEq)]
pub enum DataParam {
    /// As Motive's server information says.
    FromServer,
    /// This multicast group (ip:port).
    Multicast(String),
    /// Unicast to the source's own socket.
    Unicast,
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceParams {
    /// Motive's command port: host (port 1510) or host:port
    server: String,
    /// the local interface (the multicast membership's)
    #[param(default = "0.0.0.0")]
    local: String,
    /// where frames come from
    #[param(default = DataParam::FromServer, ty = "FromServer | Multicast(\"group:port\") | Unicast")]
    data: DataParam,
    /// read frames as this NatNet version ("4.1"), not the server's
    #[param(default)]
    version: Option<String>,
    /// Motive's rigid-body names; each is an output port
    #[param(ty = "[String]")]
    bodies: Vec<String>,
    /// mocap frame → base frame
    #[param(ty = "Identity | YUpToZUp | Transform(translation, rotation) | File(path)")]
    calibration: CalibrationParam,
    /// the header's frame
    #[param(default = "base")]
    frame_id: String,
    /// no frame for this long: logged once
    #[param(default = 0.5)]
    silence_s: f64,
}

fn ipv4(s: &str, what: &str) -> Result<Ipv4Addr, ParamError> {
    s.parse().map_err(|_| ParamError::new(format!("{what} {s:?}: expected an IPv4 address")))
}

fn check_port_names(names: &[String], what: &str) -> Result<(), ParamError> {
    if names.is_empty() {
        return Err(ParamError::new(format!("{what}: expected at least one rigid body")));
    }
    for (i, n) in names.iter().enumerate() {
        if n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(ParamError::new(format!(
                "{what}: rigid body {n:?} names a port: expected letters, digits, _ or - (rename it in Motive)"
            )));
        }
        if names[..i].contains(n) {
            return Err(ParamError::new(format!("{what}: rigid body {n:?} is listed twice")));
        }
    }
    Ok(())
}

fn parse_source(params: &Params) -> Result<(SourceParams, ClientConfig), ParamError> {
    let p: SourceParams = params.parse()?;
    check_port_names(&p.bodies, "optitrack")?;
    p.calibration.check().map_err(|e| ParamError::new(format!("optitrack: {e}")))?;
    if !(p.silence_s > 0.0 && p.silence_s.is_finite()) {
        return Err(ParamError::new(format!("optitrack: silence_s {} must be > 0", p.silence_s)));
    }
    let data = match &p.data {
        DataParam::FromServer => DataChannel::FromServer,
        DataParam::Unicast => DataChannel::Unicast,
        DataParam::Multicast(g) => {
            let a: SocketAddrV4 = g
                .parse()
                .map_err(|_| ParamError::new(format!("optitrack: multicast {g:?}: expected group:port, e.g. 239.255.42.99:1511")))?;
            if !a.ip().is_multicast() {
                return Err(ParamError::new(format!("optitrack: {} is not a multicast group", a.ip())));
            }
            DataChannel::Multicast(a)
        }
    };
    let cfg = ClientConfig {
        server: server_addr(&p.server).map_err(ParamError::new)?,
        local: ipv4(&p.local, "optitrack: local")?,
        data,
        version: p.version.as_deref().map(parse_version).transpose().map_err(ParamError::new)?,
    };
    Ok((p, cfg))
}

/// The `optitrack` plugin.
pub struct OptiTrackPlugin;

impl Plugin for OptiTrackPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "optitrack".into(),
            role: Role::Source,
            doc: "OptiTrack Motive over NatNet 3.0–4.1: one pose port per rigid body, in the base frame, stamped at mid-exposure".into(),
            params: SourceParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let (p, _) = parse_source(params)?;
        Ok(Ports {
            inputs: vec![],
            outputs: p.bodies.iter().map(|b| Port::new(b, MsgType::PoseStamped, "the rigid body's pose in the base frame")).collect(),
        })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let (p, cfg) = parse_source(params)?;
        let calibration = p.calibration.isometry(|f| ctx.resolve(f)).map_err(|e| format!("{}: {e}", ctx.name))?;
        let n = p.bodies.len();
        Ok(Box::new(OptiTrackSource {
            cfg: Some(cfg),
            client: None,
            calibration,
            ids: vec![None; n],
            lost: vec![false; n],
            generation: 0,
            last_frame: None,
            silent: false,
            invalid_poses: 0,
            name: ctx.name.clone(),
            p,
        }))
    }
}

struct OptiTrackSource {
    p: SourceParams,
    cfg: Option<ClientConfig>,
    client: Option<MotiveClient>,
    calibration: Isometry3<f64>,
    ids: Vec<Option<i32>>,
    lost: Vec<bool>,
    generation: u64,
    last_frame: Option<Instant>,
    silent: bool,
    invalid_poses: u64,
    name: String,
}

/// `pose` (Motive's frame) in the base frame through `t`; `None` for a non-finite pose or
/// a quaternion far from unit norm (not a pose).
pub fn to_base(t: &Isometry3<f64>, position: [f32; 3], orientation: [f32; 4]) -> Option<Isometry3<f64>> {
    if !position.iter().chain(&orientation).all(|v| v.is_finite()) {
        return None;
    }
    let [x, y, z, w] = orientation.map(f64::from);
    let q = Quaternion::new(w, x, y, z);
    if (q.norm() - 1.0).abs() > 0.01 {
        return None;
    }
    let body = Isometry3::from_parts(
        Point3::new(position[0] as f64, position[1] as f64, position[2] as f64).coords.into(),
        UnitQuaternion::from_quaternion(q),
    );
    Some(t * body)
}

impl Node for OptiTrackSource {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        let cfg = self.cfg.take().ok_or("optitrack: started twice")?;
        tracing::info!("{}: asking Motive at {} for its server information", ctx.name, cfg.server);
        self.client = Some(MotiveClient::open(cfg).map_err(|e| format!("{}: {e}", ctx.name))?);
        self.last_frame = Some(Instant::now());
        Ok(())
    }

    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let Some(client) = self.client.as_mut() else { return Ok(()) };
        client.poll();
        if let Some(f) = client.fatal.take() {
            return Err(NodeError::new(format!("{}: {f}", self.name)));
        }
        if client.models_generation() != self.generation {
            self.generation = client.models_generation();
            for (i, b) in self.p.bodies.iter().enumerate() {
                let id = client.id_of(b);
                if id.is_none() {
                    let known: Vec<&str> = client.names().iter().map(|(_, n)| n.as_str()).collect();
                    tracing::warn!("{}: Motive's model has no rigid body {b:?} (it has {known:?}); its port stays silent", self.name);
                } else if self.ids[i].is_some() && self.ids[i] != id {
                    tracing::info!("{}: rigid body {b:?} is now id {} in Motive's model", self.name, id.unwrap_or(-1));
                }
                self.ids[i] = id;
            }
        }
        let now = Instant::now();
        let clock = client.server_info().map_or(0, |i| i.high_res_clock_frequency);
        let Some(frame) = client.take_frame() else {
            if self.last_frame.is_some_and(|t| (now - t).as_secs_f64() > self.p.silence_s) && !self.silent {
                tracing::warn!("{}: no frame from Motive at {} for {} s", self.name, self.p.server, self.p.silence_s);
                self.silent = true;
                self.lost.iter_mut().for_each(|l| *l = true);
            }
            return Ok(());
        };
        if self.silent {
            tracing::info!("{}: frames from Motive again", self.name);
            self.silent = false;
        }
        self.last_frame = Some(now);
        // the pose was taken at mid-exposure, Motive's latency before it was sent
        let stamp = Time::from_nanos(io.now.as_nanos() - (frame.timing.latency_s(clock) * 1e9) as i64);
        for (i, name) in self.p.bodies.iter().enumerate() {
            let Some(id) = self.ids[i] else { continue };
            let found = frame.bodies().find(|b| b.id == id);
            let pose = found.filter(|b| b.tracking_valid()).and_then(|b| to_base(&self.calibration, b.position, b.orientation));
            let Some(pose) = pose else {
                if found.is_some_and(|b| b.tracking_valid()) {
                    self.invalid_poses += 1;
                }
                if !self.lost[i] {
                    let why = match found {
                        None => "absent from",
                        Some(b) if !b.tracking_valid() => "not tracked in",
                        Some(_) => "a non-finite or non-unit pose in",
                    };
                    tracing::warn!("{}: rigid body {name:?} lost: {why} frame {}", self.name, frame.frame_number);
                    self.lost[i] = true;
                }
                continue;
            };
            if self.lost[i] {
                tracing::info!("{}: rigid body {name:?} tracked again at frame {}", self.name, frame.frame_number);
                self.lost[i] = false;
            }
            let out = io.output::<PoseStamped>(i)?;
            out.header.stamp = stamp;
            if out.header.frame_id != self.p.frame_id {
                out.header.frame_id.clone_from(&self.p.frame_id);
            }
            let (t, q) = (pose.translation.vector, pose.rotation);
            out.pose.position = supple_msgs::Point { x: t.x, y: t.y, z: t.z };
            out.pose.orientation = supple_msgs::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w };
        }
        Ok(())
    }

    fn stop(&mut self) -> Result<(), NodeError> {
        if let Some(c) = self.client.as_mut() {
            c.disconnect();
            let s = c.stats;
            tracing::info!(
                "{}: {} frames, {} stale, {} refused, {} from elsewhere, {} other messages, {} model definitions",
                self.name,
                s.frames,
                s.stale,
                s.malformed,
                s.foreign,
                s.other,
                s.model_definitions
            );
        }
        Ok(())
    }

    fn live(&self) -> bool {
        true
    }

    fn counters(&self) -> Vec<(String, u64)> {
        // zeros before the first start, as the source's counters always have
        let mut c = supple_plugin_api::counters_of(Some(&self.client.as_ref().map(|c| c.stats).unwrap_or_default()));
        c.push(("invalid_poses".into(), self.invalid_poses));
        c
    }
}

/// How the simulated Motive sends its frames.
#[derive(serde::Deserialize, Clone, Debug, PartialEq)]
pub enum ServerDataParam {
    /// To a group (ip:port) out of an interface, with a TTL.
    Multicast {
        /// ip:port.
        group: String,
        /// The interface's address.
        interface: String,
        /// 0: this host only.
        ttl: u32,
    },
    /// To clients that keep alive.
    Unicast,
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ServerParams {
    /// the command port
    #[param(default = "127.0.0.1:1510")]
    command: String,
    /// where frames go
    #[param(
        default = ServerDataParam::Multicast { group: "239.255.42.99:1511".into(), interface: "127.0.0.1".into(), ttl: 0 },
        text = "Multicast(group: \"239.255.42.99:1511\", interface: \"127.0.0.1\", ttl: 0)",
        ty = "Multicast(group, interface, ttl) | Unicast"
    )]
    data: ServerDataParam,
    /// the NatNet version streamed
    #[param(default = "4.1")]
    version: String,
    /// frames a second
    #[param(default = 120.0)]
    rate_hz: f64,
    /// rigid bodies: name (an input port) and streaming id
    #[param(ty = "[(String, i32)]")]
    bodies: Vec<(String, i32)>,
    /// mocap → base: the inputs (base frame) go out through its inverse
    #[param(ty = "Identity | YUpToZUp | Transform(..) | File(path)")]
    calibration: CalibrationParam,
    /// mid-exposure to transmission, as the frames report it
    #[param(default = 0.004)]
    latency_s: f64,
    /// an input older than this is streamed as not tracked
    #[param(default = 0.1)]
    stale_s: f64,
}

/// The server's configuration from its parameters (also for `supple sim natnet-server`).
pub fn server_config(command: &str, data: &ServerDataParam, version: &str, bodies: Vec<(String, i32)>) -> Result<ServerConfig, String> {
    let command: SocketAddrV4 = command.parse().map_err(|_| format!("command {command:?}: expected ip:port"))?;
    let data = match data {
        ServerDataParam::Unicast => ServerData::Unicast,
        ServerDataParam::Multicast { group, interface, ttl } => {
            let g: SocketAddrV4 = group.parse().map_err(|_| format!("multicast group {group:?}: expected group:port"))?;
            if !g.ip().is_multicast() {
                return Err(format!("{} is not a multicast group", g.ip()));
            }
            ServerData::Multicast {
                group: g,
                interface: interface.parse().map_err(|_| format!("interface {interface:?}: expected an IPv4 address"))?,
                ttl: *ttl,
            }
        }
    };
    let mut c = ServerConfig::new(command, Ipv4Addr::LOCALHOST, bodies);
    c.data = data;
    c.version = parse_version(version)?;
    Ok(c)
}

fn parse_server(params: &Params) -> Result<(ServerParams, ServerConfig), ParamError> {
    let p: ServerParams = params.parse()?;
    let names: Vec<String> = p.bodies.iter().map(|(n, _)| n.clone()).collect();
    check_port_names(&names, "natnet-server")?;
    p.calibration.check().map_err(|e| ParamError::new(format!("natnet-server: {e}")))?;
    let mut c =
        server_config(&p.command, &p.data, &p.version, p.bodies.clone()).map_err(|e| ParamError::new(format!("natnet-server: {e}")))?;
    c.rate_hz = p.rate_hz;
    c.latency_s = p.latency_s;
    c.stale_s = p.stale_s;
    c.check().map_err(|e| ParamError::new(format!("natnet-server: {e}")))?;
    Ok((p, c))
}

/// The `natnet-server` plugin.
pub struct NatNetServerPlugin;

impl Plugin for NatNetServerPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "natnet-server".into(),
            role: Role::Sink,
            doc: "a simulated OptiTrack Motive on the wire (NatNet 3.0–4.1), tracking its inputs".into(),
            params: ServerParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let (p, _) = parse_server(params)?;
        Ok(Ports {
            inputs: p.bodies.iter().map(|(n, _)| Port::new(n, MsgType::PoseStamped, "the rigid body's pose in the base frame")).collect(),
            outputs: vec![],
        })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let (p, cfg) = parse_server(params)?;
        let to_mocap = p.calibration.isometry(|f| ctx.resolve(f)).map_err(|e| format!("{}: {e}", ctx.name))?.inverse();
        Ok(Box::new(NatNetServerNode { cfg: Some(cfg), server: None, to_mocap }))
    }
}

struct NatNetServerNode {
    cfg: Option<ServerConfig>,
    server: Option<Server>,
    to_mocap: Isometry3<f64>,
}

/// A base-frame pose in Motive's frame, through the inverse calibration `to_mocap`.
pub fn to_mocap(to_mocap: &Isometry3<f64>, p: &PoseStamped) -> crate::server::MocapPose {
    let (pp, q) = (&p.pose.position, &p.pose.orientation);
    let base = Isometry3::from_parts(
        nalgebra::Translation3::new(pp.x, pp.y, pp.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    );
    let m = to_mocap * base;
    let (t, r) = (m.translation.vector, m.rotation);
    ([t.x as f32, t.y as f32, t.z as f32], [r.i as f32, r.j as f32, r.k as f32, r.w as f32])
}

impl Node for NatNetServerNode {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        let cfg = self.cfg.take().ok_or("natnet-server: started twice")?;
        let s = Server::start(cfg, Motion::Shared).map_err(|e| format!("{}: {e}", ctx.name))?;
        tracing::info!("{}: a simulated Motive on {}", ctx.name, s.local_addr());
        self.server = Some(s);
        Ok(())
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let Some(s) = self.server.as_ref() else { return Ok(()) };
        for i in 0..s.bodies() {
            if io.is_fresh(i) {
                if let Some(p) = io.input::<PoseStamped>(i) {
                    s.set(i, Some(to_mocap(&self.to_mocap, p)));
                }
            }
        }
        Ok(())
    }
    fn stop(&mut self) -> Result<(), NodeError> {
        // stopped in place: its counts are asked for after this
        if let Some(s) = self.server.as_mut() {
            s.stop();
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        supple_plugin_api::counters_of(self.server.as_ref().map(|s| &*s.stats))
    }
}
