//! The supple runtime: reads RON pipelines and staged files, checks them against the
//! plugin registry (plugins handed in, or loaded from shared libraries), and runs them on
//! a sim or wall clock with an in-process bus, per-node timing, and recorder and replay
//! nodes (on `supple-recording`). It knows no plugin crate and no transport library.
//!
//! ```text
//! pipeline::load ──► plan::plan (validation, all errors at once) ──► scheduler::run
//! ```
#![deny(missing_docs)]

pub mod builtin;
pub mod diag;
pub mod loader;
pub mod pipeline;
pub mod plan;
pub mod registry;
pub mod ros_names;
pub mod scheduler;
pub mod sron;
pub mod stages;
pub mod stats;
pub mod tap;
pub mod transport;

pub use diag::{Diagnostic, Diagnostics};
pub use pipeline::{load, Override, Pipeline};
pub use plan::{plan, Plan};
pub use registry::Registry;
pub use scheduler::{run, RunError, RunOptions, RunReport};
