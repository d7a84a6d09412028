//! The links that leave this process: an output that a node of another host reads
//! (published after each step that writes it), an input from another host (the latest
//! payload received, decoded into a slot that mirrors the remote output), outputs mirrored
//! as ROS 2 topics, and the tap a live view watches. Untrusted bytes: a payload that does
//! not decode, or holds a NaN, is refused (counted, logged once), never reaches a node.

use super::bus::{step_recorder, RtNode, Slot};
use super::{HostRun, MirrorRun, RunError};
use crate::plan::{InputSource, Plan};
use crate::tap::{Tap, TapOutput};
use crate::transport::{key_for, Delivery, Subscription};
use supple_msgs::{Msg, Time};

/// The newest payloads of a link tried in a tick for one that is whole and finite (each
/// refused one counted): a peer flooding a key with bad payloads costs a host at most
/// this many decodes a link a tick, and does not hide the good sample behind them.
const NEWEST_TRIES: usize = 16;

/// An output of another host that a node here reads.
pub(super) struct Feed {
    pub(super) node: usize,
    pub(super) port: usize,
    pub(super) key: String,
    pub(super) sub: Box<dyn Subscription>,
    buf: Vec<u8>,
    /// What a payload is decoded into before it is checked and reaches the slot.
    scratch: Msg,
    /// The recorders here that read it: they record every sample that arrived, not only
    /// the latest of each tick.
    recorders: Vec<usize>,
    /// Payloads refused (undecodable, non-finite) or receive errors.
    pub(super) refused: u64,
    /// Payloads delivered into the slot.
    pub(super) delivered: u64,
}

/// The payloads of a recorded link taken in a tick at most, the newest, each decoded,
/// checked and recorded: a flood costs its host at most this many decodes a link a tick,
/// and after a stall the slot holds the newest sample at once, not the backlog's oldest
/// (the older ones passed over, counted; a 7 kHz stream brings 7 a tick).
const EACH_MOST: usize = 256;

/// Why a payload was refused, formatted only when it is logged (once a link): a flood
/// of bad payloads costs a decode each, not a message each.
enum Refusal {
    Undecodable(supple_msgs::CdrError),
    NotFinite,
    Receive(crate::transport::TransportError),
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Undecodable(e) => write!(f, "{e}"),
            Refusal::NotFinite => f.write_str("it holds a NaN or an infinity"),
            Refusal::Receive(e) => write!(f, "cannot receive: {e}"),
        }
    }
}

/// Decodes an untrusted payload into `scratch` and, if whole and finite, into the slot.
fn deliver(ty: supple_msgs::MsgType, payload: &[u8], scratch: &mut Msg, slot: &mut Slot, seq: &mut u64) -> Result<(), Refusal> {
    ty.decode_into(payload, scratch).map_err(Refusal::Undecodable)?;
    if !scratch.all_finite() {
        return Err(Refusal::NotFinite);
    }
    slot.msg.assign(scratch);
    *seq += 1;
    slot.seq = *seq;
    Ok(())
}

/// Everything that crosses out of this process, set up before the first tick.
pub(super) struct Links<'o> {
    pub(super) host: Option<HostRun<'o>>,
    mirror: Option<MirrorRun<'o>>,
    pub(super) tap: Option<&'o mut dyn Tap>,
    pub(super) feeds: Vec<Feed>,
    /// `[node][port]`: the key an output is published under for the other hosts.
    publish: Vec<Vec<Option<String>>>,
    /// `[node][port]`: the name an output is mirrored under.
    mirrored: Vec<Vec<Option<String>>>,
    /// `[node][port]`: the output's index among the tap's.
    tapped: Vec<Vec<Option<usize>>>,
    /// `[node]`: an output of it is tapped, published or mirrored (else a written output
    /// is only checked and numbered).
    handed: Vec<bool>,
    /// The CDR payload being published (its allocation reused).
    encoded: Vec<u8>,
    /// The last sequence number given to a slot written (by a node, from another host,
    /// or a delayed link's copy).
    pub(super) seq: u64,
    publish_failures: u64,
    mirror_failures: u64,
}

impl<'o> Links<'o> {
    /// Subscribes to the links from other hosts, advertises those to them and the
    /// mirrored outputs, and starts the tap.
    pub(super) fn open(
        plan: &Plan,
        local: &[bool],
        host: Option<HostRun<'o>>,
        mirror: Option<MirrorRun<'o>>,
        tap: Option<&'o mut dyn Tap>,
    ) -> Result<Links<'o>, RunError> {
        let mut l = Links {
            host,
            mirror,
            tap,
            feeds: vec![],
            publish: per_output(plan),
            mirrored: per_output(plan),
            tapped: per_output(plan),
            handed: vec![],
            encoded: Vec::with_capacity(1024),
            seq: 0,
            publish_failures: 0,
            mirror_failures: 0,
        };
        l.open_host_links(plan, local)?;
        l.open_mirror(plan, local)?;
        l.start_tap(plan, local)?;
        l.handed = (0..plan.nodes.len())
            .map(|i| {
                (l.tap.is_some() && l.tapped[i].iter().any(Option::is_some))
                    || l.publish[i].iter().any(Option::is_some)
                    || l.mirrored[i].iter().any(Option::is_some)
            })
            .collect();
        Ok(l)
    }

    fn open_host_links(&mut self, plan: &Plan, local: &[bool]) -> Result<(), RunError> {
        let Some(h) = self.host.as_mut() else { return Ok(()) };
        for (i, n) in plan.nodes.iter().enumerate() {
            for s in &n.inputs {
                let (from, port) = match *s {
                    InputSource::Direct { node, port } | InputSource::Delayed { node, port } => (node, port),
                    InputSource::Unconnected => continue,
                };
                let key = key_for(&plan.pipeline.name, &plan.nodes[from].name, &plan.nodes[from].ports.outputs[port].name);
                let ty = plan.nodes[from].ports.outputs[port].ty;
                if local[i] && !local[from] && !self.feeds.iter().any(|f| f.node == from && f.port == port) {
                    let sub = h
                        .transport
                        .subscribe(&key)
                        .map_err(|e| RunError::Output(format!("host `{}`: cannot subscribe to {key}: {e}", h.name)))?;
                    let recorders = recorders_of(plan, local, from, port);
                    self.feeds.push(Feed {
                        node: from,
                        port,
                        key,
                        sub,
                        buf: Vec::with_capacity(1024),
                        scratch: ty.default_msg(),
                        recorders,
                        refused: 0,
                        delivered: 0,
                    });
                } else if !local[i] && local[from] && self.publish[from][port].is_none() {
                    h.transport
                        .advertise(&key, ty, plan.delivery(from, port))
                        .map_err(|e| RunError::Output(format!("host `{}`: cannot publish {key}: {e}", h.name)))?;
                    self.publish[from][port] = Some(key);
                }
            }
        }
        Ok(())
    }

    fn open_mirror(&mut self, plan: &Plan, local: &[bool]) -> Result<(), RunError> {
        let Some(m) = self.mirror.as_mut() else { return Ok(()) };
        for (node, port, name) in &m.outputs {
            if *node < plan.nodes.len() && *port < plan.nodes[*node].ports.outputs.len() && local[*node] {
                m.transport
                    .advertise(name, plan.nodes[*node].ports.outputs[*port].ty, Delivery::Reliable)
                    .map_err(|e| RunError::Output(format!("cannot publish {name}: {e}")))?;
                self.mirrored[*node][*port] = Some(name.clone());
            }
        }
        Ok(())
    }

    /// What a tap sees: every output of this process's nodes, and each link received
    /// from another host, by the index of its place in the list it is started with.
    fn start_tap(&mut self, plan: &Plan, local: &[bool]) -> Result<(), RunError> {
        let Some(t) = self.tap.as_mut() else { return Ok(()) };
        let mut watched = vec![];
        for (i, n) in plan.nodes.iter().enumerate() {
            for (k, o) in n.ports.outputs.iter().enumerate() {
                let received = self.feeds.iter().any(|f| f.node == i && f.port == k);
                if local[i] || received {
                    self.tapped[i][k] = Some(watched.len());
                    watched.push(TapOutput { topic: format!("/{}/{}", n.name, o.name), ty: o.ty, host: n.host.clone() });
                }
            }
        }
        t.start(&watched).map_err(|e| RunError::Output(format!("the live view cannot start: {e}")))
    }

    /// What arrived from the other hosts since the last tick: the latest of each link
    /// into its slot; where a recorder here reads the link, every sample, the recorders
    /// stepped between them. An error is a recorder's that failed.
    pub(super) fn receive(&mut self, plan: &Plan, nodes: &mut [RtNode], slots: &mut [Slot], now: Time, tick: u64) -> Result<(), RunError> {
        let (tapped, mut tap, seq) = (&self.tapped, self.tap.as_deref_mut(), &mut self.seq);
        for f in self.feeds.iter_mut() {
            let ty = plan.nodes[f.node].ports.outputs[f.port].ty;
            let slot = nodes[f.node].first + f.port;
            let Feed { node: from, port, key, sub, buf, scratch, recorders, refused, delivered } = f;
            // the link's first refusal is logged, the rest counted
            let (refused_before, mut why) = (*refused, None);
            let mut taken = |ok: Result<(), Refusal>, slots: &[Slot], tap: &mut Option<&mut (dyn Tap + 'o)>| match ok {
                Ok(()) => {
                    *delivered += 1;
                    if let (Some(t), Some(ix)) = (tap.as_deref_mut(), tapped[*from][*port]) {
                        t.message(ix, now, &slots[slot].msg);
                    }
                    true
                }
                Err(e) => {
                    *refused += 1;
                    why.get_or_insert(e);
                    false
                }
            };
            let got = if recorders.is_empty() {
                // the newest payload that is whole and finite, a few tried at most
                sub.take_newest(buf, NEWEST_TRIES, &mut |payload| {
                    let ok = deliver(ty, payload, scratch, &mut slots[slot], seq);
                    taken(ok, slots, &mut tap)
                })
                .map(|_| ())
            } else {
                let mut pending = false;
                let mut record_failure: Option<RunError> = None;
                let r = sub.take_each(EACH_MOST, &mut |payload| {
                    // the sample before this one was delivered: record it before it goes
                    if pending && record_failure.is_none() {
                        for &r in recorders.iter() {
                            if let Err(e) = step_recorder(slots, &mut nodes[r], now, tick, *seq) {
                                record_failure =
                                    Some(RunError::Node { node: plan.nodes[r].name.clone(), phase: "step", tick, message: e.message });
                            }
                        }
                    }
                    let ok = deliver(ty, payload, scratch, &mut slots[slot], seq);
                    pending |= taken(ok, slots, &mut tap);
                });
                if let Some(e) = record_failure {
                    return Err(e);
                }
                r.map(|_| ())
            };
            if let Err(e) = got {
                *refused += 1;
                why.get_or_insert(Refusal::Receive(e));
            }
            if let (0, Some(why)) = (refused_before, why) {
                tracing::warn!("{key}: a payload was refused ({why}); refusing the next ones silently, counted");
            }
        }
        Ok(())
    }

    /// After node `i`'s step: each output it wrote is checked finite (a NaN or an infinity
    /// stops the run, the node and port named), numbered, and handed to the tap, the other
    /// hosts and the mirror. Returns whether anything was handed on.
    #[inline]
    pub(super) fn hand(
        &mut self,
        plan: &Plan,
        i: usize,
        outputs: &mut [Slot],
        written: &[u64],
        now: Time,
        tick: u64,
    ) -> Result<bool, RunError> {
        let mut sent = false;
        for k in 0..outputs.len() {
            if written[k] != tick + 1 {
                continue;
            }
            if !outputs[k].msg.all_finite() {
                return Err(RunError::NonFinite {
                    node: plan.nodes[i].name.clone(),
                    port: plan.nodes[i].ports.outputs[k].name.clone(),
                    tick,
                });
            }
            self.seq += 1;
            outputs[k].seq = self.seq;
            if !self.handed[i] {
                continue;
            }
            if let (Some(t), Some(ix)) = (self.tap.as_deref_mut(), self.tapped[i][k]) {
                t.message(ix, now, &outputs[k].msg);
                sent = true;
            }
            let to_host = self.publish[i][k].as_ref().zip(self.host.as_mut());
            let to_mirror = self.mirrored[i][k].as_ref().zip(self.mirror.as_mut());
            if to_host.is_some() || to_mirror.is_some() {
                outputs[k].msg.encode_into(&mut self.encoded);
                sent = true;
            }
            if let Some((name, m)) = to_mirror {
                if let Err(e) = m.transport.publish(name, &self.encoded) {
                    self.mirror_failures += 1;
                    if self.mirror_failures == 1 {
                        tracing::warn!("{name}: cannot publish: {e}");
                    }
                }
            }
            if let Some((key, h)) = to_host {
                // a link that cannot be published is counted, not a stop: the hosts that
                // read it see its age grow and go to their safe behaviour
                if let Err(e) = h.transport.publish(key, &self.encoded) {
                    self.publish_failures += 1;
                    if self.publish_failures == 1 {
                        tracing::warn!("{key}: cannot publish: {e}");
                    }
                }
            }
        }
        Ok(sent)
    }
}

/// `[node][port]`, none set: a table with a place for each output of the plan.
fn per_output<T: Clone>(plan: &Plan) -> Vec<Vec<Option<T>>> {
    plan.nodes.iter().map(|n| vec![None; n.ports.outputs.len()]).collect()
}

/// The recorders of this process that read output `port` of node `from`.
fn recorders_of(plan: &Plan, local: &[bool], from: usize, port: usize) -> Vec<usize> {
    (0..plan.nodes.len())
        .filter(|&r| local[r] && plan.nodes[r].info.name == "record" && plan.nodes[r].ports.outputs.is_empty())
        .filter(|&r| {
            plan.nodes[r].inputs.iter().any(|s| {
                matches!(*s, InputSource::Direct { node, port: q } | InputSource::Delayed { node, port: q } if node == from && q == port)
            })
        })
        .collect()
}
