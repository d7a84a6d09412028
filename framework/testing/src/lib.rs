//! What the workspace's tests share (a dev-dependency only):
//!
//! - [`Counting`], a global allocator that counts the allocations each thread makes, for
//!   the tests that a step allocates nothing (`#[global_allocator] static A: Counting =
//!   Counting;`, then [`allocations_on_this_thread`] around the steps). Counted per thread,
//!   so the tests beside one, and a simulator's own threads, do not add to it.
//! - [`Io`], a node's inputs and outputs for stepping it outside the runtime, with which
//!   outputs the last step wrote.
//! - [`Scratch`], a test's scratch folder, removed when the test passes.
//! - [`Xorshift`] and [`fuzz_cases`], for the bounded fuzz loops of the test run.
#![deny(missing_docs)]

mod fuzz;
mod scratch;
pub use fuzz::{fuzz_cases, Xorshift};
pub use scratch::Scratch;

use std::alloc::{GlobalAlloc, Layout, System};
use supple_msgs::Msg;
use supple_plugin_api::StepIoBackend;

thread_local! {
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn count() {
    let _ = MINE.try_with(|c| c.set(c.get() + 1));
}

/// The allocations (and reallocations) this thread has made so far.
pub fn allocations_on_this_thread() -> usize {
    MINE.with(|c| c.get())
}

/// The system allocator, counting per thread.
pub struct Counting;

// SAFETY: every call is handed to the system allocator unchanged; counting touches a
// thread-local cell only (`try_with`: nothing during the thread's teardown).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

/// A node's ports for one test: the inputs it reads (and whether each is fresh), the
/// output slots it writes, and which of them the last step took.
pub struct Io {
    /// The latest message on each input.
    pub inputs: Vec<Option<Msg>>,
    /// Whether each input is fresh this step.
    pub fresh: Vec<bool>,
    /// The output slots.
    pub outputs: Vec<Msg>,
    /// Which outputs were taken since [`Io::clear_written`].
    pub written: Vec<bool>,
}

impl Io {
    /// No inputs; outputs of these types (their default messages).
    pub fn outputs(types: &[supple_msgs::MsgType]) -> Io {
        Io {
            inputs: Vec::new(),
            fresh: Vec::new(),
            outputs: types.iter().map(|t| t.default_msg()).collect(),
            written: vec![false; types.len()],
        }
    }
    /// Forgets which outputs were written (before a step).
    pub fn clear_written(&mut self) {
        self.written.iter_mut().for_each(|w| *w = false);
    }
}

impl StepIoBackend for Io {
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
