//! KUKA's Fast Research Interface 1.x, as the KRC of a LWR 4 speaks it: every cycle (1 to
//! 100 ms) the KRC sends a measurement datagram and the remote side answers with a command
//! datagram within the cycle.
//!
//! - [`packet`]: the two datagrams (916 and 376 bytes, little-endian, IEEE f32, 4-byte
//!   aligned), decoded from and encoded into fixed buffers, allocation-free and panic-free
//!   on any bytes.
//! - the `fri` sink: the remote side, answering every measurement with the paper's law.
//! - [`cartesian`]: a full stiffness through FRI's diagonal Cartesian impedance (its
//!   eigenbasis as the commanded frame), and the normalised damping's convention.
//!
//! The layouts are `../shared/PROTOCOLS.md`'s (from KUKA's FRI 1.x documentation and the
//! open `friComm.h` of the FRI SDK, whose structures they follow field for field).
//!
//! The simulated KRC is the `supple-fri-sim` crate's, so this driver builds without it.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod cartesian;
pub mod packet;
mod sink;

pub use sink::FriPlugin;

/// Hands the plugin to a registry.
pub fn register(mut add: impl FnMut(Box<dyn supple_plugin_api::Plugin>)) {
    add(Box::new(FriPlugin));
}
