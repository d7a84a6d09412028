//! ROS 2 over Zenoh, in rmw_zenoh's format, so that a ROS 2 machine running
//! `rmw_zenoh_cpp` (Jazzy 0.2.4 and later, Kilted, Rolling) sees supple's topics and
//! supple reads ROS 2 topics, with no bridge process between them.
//!
//! The format, as rmw_zenoh's `docs/design.md` describes it and its sources
//! (`liveliness_utils.cpp`, `attachment_helpers.cpp`, `qos.cpp`) write it:
//! - data key: `<domain>/<topic without its leading and trailing />/<dds type>/<type hash>`,
//!   for example `0/lwr/tool/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_10f3…`; the
//!   payload is the CDR message (as supple's);
//! - an attachment on every sample: the sequence number (i64 LE), the source timestamp
//!   (i64 LE, ns since the Unix epoch, when it was published), the publisher's 16-byte GID
//!   after its length as one LEB128 byte (0x10), 33 bytes in all ([`Attachment`]); a
//!   subscriber of rmw_zenoh drops a sample without one;
//! - a liveliness token per entity ([`Entity::token_key`]):
//!   `@ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`,
//!   `NN` for a node, `MP` a publisher, `MS` a subscription; every `/` inside a component
//!   is written `%`, so an empty enclave or the root namespace is `%`; the QoS as
//!   `<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>`
//!   ([`Qos::encode`] writes every value out, where rmw_zenoh leaves its defaults empty,
//!   so every release reads them alike);
//! - the GID is what rmw_zenoh makes of a token: XXH3-128 of the token's key, its low then
//!   its high 64 bits, little-endian ([`gid_of`]), so `ros2 topic info -v` and a sample's
//!   publisher agree.
//!
//! [`Ros2Graph`] is one process's place in the ROS 2 graph: its session, domain and
//! namespace, the nodes it announced; it makes [`Ros2Publisher`]s and ROS 2
//! subscriptions ([`Ros2Graph::subscribe`]). [`Ros2Mirror`] is the runtime's transport for
//! the outputs a pipeline also publishes as ROS 2 topics.

use crate::{queued_subscriber_with, Queued};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use supple_msgs::MsgType;
use supple_runtime::transport::{Subscription, Transport, TransportError};
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::Wait;

/// The key space of rmw_zenoh's liveliness tokens.
pub const ADMIN_SPACE: &str = "@ros2_lv";
/// Where rmw_zenoh's nodes find their router unless told otherwise (`rmw_zenohd`'s
/// default listening endpoint).
pub const DEFAULT_ROUTER: &str = "tcp/localhost:7447";
/// Where `supple router` listens unless told otherwise (as `rmw_zenohd` does).
pub const ROUTER_LISTEN: &str = "tcp/[::]:7447";
/// The namespace supple's nodes are announced under unless the pipeline says otherwise
/// (the pipeline's `ros2:` section's default).
pub const DEFAULT_NAMESPACE: &str = supple_runtime::pipeline::Ros2Decl::DEFAULT_NAMESPACE;
/// The type hash a ROS 2 Humble publisher writes (it has none).
pub const HASH_NOT_SUPPORTED: &str = "TypeHashNotSupported";

/// Writes every `/` of a key component as `%`; an empty component as `%` (rmw_zenoh's
/// `mangle_name`, with rcl's `/` for the root namespace and the default enclave).
pub fn mangle(s: &str) -> String {
    if s.is_empty() {
        "%".into()
    } else {
        s.replace('/', "%")
    }
}

/// The inverse of [`mangle`]: `%` back to `/`.
pub fn demangle(s: &str) -> String {
    s.replace('%', "/")
}

/// Checks a fully qualified ROS 2 topic name (rcl's rules): `/`, then tokens of letters,
/// digits and `_` that do not start with a digit, separated by single `/`.
pub fn check_topic(topic: &str) -> Result<(), String> {
    let bad = |why: &str| Err(format!("ROS 2 topic `{topic}`: {why}; expected a name such as `/lwr/tool`"));
    let Some(rest) = topic.strip_prefix('/') else { return bad("it does not start with `/`") };
    if rest.is_empty() {
        return bad("it is empty");
    }
    for tok in rest.split('/') {
        if tok.is_empty() {
            return bad("it has an empty part (`//` or a trailing `/`)");
        }
        if !is_ros_token(tok) {
            return bad(&format!("part `{tok}` is not letters, digits and `_` (not starting with a digit)"));
        }
    }
    Ok(())
}

pub use supple_runtime::ros_names::{is_ros_token, ros_token};

/// Checks a ROS 2 namespace: `/`, or a topic-like name (`/supple`, `/lab/arm`).
pub fn check_namespace(ns: &str) -> Result<(), String> {
    if ns == "/" {
        return Ok(());
    }
    check_topic(ns).map_err(|e| e.replace("topic", "namespace").replace("`/lwr/tool`", "`/supple`"))
}

/// The ROS domain `ROS_DOMAIN_ID` names, if it is set; an error if it is not a domain.
pub fn env_domain() -> Result<Option<u32>, String> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if v.trim().is_empty() => Ok(None),
        Ok(v) => match v.trim().parse::<u32>() {
            Ok(d) if d <= 232 => Ok(Some(d)),
            _ => Err(format!("ROS_DOMAIN_ID=`{v}`: expected a ROS domain id, a whole number 0 ..= 232")),
        },
        Err(_) => Ok(None),
    }
}

/// The key expression of every sample of `topic`, whatever its type:
/// `<domain>/<topic>/*/*`.
pub fn topic_key_expr(domain: u32, topic: &str) -> String {
    format!("{domain}/{}/*/*", topic.trim_matches('/'))
}

/// The data key of a topic of a type: `<domain>/<topic>/<dds type>/<hash>`.
pub fn data_key(domain: u32, topic: &str, ty: MsgType) -> String {
    format!("{domain}/{}/{}/{}", topic.trim_matches('/'), ty.dds_name(), ty.type_hash())
}

/// A ROS 2 QoS profile, as far as a liveliness token says it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// RELIABLE (else BEST_EFFORT).
    pub reliable: bool,
    /// TRANSIENT_LOCAL (else VOLATILE).
    pub transient_local: bool,
    /// KEEP_LAST depth (0: KEEP_ALL).
    pub depth: u32,
}

impl Default for Qos {
    /// rclcpp's default for a publisher or subscription: reliable, volatile, keep last 10.
    fn default() -> Self {
        Qos { reliable: true, transient_local: false, depth: 10 }
    }
}

// rmw_qos_profile_t's enumerations, and RMW_DURATION_INFINITE (rmw/types.h, rmw/time.h)
const RELIABLE: u32 = 1;
const BEST_EFFORT: u32 = 2;
const TRANSIENT_LOCAL: u32 = 1;
const VOLATILE: u32 = 2;
const KEEP_LAST: u32 = 1;
const KEEP_ALL: u32 = 2;
const AUTOMATIC: u32 = 1;
const INFINITE: &str = "9223372036,854775807";

impl Qos {
    /// The token's QoS component, every value written out: deadline, lifespan and lease
    /// infinite, liveliness automatic (what rmw_zenoh's defaults are).
    pub fn encode(&self) -> String {
        let (history, depth) = if self.depth == 0 { (KEEP_ALL, 0) } else { (KEEP_LAST, self.depth) };
        format!(
            "{}:{}:{history},{depth}:{INFINITE}:{INFINITE}:{AUTOMATIC},{INFINITE}",
            if self.reliable { RELIABLE } else { BEST_EFFORT },
            if self.transient_local { TRANSIENT_LOCAL } else { VOLATILE },
        )
    }

    /// Reads a token's QoS component as rmw_zenoh writes it (an empty value is its
    /// default: reliable, volatile, keep last 42).
    pub fn decode(s: &str) -> Result<Qos, String> {
        let bad = |why: &str| Err(format!("QoS `{s}`: {why}; expected `<rel>:<dur>:<hist>,<depth>:<s>,<ns>:<s>,<ns>:<kind>,<s>,<ns>`"));
        let parts: Vec<&str> = s.split(':').collect();
        if parts.len() < 6 {
            return bad("fewer than six `:`-separated parts");
        }
        let num = |v: &str| -> Result<Option<u64>, ()> {
            if v.is_empty() {
                Ok(None)
            } else {
                v.parse().map(Some).map_err(|_| ())
            }
        };
        let reliable = match num(parts[0]) {
            Ok(None) | Ok(Some(0)) | Ok(Some(1)) => true,
            Ok(Some(2)) => false,
            _ => return bad("reliability is neither 1 nor 2"),
        };
        let transient_local = match num(parts[1]) {
            Ok(None) | Ok(Some(0)) | Ok(Some(2)) => false,
            Ok(Some(1)) => true,
            _ => return bad("durability is neither 1 nor 2"),
        };
        let Some((h, d)) = parts[2].split_once(',') else { return bad("history has no `,<depth>`") };
        let depth = match (num(h), num(d)) {
            (Ok(Some(2)), _) => 0,
            (Ok(None | Some(0) | Some(1)), Ok(None | Some(0))) => 42,
            (Ok(None | Some(0) | Some(1)), Ok(Some(d))) if d <= u32::MAX as u64 => d as u32,
            _ => return bad("history is not `<kind>,<depth>`"),
        };
        for (k, p) in parts[3..6].iter().enumerate() {
            let n = p.split(',').count();
            if n < 2 + (k == 2) as usize || p.split(',').any(|v| num(v).is_err()) {
                return bad("a duration is not `<s>,<ns>`");
            }
        }
        Ok(Qos { reliable, transient_local, depth })
    }
}

/// The attachment rmw_zenoh puts on every sample (33 bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number, from 1.
    pub sequence_number: i64,
    /// When it was published, ns since the Unix epoch.
    pub source_timestamp: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// The size of an [`Attachment`] on the wire.
pub const ATTACHMENT_LEN: usize = 33;

impl Attachment {
    /// The wire bytes: i64 LE, i64 LE, then 0x10 (16 as LEB128) and the 16 GID bytes.
    pub fn encode(&self) -> [u8; ATTACHMENT_LEN] {
        let mut b = [0u8; ATTACHMENT_LEN];
        b[..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        b[8..16].copy_from_slice(&self.source_timestamp.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    /// Reads an attachment; an error says what was found where.
    pub fn decode(b: &[u8]) -> Result<Attachment, String> {
        if b.len() < ATTACHMENT_LEN {
            return Err(format!("an rmw_zenoh attachment is {ATTACHMENT_LEN} bytes; this one is {}", b.len()));
        }
        if b[16] != 16 {
            return Err(format!("byte 16 of an rmw_zenoh attachment is the GID's length, 16 (0x10); this one is {:#04x}", b[16]));
        }
        let i64_at = |k: usize| i64::from_le_bytes(b[k..k + 8].try_into().expect("8 bytes"));
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&b[17..33]);
        Ok(Attachment { sequence_number: i64_at(0), source_timestamp: i64_at(8), gid })
    }
}

/// The GID rmw_zenoh gives an entity: XXH3-128 of its token's key, low 64 bits then high,
/// each little-endian.
pub fn gid_of(token_key: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(token_key.as_bytes());
    let mut g = [0u8; 16];
    g[..8].copy_from_slice(&(h as u64).to_le_bytes());
    g[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    g
}

/// What a liveliness token announces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntityKind {
    /// `NN`
    Node,
    /// `MP`
    Publisher,
    /// `MS`
    Subscription,
    /// `SS`
    Service,
    /// `SC`
    Client,
}

impl EntityKind {
    /// The token's two letters.
    pub fn as_str(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
            EntityKind::Service => "SS",
            EntityKind::Client => "SC",
        }
    }
    fn parse(s: &str) -> Option<Self> {
        [EntityKind::Node, EntityKind::Publisher, EntityKind::Subscription, EntityKind::Service, EntityKind::Client]
            .into_iter()
            .find(|k| k.as_str() == s)
    }
}

/// The topic part of a publisher's or subscription's token.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// The fully qualified topic name, `/lwr/tool`.
    pub name: String,
    /// The DDS type name, `geometry_msgs::msg::dds_::PoseStamped_`.
    pub dds_type: String,
    /// `RIHS01_<64 hex>` (or what the publisher wrote).
    pub hash: String,
    /// Its QoS.
    pub qos: Qos,
}

/// One entity of the ROS 2 graph, as its liveliness token says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entity {
    /// The ROS domain.
    pub domain: u32,
    /// The Zenoh session's id.
    pub zid: String,
    /// The node's id within its session.
    pub nid: u64,
    /// The entity's id within its session (a node's own id for a node).
    pub eid: u64,
    /// What it is.
    pub kind: EntityKind,
    /// The enclave (`/` by default).
    pub enclave: String,
    /// The node's namespace (`/` for the root).
    pub namespace: String,
    /// The node's name.
    pub node: String,
    /// The topic, for a publisher or a subscription.
    pub topic: Option<TopicInfo>,
}

impl Entity {
    /// The liveliness token's key.
    pub fn token_key(&self) -> String {
        let mut k = format!(
            "{ADMIN_SPACE}/{}/{}/{}/{}/{}/{}/{}/{}",
            self.domain,
            self.zid,
            self.nid,
            self.eid,
            self.kind.as_str(),
            mangle(&self.enclave),
            mangle(&self.namespace),
            mangle(&self.node)
        );
        if let Some(t) = &self.topic {
            k.push_str(&format!("/{}/{}/{}/{}", mangle(&t.name), mangle(&t.dds_type), mangle(&t.hash), t.qos.encode()));
        }
        k
    }

    /// Reads a token's key; an error names the part that is not as expected.
    pub fn parse(key: &str) -> Result<Entity, String> {
        let parts: Vec<&str> = key.split('/').collect();
        let bad = |why: String| Err(format!("liveliness token `{key}`: {why}"));
        if parts.first() != Some(&ADMIN_SPACE) {
            return bad(format!("does not start with `{ADMIN_SPACE}`"));
        }
        if parts.len() < 9 {
            return bad(format!("{} parts, expected at least 9 (up to the node's name)", parts.len()));
        }
        // `mangle` writes an empty name as `%`: an empty part is no token's (and would read
        // back as another entity than its writer's)
        if let Some(i) = parts.iter().position(|p| p.is_empty()) {
            return bad(format!("part {} is empty", i + 1));
        }
        let num = |i: usize, what: &str| {
            parts[i].parse::<u64>().map_err(|_| format!("liveliness token `{key}`: {what} `{}` is not a number", parts[i]))
        };
        let domain = num(1, "the domain")?;
        let Ok(domain) = u32::try_from(domain) else { return bad(format!("domain {domain} is out of range")) };
        let (nid, eid) = (num(3, "the node id")?, num(4, "the entity id")?);
        let Some(kind) = EntityKind::parse(parts[5]) else { return bad(format!("kind `{}` is none of NN, MP, MS, SS, SC", parts[5])) };
        let name = |s: &str| if s == "%" { "/".to_string() } else { demangle(s) };
        let topic = match (kind, parts.len()) {
            (EntityKind::Node, 9) => None,
            (EntityKind::Node, n) => return bad(format!("a node's token has {n} parts, expected 9")),
            (_, 13) => Some(TopicInfo {
                name: demangle(parts[9]),
                dds_type: demangle(parts[10]),
                hash: demangle(parts[11]),
                qos: Qos::decode(parts[12]).map_err(|e| format!("liveliness token `{key}`: {e}"))?,
            }),
            (_, n) => return bad(format!("an endpoint's token has {n} parts, expected 13")),
        };
        Ok(Entity {
            domain,
            zid: parts[2].to_string(),
            nid,
            eid,
            kind,
            enclave: name(parts[6]),
            namespace: name(parts[7]),
            node: demangle(parts[8]),
            topic,
        })
    }
}

/// How a process takes part in the ROS 2 graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ros2Options {
    /// The ROS domain (`ROS_DOMAIN_ID`).
    pub domain: u32,
    /// The namespace supple's nodes are announced under.
    pub namespace: String,
}

impl Default for Ros2Options {
    fn default() -> Self {
        Ros2Options { domain: 0, namespace: DEFAULT_NAMESPACE.into() }
    }
}

/// One process's place in the ROS 2 graph: its session, domain and namespace, and the
/// nodes it announced (their tokens live as long as the graph).
pub struct Ros2Graph {
    session: zenoh::Session,
    options: Ros2Options,
    zid: String,
    next_id: AtomicU64,
    nodes: Mutex<BTreeMap<String, (u64, LivelinessToken)>>,
}

impl Ros2Graph {
    /// Joins the graph over `session`.
    pub fn new(session: zenoh::Session, options: Ros2Options) -> Result<Arc<Self>, String> {
        check_namespace(&options.namespace)?;
        let zid = session.zid().to_string();
        Ok(Arc::new(Ros2Graph { session, options, zid, next_id: AtomicU64::new(0), nodes: Mutex::new(BTreeMap::new()) }))
    }

    /// Its options.
    pub fn options(&self) -> &Ros2Options {
        &self.options
    }

    fn entity(&self, node: &str, nid: u64, eid: u64, kind: EntityKind, topic: Option<TopicInfo>) -> Entity {
        Entity {
            domain: self.options.domain,
            zid: self.zid.clone(),
            nid,
            eid,
            kind,
            enclave: "/".into(),
            namespace: self.options.namespace.clone(),
            node: node.to_string(),
            topic,
        }
    }

    /// Announces a ROS node (its `NN` token; once per name, a supple name made a ROS
    /// name by [`ros_token`]) and returns its id.
    pub fn node(&self, name: &str) -> Result<u64, String> {
        let name = ros_token(name);
        let mut nodes = self.nodes.lock().map_err(|_| "the ROS 2 graph's nodes are poisoned".to_string())?;
        if let Some((id, _)) = nodes.get(&name) {
            return Ok(*id);
        }
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let key = self.entity(&name, id, id, EntityKind::Node, None).token_key();
        let token =
            self.session.liveliness().declare_token(key.clone()).wait().map_err(|e| format!("cannot declare the token {key}: {e}"))?;
        nodes.insert(name, (id, token));
        Ok(id)
    }

    /// The entity of a publisher or subscription (its node announced, the first time).
    fn endpoint(&self, node: &str, topic: &str, ty: MsgType, kind: EntityKind) -> Result<Entity, String> {
        check_topic(topic)?;
        let nid = self.node(node)?;
        let eid = self.next_id.fetch_add(1, Ordering::Relaxed);
        let info = TopicInfo { name: topic.to_string(), dds_type: ty.dds_name(), hash: ty.type_hash().to_string(), qos: Qos::default() };
        Ok(self.entity(&ros_token(node), nid, eid, kind, Some(info)))
    }

    /// Declares an entity's token: after its Zenoh publisher or subscriber, so that who
    /// sees the token finds it ready.
    fn token(&self, e: &Entity) -> Result<LivelinessToken, String> {
        let key = e.token_key();
        self.session.liveliness().declare_token(key.clone()).wait().map_err(|e| format!("cannot declare the token {key}: {e}"))
    }

    /// A publisher of `topic` for node `node`: its Zenoh publisher on the data key and
    /// its `MP` token (the node's `NN` token too, the first time).
    pub fn publisher(&self, node: &str, topic: &str, ty: MsgType) -> Result<Ros2Publisher, String> {
        let entity = self.endpoint(node, topic, ty, EntityKind::Publisher)?;
        let key = data_key(self.options.domain, topic, ty);
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .encoding(Encoding::APPLICATION_CDR.with_schema(ty.ros_name()))
            .wait()
            .map_err(|e| format!("cannot declare a publisher on {key}: {e}"))?;
        let token = self.token(&entity)?;
        Ok(Ros2Publisher { gid: gid_of(&entity.token_key()), publisher, _token: token, seq: 0, topic: topic.to_string() })
    }

    /// A subscription of node `node` to `topic`: its `MS` token, and a queue of the
    /// samples of that type. A sample is taken when its attachment is rmw_zenoh's and its
    /// key names supple's type hash (or a Humble publisher's `TypeHashNotSupported`);
    /// others are counted in [`Ros2Counters`] and dropped.
    pub fn subscribe(&self, node: &str, topic: &str, ty: MsgType) -> Result<Ros2Subscription, String> {
        let entity = self.endpoint(node, topic, ty, EntityKind::Subscription)?;
        // any hash: a publisher with another one is counted, not silently unheard
        let key = format!("{}/{}/{}/*", self.options.domain, topic.trim_matches('/'), ty.dds_name());
        let counters = Arc::new(Ros2Counters::default());
        let c = counters.clone();
        let (subscriber, queue) = queued_subscriber_with(&self.session, &key, move |sample| {
            let hash = sample.key_expr().as_str().rsplit('/').next().unwrap_or_default();
            if hash != ty.type_hash() && hash != HASH_NOT_SUPPORTED {
                c.wrong_type_hash.fetch_add(1, Ordering::Relaxed);
                return false;
            }
            match sample.attachment().map(|a| Attachment::decode(&a.to_bytes())) {
                Some(Ok(_)) => true,
                _ => {
                    c.bad_attachment.fetch_add(1, Ordering::Relaxed);
                    false
                }
            }
        })
        .map_err(|e| format!("cannot subscribe to {key}: {e}"))?;
        let token = self.token(&entity)?;
        Ok(Ros2Subscription { queue, counters, _subscriber: subscriber, _token: token })
    }
}

/// What a ROS 2 subscription dropped.
#[derive(Debug, Default)]
pub struct Ros2Counters {
    /// Samples without an rmw_zenoh attachment, or with one that does not parse.
    pub bad_attachment: AtomicU64,
    /// Samples whose key names another type hash than supple's for the type.
    pub wrong_type_hash: AtomicU64,
}

/// A ROS 2 subscription: its queue of CDR payloads (a [`Subscription`]) and what it dropped.
pub struct Ros2Subscription {
    queue: Queued,
    counters: Arc<Ros2Counters>,
    _subscriber: Subscriber<()>,
    _token: LivelinessToken,
}

impl Ros2Subscription {
    /// Samples dropped for a bad attachment, and for another type hash.
    pub fn dropped(&self) -> (u64, u64) {
        (self.counters.bad_attachment.load(Ordering::Relaxed), self.counters.wrong_type_hash.load(Ordering::Relaxed))
    }
}

impl Subscription for Ros2Subscription {
    fn take_latest(&mut self, buf: &mut Vec<u8>) -> Result<bool, TransportError> {
        self.queue.take_latest(buf)
    }
    fn take_each(&mut self, most: usize, each: &mut dyn FnMut(&[u8])) -> Result<usize, TransportError> {
        self.queue.take_each(most, each)
    }
    fn overflowed(&self) -> u64 {
        self.queue.overflowed()
    }
}

/// A ROS 2 publisher: each sample gets the next sequence number, the time and its GID.
pub struct Ros2Publisher {
    publisher: Publisher<'static>,
    _token: LivelinessToken,
    gid: [u8; 16],
    seq: i64,
    topic: String,
}

impl Ros2Publisher {
    /// Publishes one CDR payload with its attachment.
    pub fn put(&mut self, payload: &[u8]) -> zenoh::Result<()> {
        self.seq += 1;
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
        let a = Attachment { sequence_number: self.seq, source_timestamp: now, gid: self.gid };
        self.publisher.put(payload).attachment(a.encode()).wait()
    }
    /// Samples published so far (failed puts included).
    pub fn seq(&self) -> i64 {
        self.seq
    }
    /// Its GID.
    pub fn gid(&self) -> [u8; 16] {
        self.gid
    }
    /// Its topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// The outputs a pipeline also publishes as ROS 2 topics, as the runtime's transport:
/// `publish(topic, payload)`; it subscribes to nothing.
pub struct Ros2Mirror {
    publishers: Vec<Ros2Publisher>,
    _graph: Arc<Ros2Graph>,
}

impl Ros2Mirror {
    /// Publishers for each `(node, topic, type)`, announced now.
    pub fn new(graph: Arc<Ros2Graph>, topics: &[(String, String, MsgType)]) -> Result<Self, String> {
        let publishers = topics.iter().map(|(node, topic, ty)| graph.publisher(node, topic, *ty)).collect::<Result<_, _>>()?;
        Ok(Ros2Mirror { publishers, _graph: graph })
    }
}

impl Transport for Ros2Mirror {
    fn publish(&mut self, topic: &str, payload: &[u8]) -> Result<(), TransportError> {
        match self.publishers.iter_mut().find(|p| p.topic == topic) {
            Some(p) => p.put(payload).map_err(|e| TransportError(format!("ROS 2 topic {topic}: {e}"))),
            None => Err(TransportError(format!("ROS 2 topic {topic} has no publisher"))),
        }
    }
    fn subscribe(&mut self, topic: &str) -> Result<Box<dyn Subscription>, TransportError> {
        Err(TransportError(format!("the ROS 2 mirror publishes only; {topic} cannot be subscribed to here")))
    }
}

/// Opens a Zenoh router listening on `listen` (over `config_file`'s settings, if given),
/// multicast scouting off; an error says why (an endpoint in use, say).
pub fn open_router(listen: &[String], config_file: Option<&std::path::Path>) -> Result<zenoh::Session, String> {
    let mut c = match config_file {
        Some(f) => zenoh::Config::from_file(f).map_err(|e| format!("the Zenoh configuration {}: {e}", f.display()))?,
        None => zenoh::Config::default(),
    };
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| format!("Zenoh configuration `{key}` = {value}: {e}"))
    };
    set(&mut c, "mode", "\"router\"".into())?;
    let list = format!("[{}]", listen.iter().map(|e| format!("{e:?}")).collect::<Vec<_>>().join(","));
    set(&mut c, "listen/endpoints", list)?;
    if config_file.is_none() {
        set(&mut c, "scouting/multicast/enabled", "false".into())?;
    }
    zenoh::open(c).wait().map_err(|e| format!("cannot open the Zenoh router on {}: {e}", listen.join(", ")))
}

/// A topic of the ROS 2 graph: its name, type and who publishes and subscribes to it.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct GraphTopic {
    /// `/lwr/tool`.
    pub name: String,
    /// The ROS type names (`geometry_msgs/msg/PoseStamped`), as `ros2 topic list -t` shows.
    pub types: Vec<String>,
    /// Publishers (`namespace/node`).
    pub publishers: Vec<String>,
    /// Subscriptions (`namespace/node`).
    pub subscriptions: Vec<String>,
}

/// The topics of `domain`'s graph, from its liveliness tokens (asked for, and waited for at
/// most `wait`), sorted by name; tokens that do not parse are counted in the second value.
pub fn graph_topics(session: &zenoh::Session, domain: u32, wait: std::time::Duration) -> Result<(Vec<GraphTopic>, usize), String> {
    let key = format!("{ADMIN_SPACE}/{domain}/**");
    let replies = session.liveliness().get(key.clone()).timeout(wait).wait().map_err(|e| format!("cannot ask for {key}: {e}"))?;
    let mut topics: BTreeMap<String, GraphTopic> = BTreeMap::new();
    let mut unreadable = 0;
    let deadline = std::time::Instant::now() + wait + std::time::Duration::from_millis(200);
    while let Ok(Some(r)) = replies.recv_deadline(deadline) {
        let Ok(sample) = r.result() else { continue };
        let Ok(e) = Entity::parse(sample.key_expr().as_str()) else {
            unreadable += 1;
            continue;
        };
        let Some(t) = e.topic else { continue };
        let who = if e.namespace == "/" { format!("/{}", e.node) } else { format!("{}/{}", e.namespace, e.node) };
        let entry = topics.entry(t.name.clone()).or_insert_with(|| GraphTopic {
            name: t.name.clone(),
            types: vec![],
            publishers: vec![],
            subscriptions: vec![],
        });
        let ty = supple_msgs::type_hash::ros_name_of_dds(&t.dds_type).unwrap_or(t.dds_type);
        if !entry.types.contains(&ty) {
            entry.types.push(ty);
        }
        match e.kind {
            EntityKind::Publisher => entry.publishers.push(who),
            EntityKind::Subscription => entry.subscriptions.push(who),
            _ => {}
        }
    }
    Ok((topics.into_values().collect(), unreadable))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_data_key_is_rmw_zenohs() {
        assert_eq!(
            data_key(0, "/lwr/tool", MsgType::PoseStamped),
            "0/lwr/tool/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
    }

    #[test]
    fn an_attachment_is_33_bytes_and_reads_back() {
        let a = Attachment { sequence_number: 7, source_timestamp: 1_765_000_000_123_456_789, gid: [0xab; 16] };
        let b = a.encode();
        assert_eq!(b.len(), 33);
        assert_eq!(&b[..8], &7i64.to_le_bytes());
        assert_eq!(b[16], 0x10);
        assert_eq!(Attachment::decode(&b), Ok(a));
        assert!(Attachment::decode(&b[..32]).unwrap_err().contains("33 bytes; this one is 32"));
        let mut c = b;
        c[16] = 15;
        assert!(Attachment::decode(&c).unwrap_err().contains("0x0f"));
        // supple's own 8-byte sequence attachment is not rmw_zenoh's
        assert!(Attachment::decode(&1u64.to_le_bytes()).is_err());
    }

    #[test]
    fn tokens_write_and_read_every_part() {
        let e = Entity {
            domain: 3,
            zid: "1234567890abcdef1234567890abcdef".into(),
            nid: 0,
            eid: 4,
            kind: EntityKind::Publisher,
            enclave: "/".into(),
            namespace: "/supple".into(),
            node: "lwr".into(),
            topic: Some(TopicInfo {
                name: "/lwr/tool".into(),
                dds_type: MsgType::PoseStamped.dds_name(),
                hash: MsgType::PoseStamped.type_hash().into(),
                qos: Qos::default(),
            }),
        };
        let k = e.token_key();
        assert_eq!(
            k,
            format!(
                "@ros2_lv/3/1234567890abcdef1234567890abcdef/0/4/MP/%/%supple/lwr/%lwr%tool/geometry_msgs::msg::dds_::PoseStamped_/{}/1:2:1,10:9223372036,854775807:9223372036,854775807:1,9223372036,854775807",
                MsgType::PoseStamped.type_hash()
            )
        );
        assert_eq!(Entity::parse(&k), Ok(e));
        let node = Entity::parse("@ros2_lv/0/aa/5/5/NN/%/%/talker").unwrap();
        assert_eq!((node.kind, node.namespace.as_str(), node.node.as_str()), (EntityKind::Node, "/", "talker"));
        for bad in ["@ros2_lv/0/aa/5/5/XX/%/%/talker", "@ros2_lv/x/aa/5/5/NN/%/%/talker", "@ros2_lv/0/aa/5/5/MP/%/%/n/%t", "other/0"] {
            assert!(Entity::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn qos_reads_rmw_zenohs_defaults_and_explicit_values() {
        // rmw_zenoh leaves a value equal to its default empty
        assert_eq!(Qos::decode("::,:,:,:,,").unwrap(), Qos { reliable: true, transient_local: false, depth: 42 });
        assert_eq!(Qos::decode("2:1:,5:,:,:,,").unwrap(), Qos { reliable: false, transient_local: true, depth: 5 });
        assert_eq!(Qos::decode(&Qos { reliable: false, transient_local: true, depth: 0 }.encode()).unwrap().depth, 0);
        for bad in ["1:2", "7:2:1,10:,:,:,,", "1:2:1,x:,:,:,,", "1:2:1:,:,:,,"] {
            assert!(Qos::decode(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn tokens_and_attachments_from_the_network_never_panic() {
        // whatever arrives: cut keys, stray separators, non-ASCII, huge numbers; an error
        // or an entity, never a panic (a small xorshift, so the cases are the same each run)
        let good = Entity {
            domain: 0,
            zid: "ab".into(),
            nid: 1,
            eid: 2,
            kind: EntityKind::Subscription,
            enclave: "/".into(),
            namespace: "/".into(),
            node: "n".into(),
            topic: Some(TopicInfo { name: "/t".into(), dds_type: "p::msg::dds_::T_".into(), hash: "h".into(), qos: Qos::default() }),
        }
        .token_key();
        let alphabet: Vec<char> = "/%:,0123456789aMPNS_é".chars().collect();
        let mut rng = supple_testing::Xorshift::new(0x9e3779b97f4a7c15);
        let mut next = || rng.next();
        for _ in 0..20_000 {
            let mut k: Vec<char> = good.chars().collect();
            for _ in 0..(next() % 4) {
                let at = (next() as usize) % k.len().max(1);
                match next() % 3 {
                    0 if !k.is_empty() => {
                        k.remove(at);
                    }
                    1 => k.insert(at, alphabet[(next() as usize) % alphabet.len()]),
                    _ => k.truncate(at),
                }
            }
            let k: String = k.into_iter().collect();
            // a token that parses writes back a key that parses to the same entity
            if let Ok(e) = Entity::parse(&k) {
                assert_eq!(Entity::parse(&e.token_key()).as_ref(), Ok(&e), "{k}");
            }
            let _ = Qos::decode(k.rsplit('/').next().unwrap_or_default());
            let mut bytes: Vec<u8> = (0..(next() % 40)).map(|_| next() as u8).collect();
            if bytes.len() > 16 && next() % 2 == 0 {
                bytes[16] = 16;
            }
            if let Ok(a) = Attachment::decode(&bytes) {
                assert_eq!(&a.encode()[..], &bytes[..ATTACHMENT_LEN]);
            }
        }
        assert!(Entity::parse(&good).is_ok());
        // found by the round trip above: an empty namespace part read as "", written as `%`
        let empty = good.replacen("/%/%/n/", "/%//n/", 1);
        assert!(Entity::parse(&empty).unwrap_err().contains("part 8 is empty"), "{empty}");
        assert!(Entity::parse(&format!("@ros2_lv/99999999999/ab/1/2/MS/%/%/n/%t/x/h/{}", Qos::default().encode())).is_err());
    }

    #[test]
    fn names_are_checked_and_made_ros_tokens() {
        assert!(check_topic("/lwr/tool").is_ok());
        for bad in ["lwr/tool", "/", "/a//b", "/a/", "/1a", "/a-b"] {
            assert!(check_topic(bad).is_err(), "{bad}");
        }
        assert_eq!(ros_token("load-comp"), "load_comp");
        assert_eq!(ros_token("2nd"), "_2nd");
        assert!(check_namespace("/").is_ok() && check_namespace("/supple").is_ok() && check_namespace("supple").is_err());
    }

    #[test]
    fn the_gid_is_xxh3_128_of_the_token() {
        // XXH3-128 from the reference implementation (Python's xxhash 3.x,
        // `xxh3_128_hexdigest`), over each of its code paths' lengths: 3 bytes, a
        // 183-byte token (129..=240) and 300 bytes (> 240)
        let token = "@ros2_lv/0/1234567890abcdef1234567890abcdef/0/1/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,";
        let long = "x".repeat(300);
        for (input, h) in [
            ("abc", 0x06b05ab6733a618578af5f94892f3950u128),
            (token, 0x354b1edb1a6805005dd1e0d41673a550),
            (long.as_str(), 0x125237ea2ad7bc7aa5d1b4607dc83554),
        ] {
            let mut g = [0u8; 16];
            g[..8].copy_from_slice(&(h as u64).to_le_bytes());
            g[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
            assert_eq!(gid_of(input), g, "{} bytes", input.len());
        }
    }
}
