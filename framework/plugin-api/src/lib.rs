//! What a supple plugin implements.
//!
//! A plugin provides one or more [`Plugin`]s, each with a [`Role`]: a source, processor
//! or sink is a factory of [`Node`]s (declared typed ports; `start`, `step`, `stop`; its
//! parameters handed in as RON and parsed into the node's own serde struct), an
//! estimator is a factory of [`Estimator`]s (per model component: offsets, forces,
//! weights and covariances in, one 3×3 stiffness out).
//!
//! Built-in plugins are handed to the runtime's registry as `Box<dyn Plugin>`. A
//! third-party plugin is a `cdylib` that calls [`export_plugin!`] once: the macro exports
//! one versioned declaration ([`abi::PluginDeclaration`]) through which only C-compatible
//! values cross (numbers, UTF-8 text, CDR bytes), with every panic caught at the
//! boundary. This crate knows nothing of the runtime or of any transport.
#![deny(missing_docs)]

pub mod abi;
mod contract;
mod counts;
mod estimator;
pub mod fs;
mod job;
mod node;
mod params;
mod plugin;
mod ports;
pub mod realtime;
pub mod testing;

pub use contract::{
    check_finite, check_stiffness, symmetric_eigenvalues, ContractError, DEFINITENESS_TOLERANCE, LWR_MAX_TRANSLATIONAL_STIFFNESS,
    SYMMETRY_TOLERANCE,
};
pub use counts::{counters_of, Counts};
pub use estimator::{ComponentData, Estimator, EstimatorError, Motion};
pub use job::{CheckedEstimator, EstimatorFamily, EstimatorSource, Estimators, Job, JobContext, JobInfo, Provenance};
pub use node::{ClockKind, Node, NodeContext, NodeError, Port, StepIo, StepIoBackend};
pub use params::{numbers, DeclaredParams, ParamError, ParamSpec, Params};
pub use plugin::{Plugin, PluginInfo, Ports, Role};
pub use ports::{In, Out};
/// serde, which a plugin's parameter struct derives `Deserialize` from (`#[params]` adds
/// the derive through this path, so a plugin needs no serde dependency of its own).
pub use serde;
pub use supple_derive::params;
pub use supple_msgs as msgs;
