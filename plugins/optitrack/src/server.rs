//! A Motive server on the wire: answers the connect handshake with its server
//! information, the model-definition and frame requests and keep-alives as Motive does,
//! and streams frames of its rigid bodies at its rate (120 Hz by default), by multicast or
//! to unicast clients, in NatNet 3.0, 3.1, 4.0 or 4.1. Frames are encoded by the `natnet`
//! crate's checked encoder. What it tracks comes from a pipeline (the `natnet-server`
//! node), a recording, or a built-in motion.

use crate::frame::Layout;
use natnet::{DataSet, FrameOfData, FrameTiming, ModelDef, RawSection, RigidBody, RigidBodyDef, ServerInfo, Version};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How frames leave the server.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServerData {
    /// To a multicast group and port, out of an interface (127.0.0.1 keeps it on this
    /// machine), with a TTL.
    Multicast {
        /// Group and port.
        group: SocketAddrV4,
        /// The interface sent from.
        interface: Ipv4Addr,
        /// Hops: 0 stays on this host, 1 on its network.
        ttl: u32,
    },
    /// To every data socket that sent a keep-alive in the last 5 s.
    Unicast,
}

/// A pose in Motive's frame: position (m), quaternion qx qy qz qw.
pub type MocapPose = ([f32; 3], [f32; 4]);

/// How the simulated Motive behaves.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// The command port's address.
    pub command: SocketAddrV4,
    /// Where frames go.
    pub data: ServerData,
    /// The NatNet version streamed (3.0 to 4.1).
    pub version: Version,
    /// Frames a second.
    pub rate_hz: f64,
    /// Rigid bodies: name and streaming id.
    pub bodies: Vec<(String, i32)>,
    /// The high-resolution clock's ticks a second.
    pub clock_hz: u64,
    /// From mid-exposure to transmission, s (what the frame's times report).
    pub latency_s: f64,
    /// A shared pose older than this is not tracked (tracking-valid off), s.
    pub stale_s: f64,
}

impl ServerConfig {
    /// Motive's defaults: 120 Hz, the default multicast group on `interface`, NatNet 4.1.
    pub fn new(command: SocketAddrV4, interface: Ipv4Addr, bodies: Vec<(String, i32)>) -> ServerConfig {
        ServerConfig {
            command,
            data: ServerData::Multicast {
                group: SocketAddrV4::new(crate::client::MULTICAST_GROUP, crate::client::DATA_PORT),
                interface,
                ttl: 1,
            },
            version: Version::V4_1,
            rate_hz: 120.0,
            bodies,
            clock_hz: 10_000_000,
            latency_s: 0.004,
            stale_s: 0.1,
        }
    }
    /// Refuses what Motive could not stream, naming the value.
    pub fn check(&self) -> Result<(), String> {
        if Layout::of(self.version).is_none() {
            return Err(format!("NatNet {}.{}: the simulator streams 3.0, 3.1, 4.0 and 4.1", self.version.major, self.version.minor));
        }
        if !(self.rate_hz >= 1.0 && self.rate_hz <= 1000.0) {
            return Err(format!("rate_hz {}: expected 1 to 1000 frames a second", self.rate_hz));
        }
        if !(self.latency_s >= 0.0 && self.latency_s < 1.0 && self.stale_s > 0.0 && self.stale_s.is_finite()) {
            return Err("latency_s must be in [0, 1) s and stale_s > 0".into());
        }
        if self.bodies.is_empty() {
            return Err("no rigid bodies to stream".into());
        }
        for (i, (n, id)) in self.bodies.iter().enumerate() {
            if n.is_empty() || n.len() > 255 || n.contains('\0') || self.bodies[..i].iter().any(|(m, j)| m == n || j == id) {
                return Err(format!("rigid body {n:?} (id {id}): names must be 1 to 255 bytes without NUL, names and ids unique"));
            }
        }
        Ok(())
    }
}

/// What the server tracks.
pub enum Motion {
    /// The poses handed in with [`Server::set`] (a pipeline's node), by body index.
    Shared,
    /// A function of time (s) to each body's pose (`None`: not tracked).
    Signal(Box<dyn Fn(f64) -> Vec<Option<MocapPose>> + Send>),
}

/// The built-in motion: each body on a circle of 0.2 m in Motive's horizontal plane
/// (x, z) at 1.5 m height, one turn in 4 s, turning about the vertical as it goes.
pub fn builtin_motion(n: usize) -> impl Fn(f64) -> Vec<Option<MocapPose>> + Send {
    move |t| {
        (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * (t / 4.0 + i as f64 / n.max(1) as f64);
                let (s, c) = (a / 2.0).sin_cos();
                Some(([(0.2 * a.cos()) as f32, 1.5, (0.2 * a.sin()) as f32], [0.0, s as f32, 0.0, c as f32]))
            })
            .collect()
    }
}

/// What the server did, counted.
#[derive(Debug, Default)]
pub struct ServerStats {
    /// Frames sent (to the group, or to each unicast client).
    pub frames: AtomicU64,
    /// Connect messages answered.
    pub connects: AtomicU64,
    /// Model definitions sent.
    pub model_definitions: AtomicU64,
    /// Requests not understood (answered with message 100) or not NatNet.
    pub unrecognised: AtomicU64,
}

impl supple_plugin_api::Counts for ServerStats {
    fn counts(&self) -> Vec<(&'static str, u64)> {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        vec![
            ("frames_sent", l(&self.frames)),
            ("connects", l(&self.connects)),
            ("model_definitions", l(&self.model_definitions)),
            ("unrecognised", l(&self.unrecognised)),
        ]
    }
}

struct SharedState {
    poses: Vec<Option<(MocapPose, Instant)>>,
    bodies: Vec<(String, i32)>,
    models_changed: bool,
}

/// A running simulated Motive; stopped when dropped.
pub struct Server {
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<SharedState>>,
    thread: Option<JoinHandle<()>>,
    command: SocketAddr,
    /// Its counts.
    pub stats: Arc<ServerStats>,
}

impl Server {
    /// Binds the command port (an error names the address) and starts streaming.
    pub fn start(cfg: ServerConfig, motion: Motion) -> Result<Server, String> {
        cfg.check()?;
        let command = UdpSocket::bind(cfg.command).map_err(|e| format!("the simulated Motive's command port {}: {e}", cfg.command))?;
        command.set_nonblocking(true).map_err(|e| e.to_string())?;
        let data = UdpSocket::bind(SocketAddrV4::new(
            match cfg.data {
                ServerData::Multicast { interface, .. } => interface,
                ServerData::Unicast => *cfg.command.ip(),
            },
            0,
        ))
        .map_err(|e| format!("the simulated Motive's data socket: {e}"))?;
        if let ServerData::Multicast { interface, ttl, .. } = cfg.data {
            let s = socket2::SockRef::from(&data);
            s.set_multicast_if_v4(&interface).map_err(|e| format!("multicast out of {interface}: {e}"))?;
            s.set_multicast_ttl_v4(ttl).map_err(|e| e.to_string())?;
            s.set_multicast_loop_v4(true).map_err(|e| e.to_string())?;
        }
        let addr = command.local_addr().map_err(|e| e.to_string())?;
        let stop = Arc::new(AtomicBool::new(false));
        let shared =
            Arc::new(Mutex::new(SharedState { poses: vec![None; cfg.bodies.len()], bodies: cfg.bodies.clone(), models_changed: false }));
        let stats = Arc::new(ServerStats::default());
        let mut m = Motive { cfg, motion, shared: shared.clone(), stats: stats.clone(), t0: Instant::now(), frame: 0, unicast: Vec::new() };
        let st = stop.clone();
        let thread =
            std::thread::Builder::new().name("natnet-server".into()).spawn(move || m.run(command, data, st)).map_err(|e| e.to_string())?;
        Ok(Server { stop, shared, thread: Some(thread), command: addr, stats })
    }
    /// The command port's address (the port the OS chose, for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.command
    }
    /// Body `index`'s pose now (for [`Motion::Shared`]); `None` is not tracked.
    pub fn set(&self, index: usize, pose: Option<MocapPose>) {
        if let Ok(mut s) = self.shared.lock() {
            if let Some(p) = s.poses.get_mut(index) {
                *p = pose.map(|p| (p, Instant::now()));
            }
        }
    }
    /// Changes the model (names and ids, as when a user edits Motive's assets): the next
    /// frame says the models changed.
    pub fn set_bodies(&self, bodies: Vec<(String, i32)>) {
        if let Ok(mut s) = self.shared.lock() {
            s.poses.resize(bodies.len(), None);
            s.bodies = bodies;
            s.models_changed = true;
        }
    }
    /// The rigid bodies streamed.
    pub fn bodies(&self) -> usize {
        self.shared.lock().map_or(0, |s| s.bodies.len())
    }
    /// Stops the thread and waits for it.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

struct Motive {
    cfg: ServerConfig,
    motion: Motion,
    shared: Arc<Mutex<SharedState>>,
    stats: Arc<ServerStats>,
    t0: Instant,
    frame: i32,
    unicast: Vec<(SocketAddr, Instant)>,
}

impl Motive {
    fn run(&mut self, command: UdpSocket, data: UdpSocket, stop: Arc<AtomicBool>) {
        let mut buf = vec![0u8; 65536];
        let period = Duration::from_secs_f64(1.0 / self.cfg.rate_hz);
        let mut next = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            for _ in 0..64 {
                let Ok((n, from)) = command.recv_from(&mut buf) else { break };
                self.request(&command, &buf[..n], from);
            }
            let now = Instant::now();
            if now >= next {
                if let Some(d) = self.frame_datagram() {
                    self.send_frame(&data, &d);
                }
                next += period;
                // after a stall, frames missed are not sent late
                if next < now {
                    next = now + period;
                }
            }
            std::thread::sleep(next.saturating_duration_since(Instant::now()).min(Duration::from_millis(1)));
        }
    }

    fn server_info(&self) -> ServerInfo {
        let (multicast, group, port) = match self.cfg.data {
            ServerData::Multicast { group, .. } => (true, group.ip().octets(), group.port()),
            ServerData::Unicast => (false, [0; 4], crate::client::DATA_PORT),
        };
        ServerInfo {
            application_name: "Motive (supple sim natnet-server)".into(),
            server_version: Version::new(3, 1, 0, 0),
            protocol_version: self.cfg.version,
            high_res_clock_frequency: self.cfg.clock_hz,
            connection: natnet::ConnectionInfo { data_port: port, multicast, multicast_group: group },
        }
    }

    fn model_def(&self) -> Option<Vec<u8>> {
        let bodies = self.shared.lock().ok()?.bodies.clone();
        let datasets = bodies
            .into_iter()
            // no markers described: a marker count of 0 is the whole tail in 3.0 to 4.1
            .map(|(name, id)| {
                DataSet::RigidBody(RigidBodyDef { name, id, parent_id: -1, offset: [0.0; 3], tail: 0i32.to_le_bytes().to_vec() })
            })
            .collect();
        ModelDef { datasets }.to_datagram(self.cfg.version).ok()
    }

    fn request(&mut self, command: &UdpSocket, bytes: &[u8], from: SocketAddr) {
        let id = if bytes.len() >= 4 { Some(u16::from_le_bytes([bytes[0], bytes[1]])) } else { None };
        let answer = match id {
            Some(natnet::NAT_CONNECT) => {
                self.stats.connects.fetch_add(1, Ordering::Relaxed);
                self.server_info().to_datagram().ok()
            }
            Some(natnet::NAT_REQUEST_MODELDEF) => {
                self.stats.model_definitions.fetch_add(1, Ordering::Relaxed);
                self.model_def()
            }
            Some(natnet::NAT_REQUEST_FRAMEOFDATA) => self.frame_datagram(),
            Some(natnet::NAT_KEEPALIVE) => {
                if self.cfg.data == ServerData::Unicast {
                    self.unicast.retain(|(a, _)| *a != from);
                    // bounded: one entry a client socket, at most 64
                    if self.unicast.len() < 64 {
                        self.unicast.push((from, Instant::now()));
                    }
                }
                None
            }
            Some(natnet::NAT_DISCONNECT) => {
                self.unicast.retain(|(a, _)| a.ip() != from.ip());
                None
            }
            _ => {
                self.stats.unrecognised.fetch_add(1, Ordering::Relaxed);
                Some(natnet::NAT_UNRECOGNIZED_REQUEST.to_le_bytes().into_iter().chain([0, 0]).collect())
            }
        };
        if let Some(a) = answer {
            // answers go back where asked (a keep-alive, from a data socket, has none)
            let _ = command.send_to(&a, from);
        }
    }

    fn frame_datagram(&mut self) -> Option<Vec<u8>> {
        let t = self.t0.elapsed().as_secs_f64();
        let (poses, models_changed) = {
            let mut s = self.shared.lock().ok()?;
            let now = Instant::now();
            let poses: Vec<(i32, Option<MocapPose>)> = match &self.motion {
                Motion::Shared => s
                    .bodies
                    .iter()
                    .zip(&s.poses)
                    .map(|((_, id), p)| (*id, p.and_then(|(p, at)| ((now - at).as_secs_f64() <= self.cfg.stale_s).then_some(p))))
                    .collect(),
                Motion::Signal(f) => s.bodies.iter().map(|(_, id)| *id).zip(f(t)).collect(),
            };
            (poses, std::mem::take(&mut s.models_changed))
        };
        self.frame = self.frame.wrapping_add(1);
        let ticks = |s: f64| (s.max(0.0) * self.cfg.clock_hz as f64).round() as u64;
        let rigid_bodies = poses
            .into_iter()
            .map(|(id, p)| {
                let (position, orientation, valid) = match p {
                    Some((p, q)) => (p, q, true),
                    // a body Motive does not see: in the frame, its tracking-valid bit off
                    None => ([0.0; 3], [0.0, 0.0, 0.0, 1.0], false),
                };
                RigidBody { id, position, orientation, mean_marker_error: if valid { 0.0002 } else { 0.0 }, params: u16::from(valid) }
            })
            .collect();
        let empty = || RawSection { count: 0, payload: Vec::new() };
        let frame = FrameOfData {
            frame_number: self.frame,
            marker_sets: Vec::new(),
            other_markers: Vec::new(),
            rigid_bodies,
            skeletons: empty(),
            assets: empty(),
            labeled_markers: Vec::new(),
            force_plates: empty(),
            devices: empty(),
            timing: FrameTiming {
                timecode: 0,
                timecode_subframe: 0,
                timestamp: t,
                camera_mid_exposure: ticks(t - self.cfg.latency_s),
                camera_data_received: ticks(t - self.cfg.latency_s / 2.0),
                transmit: ticks(t),
                precision_timestamp_secs: 0,
                precision_timestamp_fractional_secs: 0,
            },
            params: if models_changed { 0x02 } else { 0 },
        };
        frame.to_datagram(self.cfg.version).ok()
    }

    fn send_frame(&mut self, data: &UdpSocket, d: &[u8]) {
        match self.cfg.data {
            ServerData::Multicast { group, .. } => {
                if data.send_to(d, group).is_ok() {
                    self.stats.frames.fetch_add(1, Ordering::Relaxed);
                }
            }
            ServerData::Unicast => {
                let now = Instant::now();
                self.unicast.retain(|(_, at)| now - *at < Duration::from_secs(5));
                for (a, _) in &self.unicast {
                    if data.send_to(d, a).is_ok() {
                        self.stats.frames.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        }
    }
}
