//! A NatNet client that never blocks: the connect handshake (asked again until Motive
//! answers), the server information and its NatNet version, the model definitions (asked
//! again when Motive says its models changed, or a frame names an unknown body), and the
//! frames by multicast or unicast. The source steps it once a tick; `supple natnet
//! listen` polls it in a loop.

use crate::frame::{parse_frame, FrameView, Layout};
use natnet::{DataSet, ModelDef, ParsePolicy, ServerInfo, Version};
use std::io::ErrorKind;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

/// Motive's command port.
pub const COMMAND_PORT: u16 = 1510;
/// Motive's data port.
pub const DATA_PORT: u16 = 1511;
/// Motive's default multicast group.
pub const MULTICAST_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 99);
/// The largest datagram read (an IPv4 UDP payload at most).
pub const MAX_DATAGRAM: usize = 65_507;

/// Where frames come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataChannel {
    /// As the server information says (multicast group and port, or unicast).
    FromServer,
    /// A multicast group and port.
    Multicast(SocketAddrV4),
    /// To this client's own data socket (kept alive with keep-alive messages).
    Unicast,
}

/// How to reach Motive.
#[derive(Clone, Debug)]
pub struct ClientConfig {
    /// Motive's command port.
    pub server: SocketAddr,
    /// The local interface: the sockets' address and the multicast membership's.
    pub local: Ipv4Addr,
    /// Where frames come from.
    pub data: DataChannel,
    /// Reads frames in this NatNet version whatever the server says (and asks the server
    /// for it in the connect message).
    pub version: Option<Version>,
}

/// What the client counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClientStats {
    /// Frames taken.
    pub frames: u64,
    /// Frames older than or equal to one already taken: dropped.
    pub stale: u64,
    /// Datagrams that did not decode (truncated, bad counts, oversized): dropped.
    pub malformed: u64,
    /// Datagrams from another host than the server on the command socket: dropped.
    pub foreign: u64,
    /// Messages of other ids (message strings, echoes, unrecognised requests).
    pub other: u64,
    /// Model definitions taken.
    pub model_definitions: u64,
    /// Connect messages sent.
    pub connects: u64,
}

impl supple_plugin_api::Counts for ClientStats {
    fn counts(&self) -> Vec<(&'static str, u64)> {
        vec![
            ("frames", self.frames),
            ("stale", self.stale),
            ("malformed", self.malformed),
            ("foreign", self.foreign),
            ("other", self.other),
            ("model_definitions", self.model_definitions),
        ]
    }
}

/// The client.
pub struct MotiveClient {
    cfg: ClientConfig,
    command: UdpSocket,
    data: Option<UdpSocket>,
    info: Option<ServerInfo>,
    version: Option<Version>,
    layout: Option<Layout>,
    names: Vec<(i32, String)>,
    models_generation: u64,
    last_connect: Option<Instant>,
    last_models_request: Option<Instant>,
    models_wanted: bool,
    last_keepalive: Option<Instant>,
    buf: Box<[u8]>,
    latest: Vec<u8>,
    fresh: bool,
    last_frame: Option<i32>,
    every: Option<std::collections::VecDeque<Vec<u8>>>,
    /// Counts so far.
    pub stats: ClientStats,
    /// A problem the caller should stop on (an unsupported version), said once.
    pub fatal: Option<String>,
}

/// The address of a server's command port: `host` (port 1510) or `host:port`.
pub fn server_addr(text: &str) -> Result<SocketAddr, String> {
    let with_port = if text.parse::<SocketAddr>().is_ok() || text.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()) {
        text.to_string()
    } else {
        format!("{text}:{COMMAND_PORT}")
    };
    with_port
        .to_socket_addrs()
        .map_err(|e| format!("the server address {text:?}: {e} (expected host or host:port)"))?
        .find(SocketAddr::is_ipv4)
        .ok_or_else(|| format!("the server address {text:?} has no IPv4 address (NatNet is IPv4)"))
}

/// A version written `X.Y`.
pub fn parse_version(text: &str) -> Result<Version, String> {
    let (a, b) = text.split_once('.').ok_or_else(|| format!("NatNet version {text:?}: expected X.Y, e.g. 4.1"))?;
    let (Ok(a), Ok(b)) = (a.parse::<u8>(), b.parse::<u8>()) else {
        return Err(format!("NatNet version {text:?}: expected X.Y, e.g. 4.1"));
    };
    let v = Version::new(a, b, 0, 0);
    Layout::of(v).ok_or_else(|| format!("NatNet {a}.{b}: supple reads NatNet 3.0, 3.1, 4.0 and 4.1"))?;
    Ok(v)
}

fn udp(local: SocketAddrV4, reuse: bool) -> Result<UdpSocket, String> {
    let s = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::DGRAM, Some(socket2::Protocol::UDP))
        .map_err(|e| format!("a UDP socket: {e}"))?;
    if reuse {
        // several clients on one machine share the multicast port, as Motive's do
        s.set_reuse_address(true).map_err(|e| e.to_string())?;
        #[cfg(unix)]
        s.set_reuse_port(true).map_err(|e| e.to_string())?;
    }
    // a few hundred frames of slack, whatever the caller's pace
    let _ = s.set_recv_buffer_size(4 << 20);
    s.bind(&SocketAddr::V4(local).into()).map_err(|e| format!("binding {local}: {e}"))?;
    s.set_nonblocking(true).map_err(|e| e.to_string())?;
    Ok(s.into())
}

impl MotiveClient {
    /// Binds the command socket and says hello.
    pub fn open(cfg: ClientConfig) -> Result<MotiveClient, String> {
        let command = udp(SocketAddrV4::new(cfg.local, 0), false)?;
        let mut c = MotiveClient {
            cfg,
            command,
            data: None,
            info: None,
            version: None,
            layout: None,
            names: Vec::new(),
            models_generation: 0,
            last_connect: None,
            last_models_request: None,
            models_wanted: false,
            last_keepalive: None,
            buf: vec![0u8; MAX_DATAGRAM + 1].into_boxed_slice(),
            latest: Vec::with_capacity(MAX_DATAGRAM + 1),
            fresh: false,
            last_frame: None,
            every: None,
            stats: ClientStats::default(),
            fatal: None,
        };
        c.connect();
        Ok(c)
    }

    fn connect(&mut self) {
        let options = natnet::command::ConnectOptions { subscribed_data_only: false, bitstream_version: self.cfg.version };
        if let Ok(r) = natnet::command::connect_request_with(options) {
            let _ = self.command.send_to(r.as_bytes(), self.cfg.server);
        }
        self.stats.connects += 1;
        self.last_connect = Some(Instant::now());
    }

    /// Asks for the model definitions: now, or once a second has passed since the last
    /// time they were asked for (Motive may flag every frame while its models change).
    pub fn request_models(&mut self) {
        self.models_wanted = true;
        if self.last_models_request.is_some_and(|t| t.elapsed() < Duration::from_secs(1)) {
            return;
        }
        self.models_wanted = false;
        if let Ok(r) = natnet::command::request_modeldef() {
            let _ = self.command.send_to(r.as_bytes(), self.cfg.server);
        }
        self.last_models_request = Some(Instant::now());
    }

    /// The server's information, once it answered.
    pub fn server_info(&self) -> Option<&ServerInfo> {
        self.info.as_ref()
    }
    /// The NatNet version frames are read in.
    pub fn version(&self) -> Option<Version> {
        self.version
    }
    /// The rigid bodies' names by id, from the latest model definitions.
    pub fn names(&self) -> &[(i32, String)] {
        &self.names
    }
    /// Bumps each time model definitions arrive.
    pub fn models_generation(&self) -> u64 {
        self.models_generation
    }
    /// The name of a rigid body id.
    pub fn name_of(&self, id: i32) -> Option<&str> {
        self.names.iter().find(|(i, _)| *i == id).map(|(_, n)| n.as_str())
    }
    /// The id of a rigid body name.
    pub fn id_of(&self, name: &str) -> Option<i32> {
        self.names.iter().find(|(_, n)| n == name).map(|(i, _)| *i)
    }
    /// The data socket's address, once open.
    pub fn data_addr(&self) -> Option<SocketAddr> {
        self.data.as_ref().and_then(|s| s.local_addr().ok())
    }

    /// Takes what arrived; returns the frames taken. Never blocks.
    pub fn poll(&mut self) -> usize {
        let now = Instant::now();
        let mut frames = 0;
        // bounded: a flood cannot hold the caller here
        for _ in 0..256 {
            match self.command.recv_from(&mut self.buf) {
                Ok((n, from)) if from == self.cfg.server => frames += self.message(n),
                Ok(_) => self.stats.foreign += 1,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(_) => break,
            }
        }
        if self.models_wanted {
            self.request_models();
        }
        if self.info.is_none() && self.last_connect.is_none_or(|t| now - t > Duration::from_millis(500)) {
            self.connect();
        }
        for _ in 0..256 {
            let Some(d) = self.data.as_ref() else { break };
            match d.recv_from(&mut self.buf) {
                // multicast frames come from the server's host, from whatever port
                Ok((n, from)) if from.ip() == self.cfg.server.ip() || self.cfg.server.ip().is_unspecified() => frames += self.message(n),
                Ok(_) => self.stats.foreign += 1,
                Err(_) => break,
            }
        }
        if self.data.is_some() && self.unicast() && self.last_keepalive.is_none_or(|t| now - t > Duration::from_secs(1)) {
            if let Some(d) = self.data.as_ref() {
                let _ = d.send_to(&natnet::command::keepalive_datagram(), self.cfg.server);
            }
            self.last_keepalive = Some(now);
        }
        frames
    }

    fn unicast(&self) -> bool {
        match self.cfg.data {
            DataChannel::Unicast => true,
            DataChannel::Multicast(_) => false,
            DataChannel::FromServer => self.info.as_ref().is_some_and(|i| !i.connection.multicast),
        }
    }

    /// Handles the datagram in `buf[..n]`; 1 when it was a new frame.
    fn message(&mut self, n: usize) -> usize {
        if !(4..=MAX_DATAGRAM).contains(&n) {
            self.stats.malformed += 1;
            return 0;
        }
        let id = u16::from_le_bytes([self.buf[0], self.buf[1]]);
        match id {
            natnet::NAT_FRAMEOFDATA => {
                let Some(layout) = self.layout else {
                    // frames before the server said its version cannot be read
                    self.stats.other += 1;
                    return 0;
                };
                let (number, changed) = match parse_frame(&self.buf[..n], layout) {
                    Ok(f) => (f.frame_number, f.models_changed() || f.bodies().any(|b| !self.names.iter().any(|(i, _)| *i == b.id))),
                    Err(_) => {
                        self.stats.malformed += 1;
                        return 0;
                    }
                };
                // newer, or far older (Motive restarted its count)
                let newer = self.last_frame.is_none_or(|l| number > l || l.wrapping_sub(number) > 1200);
                if !newer {
                    self.stats.stale += 1;
                    return 0;
                }
                if changed && self.info.is_some() {
                    self.request_models();
                }
                self.last_frame = Some(number);
                self.latest.clear();
                self.latest.extend_from_slice(&self.buf[..n]);
                self.fresh = true;
                if let Some(q) = self.every.as_mut() {
                    // bounded: a reader that falls behind loses the oldest, counted
                    if q.len() >= 1024 {
                        q.pop_front();
                        self.stats.stale += 1;
                    }
                    q.push_back(self.buf[..n].to_vec());
                }
                self.stats.frames += 1;
                1
            }
            natnet::NAT_SERVERINFO => {
                match ServerInfo::parse(&self.buf[..n]) {
                    Ok(info) => self.server_info_arrived(info),
                    Err(_) => self.stats.malformed += 1,
                }
                0
            }
            natnet::NAT_MODELDEF => {
                let Some(v) = self.version else {
                    self.stats.other += 1;
                    return 0;
                };
                match ModelDef::parse_payload_with_policy(&self.buf[4..n], v, ParsePolicy::Compatible) {
                    Ok(m) => {
                        self.names.clear();
                        for d in &m.datasets {
                            if let DataSet::RigidBody(b) = d {
                                self.names.push((b.id, b.name.clone()));
                            }
                        }
                        self.models_generation += 1;
                        self.stats.model_definitions += 1;
                    }
                    Err(_) => self.stats.malformed += 1,
                }
                0
            }
            _ => {
                self.stats.other += 1;
                0
            }
        }
    }

    fn server_info_arrived(&mut self, info: ServerInfo) {
        let version = self.cfg.version.unwrap_or(info.protocol_version);
        match Layout::of(version) {
            Some(l) => {
                self.layout = Some(l);
                self.version = Some(version);
            }
            None => {
                self.fatal = Some(format!(
                    "{} at {} streams NatNet {}.{}: supple reads NatNet 3.0, 3.1, 4.0 and 4.1 (give the version to read in if the server's information is wrong)",
                    info.application_name, self.cfg.server, version.major, version.minor
                ));
            }
        }
        let first = self.info.is_none();
        if first && self.layout.is_some() {
            if let Err(e) = self.open_data(&info) {
                self.fatal = Some(e);
            }
            self.request_models();
        }
        self.info = Some(info);
    }

    fn open_data(&mut self, info: &ServerInfo) -> Result<(), String> {
        let channel = match self.cfg.data {
            DataChannel::FromServer if info.connection.multicast => {
                let port = if info.connection.data_port == 0 { DATA_PORT } else { info.connection.data_port };
                DataChannel::Multicast(SocketAddrV4::new(Ipv4Addr::from(info.connection.multicast_group), port))
            }
            DataChannel::FromServer => DataChannel::Unicast,
            c => c,
        };
        let s = match channel {
            DataChannel::Multicast(g) => {
                if !g.ip().is_multicast() {
                    return Err(format!("the multicast group {} is not a multicast address", g.ip()));
                }
                // bound to the group, so that other groups on the same port are not read
                let s = udp(if cfg!(unix) { g } else { SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, g.port()) }, true)?;
                s.join_multicast_v4(g.ip(), &self.cfg.local).map_err(|e| format!("joining {} on {}: {e}", g.ip(), self.cfg.local))?;
                s
            }
            _ => udp(SocketAddrV4::new(self.cfg.local, 0), false)?,
        };
        self.data = Some(s);
        Ok(())
    }

    /// The newest frame taken since the previous call, if one was.
    pub fn take_frame(&mut self) -> Option<FrameView<'_>> {
        if !std::mem::take(&mut self.fresh) {
            return None;
        }
        parse_frame(&self.latest, self.layout?).ok()
    }

    /// Keeps every frame taken, not only the newest, for [`Self::next_datagram`] (the
    /// tools; it allocates a copy of each).
    pub fn keep_every_frame(&mut self) {
        self.every = Some(std::collections::VecDeque::new());
    }

    /// The oldest frame datagram kept by [`Self::keep_every_frame`] and not yet taken.
    pub fn next_datagram(&mut self) -> Option<Vec<u8>> {
        self.every.as_mut()?.pop_front()
    }

    /// The layout frames are read in, once the server said its version.
    pub fn layout(&self) -> Option<Layout> {
        self.layout
    }

    /// Tells the server this client leaves.
    pub fn disconnect(&mut self) {
        let _ = self.command.send_to(&natnet::command::disconnect_datagram(), self.cfg.server);
    }
}
