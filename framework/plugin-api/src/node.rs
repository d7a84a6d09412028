//! A node: the unit the scheduler steps (copper-rs style: start, step, stop).

use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;
use supple_msgs::{Message, Msg, MsgType, Time};

/// A typed port of a node.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Port {
    /// The name used in links: `"node.port"`.
    pub name: String,
    /// The message type it carries.
    pub ty: MsgType,
    /// What flows through it.
    pub doc: String,
    /// An input the node can run without (validation does not ask for a link).
    #[serde(default)]
    pub optional: bool,
}

impl Port {
    /// A port.
    pub fn new(name: &str, ty: MsgType, doc: &str) -> Self {
        Port { name: name.into(), ty, doc: doc.into(), optional: false }
    }
    /// An input that may stay unconnected.
    pub fn optional(name: &str, ty: MsgType, doc: &str) -> Self {
        Port { name: name.into(), ty, doc: doc.into(), optional: true }
    }
}

/// Which clock drives the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ClockKind {
    /// Deterministic simulated time, stepped as fast as the machine allows.
    Sim,
    /// Wall time, paced by a timer or by a node that owns the cycle.
    Wall,
}

/// What a node is told when it is made and started.
#[derive(Clone, Debug)]
pub struct NodeContext {
    /// The node's name in the pipeline.
    pub name: String,
    /// A seed for the node's random numbers, derived from the pipeline seed and the name.
    pub seed: u64,
    /// The node's rate, Hz.
    pub rate_hz: f64,
    /// The pipeline's clock.
    pub clock: ClockKind,
    /// The pipeline clock's origin: 0 on the sim clock; on the wall clock, the Unix time
    /// at which the run began, so that the stamps of several hosts (each its own process)
    /// compare. A node whose behaviour follows time since the start (a scene's timeline,
    /// a signal's phase) measures it from here: `now - epoch`.
    pub epoch: Time,
    /// Where the run writes its outputs.
    pub out_dir: PathBuf,
    /// The folder of the pipeline file, against which relative paths in parameters resolve.
    pub base_dir: PathBuf,
}

impl NodeContext {
    /// A context for tests and for using nodes outside a pipeline.
    pub fn for_test(name: &str) -> Self {
        NodeContext {
            name: name.into(),
            seed: 0,
            rate_hz: 1000.0,
            clock: ClockKind::Sim,
            epoch: Time::from_nanos(0),
            out_dir: std::env::temp_dir(),
            base_dir: PathBuf::from("."),
        }
    }
    /// Resolves a path from the parameters against the pipeline's folder.
    pub fn resolve(&self, path: &str) -> PathBuf {
        let p = PathBuf::from(path);
        if p.is_absolute() {
            p
        } else {
            self.base_dir.join(p)
        }
    }
}

/// A failure inside a node (or a plugin), with what happened.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeError {
    /// What went wrong.
    pub message: String,
}

impl NodeError {
    /// An error with a message.
    pub fn new(message: impl Into<String>) -> Self {
        NodeError { message: message.into() }
    }
}

impl std::fmt::Display for NodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for NodeError {}

impl From<String> for NodeError {
    fn from(message: String) -> Self {
        NodeError { message }
    }
}

impl From<&str> for NodeError {
    fn from(message: &str) -> Self {
        NodeError { message: message.into() }
    }
}

impl From<crate::ParamError> for NodeError {
    fn from(e: crate::ParamError) -> Self {
        NodeError { message: e.to_string() }
    }
}

/// How the runtime lends a node its inputs and outputs for one step.
pub trait StepIoBackend {
    /// The latest message on input `port`, if any has arrived.
    fn input(&self, port: usize) -> Option<&Msg>;
    /// True when input `port` got a new message since this node's previous step.
    fn input_fresh(&self, port: usize) -> bool;
    /// The slot of output `port`; taking it publishes what is left in it after the step.
    fn output(&mut self, port: usize) -> Option<&mut Msg>;
}

/// A node's view of one scheduler tick: the time, its inputs and its outputs.
pub struct StepIo<'a> {
    /// The tick's time on the pipeline clock: tick / rate on the sim clock; on the wall
    /// clock, the Unix time at the tick's start (read from a monotonic clock from the
    /// run's [`NodeContext::epoch`] on, so it never steps back). Header stamps carry it.
    pub now: Time,
    /// The tick's index (0 at start).
    pub tick: u64,
    /// The run is stopping (Ctrl-C, SIGTERM, or asked to by its caller): a node that
    /// drives an arm ramps to its safe state now, and says when it is there through
    /// [`Node::ready_to_stop`]. The scheduler keeps stepping every node until all are
    /// ready (or a bound passes), then calls `stop`. A run that ends at its duration does
    /// not go through this.
    pub stopping: bool,
    backend: &'a mut dyn StepIoBackend,
}

impl<'a> StepIo<'a> {
    /// Wraps a backend (the runtime does this).
    pub fn new(now: Time, tick: u64, backend: &'a mut dyn StepIoBackend) -> Self {
        StepIo { now, tick, stopping: false, backend }
    }
    /// The latest message of type `T` on input `port`, if one has arrived.
    pub fn input<T: Message>(&self, port: usize) -> Option<&T> {
        self.backend.input(port).and_then(T::from_msg)
    }
    /// The latest message on input `port`, whatever its type.
    pub fn input_msg(&self, port: usize) -> Option<&Msg> {
        self.backend.input(port)
    }
    /// True when input `port` got a new message since this node last stepped.
    pub fn is_fresh(&self, port: usize) -> bool {
        self.backend.input_fresh(port)
    }
    /// The slot of output `port` as a `T`; what it holds after the step is published.
    /// The slot keeps the previous value, so a node may update only some fields.
    pub fn output<T: Message>(&mut self, port: usize) -> Result<&mut T, NodeError> {
        match self.backend.output(port) {
            Some(m) => {
                let ty = m.msg_type();
                T::from_msg_mut(m).ok_or_else(|| NodeError::new(format!("output port {port} carries {ty}, the node wrote {}", T::TYPE)))
            }
            None => Err(NodeError::new(format!("no output port {port}"))),
        }
    }
    /// The slot of output `port`, whatever its type.
    pub fn output_msg(&mut self, port: usize) -> Result<&mut Msg, NodeError> {
        self.backend.output(port).ok_or_else(|| NodeError::new(format!("no output port {port}")))
    }
    /// The latest message on a declared input ([`ports!`](crate::ports)), if one arrived.
    #[inline]
    pub fn read<T: Message>(&self, port: crate::In<T>) -> Option<&T> {
        self.input(port.index())
    }
    /// True when a declared input got a new message since this node last stepped.
    #[inline]
    pub fn fresh<T: Message>(&self, port: crate::In<T>) -> bool {
        self.is_fresh(port.index())
    }
    /// The slot of a declared output ([`ports!`](crate::ports)); what it holds after the
    /// step is published.
    #[inline]
    pub fn write<T: Message>(&mut self, port: crate::Out<T>) -> Result<&mut T, NodeError> {
        self.output(port.index())
    }
    /// Copies `msg` into output `port` (reusing the slot's allocations) and publishes it.
    pub fn publish<T: Message>(&mut self, port: usize, msg: &T) -> Result<(), NodeError> {
        self.output::<T>(port)?.clone_from(msg);
        Ok(())
    }
}

/// A node of a pipeline: made by its plugin from its parameters, then started, stepped
/// at its rate and stopped by the scheduler.
pub trait Node: Send {
    /// Called once before the first step (open devices and files here).
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        let _ = ctx;
        Ok(())
    }
    /// One step: read inputs, write outputs. On the control path this must not allocate.
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError>;
    /// Called once after the last step, also after an error (flush and close here).
    fn stop(&mut self) -> Result<(), NodeError> {
        Ok(())
    }
    /// For a node that owns the cycle (a wall clock "driven by" it): blocks until its
    /// device starts the next cycle. `Ok(false)` on timeout, an error when it cannot.
    fn wait_cycle(&mut self, timeout: Duration) -> Result<bool, NodeError> {
        let _ = timeout;
        Err(NodeError::new("this node cannot drive the clock"))
    }
    /// While the run is stopping ([`StepIo::stopping`]): true once this node is in the
    /// state it may be left in (an arm at its safe stiffness). Most nodes are at once.
    fn ready_to_stop(&self) -> bool {
        true
    }
    /// Counters for the run's statistics (`stats.json`), asked once after `stop`: for
    /// example the messages a recorder dropped.
    fn counters(&self) -> Vec<(String, u64)> {
        Vec::new()
    }
    /// True once a source has nothing more to produce (a replay at its end); the
    /// scheduler ends a run (before its duration, or without one) when every source that
    /// can end is done.
    fn finished(&self) -> bool {
        false
    }
    /// A live source: a device that produces as long as it runs (a motion-capture system,
    /// a force sensor) and so never finishes. It does not hold a run open: a run that also
    /// has a source with an end (a replay, a scene's episode) ends when those are done.
    fn live(&self) -> bool {
        false
    }
}
