//! Two built-in plugins that bring data from outside supple in and out over Zenoh:
//!
//! - `zenoh-source` subscribes to a key expression (any publisher: a Python script, a
//!   device driver, another framework) and outputs, each tick, the latest sample that
//!   arrived, decoded as its declared message type. A payload that does not decode, or
//!   holds a NaN, is refused (counted in `stats.json`, logged once) and never reaches a node.
//! - `zenoh-sink` publishes every fresh message of its input to a key, in supple's wire
//!   format (CDR, the type in the encoding, the sequence number in the attachment).
//!
//! Both use the process's session ([`Sessions`]): the host's, with `--host`, or one
//! opened from `supple run`'s Zenoh flags.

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
}

impl Sessions {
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
    add(Box::new(SinkPlugin { sessions }));
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceParams {
    key_expr: String,
    #[serde(rename = "type")]
    ty: MsgType,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SinkParams {
    key: String,
    #[serde(rename = "type")]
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
            params: vec![
                ParamSpec::required("key_expr", "String", "what to subscribe to, such as `lab/ft/**`"),
                ParamSpec::required("type", &types(), "the message type the payloads carry (CDR)"),
            ],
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
        Ok(Box::new(Source {
            sub,
            _subscriber: subscriber,
            buf: Vec::with_capacity(1024),
            scratch: p.ty.default_msg(),
            p,
            received: 0,
            refused: 0,
        }))
    }
}

struct Source {
    p: SourceParams,
    sub: Queued,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    buf: Vec<u8>,
    scratch: Msg,
    received: u64,
    refused: u64,
}

impl Node for Source {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if !self.sub.take_latest(&mut self.buf).map_err(|e| NodeError::new(e.0))? {
            return Ok(());
        }
        let why = match self.p.ty.decode_into(&self.buf, &mut self.scratch) {
            Ok(()) if self.scratch.all_finite() => {
                io.output_msg(0)?.assign(&self.scratch);
                self.received += 1;
                return Ok(());
            }
            Ok(()) => "it holds a NaN or an infinity".to_string(),
            Err(e) => format!("not a {}: {e}", self.p.ty),
        };
        self.refused += 1;
        if self.refused == 1 {
            tracing::warn!("zenoh-source {}: a payload was refused ({why}); refusing the next ones silently, counted", self.p.key_expr);
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        vec![("received".into(), self.received), ("refused".into(), self.refused), ("overflowed".into(), self.sub.overflowed())]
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
            params: vec![
                ParamSpec::required("key", "String", "the key to publish to, such as `lab/policy/cmd` (no wildcard)"),
                ParamSpec::required("type", &types(), "the message type of its input"),
            ],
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
        let publisher =
            WirePublisher::declare(&session, &p.key, p.ty).map_err(|e| NodeError::new(format!("cannot publish on {}: {e}", p.key)))?;
        Ok(Box::new(Sink { p, publisher, buf: Vec::with_capacity(1024), failed: 0 }))
    }
}

struct Sink {
    p: SinkParams,
    publisher: WirePublisher,
    buf: Vec<u8>,
    failed: u64,
}

impl Node for Sink {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if !io.is_fresh(0) {
            return Ok(());
        }
        let Some(m) = io.input_msg(0) else { return Ok(()) };
        m.encode_into(&mut self.buf);
        if let Err(e) = self.publisher.put(&self.buf) {
            self.failed += 1;
            if self.failed == 1 {
                tracing::warn!("zenoh-sink {}: cannot publish: {e}", self.p.key);
            }
        }
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        vec![("published".into(), self.publisher.seq() - self.failed), ("failed".into(), self.failed)]
    }
}
