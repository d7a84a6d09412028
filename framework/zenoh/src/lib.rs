//! supple's transport between hosts over Zenoh: [`ZenohTransport`] implements the
//! runtime's `Transport` over one Zenoh session, so one host's share of a spread pipeline
//! (`supple run FILE --host NAME`) publishes the outputs other hosts read and subscribes
//! to the outputs it reads. Only this crate (and the command that wires it) depends on
//! `zenoh`; a pipeline on one host opens no session.
//!
//! On the wire, for each output another host reads:
//! - key expression `supple/<pipeline>/<node>/<port>`;
//! - payload: the message's CDR bytes (XCDR1 little-endian, with the 4-byte encapsulation
//!   header `00 01 00 00`), exactly as in supple's MCAP recordings;
//! - encoding `application/cdr` with the ros2msg type name as its schema (for example
//!   `application/cdr;geometry_msgs/msg/WrenchStamped`);
//! - attachment: the publisher's sequence number, a u64 little-endian (8 bytes), 1 for
//!   the first sample, so a subscriber counts what it missed.
//!
//! [`ros2`] speaks ROS 2's own format over the same session (rmw_zenoh's keys, tokens and
//! attachments), for the outputs a pipeline also publishes as ROS 2 topics and the
//! `ros2-topic` plugins.
//!
//! Each running host also says that it is there ([`ZenohTransport::announce`]):
//! - a liveliness token `supple-host/<pipeline>/<host>/<session id>`, alive while the
//!   process and its session are (a killed host's token goes within Zenoh's lease);
//! - a queryable on the same key answering a [`HostInfo`] as JSON: its nodes, and the keys
//!   it publishes and subscribes to, with their types (what `supple topic list` shows).
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod nodes;
pub mod ros2;
pub mod tap;
pub mod wrench;

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use supple_msgs::MsgType;
use supple_runtime::transport::{Delivery, Subscription, Transport, TransportError};
use zenoh::bytes::Encoding;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::Wait;

/// How a host's Zenoh session is set up: the options `supple run` takes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ZenohOptions {
    /// A Zenoh JSON5 configuration file, read first; the options below are applied over it.
    pub config_file: Option<PathBuf>,
    /// `peer` (the default) or `client` (then `connect` names a router).
    pub mode: Option<String>,
    /// Endpoints to connect to, such as `tcp/192.168.1.10:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on, such as `tcp/0.0.0.0:7447`.
    pub listen: Vec<String>,
    /// Multicast scouting: off unless asked for (a lab's network is not for guessing).
    pub multicast_scouting: bool,
    /// How long opening the session waits for the `connect` endpoints (peers started
    /// later are waited for): until as many peers are connected as endpoints are given;
    /// one still unreachable, or refusing this session (a wrong user or password), then
    /// fails the open. `None` does not wait (a peer retries in the background).
    pub connect_timeout_s: Option<f64>,
    /// Connect by itself to the peers gossip tells of (for the tools, which connect to one
    /// host and then see them all). A host does not: two hosts connecting to each other at
    /// once make a redundant link, and closing it loses the samples on it (seen as a gap
    /// of 5 to 7 consecutive samples); a deployment's file says who connects to whom.
    pub autoconnect: bool,
    /// Beside each `tcp/` endpoint listened on or connected to, the same address over UDP,
    /// in the same transport (Zenoh's multilink): best-effort samples (the links whose
    /// delivery is `BestEffort`) go on the UDP link, where a lost one is not resent and
    /// holds nothing back; everything else on TCP. A host's session has them (`supple run
    /// --host`); the tools and the Zenoh nodes' own sessions, which publish reliably, do not.
    pub udp_links: bool,
}

impl ZenohOptions {
    /// The Zenoh configuration these options give.
    pub fn config(&self) -> Result<zenoh::Config, String> {
        let mut c = match &self.config_file {
            Some(f) => zenoh::Config::from_file(f).map_err(|e| format!("the Zenoh configuration {}: {e}", f.display()))?,
            None => zenoh::Config::default(),
        };
        let set = |c: &mut zenoh::Config, key: &str, value: String| {
            c.insert_json5(key, &value).map_err(|e| format!("Zenoh configuration `{key}` = {value}: {e}"))
        };
        if let Some(m) = &self.mode {
            if m != "peer" && m != "client" {
                return Err(format!("Zenoh mode `{m}`: expected `peer` or `client`"));
            }
            set(&mut c, "mode", format!("{m:?}"))?;
        }
        let list = |v: &[String]| format!("[{}]", v.iter().map(|e| format!("{e:?}")).collect::<Vec<_>>().join(","));
        // the UDP twins' TCP links first, each awaited within the connect timeout, so
        // that a transport opens on TCP (opened on the UDP link, its first declarations
        // would cross unreliably, and one lost is never resent)
        let twins = self.udp_links && self.connect_timeout_s.is_some() && self.mode.as_deref() != Some("client");
        if !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", list(&with_udp(&self.connect, twins, true)))?;
        }
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", list(&with_udp(&self.listen, twins, false)))?;
        }
        if twins && self.connect.iter().chain(&self.listen).any(|e| e.starts_with("tcp/")) {
            // a TCP and a UDP link to each peer, in one transport
            let links = c.get_json("transport/unicast/max_links").ok().and_then(|v| v.parse::<usize>().ok()).unwrap_or(1);
            set(&mut c, "transport/unicast/max_links", links.max(2).to_string())?;
            // a killed host's TCP link closes at once, but its UDP link (no connection to
            // reset) lives until the lease runs out, and the transport with it: 5 s, not
            // Zenoh's 10, says a host is lost within 5 s and rides out a 2 s cut (TCP's
            // retransmission comes up to 3 s after the last segment through) or freeze
            if c.get_json("transport/link/tx/lease").ok().as_deref() == Some("10000") {
                set(&mut c, "transport/link/tx/lease", HOST_LEASE_MS.to_string())?;
            }
            // a UDP twin's handshake that lost a datagram is given up after this and
            // tried again (after 1 s, Zenoh's retry period): with Zenoh's 10 s, one lost
            // datagram at 5 % loss left a host's best-effort links on TCP for a whole run
            if c.get_json("transport/unicast/open_timeout").ok().as_deref() == Some("10000") {
                set(&mut c, "transport/unicast/open_timeout", HOST_OPEN_TIMEOUT_MS.to_string())?;
            }
        }
        set(&mut c, "scouting/multicast/enabled", self.multicast_scouting.to_string())?;
        if !self.autoconnect {
            set(&mut c, "scouting/gossip/autoconnect", "{ router: [], peer: [], client: [] }".into())?;
        }
        if self.config_file.is_none() {
            // Zenoh seals a batch after 1 ms and drops a sample that finds no free batch
            // for 1 ms: with its default of 2 batches a link drops samples when its
            // sending thread is held off for 2 ms on a loaded machine. 16 (the most; lazily
            // allocated, 64 KiB each) carry a control loop through 16 ms of that. A
            // configuration file sets its own.
            set(&mut c, "transport/link/tx/queue/size/data", "16".into())?;
        }
        if let Some(t) = self.connect_timeout_s {
            if !(t.is_finite() && t > 0.0) {
                return Err(format!("the connect timeout {t} s: expected a number of seconds > 0"));
            }
            // a client needs its router to open at all: Zenoh waits for it this long (and
            // a host for the TCP links of its twins). A peer retries its endpoints in the
            // background; `open_session` waits for them.
            if self.mode.as_deref() == Some("client") || twins {
                set(&mut c, "connect/timeout_ms", format!("{}", (t * 1e3).round() as i64))?;
            }
        }
        Ok(c)
    }
}

/// The lease of a host's links with UDP twins, ms: a host is lost this long after its last
/// message at most.
pub const HOST_LEASE_MS: u64 = 5000;

/// How long a host's session waits for one link to open (connect and handshake), ms,
/// before it tries again.
pub const HOST_OPEN_TIMEOUT_MS: u64 = 1000;

/// `endpoints`, each `tcp/` one followed, when `twins`, by its UDP twin (the same address;
/// the TCP endpoint's options, after `#` or `?`, do not carry over), a connected TCP
/// endpoint awaited before the next (`exit_on_failure`, within the connect timeout): a
/// transport opened on the UDP link would send its declarations unreliably. (QUIC with
/// datagrams, `udp/…?rel=1;mixed_rel=1`, one link for both reliabilities, was tried: its
/// datagrams put the commands' median age 1.2 ms higher; BENCHMARKS.md.)
fn with_udp(endpoints: &[String], twins: bool, connect: bool) -> Vec<String> {
    let mut all = vec![];
    for e in endpoints {
        let Some(rest) = e.strip_prefix("tcp/").filter(|_| twins) else {
            all.push(e.clone());
            continue;
        };
        all.push(match (connect, e.contains('#')) {
            (false, _) => e.clone(),
            (true, false) => format!("{e}#exit_on_failure=true"),
            (true, true) => format!("{e};exit_on_failure=true"),
        });
        let twin = format!("udp/{}", rest.split(['#', '?']).next().unwrap_or(rest));
        if !endpoints.contains(&twin) {
            all.push(twin);
        }
    }
    all
}

/// The key under which a host says it is there: its liveliness token and its
/// [`HostInfo`] queryable are `<this>/<its session's id>`, one key for each run of the
/// host, so that a host restarted before its last run's lease ran out is seen joining
/// (Zenoh's liveliness is by key: two runs under one key would be one presence).
pub fn host_key(pipeline: &str, host: &str) -> String {
    format!("supple-host/{pipeline}/{host}")
}

/// The pipeline and host a presence key names (`supple-host/<pipeline>/<host>/<id>`).
pub fn host_of_key(key: &str) -> Option<(&str, &str)> {
    let mut parts = key.split('/');
    match (parts.next(), parts.next(), parts.next()) {
        (Some("supple-host"), Some(pipeline), Some(host)) => Some((pipeline, host)),
        _ => None,
    }
}

/// A key a host publishes or subscribes to, with its message type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyInfo {
    /// The key expression.
    pub key: String,
    /// The ros2msg type name, such as `geometry_msgs/msg/WrenchStamped`.
    #[serde(rename = "type")]
    pub ty: String,
}

/// What a running host says about itself (its queryable's answer, as JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HostInfo {
    /// The pipeline's name.
    pub pipeline: String,
    /// The host's name in the pipeline file.
    pub host: String,
    /// Its process id on its machine.
    pub pid: u32,
    /// The nodes it runs.
    pub nodes: Vec<String>,
    /// The keys it publishes (the outputs other hosts read).
    pub publishes: Vec<KeyInfo>,
    /// The keys it subscribes to (the inputs it reads from other hosts).
    pub subscribes: Vec<KeyInfo>,
}

/// A publisher in supple's wire format: the type in the encoding's schema, the sequence
/// number (from 1) in each sample's attachment. The transport's publishers and the
/// `zenoh-sink` node's.
pub(crate) struct WirePublisher {
    publisher: Publisher<'static>,
    seq: u64,
}

impl WirePublisher {
    /// A publisher of `key`: best effort (on a UDP link where the hosts have one) or
    /// reliable, as `delivery` says; a sample that finds the link congested is dropped
    /// either way, never waited for (the control loop publishes).
    pub(crate) fn declare(session: &zenoh::Session, key: &str, ty: MsgType, delivery: Delivery) -> zenoh::Result<Self> {
        let reliability = match delivery {
            Delivery::BestEffort => zenoh::qos::Reliability::BestEffort,
            Delivery::Reliable => zenoh::qos::Reliability::Reliable,
        };
        let publisher = session
            .declare_publisher(key.to_string())
            .encoding(Encoding::APPLICATION_CDR.with_schema(ty.ros_name()))
            .reliability(reliability)
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .express(delivery == Delivery::BestEffort)
            .wait()?;
        Ok(WirePublisher { publisher, seq: 0 })
    }
    /// Publishes one CDR payload, the next sequence number attached.
    pub(crate) fn put(&mut self, payload: &[u8]) -> zenoh::Result<()> {
        self.seq += 1;
        self.publisher.put(payload).attachment(self.seq.to_le_bytes().to_vec()).wait()
    }
    /// Samples published so far (failed puts included).
    pub(crate) fn seq(&self) -> u64 {
        self.seq
    }
}

/// Subscribes to `key`, queueing each payload in a recycled buffer on Zenoh's thread; the
/// subscriber must live as long as the queue is read.
pub(crate) fn queued_subscriber(session: &zenoh::Session, key: &str) -> zenoh::Result<(Subscriber<()>, Queued)> {
    queued_subscriber_with(session, key, |_| true)
}

/// As [`queued_subscriber`], queueing only the samples `take` accepts (it sees the key
/// and the attachment).
pub(crate) fn queued_subscriber_with(
    session: &zenoh::Session,
    key: &str,
    take: impl Fn(&zenoh::sample::Sample) -> bool + Send + Sync + 'static,
) -> zenoh::Result<(Subscriber<()>, Queued)> {
    subscriber_queue(session, key, take, false)
}

/// As [`queued_subscriber`], for a key one publisher numbers ([`WirePublisher`]): the
/// samples it numbered that never arrived (lost on the way, or dropped at its end) are
/// counted from the gaps in the numbers ([`Subscription::missed`]).
fn numbered_subscriber(session: &zenoh::Session, key: &str) -> zenoh::Result<(Subscriber<()>, Queued)> {
    subscriber_queue(session, key, |_| true, true)
}

/// The subscriber and queue of the functions above: each sample `take` accepts queued,
/// its sequence number (supple's 8-byte attachment) counted first when `numbered`.
fn subscriber_queue(
    session: &zenoh::Session,
    key: &str,
    take: impl Fn(&zenoh::sample::Sample) -> bool + Send + Sync + 'static,
    numbered: bool,
) -> zenoh::Result<(Subscriber<()>, Queued)> {
    let queue: Arc<Mutex<Queue>> = Arc::default();
    let into = queue.clone();
    let sub = session
        .declare_subscriber(key.to_string())
        .callback(move |sample| {
            if !take(&sample) {
                return;
            }
            let seq = || sample.attachment().and_then(|a| <[u8; 8]>::try_from(&*a.to_bytes()).ok()).map(u64::from_le_bytes);
            if let Ok(mut q) = into.lock() {
                if numbered {
                    q.number(seq());
                }
                q.push(&sample.payload().to_bytes());
            }
        })
        .wait()?;
    Ok((sub, Queued { queue, taken: Vec::new() }))
}

/// A Zenoh session as supple's transport.
pub struct ZenohTransport {
    session: zenoh::Session,
    publishers: BTreeMap<String, WirePublisher>,
    // subscribers live as long as the transport (dropping one undeclares it)
    subscribers: Vec<Subscriber<()>>,
    // the host's presence, while the transport lives
    token: Option<zenoh::liveliness::LivelinessToken>,
    queryable: Option<zenoh::query::Queryable<()>>,
    watch: Option<Subscriber<()>>,
    links: Option<zenoh::session::LinkEventsListener<()>>,
}

impl ZenohTransport {
    /// Opens a session; an error says why (an endpoint that cannot be bound or reached,
    /// a refused authentication, a bad configuration).
    pub fn open(options: &ZenohOptions) -> Result<Self, TransportError> {
        let config = options.config().map_err(TransportError)?;
        let session = open_session(config, options)?;
        Ok(ZenohTransport {
            session,
            publishers: BTreeMap::new(),
            subscribers: vec![],
            token: None,
            queryable: None,
            watch: None,
            links: None,
        })
    }

    /// The session (for the Zenoh source and sink nodes of the same host).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Says that this host is there: its liveliness token and its [`HostInfo`] queryable
    /// ([`host_key`]), and logs, with the time, every other host of the pipeline that
    /// joins or is lost (a killed process, a cut link), as Zenoh's liveliness sees it.
    pub fn announce(&mut self, info: &HostInfo) -> Result<(), TransportError> {
        let key = format!("{}/{}", host_key(&info.pipeline, &info.host), self.session.zid());
        let err = |what: &str, e: zenoh::Error| TransportError(format!("cannot declare {what} {key}: {e}"));
        let json = serde_json::to_vec(info).map_err(|e| TransportError(e.to_string()))?;
        let reply_key = key.clone();
        self.queryable = Some(
            self.session
                .declare_queryable(key.clone())
                .callback(move |q| {
                    let _ = q.reply(reply_key.clone(), json.clone()).wait();
                })
                .wait()
                .map_err(|e| err("the queryable", e))?,
        );
        let me = key.clone();
        self.watch = Some(
            self.session
                .liveliness()
                .declare_subscriber(format!("{}/*", host_key(&info.pipeline, "*")))
                .history(true)
                .callback(move |s| {
                    let k = s.key_expr().as_str();
                    if k == me {
                        return;
                    }
                    let host = host_of_key(k).map_or(k, |(_, h)| h);
                    let t = unix_seconds();
                    match s.kind() {
                        zenoh::sample::SampleKind::Put => tracing::info!(t, host, "host {host} is alive"),
                        zenoh::sample::SampleKind::Delete => tracing::warn!(t, host, "host {host} lost (its process or its link)"),
                    }
                })
                .wait()
                .map_err(|e| err("the liveliness subscriber on", e))?,
        );
        self.token = Some(self.session.liveliness().declare_token(key.clone()).wait().map_err(|e| err("the liveliness token", e))?);
        // which links carry the traffic: a best-effort sample crosses on a UDP twin when
        // there is one, else on the TCP link, where a lost segment holds the ones behind it
        self.links = Some(
            self.session
                .info()
                .link_events_listener()
                .history(true)
                .callback(|e| {
                    let (l, t) = (e.link(), unix_seconds());
                    let (peer, over) = (l.zid().to_string(), l.dst().to_string());
                    match e.kind() {
                        zenoh::sample::SampleKind::Put => tracing::info!(t, peer, over, "link to {peer} over {over}: up"),
                        zenoh::sample::SampleKind::Delete => tracing::info!(t, peer, over, "link to {peer} over {over}: down"),
                    }
                })
                .wait()
                .map_err(|e| err("the link events listener for", e))?,
        );
        Ok(())
    }
}

/// Opens a session; an error says why, with what it likely means.
pub(crate) fn open_session(config: zenoh::Config, options: &ZenohOptions) -> Result<zenoh::Session, TransportError> {
    let auth = config.get_json("transport/auth/usrpwd/user").map(|u| u != "null").unwrap_or(false);
    // (the configuration holds the options' endpoints and a configuration file's)
    let tls = config.get_json("connect/endpoints").is_ok_and(|e| e.contains("\"tls/"));
    let hint = |m: &mut String| {
        if tls {
            // a refused TLS handshake closes the link as it opens: Zenoh says only that
            // it did not connect
            m.push_str("; TLS: either the other host refused this host's certificate (none, or signed by an authority it does not trust) or this host does not trust the other's (`root_ca_certificate`, and the name it connects to must be in the other's certificate)");
        }
        m.push_str(if auth {
            "; user/password authentication is configured: either a peer refused the user or password (it closes the link while it opens, which Zenoh reports as not connecting) or no host is reachable on the endpoint"
        } else {
            "; is a host listening on the endpoint (and reachable from here)?"
        })
    };
    let session = zenoh::open(config).wait().map_err(|e| {
        let mut m = format!("cannot open the Zenoh session: {e}");
        if !options.connect.is_empty() || options.config_file.is_some() {
            hint(&mut m);
        }
        TransportError(m)
    })?;
    // A peer's session opens at once and connects in the background (retrying, so hosts
    // start in any order). Wait for as many peers as endpoints it connects to: one that
    // never answers, or refuses this session, fails the open. (Zenoh's own exit-on-failure
    // would also fail an endpoint whose host had already connected here by gossip.)
    let want = options.connect.len();
    if let (Some(t), false) = (options.connect_timeout_s, want == 0 || options.mode.as_deref() == Some("client")) {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs_f64(t);
        loop {
            let info = session.info();
            let n = info.peers_zid().wait().count() + info.routers_zid().wait().count();
            if n >= want {
                break;
            }
            if std::time::Instant::now() > deadline {
                let mut m = format!(
                    "cannot open the Zenoh session: connected to {n} of the {want} hosts it connects to ({}) within {t} s",
                    options.connect.join(", ")
                );
                hint(&mut m);
                return Err(TransportError(m));
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
    Ok(session)
}

/// The Unix time, s (the events' times; the wall clock's stamps are Unix time too).
fn unix_seconds() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

impl Transport for ZenohTransport {
    fn advertise(&mut self, key: &str, ty: MsgType, delivery: Delivery) -> Result<(), TransportError> {
        if !self.publishers.contains_key(key) {
            let p = WirePublisher::declare(&self.session, key, ty, delivery)
                .map_err(|e| TransportError(format!("cannot declare a publisher on {key}: {e}")))?;
            self.publishers.insert(key.to_string(), p);
        }
        Ok(())
    }

    fn publish(&mut self, key: &str, payload: &[u8]) -> Result<(), TransportError> {
        match self.publishers.get_mut(key) {
            Some(p) => p.put(payload).map_err(|e| TransportError(format!("{key}: {e}"))),
            None => Err(TransportError(format!("{key} was not advertised before its first sample"))),
        }
    }

    fn subscribe(&mut self, key: &str) -> Result<Box<dyn Subscription>, TransportError> {
        let (sub, queued) =
            numbered_subscriber(&self.session, key).map_err(|e| TransportError(format!("cannot subscribe to {key}: {e}")))?;
        self.subscribers.push(sub);
        Ok(Box::new(queued))
    }
}

/// Payloads a subscription holds between two takes (its host's ticks): 4 s of a 1 kHz
/// stream; beyond it the oldest go, counted.
pub const QUEUE_LEN: usize = 4096;

/// The bytes a subscription holds between two takes, at most: beyond them the oldest go,
/// counted as overflowed (a peer flooding large payloads cannot grow a host's memory).
pub const QUEUE_BYTES: usize = 8 << 20;

/// The largest payload a subscription takes: supple's largest message (a scene update)
/// is some kilobytes; a larger payload is refused, counted, never queued.
pub const MAX_PAYLOAD: usize = 1 << 20;

/// The payloads of a key not yet taken, oldest first; taken buffers come back to `free`,
/// so a steady stream allocates nothing.
#[derive(Default)]
struct Queue {
    pending: std::collections::VecDeque<Vec<u8>>,
    /// The bytes in `pending`.
    bytes: usize,
    free: Vec<Vec<u8>>,
    overflowed: u64,
    oversized: u64,
    /// The last sequence number seen, and the numbers skipped.
    last_seq: u64,
    missed: u64,
}

impl Queue {
    /// Counts the numbers skipped before `seq`; a number not above the last one is a
    /// publisher that started again (its host restarted) and counts from there.
    fn number(&mut self, seq: Option<u64>) {
        let Some(seq) = seq else { return };
        if seq > self.last_seq {
            self.missed += seq - self.last_seq - 1;
        }
        self.last_seq = seq;
    }
    fn push(&mut self, payload: &[u8]) {
        if payload.len() > MAX_PAYLOAD {
            self.oversized += 1;
            return;
        }
        while self.pending.len() >= QUEUE_LEN || (self.bytes + payload.len() > QUEUE_BYTES && !self.pending.is_empty()) {
            let Some(old) = self.pending.pop_front() else { break };
            self.overflowed += 1;
            self.release(old);
        }
        let mut b = self.free.pop().unwrap_or_default();
        b.clear();
        b.extend_from_slice(payload);
        self.bytes += b.len();
        self.pending.push_back(b);
    }
    /// A buffer taken out of `pending`, back to `free`.
    fn release(&mut self, b: Vec<u8>) {
        self.bytes -= b.len();
        self.recycle(b);
    }
    /// A buffer to `free` (one that grew past a steady stream's sizes is let go, so that
    /// a burst of large payloads does not stay held).
    fn recycle(&mut self, b: Vec<u8>) {
        if b.capacity() <= 64 << 10 && self.free.len() < QUEUE_LEN {
            self.free.push(b);
        }
    }
}

pub(crate) struct Queued {
    queue: Arc<Mutex<Queue>>,
    // buffers moved out of the lock, handed to the reader, then given back
    taken: Vec<Vec<u8>>,
}

fn lock(queue: &Mutex<Queue>) -> Result<std::sync::MutexGuard<'_, Queue>, TransportError> {
    queue.lock().map_err(|_| TransportError("a subscription's queue is poisoned".into()))
}

impl Subscription for Queued {
    fn take_latest(&mut self, buf: &mut Vec<u8>) -> Result<bool, TransportError> {
        let mut q = lock(&self.queue)?;
        let Some(last) = q.pending.pop_back() else { return Ok(false) };
        buf.clear();
        buf.extend_from_slice(&last);
        q.release(last);
        while let Some(b) = q.pending.pop_front() {
            q.release(b);
        }
        Ok(true)
    }
    fn take_each(&mut self, most: usize, each: &mut dyn FnMut(&[u8])) -> Result<usize, TransportError> {
        // out of the lock first: Zenoh's thread keeps queueing while the reader decodes
        {
            let mut q = lock(&self.queue)?;
            // the newest `most`: the older ones passed over, counted
            for _ in most..q.pending.len() {
                let old = q.pending.pop_front().expect("counted");
                q.overflowed += 1;
                q.release(old);
            }
            self.taken.extend(q.pending.drain(..));
            q.bytes = 0;
        }
        let n = self.taken.len();
        for b in &self.taken {
            each(b);
        }
        let mut q = lock(&self.queue)?;
        for b in self.taken.drain(..) {
            q.recycle(b);
        }
        Ok(n)
    }
    fn take_newest(&mut self, _: &mut Vec<u8>, tries: usize, accept: &mut dyn FnMut(&[u8]) -> bool) -> Result<usize, TransportError> {
        {
            let mut q = lock(&self.queue)?;
            let Queue { pending, bytes, .. } = &mut *q;
            self.taken.extend(pending.drain(..).rev());
            *bytes = 0;
        }
        let mut handed = 0;
        for b in self.taken.iter().take(tries) {
            handed += 1;
            if accept(b) {
                break;
            }
        }
        let mut q = lock(&self.queue)?;
        for b in self.taken.drain(..) {
            q.recycle(b);
        }
        Ok(handed)
    }
    fn overflowed(&self) -> u64 {
        lock(&self.queue).map(|q| q.overflowed).unwrap_or(0)
    }
    fn missed(&self) -> u64 {
        lock(&self.queue).map(|q| q.missed).unwrap_or(0)
    }
    fn oversized(&self) -> u64 {
        lock(&self.queue).map(|q| q.oversized).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::{Queue, Queued, ZenohOptions, MAX_PAYLOAD, QUEUE_BYTES, QUEUE_LEN};
    use std::sync::{Arc, Mutex};
    use supple_runtime::transport::Subscription;

    fn queued() -> (Arc<Mutex<Queue>>, Queued) {
        let q: Arc<Mutex<Queue>> = Arc::default();
        (q.clone(), Queued { queue: q, taken: vec![] })
    }

    #[test]
    fn a_flood_of_large_or_many_payloads_holds_a_bounded_queue() {
        let (q, sub) = queued();
        let big = vec![7u8; 512 << 10];
        for _ in 0..100 {
            q.lock().unwrap().push(&big);
        }
        // 50 MB pushed: at most QUEUE_BYTES held, the oldest counted as passed over
        let held = q.lock().unwrap().bytes;
        assert!(held <= QUEUE_BYTES && held == q.lock().unwrap().pending.iter().map(Vec::len).sum::<usize>(), "{held}");
        assert_eq!(sub.overflowed(), 100 - (QUEUE_BYTES / big.len()) as u64);
        // larger than any message: refused, never queued
        q.lock().unwrap().push(&vec![0u8; MAX_PAYLOAD + 1]);
        assert_eq!((sub.oversized(), q.lock().unwrap().bytes), (1, held));
        // many small ones: at most QUEUE_LEN
        for k in 0..(2 * QUEUE_LEN) {
            q.lock().unwrap().push(&k.to_le_bytes());
        }
        assert_eq!(q.lock().unwrap().pending.len(), QUEUE_LEN);
        // the large buffers are let go once taken, not kept for reuse
        let mut sub = sub;
        sub.take_each(usize::MAX, &mut |_| {}).unwrap();
        let q = q.lock().unwrap();
        assert_eq!((q.bytes, q.pending.len()), (0, 0));
        assert!(q.free.iter().all(|b| b.capacity() <= 64 << 10));
    }

    #[test]
    fn each_payload_is_taken_oldest_first_at_most_the_newest_few_a_take_the_older_passed_over_and_counted() {
        let (q, mut sub) = queued();
        for k in 0u8..10 {
            q.lock().unwrap().push(&[k; 3]);
        }
        let mut got = vec![];
        assert_eq!(sub.take_each(4, &mut |p| got.push(p[0])).unwrap(), 4);
        assert_eq!(got, [6, 7, 8, 9]);
        let held = |q: &Mutex<Queue>| {
            let q = q.lock().unwrap();
            (q.pending.len(), q.bytes, q.overflowed)
        };
        assert_eq!(held(&q), (0, 0, 6));
        for k in 10u8..13 {
            q.lock().unwrap().push(&[k; 3]);
        }
        assert_eq!(sub.take_each(100, &mut |p| got.push(p[0])).unwrap(), 3);
        assert_eq!(got, [6, 7, 8, 9, 10, 11, 12]);
        assert_eq!(held(&q), (0, 0, 6));
    }

    #[test]
    fn the_newest_good_payload_is_found_behind_bad_ones_and_the_numbers_count_the_missed() {
        let (q, mut sub) = queued();
        for (seq, p) in [(1, b"good-1".as_slice()), (2, b"good-2"), (5, b"bad"), (6, b"bad")] {
            let mut q = q.lock().unwrap();
            q.number(Some(seq));
            q.push(p);
        }
        let mut seen = vec![];
        let handed = sub
            .take_newest(&mut vec![], 16, &mut |p| {
                seen.push(p.to_vec());
                p.starts_with(b"good")
            })
            .unwrap();
        assert_eq!((handed, seen.last().map(Vec::as_slice)), (3, Some(b"good-2".as_slice())));
        assert_eq!(sub.missed(), 2, "3 and 4 never came");
        // the rest was passed over; a restarted publisher (1 again) counts from there
        assert_eq!(sub.take_newest(&mut vec![], 16, &mut |_| true).unwrap(), 0);
        q.lock().unwrap().number(Some(1));
        q.lock().unwrap().number(Some(2));
        assert_eq!(sub.missed(), 2);
        // at most `tries` handed
        for _ in 0..40 {
            q.lock().unwrap().push(b"bad");
        }
        assert_eq!(sub.take_newest(&mut vec![], 16, &mut |_| false).unwrap(), 16);
    }

    fn json(c: &zenoh::Config, key: &str) -> String {
        c.get_json(key).unwrap_or_else(|e| panic!("{key}: {e}"))
    }

    #[test]
    fn a_host_s_tcp_endpoints_get_udp_twins() {
        let host = ZenohOptions {
            listen: vec!["tcp/127.0.0.1:7461".into(), "tls/127.0.0.1:7464".into()],
            connect: vec!["tcp/127.0.0.1:7462".into(), "tcp/10.0.0.2:7463#iface=eth0".into()],
            connect_timeout_s: Some(5.0),
            udp_links: true,
            ..Default::default()
        };
        let c = host.config().unwrap();
        // (Zenoh writes an endpoint's options in name order)
        let twin = |a: &str| format!("udp/{a}");
        assert_eq!(json(&c, "listen/endpoints"), format!(r#"["tcp/127.0.0.1:7461","{}","tls/127.0.0.1:7464"]"#, twin("127.0.0.1:7461")));
        assert_eq!(
            json(&c, "connect/endpoints"),
            format!(
                r#"["tcp/127.0.0.1:7462#exit_on_failure=true","{}","tcp/10.0.0.2:7463#exit_on_failure=true;iface=eth0","{}"]"#,
                twin("127.0.0.1:7462"),
                twin("10.0.0.2:7463")
            )
        );
        assert_eq!(json(&c, "transport/unicast/max_links"), "2");
        assert_eq!(json(&c, "connect/timeout_ms"), "5000");
        assert_eq!(json(&c, "transport/link/tx/lease"), "5000");
        assert_eq!(json(&c, "transport/unicast/open_timeout"), crate::HOST_OPEN_TIMEOUT_MS.to_string());
        // a tool only watches; a session that does not wait cannot put TCP first: none
        for plain in [ZenohOptions { udp_links: false, ..host.clone() }, ZenohOptions { connect_timeout_s: None, ..host.clone() }] {
            let plain = plain.config().unwrap();
            assert_eq!(json(&plain, "connect/endpoints"), r#"["tcp/127.0.0.1:7462","tcp/10.0.0.2:7463#iface=eth0"]"#);
            assert_eq!(json(&plain, "transport/unicast/max_links"), "1");
            assert_eq!(json(&plain, "transport/link/tx/lease"), "10000");
            assert_eq!(json(&plain, "transport/unicast/open_timeout"), "10000");
        }
    }
}
