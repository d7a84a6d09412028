//! The `supple` command. The library half holds what the binary and the end-to-end tests
//! share: the registry of built-in plugins and the subcommands.

pub mod commands;
pub mod fit;
pub mod inspect;
pub mod report;
pub mod svg;

use supple_runtime::Registry;

/// Every built-in plugin: the runtime's generic nodes, the TP-GMM policy, the stiffness
/// estimators, the simulated LWR 4+ and the assembly scene.
pub fn builtin_registry() -> Registry {
    let mut r = Registry::with_builtins();
    supple_stiffness::register(|p| r.register_boxed(p));
    supple_tpgmm::register(|p| r.register_boxed(p));
    supple_lwr_sim::register(|p| r.register_boxed(p));
    supple_assembly::register(|p| r.register_boxed(p));
    r.register_job(Box::new(fit::FitJob::new()));
    r.register_job(Box::new(report::ReportJob));
    r
}
