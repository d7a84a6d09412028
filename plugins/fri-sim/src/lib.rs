//! A simulated KUKA KRC on FRI 1.x, so that the `fri` sink and the lab's pipelines run on
//! one machine without the arm: [`krc`] runs `lwr-sim`'s LWR 4+ physics under the KRC's
//! joint or Cartesian impedance controller, through monitor and command mode, and
//! `krc-sim` is its node. Apart from `supple-fri` so that the real arm's driver builds
//! without the simulator.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod krc;
mod krc_node;

pub use krc_node::KrcSimPlugin;

/// Hands the plugin to a registry.
pub fn register(mut add: impl FnMut(Box<dyn supple_plugin_api::Plugin>)) {
    add(Box::new(KrcSimPlugin));
}
