//! Stepping a node in a unit test, without a runtime: [`TestIo`] holds a node's inputs and
//! outputs for its declared [`Ports`], as the scheduler's bus does for one tick.

use crate::node::{Node, NodeError, StepIo, StepIoBackend};
use crate::plugin::Ports;
use crate::ports::{In, Out};
use supple_msgs::{Message, Msg, Time};

/// The inputs and outputs of one node under test.
pub struct TestIo {
    inputs: Vec<Option<Msg>>,
    fresh: Vec<bool>,
    outputs: Vec<Msg>,
    written: Vec<bool>,
}

impl TestIo {
    /// Empty inputs and default outputs for these ports.
    pub fn new(ports: &Ports) -> Self {
        TestIo {
            inputs: vec![None; ports.inputs.len()],
            fresh: vec![false; ports.inputs.len()],
            outputs: ports.outputs.iter().map(|p| p.ty.default_msg()).collect(),
            written: vec![false; ports.outputs.len()],
        }
    }
    /// Puts a new message on an input: the next step sees it as fresh.
    pub fn give<T: Message>(&mut self, port: In<T>, msg: T) {
        self.inputs[port.index()] = Some(msg.into_msg());
        self.fresh[port.index()] = true;
    }
    /// Steps the node once at tick `tick`, time `now` (the run stopping when `stopping`);
    /// the inputs are no longer fresh afterwards.
    pub fn step(&mut self, node: &mut dyn Node, tick: u64, now: Time, stopping: bool) -> Result<(), NodeError> {
        self.written.iter_mut().for_each(|w| *w = false);
        let mut io = StepIo::new(now, tick, self);
        io.stopping = stopping;
        let r = node.step(&mut io);
        self.fresh.iter_mut().for_each(|f| *f = false);
        r
    }
    /// What the last step wrote on an output (None if it wrote nothing there).
    pub fn written<T: Message>(&self, port: Out<T>) -> Option<&T> {
        self.written[port.index()].then(|| T::from_msg(&self.outputs[port.index()])).flatten()
    }
}

impl StepIoBackend for TestIo {
    fn input(&self, port: usize) -> Option<&Msg> {
        self.inputs.get(port).and_then(|m| m.as_ref())
    }
    fn input_fresh(&self, port: usize) -> bool {
        self.fresh.get(port).copied().unwrap_or(false)
    }
    fn output(&mut self, port: usize) -> Option<&mut Msg> {
        if let Some(w) = self.written.get_mut(port) {
            *w = true;
        }
        self.outputs.get_mut(port)
    }
}
