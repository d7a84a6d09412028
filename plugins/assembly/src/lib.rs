//! The collaborative table assembly of Rozo et al. (AAAI 2013), simulated: a robot holds a
//! table while a person (D_L in the paper) screws its four legs in.
//!
//! - [`scene`]: the table (55 × 55 cm, four threads near its corners), the legs, motion
//!   capture at 30 Hz with noise and dropouts, and one randomised episode of the person:
//!   first moving and turning the table by pushing its edge (the compliant phase), then
//!   bringing a leg to its thread and inserting and screwing it (the stiff phase).
//! - the teacher (D_T) of kinesthetic teaching: a virtual spring on the arm with a known,
//!   time-varying stiffness (compliant, then stiff and anisotropic, with smooth
//!   transitions), so every estimate can be compared with the truth.
//! - [`node`]: the `assembly-scene` source and the `load-compensation` processor.
//! - [`report`]: the `assembly-report` job (`report.json`, `report.html`: the paper's
//!   figures and claims beside this run's).
//!
//! **Sign convention** (Eq. 5 reads F as the force of the virtual springs,
//! F = Σ h K (µx − x)): the wrist sensor reads what the tool side pushes on it, the
//! person's wrench plus the table's weight, in the sensor frame. Load compensation turns
//! it into the base frame, removes the weight, and negates it: at rest the arm's spring
//! balances the person, so the spring's force is minus the person's. ξ = [x; F; T] uses
//! that spring wrench. With the person's force instead, every stiffness estimate is
//! negative definite and the SPSD projection (Eq. 6) leaves zero (tested).
#![deny(missing_docs)]

pub mod node;
pub mod report;
pub mod scene;

/// Hands the plugins to a registry.
pub fn register(mut add: impl FnMut(Box<dyn supple_plugin_api::Plugin>)) {
    add(Box::new(node::ScenePlugin));
    add(Box::new(node::LoadCompensationPlugin));
}

/// Hands the jobs (`assembly-report`) to a registry.
pub fn register_jobs(mut add: impl FnMut(Box<dyn supple_plugin_api::Job>)) {
    add(Box::new(report::ReportJob));
}
