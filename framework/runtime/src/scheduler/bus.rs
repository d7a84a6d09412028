//! The in-process bus: every output port is a slot holding the latest message and a
//! sequence number; an input reads its producer's slot directly (no copy, no
//! serialisation). A delayed link (`~>`) reads a copy taken at the end of the previous
//! tick. Nothing is allocated per tick: slots are reused (`assign`).

use super::step_clock::StepClock;
use super::RunError;
use crate::plan::{InputSource, Plan};
use crate::stats::NodeTimer;
use std::time::Duration;
use supple_msgs::{Msg, Time};
use supple_plugin_api::{Node, NodeContext, NodeError, Role, StepIo, StepIoBackend};

pub(super) struct Slot {
    pub(super) msg: Msg,
    pub(super) seq: u64,
}

/// A node of another host, in this host's run: its output slots are filled from the
/// transport; it is never started or stepped here.
pub(super) struct Mirror;

impl Node for Mirror {
    fn step(&mut self, _: &mut StepIo<'_>) -> Result<(), NodeError> {
        Ok(())
    }
}

/// Updates what node `i` has seen of its inputs (after a step).
pub(super) fn mark_seen(i: usize, before: &[RtNode], after: &[RtNode], delays: &[Delay], wires: &[Wire], seen: &mut [u64]) {
    for k in 0..seen.len() {
        seen[k] = match wires[k] {
            Wire::None => 0,
            Wire::Direct { node, port } => {
                let n = if node < i { &before[node] } else { &after[node - i - 1] };
                n.outputs[port].seq
            }
            Wire::Delayed { buf } => delays[buf].slot.seq,
        };
    }
}

/// Steps a node that has no outputs (a recorder) between two samples of one tick.
pub(super) fn step_recorder(nodes: &mut [RtNode], delays: &[Delay], i: usize, now: Time, tick: u64) -> Result<(), NodeError> {
    let (before, rest) = nodes.split_at_mut(i);
    let (me, after) = rest.split_first_mut().expect("index in range");
    let RtNode { node, outputs, written, seen, wires, .. } = me;
    let mut bus = Bus { me: i, before, after, delays, wires, seen, outputs, written, stamp: tick + 1 };
    let r = node.step(&mut StepIo::new(now, tick, &mut bus));
    mark_seen(i, before, after, delays, wires, seen);
    r
}

#[derive(Clone, Copy)]
pub(super) enum Wire {
    None,
    Direct { node: usize, port: usize },
    Delayed { buf: usize },
}

/// A node as the run holds it: the node, its output slots, what it read of its inputs.
pub(super) struct RtNode {
    pub(super) node: Box<dyn Node>,
    pub(super) outputs: Vec<Slot>,
    /// The tick (+ 1) at which each output was last written: the current step wrote those
    /// that hold its own, and nothing needs clearing before a step.
    pub(super) written: Vec<u64>,
    /// The sequence number of each input when the node last stepped.
    pub(super) seen: Vec<u64>,
    pub(super) wires: Vec<Wire>,
    /// It steps every `divisor` ticks.
    pub(super) divisor: u64,
    /// The tick it steps next.
    pub(super) due: u64,
    pub(super) timer: NodeTimer,
    /// A source of this process (it may end the run by finishing).
    pub(super) is_source: bool,
}

/// The copy of an output taken at the end of a tick, for the delayed links (`~>`) that
/// read it on the next.
pub(super) struct Delay {
    pub(super) node: usize,
    pub(super) port: usize,
    pub(super) slot: Slot,
}

/// One node's view of the bus during its step.
pub(super) struct Bus<'a> {
    pub(super) me: usize,
    pub(super) before: &'a [RtNode],
    pub(super) after: &'a [RtNode],
    pub(super) delays: &'a [Delay],
    pub(super) wires: &'a [Wire],
    pub(super) seen: &'a [u64],
    pub(super) outputs: &'a mut [Slot],
    pub(super) written: &'a mut [u64],
    /// This step's mark in `written` (its tick + 1).
    pub(super) stamp: u64,
}

impl Bus<'_> {
    #[inline]
    fn slot(&self, port: usize) -> Option<&Slot> {
        match *self.wires.get(port)? {
            Wire::None => None,
            Wire::Direct { node, port } => {
                let n = if node < self.me { &self.before[node] } else { &self.after[node - self.me - 1] };
                Some(&n.outputs[port])
            }
            Wire::Delayed { buf } => Some(&self.delays[buf].slot),
        }
    }
}

impl StepIoBackend for Bus<'_> {
    #[inline]
    fn input(&self, port: usize) -> Option<&Msg> {
        self.slot(port).filter(|s| s.seq != 0).map(|s| &s.msg)
    }
    #[inline]
    fn input_fresh(&self, port: usize) -> bool {
        self.slot(port).is_some_and(|s| s.seq != 0 && s.seq != self.seen[port])
    }
    #[inline]
    fn output(&mut self, port: usize) -> Option<&mut Msg> {
        let w = self.written.get_mut(port)?;
        *w = self.stamp;
        self.outputs.get_mut(port).map(|s| &mut s.msg)
    }
}

/// Makes every node of the plan (a mirror for those of another host) with its slots and
/// wires, before any starts, so that a bad file or parameter stops the run here.
pub(super) fn make_nodes(
    plan: &Plan,
    local: &[bool],
    ctxs: &[NodeContext],
    clock: &StepClock,
) -> Result<(Vec<RtNode>, Vec<Delay>), RunError> {
    let mut delays: Vec<Delay> = vec![];
    let mut nodes: Vec<RtNode> = Vec::with_capacity(plan.nodes.len());
    for (i, n) in plan.nodes.iter().enumerate() {
        let node: Box<dyn Node> = if local[i] {
            n.plugin.create_node(&n.params, &ctxs[i]).map_err(|e| RunError::Create { node: n.name.clone(), message: e.message })?
        } else {
            Box::new(Mirror)
        };
        let wires = n
            .inputs
            .iter()
            .map(|s| match *s {
                InputSource::Unconnected => Wire::None,
                InputSource::Direct { node, port } => Wire::Direct { node, port },
                InputSource::Delayed { node, port } => {
                    let buf = match delays.iter().position(|d| d.node == node && d.port == port) {
                        Some(b) => b,
                        None => {
                            let ty = plan.nodes[node].ports.outputs[port].ty;
                            delays.push(Delay { node, port, slot: Slot { msg: ty.default_msg(), seq: 0 } });
                            delays.len() - 1
                        }
                    };
                    Wire::Delayed { buf }
                }
            })
            .collect();
        nodes.push(RtNode {
            node,
            outputs: n.ports.outputs.iter().map(|p| Slot { msg: p.ty.default_msg(), seq: 0 }).collect(),
            written: vec![0; n.ports.outputs.len()],
            seen: vec![0; n.ports.inputs.len()],
            wires,
            divisor: n.divisor,
            due: 0,
            timer: NodeTimer::new(clock.units_of(Duration::from_nanos((1e9 / n.rate_hz) as u64))),
            is_source: local[i] && n.info.role == Role::Source,
        });
    }
    Ok((nodes, delays))
}

/// At the end of a tick: the delayed links' copies of the outputs that changed.
pub(super) fn copy_delays(nodes: &[RtNode], delays: &mut [Delay]) {
    for d in delays.iter_mut() {
        let s = &nodes[d.node].outputs[d.port];
        if s.seq != d.slot.seq {
            d.slot.msg.assign(&s.msg);
            d.slot.seq = s.seq;
        }
    }
}
