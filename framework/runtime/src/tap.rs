//! The seam for watching a run (a live view): a [`Tap`] is handed every output message
//! a tick writes, after the scheduler's finite check, and the end of every tick. It runs
//! on the scheduler's thread, between steps, so an implementation hands the message on
//! (a copy into a buffer of its own, a bounded queue to a thread) and returns: a viewer
//! must never slow the control loop. `supple-live` implements it over the Foxglove SDK,
//! so the runtime never depends on it.

use supple_msgs::{Msg, MsgType, Time};

/// One output a tap sees: a port of a node that runs in this process, or a link from
/// another host that this process receives.
#[derive(Clone, Debug, PartialEq)]
pub struct TapOutput {
    /// `/node/port`, as in the recordings.
    pub topic: String,
    /// Its message type.
    pub ty: MsgType,
    /// The host that produces it (`None`: the pipeline runs in one process).
    pub host: Option<String>,
}

/// Watches a run ([`crate::RunOptions::tap`]).
pub trait Tap: Send {
    /// Before the first tick: the outputs it will be handed, by index.
    fn start(&mut self, outputs: &[TapOutput]) -> Result<(), String>;
    /// Output `index` was written at `now` (pipeline time).
    fn message(&mut self, index: usize, now: Time, msg: &Msg);
    /// A tick ended at `now`.
    fn end_tick(&mut self, now: Time) {
        let _ = now;
    }
    /// After the last tick: what it counted (for `stats.json`), by name.
    fn stop(&mut self) -> Vec<(String, u64)> {
        vec![]
    }
}
