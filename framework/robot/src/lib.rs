//! Serial-chain robot models from URDF (urdf-rs) with nalgebra: forward kinematics of
//! any link, the geometric Jacobian, inverse dynamics by recursive Newton–Euler, the
//! joint-space mass matrix by the composite-rigid-body algorithm, forward dynamics, and
//! the joint limits. A [`Robot`] owns its work buffers: no call allocates.
//!
//! Supported: chains of revolute (and continuous) joints, with fixed joints anywhere
//! (fixed links are lumped into the moving body they hang from, so sensor and tool frames
//! cost nothing). Anything else (prismatic, floating, planar joints; branches with moving
//! joints; loops) is refused with an error naming the joint and the file.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod chain;
mod dynamics;

pub use chain::{Body, ChainJoint, Frame, RobotError};
pub use dynamics::{solve_spd, Robot};
