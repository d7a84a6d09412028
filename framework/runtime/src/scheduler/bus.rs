//! The in-process bus: every output port is a slot holding the latest message and a
//! sequence number; an input reads its producer's slot directly (no copy, no
//! serialisation). A delayed link (`~>`) reads a copy taken at the end of the previous
//! tick. Nothing is allocated per tick: slots are reused (`assign`).
//!
//! The slots of a run are one arena, laid out when the run is made, so that an input is
//! one index and a step looks nothing up: first the empty slot (an unconnected input
//! reads it; it is never written), then the delayed links' copies, then each node's
//! outputs, the nodes in step order. A direct link's producer steps before its consumer
//! (the plan's order is topological), so every slot a node reads lies before its own
//! outputs: a step borrows the arena as what it reads and what it writes, split there.

use super::step_clock::StepClock;
use super::RunError;
use crate::plan::{InputSource, Plan};
use crate::stats::NodeTimer;
use std::time::Duration;
use supple_msgs::{Msg, Time};
use supple_plugin_api::{Node, NodeContext, NodeError, Role, StepIo, StepIoBackend};

pub(super) struct Slot {
    pub(super) msg: Msg,
    /// The run's sequence number given when it was last written; 0 before.
    pub(super) seq: u64,
}

/// The arena's empty slot: what an unconnected input reads.
const EMPTY: usize = 0;

/// A node of another host, in this host's run: its output slots are filled from the
/// transport; it is never started or stepped here.
pub(super) struct Mirror;

impl Node for Mirror {
    fn step(&mut self, _: &mut StepIo<'_>) -> Result<(), NodeError> {
        Ok(())
    }
}

/// Steps a node that has no outputs (a recorder) between two samples of one tick.
pub(super) fn step_recorder(slots: &[Slot], me: &mut RtNode, now: Time, tick: u64, seq: u64) -> Result<(), NodeError> {
    let RtNode { node, first, inputs, seen, .. } = me;
    let mut bus = Bus { before: &slots[..*first], inputs, seen: *seen, outputs: &mut [], written: &mut [], stamp: tick + 1 };
    let r = node.step(&mut StepIo::new(now, tick, &mut bus));
    *seen = seq;
    r
}

/// A node as the run holds it: the node, where its outputs are, what it reads.
pub(super) struct RtNode {
    pub(super) node: Box<dyn Node>,
    /// Its first output's place in the arena (its outputs follow).
    pub(super) first: usize,
    /// The tick (+ 1) at which each output was last written: the current step wrote those
    /// that hold its own, and nothing needs clearing before a step.
    pub(super) written: Vec<u64>,
    /// Each input's slot in the arena (before `first`).
    pub(super) inputs: Vec<usize>,
    /// The run's last sequence number when it last stepped: an input whose slot holds a
    /// later one was written since (a fresh input), with no per-input bookkeeping.
    pub(super) seen: u64,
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
    /// The output's slot.
    source: usize,
    /// The copy's slot (before every node's outputs).
    copy: usize,
    /// The output's sequence number when it was last copied.
    copied: u64,
}

/// One node's view of the bus during its step.
pub(super) struct Bus<'a> {
    /// The arena before the node's outputs: every slot it reads.
    pub(super) before: &'a [Slot],
    pub(super) inputs: &'a [usize],
    pub(super) seen: u64,
    pub(super) outputs: &'a mut [Slot],
    pub(super) written: &'a mut [u64],
    /// This step's mark in `written` (its tick + 1).
    pub(super) stamp: u64,
}

impl StepIoBackend for Bus<'_> {
    #[inline]
    fn input(&self, port: usize) -> Option<&Msg> {
        let s = &self.before[*self.inputs.get(port)?];
        (s.seq != 0).then_some(&s.msg)
    }
    #[inline]
    fn input_fresh(&self, port: usize) -> bool {
        // a slot never written holds 0, never above what the node has seen
        self.inputs.get(port).is_some_and(|&s| self.before[s].seq > self.seen)
    }
    #[inline]
    fn output(&mut self, port: usize) -> Option<&mut Msg> {
        let w = self.written.get_mut(port)?;
        *w = self.stamp;
        self.outputs.get_mut(port).map(|s| &mut s.msg)
    }
}

/// Makes every node of the plan (a mirror for those of another host) and the arena of
/// slots, before any starts, so that a bad file or parameter stops the run here.
pub(super) fn make_nodes(plan: &Plan, local: &[bool], ctxs: &[NodeContext], clock: &StepClock) -> Result<Made, RunError> {
    let empty = |ty: supple_msgs::MsgType| Slot { msg: ty.default_msg(), seq: 0 };
    // the empty slot, then one copy per delayed output read
    let mut slots = vec![empty(supple_msgs::MsgType::WrenchStamped)];
    let mut delayed: Vec<(usize, usize)> = vec![];
    for n in &plan.nodes {
        for s in &n.inputs {
            if let InputSource::Delayed { node, port } = *s {
                if !delayed.contains(&(node, port)) {
                    delayed.push((node, port));
                    slots.push(empty(plan.nodes[node].ports.outputs[port].ty));
                }
            }
        }
    }
    // the outputs, the nodes in step order
    let mut first = vec![0; plan.nodes.len()];
    for &i in &plan.order {
        first[i] = slots.len();
        slots.extend(plan.nodes[i].ports.outputs.iter().map(|p| empty(p.ty)));
    }
    let delays =
        delayed.iter().enumerate().map(|(d, &(node, port))| Delay { source: first[node] + port, copy: 1 + d, copied: 0 }).collect();
    let mut nodes: Vec<RtNode> = Vec::with_capacity(plan.nodes.len());
    for (i, n) in plan.nodes.iter().enumerate() {
        let node: Box<dyn Node> = if local[i] {
            n.plugin.create_node(&n.params, &ctxs[i]).map_err(|e| RunError::Create { node: n.name.clone(), message: e.message })?
        } else {
            Box::new(Mirror)
        };
        let inputs = n
            .inputs
            .iter()
            .map(|s| match *s {
                InputSource::Unconnected => EMPTY,
                InputSource::Direct { node, port } => first[node] + port,
                InputSource::Delayed { node, port } => 1 + delayed.iter().position(|&d| d == (node, port)).expect("listed above"),
            })
            .collect::<Vec<_>>();
        // what the split of the arena at a step relies on (the plan refused every cycle)
        debug_assert!(inputs.iter().all(|&s| s < first[i]), "node `{}` reads a slot after its own", n.name);
        nodes.push(RtNode {
            node,
            first: first[i],
            written: vec![0; n.ports.outputs.len()],
            inputs,
            seen: 0,
            divisor: n.divisor,
            due: 0,
            timer: NodeTimer::new(clock.units_of(Duration::from_nanos((1e9 / n.rate_hz) as u64))),
            is_source: local[i] && n.info.role == Role::Source,
        });
    }
    Ok(Made { nodes, slots, delays })
}

/// A run's nodes with their arena and its delayed copies, as [`make_nodes`] makes them.
pub(super) struct Made {
    pub(super) nodes: Vec<RtNode>,
    pub(super) slots: Vec<Slot>,
    pub(super) delays: Vec<Delay>,
}

/// At the end of a tick: the delayed links' copies of the outputs that changed, each
/// given a new sequence number (so that a consumer that stepped after the write, earlier
/// in this tick, still sees the copy fresh on the next).
pub(super) fn copy_delays(slots: &mut [Slot], delays: &mut [Delay], seq: &mut u64) {
    for d in delays.iter_mut() {
        // the copies lie before every output
        let (copies, outputs) = slots.split_at_mut(d.source);
        let s = &outputs[0];
        if s.seq != d.copied {
            copies[d.copy].msg.assign(&s.msg);
            d.copied = s.seq;
            *seq += 1;
            copies[d.copy].seq = *seq;
        }
    }
}
