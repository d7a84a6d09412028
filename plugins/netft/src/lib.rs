//! The ATI Net F/T: the force/torque sensor on the paper's arm (an ATI Mini45 at the
//! wrist), over its raw data transfer protocol (RDT, UDP).
//!
//! - [`rdt`]: the codec (requests, 36-byte records), allocation-free and panic-free on
//!   any bytes.
//! - [`calibration`]: counts per unit from the sensor's `netftapi2.xml`.
//! - [`client`]: one sensor's stream, with sequence gaps, status errors and refused
//!   datagrams counted.
//! - [`simulator`]: a sensor on the wire, driven by a pipeline, a recording or a signal.
//! - The plugins `netft` (the source) and `netft-sim` (the simulator as a node).
//!
//! The source's output is the wrist wrench in the sensor frame, what the
//! `load-compensation` processor takes (`pipelines/assembly/sensors.ron`).
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod calibration;
pub mod client;
mod node;
pub mod rdt;
pub mod simulator;

pub use node::{HandOn, NetFtPlugin, NetFtSimPlugin};

/// Hands the plugins to a registry.
pub fn register(mut add: impl FnMut(Box<dyn supple_plugin_api::Plugin>)) {
    add(Box::new(NetFtPlugin));
    add(Box::new(NetFtSimPlugin));
}
