//! The seam for links between hosts (DESIGN.md, "Transport").
//!
//! In one process a link is a direct read of the producer's slot. A link whose two ends
//! run on different hosts goes through a [`Transport`] instead: the producer's host
//! publishes the CDR payload under the key [`key_for`] gives, the consumer's host
//! subscribes to it and keeps the latest payload. Zenoh implements this trait in its own
//! crate (a later issue), so the runtime never depends on it; [`LoopbackTransport`]
//! implements it in memory, for tests and for running a spread pipeline in one process.

pub use crate::pipeline::Delivery;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// The key expression of an output: `supple/<pipeline>/<node>/<port>`.
pub fn key_for(pipeline: &str, node: &str, port: &str) -> String {
    format!("supple/{pipeline}/{node}/{port}")
}

/// A transport error.
#[derive(Clone, Debug, PartialEq)]
pub struct TransportError(pub String);

impl std::fmt::Display for TransportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TransportError {}

/// The payloads of one subscribed key.
pub trait Subscription: Send {
    /// Copies the newest payload into `buf` if one arrived since the last call (older
    /// ones that arrived since are passed over, as the in-process bus keeps the latest).
    fn take_latest(&mut self, buf: &mut Vec<u8>) -> Result<bool, TransportError>;
    /// Hands the payloads that arrived since the last call to `each`, oldest first, and
    /// returns how many (a host that records a remote port records every sample). At most
    /// `most`, the newest: a flood, or the backlog of a stall, costs a tick a bounded
    /// number of decodes and never holds the newest sample back; the older ones are passed
    /// over, counted in [`Subscription::overflowed`] with what a bounded queue let go. A
    /// transport that keeps only the latest hands that one.
    fn take_each(&mut self, most: usize, each: &mut dyn FnMut(&[u8])) -> Result<usize, TransportError> {
        let mut buf = Vec::new();
        if most > 0 && self.take_latest(&mut buf)? {
            each(&buf);
            return Ok(1);
        }
        Ok(0)
    }
    /// Hands the payloads that arrived since the last call to `accept`, newest first, at
    /// most `tries`, until it takes one; the others are passed over. Returns how many were
    /// handed. (A stream of bad payloads, a peer's flood, does not hide a good one behind
    /// the newest.) A transport that keeps only the latest hands that one, through `buf`.
    fn take_newest(&mut self, buf: &mut Vec<u8>, tries: usize, accept: &mut dyn FnMut(&[u8]) -> bool) -> Result<usize, TransportError> {
        if tries > 0 && self.take_latest(buf)? {
            accept(buf);
            return Ok(1);
        }
        Ok(0)
    }
    /// Payloads that arrived but were passed over: the queue was full, or more arrived
    /// between two takes than [`Subscription::take_each`] takes.
    fn overflowed(&self) -> u64 {
        0
    }
    /// Samples the publisher sent that never arrived (lost on the way, or dropped at its
    /// end), where the transport numbers them.
    fn missed(&self) -> u64 {
        0
    }
    /// Payloads refused before they were queued, for their size.
    fn oversized(&self) -> u64 {
        0
    }
}

/// Publishes and subscribes CDR payloads by key.
pub trait Transport: Send {
    /// Says, before the first `publish`, which message type a key carries and how its
    /// samples cross (a transport that labels its samples, as Zenoh's encoding does,
    /// declares its publisher here).
    fn advertise(&mut self, key: &str, ty: supple_msgs::MsgType, delivery: Delivery) -> Result<(), TransportError> {
        let _ = (key, ty, delivery);
        Ok(())
    }
    /// Publishes a payload (CDR with its encapsulation header).
    fn publish(&mut self, key: &str, payload: &[u8]) -> Result<(), TransportError>;
    /// Subscribes to a key.
    fn subscribe(&mut self, key: &str) -> Result<Box<dyn Subscription>, TransportError>;
}

type Board = Arc<Mutex<BTreeMap<String, (u64, Vec<u8>)>>>;

/// An in-memory transport: every clone shares one board of latest payloads.
#[derive(Clone, Default)]
pub struct LoopbackTransport {
    board: Board,
}

struct LoopbackSubscription {
    board: Board,
    key: String,
    seen: u64,
}

impl Transport for LoopbackTransport {
    fn publish(&mut self, key: &str, payload: &[u8]) -> Result<(), TransportError> {
        let mut b = self.board.lock().map_err(|_| TransportError("loopback board poisoned".into()))?;
        let e = b.entry(key.to_string()).or_insert((0, Vec::new()));
        e.0 += 1;
        e.1.clear();
        e.1.extend_from_slice(payload);
        Ok(())
    }
    fn subscribe(&mut self, key: &str) -> Result<Box<dyn Subscription>, TransportError> {
        Ok(Box::new(LoopbackSubscription { board: self.board.clone(), key: key.into(), seen: 0 }))
    }
}

impl Subscription for LoopbackSubscription {
    fn take_each(&mut self, most: usize, each: &mut dyn FnMut(&[u8])) -> Result<usize, TransportError> {
        // the board keeps the latest only: that one
        let b = self.board.lock().map_err(|_| TransportError("loopback board poisoned".into()))?;
        match b.get(&self.key) {
            Some((n, p)) if *n != self.seen && most > 0 => {
                self.seen = *n;
                each(p);
                Ok(1)
            }
            _ => Ok(0),
        }
    }
    fn take_latest(&mut self, buf: &mut Vec<u8>) -> Result<bool, TransportError> {
        let b = self.board.lock().map_err(|_| TransportError("loopback board poisoned".into()))?;
        match b.get(&self.key) {
            Some((n, p)) if *n != self.seen => {
                self.seen = *n;
                buf.clear();
                buf.extend_from_slice(p);
                Ok(true)
            }
            _ => Ok(false),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use supple_msgs::{Message, WrenchStamped};

    #[test]
    fn loopback_delivers_the_latest_payload() {
        let mut a = LoopbackTransport::default();
        let mut b = a.clone();
        let key = key_for("p", "ft", "wrench");
        assert_eq!(key, "supple/p/ft/wrench");
        let mut sub = b.subscribe(&key).unwrap();
        let mut buf = vec![];
        assert!(!sub.take_latest(&mut buf).unwrap());
        let mut m = WrenchStamped::default();
        m.wrench.force.x = 1.0;
        a.publish(&key, &m.to_cdr()).unwrap();
        m.wrench.force.x = 2.0;
        a.publish(&key, &m.to_cdr()).unwrap();
        assert!(sub.take_latest(&mut buf).unwrap());
        assert_eq!(WrenchStamped::from_cdr(&buf).unwrap().wrench.force.x, 2.0);
        assert!(!sub.take_latest(&mut buf).unwrap());
    }
}
