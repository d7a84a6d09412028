//! What `supple topic` needs from Zenoh: the hosts alive and what they publish, and the
//! samples on a key expression with their type and sequence number, as they arrive.

use crate::{HostInfo, ZenohOptions};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// One sample as it arrived.
#[derive(Clone, Debug)]
pub struct TapSample {
    /// Its key.
    pub key: String,
    /// The ros2msg type from its encoding's schema (`application/cdr;<type>`), if any.
    pub ty: Option<String>,
    /// The publisher's sequence number from its attachment (supple's 8 bytes, little-endian,
    /// or rmw_zenoh's 33), if any.
    pub seq: Option<u64>,
    /// The payload.
    pub payload: Vec<u8>,
    /// When it arrived here.
    pub arrived: Instant,
}

/// A session for looking at a running deployment.
pub struct Tap {
    session: zenoh::Session,
    subscriber: Option<zenoh::pubsub::Subscriber<()>>,
}

impl Tap {
    /// Opens a session with the same options as a host's.
    pub fn open(options: &ZenohOptions) -> Result<Self, String> {
        let config = options.config()?;
        let session = crate::open_session(config, options).map_err(|e| e.0)?;
        Ok(Tap { session, subscriber: None })
    }

    /// The session.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The hosts alive (by their liveliness tokens) and what each says about itself,
    /// waiting at most `timeout` for the answers. A host alive that does not answer in
    /// time is listed by its key alone, with no nodes.
    pub fn hosts(&self, timeout: Duration) -> Result<Vec<HostInfo>, String> {
        let alive = self
            .session
            .liveliness()
            .get("supple-host/**")
            .timeout(timeout)
            .wait()
            .map_err(|e| format!("cannot ask for the hosts alive: {e}"))?;
        let mut keys: Vec<String> = vec![];
        while let Ok(r) = alive.recv() {
            if let Ok(s) = r.result() {
                keys.push(s.key_expr().as_str().to_string());
            }
        }
        let replies =
            self.session.get("supple-host/**").timeout(timeout).wait().map_err(|e| format!("cannot ask the hosts what they run: {e}"))?;
        let mut infos: Vec<HostInfo> = vec![];
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                if let Ok(info) = serde_json::from_slice::<HostInfo>(&s.payload().to_bytes()) {
                    infos.push(info);
                }
            }
        }
        let mut out = vec![];
        for k in keys {
            let Some((pipeline, host)) = crate::host_of_key(&k).map(|(p, h)| (p.to_string(), h.to_string())) else { continue };
            match infos.iter().position(|i| i.pipeline == pipeline && i.host == host) {
                Some(i) => out.push(infos.swap_remove(i)),
                None => out.push(HostInfo { pipeline, host, pid: 0, nodes: vec![], publishes: vec![], subscribes: vec![] }),
            }
        }
        out.sort_by(|a, b| (&a.pipeline, &a.host).cmp(&(&b.pipeline, &b.host)));
        Ok(out)
    }

    /// Subscribes to a key expression; the samples come through the receiver, every one
    /// that arrives (unbounded: the reader must keep up, as `topic echo` and `hz` do).
    pub fn subscribe(&mut self, key_expr: &str) -> Result<Receiver<TapSample>, String> {
        let (tx, rx) = std::sync::mpsc::channel();
        let sub = self
            .session
            .declare_subscriber(key_expr.to_string())
            .callback(move |s| {
                let encoding = s.encoding().to_string();
                let key = s.key_expr().as_str();
                // supple's samples name their type in the encoding; a ROS 2 sample (rmw_zenoh)
                // in its key's last but one chunk, as DDS writes it
                let ty = encoding.split_once(';').map(|(_, t)| t.to_string()).filter(|t| !t.is_empty()).or_else(|| {
                    let mut chunks = key.rsplit('/');
                    chunks.next();
                    chunks.next().and_then(supple_msgs::type_hash::ros_name_of_dds)
                });
                let seq = s.attachment().and_then(|a| {
                    let b = a.to_bytes();
                    match b.len() {
                        8 => <[u8; 8]>::try_from(b.as_ref()).ok().map(u64::from_le_bytes),
                        _ => crate::ros2::Attachment::decode(&b).ok().and_then(|a| u64::try_from(a.sequence_number).ok()),
                    }
                });
                let _ = tx.send(TapSample {
                    key: key.to_string(),
                    ty,
                    seq,
                    payload: s.payload().to_bytes().into_owned(),
                    arrived: Instant::now(),
                });
            })
            .wait()
            .map_err(|e| format!("cannot subscribe to {key_expr}: {e}"))?;
        self.subscriber = Some(sub);
        Ok(rx)
    }

    /// Publishes one payload with supple's wire format (for tools and tests that stand in
    /// for a host).
    pub fn put(&self, key: &str, ty: supple_msgs::MsgType, payload: &[u8], seq: u64) -> Result<(), String> {
        self.session
            .put(key.to_string(), payload.to_vec())
            .encoding(zenoh::bytes::Encoding::APPLICATION_CDR.with_schema(ty.ros_name()))
            .attachment(seq.to_le_bytes().to_vec())
            .wait()
            .map_err(|e| format!("{key}: {e}"))
    }
}

/// Receives until `deadline`; `None` once it has passed.
pub fn recv_until(rx: &Receiver<TapSample>, deadline: Instant) -> Option<TapSample> {
    let left = deadline.checked_duration_since(Instant::now())?;
    match rx.recv_timeout(left) {
        Ok(s) => Some(s),
        Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => None,
    }
}
