//! The `supple` command: the subcommands, and the registration of the built-in plugins
//! and jobs. It knows no paper and no experiment: what those need lives in their plugin
//! crates, which this crate only registers.

pub mod commands;

use supple_runtime::Registry;

/// Every built-in plugin and job: the runtime's generic nodes, the Zenoh source and sink,
/// the TP-GMM policy and its fit job, the stiffness estimators, the simulated LWR 4+, the
/// assembly scene and its report job.
pub fn registry() -> Registry {
    registry_with(Default::default())
}

/// [`registry`], its Zenoh nodes using `sessions` (the run's: a host's session, or
/// one opened from the command's Zenoh flags).
pub fn registry_with(sessions: std::sync::Arc<supple_zenoh::nodes::Sessions>) -> Registry {
    let mut r = Registry::default();
    supple_runtime::builtin::register(|p| r.register_boxed(p));
    supple_zenoh::nodes::register(|p| r.register_boxed(p), sessions);
    supple_stiffness::register(|p| r.register_boxed(p));
    supple_tpgmm::register(|p| r.register_boxed(p));
    supple_tpgmm::register_jobs(|j| r.register_job(j));
    supple_lwr_sim::register(|p| r.register_boxed(p));
    supple_assembly::register(|p| r.register_boxed(p));
    supple_assembly::register_jobs(|j| r.register_job(j));
    supple_optitrack::register(|p| r.register_boxed(p));
    supple_scene_view::register(|p| r.register_boxed(p));
    supple_netft::register(|p| r.register_boxed(p));
    supple_fri::register(|p| r.register_boxed(p));
    supple_fri_sim::register(|p| r.register_boxed(p));
    r
}
