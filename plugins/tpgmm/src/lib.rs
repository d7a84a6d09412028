//! Task-parameterized Gaussian mixture models (Rozo, Calinon, Caldwell, Jiménez, Torras,
//! "Learning Collaborative Impedance-based Robot Behaviors", AAAI 2013), usable as a
//! plain library (like pbdlib) and as supple plugins.
//!
//! - [`data`]: demonstrations ξ_n with P frames {A_n,j, b_n,j}; CSV reading.
//! - [`em`]: EM (Eqs. 2-3), task-parameterized k-means and time-based initialisations, BIC.
//! - [`gauss`]: the Gaussian product of Eq. (1) and the activations of Eq. (2) for one step.
//! - [`policy`]: the impedance policy (Table 1, step 4) that allocates nothing per step.
//! - [`model`]: the model and its RON file.
//! - [`fit_job`]: fitting from recorded demonstrations, for `supple fit` and the
//!   `tpgmm-fit` stage.
#![deny(missing_docs)]
// The numeric loops index several arrays at once by the equations' subscripts (i
// components, j frames, r and c rows and columns); an iterator over one of them would
// hide the others.
#![allow(clippy::needless_range_loop)]

pub mod data;
pub mod em;
mod em_state;
pub mod fit_job;
pub mod gauss;
pub mod gmr;
mod gmr_node;
mod init;
mod kernels;
pub mod linalg;
mod local;
pub mod model;
pub mod node;
pub mod policy;
pub mod spd3;
pub mod stiffness;

pub use data::{read_csv, TaskData};
pub use em::{fit, select_by_bic, select_by_cv, CvScore, CvSelection, Fit, FitOptions, Init, StopSignal};
pub use model::{StiffnessSet, TpGmm};
pub use policy::{Policy, PolicyConfig};

use supple_plugin_api::{Job, Plugin};

/// Hands this crate's plugins (the policy node) to a registry.
pub fn register(mut add: impl FnMut(Box<dyn Plugin>)) {
    add(Box::new(node::PolicyPlugin));
    add(Box::new(gmr_node::GmrPlugin));
}

/// Hands this crate's jobs (`tpgmm-fit`) to a registry.
pub fn register_jobs(mut add: impl FnMut(Box<dyn Job>)) {
    add(Box::new(fit_job::FitJob::new()));
}
