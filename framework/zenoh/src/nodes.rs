//! Two built-in plugins that bring data from outside supple in and out over Zenoh:
//!
//! - `zenoh-source` subscribes to a key expression (any publisher: a Python script, a
//!   device driver, another framework) and outputs, each tick, the latest sample that
//!   arrived, decoded as its declared message type. A payload that does not decode, or
//!   holds a NaN, is refused (counted in `stats.json`, logged once) and never reaches a node.
//! - `zenoh-sink` publishes every fresh message of its input to a key, in supple's wire
//!   format (CDR, the type in the encoding, the sequence number in the attachment).
//!
//! - `ros2-topic` (a source) subscribes to a ROS 2 topic in rmw_zenoh's format (a ROS
//!   camera, a ROS driver's joint states: no bridge between) and outputs the latest
//!   message, as `zenoh-source` does; a sample without rmw_zenoh's attachment, or of
//!   another type hash, is counted and dropped.
//! - `ros2-topic-sink` publishes each fresh message of its input as a ROS 2 topic.
//!
//! All use the process's session ([`Sessions`]): the host's, with `--host`, or one
//! opened from `supple run`'s Zenoh flags; the ROS 2 ones its [`Ros2Graph`].

use crate::ros2::{check_topic, Ros2Graph, Ros2Options, Ros2Publisher, Ros2Subscription};
use crate::{queued_subscriber, Queued, WirePublisher, ZenohOptions};
use serde::Deserialize;
use std::sync::{Arc, Mutex};
use supple_msgs::{Msg, MsgType};
use supple_plugin_api::*;
use supple_runtime::transport::Subscription;

/// The Zenoh session the `zenoh-source` and `zenoh-sink` nodes of this process share:
/// given (a host's), or opened on first use from options.
#[derive(Default)]
pub struct Sessions {
    options: Mutex<ZenohOptions>,
    session: Mutex<Option<zenoh::Session>>,
    ros2_options: Mutex<Ros2Options>,
    ros2: Mutex<Option<Arc<Ros2Graph>>>,
}

impl Sessions {
    /// Sets the ROS 2 domain and namespace the graph is joined with.
    pub fn set_ros2_options(&self, options: Ros2Options) {
        if let Ok(mut o) = self.ros2_options.lock() {
            *o = options;
        }
    }
    /// This process's place in the ROS 2 graph, joined now (over [`Sessions::get`]'s
    /// session) if it was not yet.
    pub fn ros2(&self) -> Result<Arc<Ros2Graph>, String> {
        let mut g = self.ros2.lock().map_err(|_| "the ROS 2 graph cell is poisoned".to_string())?;
        if let Some(g) = g.as_ref() {
            return Ok(g.clone());
        }
        let options = self.ros2_options.lock().map_err(|_| "the ROS 2 options are poisoned".to_string())?.clone();
        let graph = Ros2Graph::new(self.get()?, options)?;
        *g = Some(graph.clone());
        Ok(graph)
    }
    /// Sets the options a session is opened with, if none is given.
    pub fn set_options(&self, options: ZenohOptions) {
        if let Ok(mut o) = self.options.lock() {
            *o = options;
        }
    }
    /// Gives the session to use (a host's transport's).
    pub fn set_session(&self, session: zenoh::Session) {
        if let Ok(mut s) = self.session.lock() {
            *s = Some(session);
        }
    }
    /// The session, opened now if none was given.
    pub fn get(&self) -> Result<zenoh::Session, String> {
        let mut s = self.session.lock().map_err(|_| "the Zenoh session cell is poisoned".to_string())?;
        if let Some(s) = s.as_ref() {
            return Ok(s.clone());
        }
        let options = self.options.lock().map_err(|_| "the Zenoh options are poisoned".to_string())?.clone();
        let opened = crate::open_session(options.config()?, &options).map_err(|e| e.0)?;
        *s = Some(opened.clone());
        Ok(opened)
    }
}

/// Registers `zenoh-source` and `zenoh-sink`, sharing `sessions`.
pub fn register(mut add: impl FnMut(Box<dyn Plugin>), sessions: Arc<Sessions>) {
    add(Box::new(SourcePlugin { sessions: sessions.clone() }));
    add(Box::new(SinkPlugin { sessions: sessions.clone() }));
    add(Box::new(Ros2SourcePlugin { sessions: sessions.clone() }));
    add(Box::new(Ros2SinkPlugin { sessions }));
}

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceParams {
    /// what to subscribe to, such as `lab/ft/**`
    key_expr: String,
    /// the message type the payloads carry (CDR)
    #[serde(rename = "type")]
    #[param(ty = types())]
    ty: MsgType,
}

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SinkParams {
    /// the key to publish to, such as `lab/policy/cmd` (no wildcard)
    key: String,
    /// the message type of its input
    #[serde(rename = "type")]
    #[param(ty = types())]
    ty: MsgType,
}

fn types() -> String {
    MsgType::ALL.iter().map(|t| t.short_name()).collect::<Vec<_>>().join(" | ")
}

fn key_expr(k: &str, wildcards: bool) -> Result<(), ParamError> {
    let ke = zenoh::key_expr::KeyExpr::try_from(k.to_string())
        .map_err(|e| ParamError::new(format!("key `{k}` is not a Zenoh key expression: {e}")))?;
    if !wildcards && ke.as_str().contains('*') {
        return Err(ParamError::new(format!("key `{k}` has a wildcard; a sink publishes to one key, such as `lab/ft/wrench`")));
    }
    Ok(())
}

struct SourcePlugin {
    sessions: Arc<Sessions>,
}

impl Plugin for SourcePlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "zenoh-source".into(),
            role: Role::Source,
            doc: "the latest sample on a Zenoh key expression, decoded as its declared type (data from outside supple)".into(),
            params: SourceParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p: SourceParams = params.parse()?;
        key_expr(&p.key_expr, true)?;
        Ok(Ports { inputs: vec![], outputs: vec![Port::new("out", p.ty, &format!("the latest sample on {}", p.key_expr))] })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p: SourceParams = params.parse()?;
        let session = self.sessions.get().map_err(|e| NodeError::new(format!("{}: {e}", ctx.name)))?;
        let (subscriber, sub) =
            queued_subscriber(&session, &p.key_expr).map_err(|e| NodeError::new(format!("cannot subscribe to {}: {e}", p.key_expr)))?;
        Ok(Box::new(Source { sub, _subscriber: subscriber, intake: Intake::new(format!("zenoh-source {}", p.key_expr), p.ty) }))
    }
}

struct Source {
    sub: Queued,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    intake: Intake,
}

impl Node for Source {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if let Some(m) = self.intake.take(&mut self.sub)? {
            io.output_msg(0)?.assign(m);
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        let mut c = self.intake.counters();
        c.push(("overflowed".into(), self.sub.overflowed()));
        c
    }
}

/// What a source keeps between ticks: the buffer of the latest payload, the scratch
/// message it is decoded into, and what it took and refused.
struct Intake {
    /// `zenoh-source lab/ft/*`, for the log.
    what: String,
    ty: MsgType,
    buf: Vec<u8>,
    scratch: Msg,
    received: u64,
    refused: u64,
}

impl Intake {
    fn new(what: String, ty: MsgType) -> Self {
        Intake { what, ty, buf: Vec::with_capacity(1024), scratch: ty.default_msg(), received: 0, refused: 0 }
    }

    /// The latest payload that arrived since the last tick, decoded and finite; one that
    /// does not decode or holds a NaN is refused (counted, the first logged) and the
    /// tick outputs nothing new.
    fn take(&mut self, sub: &mut dyn Subscription) -> Result<Option<&mut Msg>, NodeError> {
        if !sub.take_latest(&mut self.buf).map_err(|e| NodeError::new(e.0))? {
            return Ok(None);
        }
        let why = match self.ty.decode_into(&self.buf, &mut self.scratch) {
            Ok(()) if self.scratch.all_finite() => {
                self.received += 1;
                return Ok(Some(&mut self.scratch));
            }
            Ok(()) => "it holds a NaN or an infinity".to_string(),
            Err(e) => format!("not a {}: {e}", self.ty),
        };
        self.refused += 1;
        if self.refused == 1 {
            tracing::warn!("{}: a payload was refused ({why}); refusing the next ones silently, counted", self.what);
        }
        Ok(None)
    }

    fn counters(&self) -> Vec<(String, u64)> {
        vec![("received".into(), self.received), ("refused".into(), self.refused)]
    }
}

/// A sink's publisher: supple's wire format or ROS 2's.
trait Put: Send {
    fn put(&mut self, payload: &[u8]) -> zenoh::Result<()>;
    /// Samples published so far (failed puts included).
    fn seq(&self) -> u64;
}

impl Put for WirePublisher {
    fn put(&mut self, payload: &[u8]) -> zenoh::Result<()> {
        WirePublisher::put(self, payload)
    }
    fn seq(&self) -> u64 {
        WirePublisher::seq(self)
    }
}

impl Put for Ros2Publisher {
    fn put(&mut self, payload: &[u8]) -> zenoh::Result<()> {
        Ros2Publisher::put(self, payload)
    }
    fn seq(&self) -> u64 {
        Ros2Publisher::seq(self).max(0) as u64
    }
}

/// A sink: publishes each fresh message of its input; a failed put is counted (the first
/// logged), not a stop.
struct Outlet<P: Put> {
    /// `zenoh-sink lab/policy/cmd`, for the log.
    what: String,
    publisher: P,
    buf: Vec<u8>,
    failed: u64,
}

impl<P: Put> Outlet<P> {
    fn new(what: String, publisher: P) -> Self {
        Outlet { what, publisher, buf: Vec::with_capacity(1024), failed: 0 }
    }
}

impl<P: Put> Node for Outlet<P> {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if !io.is_fresh(0) {
            return Ok(());
        }
        let Some(m) = io.input_msg(0) else { return Ok(()) };
        m.encode_into(&mut self.buf);
        if let Err(e) = self.publisher.put(&self.buf) {
            self.failed += 1;
            if self.failed == 1 {
                tracing::warn!("{}: cannot publish: {e}", self.what);
            }
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        vec![("published".into(), self.publisher.seq() - self.failed), ("failed".into(), self.failed)]
    }
}

struct SinkPlugin {
    sessions: Arc<Sessions>,
}

impl Plugin for SinkPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "zenoh-sink".into(),
            role: Role::Sink,
            doc: "publishes each fresh message of its input to a Zenoh key, in supple's wire format (data to outside supple)".into(),
            params: SinkParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p: SinkParams = params.parse()?;
        key_expr(&p.key, false)?;
        Ok(Ports { inputs: vec![Port::new("in", p.ty, &format!("published to {}", p.key))], outputs: vec![] })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p: SinkParams = params.parse()?;
        let session = self.sessions.get().map_err(|e| NodeError::new(format!("{}: {e}", ctx.name)))?;
        let publisher = WirePublisher::declare(&session, &p.key, p.ty, supple_runtime::transport::Delivery::Reliable)
            .map_err(|e| NodeError::new(format!("cannot publish on {}: {e}", p.key)))?;
        Ok(Box::new(Outlet::new(format!("zenoh-sink {}", p.key), publisher)))
    }
}

/// A `ros2-topic`'s or a `ros2-topic-sink`'s parameters.
#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Ros2Params {
    /// the ROS 2 topic, such as `/ft/wrench` (for a sink, `/supple/cmd`)
    topic: String,
    /// its message type (for a sink, its input's)
    #[serde(rename = "type")]
    #[param(ty = types())]
    ty: MsgType,
}

impl Ros2Params {
    fn read(params: &Params) -> Result<Ros2Params, ParamError> {
        let p: Ros2Params = params.parse()?;
        check_topic(&p.topic).map_err(ParamError::new)?;
        Ok(p)
    }
}

struct Ros2SourcePlugin {
    sessions: Arc<Sessions>,
}

impl Plugin for Ros2SourcePlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "ros2-topic".into(),
            role: Role::Source,
            doc: "the latest message on a ROS 2 topic, in rmw_zenoh's format (a ROS node's data, no bridge between)".into(),
            params: Ros2Params::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = Ros2Params::read(params)?;
        Ok(Ports { inputs: vec![], outputs: vec![Port::new("out", p.ty, &format!("the latest message on ROS 2 topic {}", p.topic))] })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = Ros2Params::read(params)?;
        let graph = self.sessions.ros2().map_err(|e| NodeError::new(format!("{}: {e}", ctx.name)))?;
        let sub = graph.subscribe(&ctx.name, &p.topic, p.ty).map_err(|e| NodeError::new(format!("{}: {e}", ctx.name)))?;
        Ok(Box::new(Ros2Source { sub, intake: Intake::new(format!("ros2-topic {}", p.topic), p.ty), stamped: 0 }))
    }
}

struct Ros2Source {
    sub: Ros2Subscription,
    intake: Intake,
    stamped: u64,
}

impl Node for Ros2Source {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if let Some(m) = self.intake.take(&mut self.sub)? {
            // a ROS message keeps its publisher's stamp (Unix time, as the wall clock's);
            // one left at zero is stamped with its arrival, so that an age check
            // downstream measures something
            if m.header().stamp == supple_msgs::Time::default() {
                m.header_mut().stamp = io.now;
                self.stamped += 1;
            }
            io.output_msg(0)?.assign(m);
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        let (bad_attachment, wrong_type_hash) = self.sub.dropped();
        let mut c = self.intake.counters();
        c.extend([
            ("bad_attachment".into(), bad_attachment),
            ("wrong_type_hash".into(), wrong_type_hash),
            ("stamped_on_arrival".into(), self.stamped),
            ("overflowed".into(), self.sub.overflowed()),
        ]);
        c
    }
}

struct Ros2SinkPlugin {
    sessions: Arc<Sessions>,
}

impl Plugin for Ros2SinkPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "ros2-topic-sink".into(),
            role: Role::Sink,
            doc: "publishes each fresh message of its input as a ROS 2 topic, in rmw_zenoh's format".into(),
            params: Ros2Params::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = Ros2Params::read(params)?;
        Ok(Ports { inputs: vec![Port::new("in", p.ty, &format!("published as ROS 2 topic {}", p.topic))], outputs: vec![] })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = Ros2Params::read(params)?;
        let graph = self.sessions.ros2().map_err(|e| NodeError::new(format!("{}: {e}", ctx.name)))?;
        let publisher = graph.publisher(&ctx.name, &p.topic, p.ty).map_err(|e| NodeError::new(format!("{}: {e}", ctx.name)))?;
        Ok(Box::new(Outlet::new(format!("ros2-topic-sink {}", p.topic), publisher)))
    }
}
