//! A simulated KUKA LWR 4+ under a Cartesian impedance controller, with a wrist
//! force/torque sensor: the robot every supple pipeline can run against.
//!
//! **Controller** (the paper's τ = Jᵀ F + damping + dynamics): at the tool,
//! F = F_cmd + K (x_d − x) − D ẋ for the position and M = K_rot e_R − D_rot ω for the
//! orientation, held at its initial value as in the paper; τ = Jᵀ [F; M] + Nᵀ τ_posture +
//! g(q) (the LWR's passivity-based controller; `compensation: Full` adds C(q, q̇) q̇) and
//! N = I − J⁺J keeps the posture term out of the task. With x_d = x (`setpoint: Current`,
//! the policy's mode) F_cmd carries the learned spring; with `setpoint: Initial` the
//! command's K pulls towards the initial tool position. Zero stiffness is gravity
//! compensation, what kinesthetic teaching needs. Torques beyond the URDF limits are
//! saturated and reported.
//!
//! **Integrator**: semi-implicit Euler at the node's rate with the damping implicit,
//! (M + h D_q) q̇⁺ = M q̇ + h (τ − b + Jᵀ W_ext), q⁺ = q + h q̇⁺, with
//! D_q = Jᵀ diag(D, D_rot) J + d_joint I. The implicit damping is unconditionally stable, whatever D; the explicit
//! stiffness needs h·ω < 2 for the stiffest mode ω = √(λ_max(M⁻¹ Jᵀ K J)): for the LWR's
//! 5000 N/m and 300 N·m/rad at 1 kHz ω·h stays below 0.4. Joint limits stop the joint
//! (position clamped, velocity zeroed), and velocities beyond the URDF limits are clamped.
//!
//! **Sensor**: the wrench that the tool side (payload and whatever pushes on it) applies
//! to the sensor, in the sensor frame, quasi-static: F_s = R_sᵀ (F_ext + m_p g),
//! T_s = R_sᵀ (T_ext + (p_tool − p_s) × F_ext + (c_p − p_s) × m_p g); with Gaussian noise,
//! then quantised to the sensor's resolution (an ATI Mini45 resolves 1/16 N, 1/752 N·m).
#![deny(missing_docs)]

mod node;
mod sim;

pub use node::LwrSimPlugin;
pub use sim::{CartesianCommand, Compensation, FrameCommand, JointCommand, Setpoint, Sim, SimConfig, SimState};

/// Everything a user of the simulation core needs, in one import.
pub mod sim_api {
    pub use crate::sim::{CartesianCommand, Compensation, FrameCommand, JointCommand, Setpoint, Sim, SimConfig, SimState};
}

/// Hands the plugin to a registry.
pub fn register(mut add: impl FnMut(Box<dyn supple_plugin_api::Plugin>)) {
    add(Box::new(LwrSimPlugin));
}
