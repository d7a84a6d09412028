//! OptiTrack Motive: the motion capture of the paper's lab, over NatNet 3.0 to 4.1.
//!
//! - [`frame`]: a frame of data walked in place, the rigid bodies and the times, with
//!   nothing allocated whatever the bytes (the source's path).
//! - [`client`]: the non-blocking NatNet client (handshake, server information, model
//!   definitions, multicast or unicast frames).
//! - [`datagram`]: a saved stream's datagrams read one after another.
//! - [`server`]: a simulated Motive on the wire.
//! - [`calibration`]: the mocap → base transform, and the rigid fit that finds it.
//! - The plugins `optitrack` (the source) and `natnet-server` (the simulator as a node).
//!
//! The `natnet` crate (crates.io) encodes and decodes the messages other than the frame
//! walk: the connect request, the server information, the model definitions, and the
//! frames the simulator sends and the tools print.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod calibration;
pub mod client;
pub mod datagram;
pub mod frame;
mod node;
pub mod server;

pub use node::{server_config, to_base, to_mocap, DataParam, NatNetServerPlugin, OptiTrackPlugin, ServerDataParam};

/// Hands the plugins to a registry.
pub fn register(mut add: impl FnMut(Box<dyn supple_plugin_api::Plugin>)) {
    add(Box::new(OptiTrackPlugin));
    add(Box::new(NatNetServerPlugin));
}
