//! KUKA's Fast Research Interface 1.x, as the KRC of a LWR 4 speaks it: every cycle (1 to
//! 100 ms) the KRC sends a measurement datagram and the remote side answers with a command
//! datagram within the cycle.
//!
//! - [`packet`]: the two datagrams (916 and 376 bytes, little-endian, IEEE f32, 4-byte
//!   aligned), decoded from and encoded into fixed buffers, allocation-free and panic-free
//!   on any bytes.
//! - [`krc`]: a KRC on the wire, running the LWR 4+ physics of `lwr-sim` under its joint
//!   or Cartesian impedance controller, through monitor and command mode.
//! - [`cartesian`]: a full stiffness through FRI's diagonal Cartesian impedance (its
//!   eigenbasis as the commanded frame), and the normalised damping's convention.
//!
//! The layouts are `../shared/PROTOCOLS.md`'s (from KUKA's FRI 1.x documentation and the
//! open `friComm.h` of the FRI SDK, whose structures they follow field for field).
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod cartesian;
pub mod krc;
mod krc_node;
pub mod packet;
mod sink;

pub use krc_node::KrcSimPlugin;
pub use sink::FriPlugin;

/// Hands the plugins to a registry.
pub fn register(mut add: impl FnMut(Box<dyn supple_plugin_api::Plugin>)) {
    add(Box::new(FriPlugin));
    add(Box::new(KrcSimPlugin));
}
