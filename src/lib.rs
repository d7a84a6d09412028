//! The `supple` command: the subcommands, and the registration of the built-in plugins
//! and jobs. It knows no paper and no experiment: what those need lives in their plugin
//! crates, which this crate only registers.

pub mod commands;
pub mod lab;
pub mod parts;

pub use parts::{Part, Parts};
use supple_runtime::Registry;

/// The plugins of the `distributed` part (supple-zenoh's nodes), by name: marked as left
/// out in a build without it (a test holds the list to what supple-zenoh registers).
pub const DISTRIBUTED_PLUGINS: [&str; 4] = ["ros2-topic", "ros2-topic-sink", "zenoh-sink", "zenoh-source"];

/// Every built-in plugin and job of this build: the runtime's generic nodes, the Zenoh
/// source and sink (with the `distributed` part), the TP-GMM policy and its fit job, the
/// stiffness estimators, the simulated LWR 4+, the assembly scene and its report job, the
/// devices and their simulators.
pub fn registry() -> Registry {
    registry_of(Parts::BUILT)
}

/// The built-in plugins of `parts` (what this build holds of them): the plugins of a part
/// left out are marked so, with the feature that brings them.
pub fn registry_of(parts: Parts) -> Registry {
    let mut r = Registry::default();
    register_core(&mut r);
    #[cfg(feature = "distributed")]
    if parts.distributed {
        supple_zenoh::nodes::register(|p| r.register_boxed(p), Default::default());
    }
    if !(parts.distributed && Parts::BUILT.distributed) {
        for name in DISTRIBUTED_PLUGINS {
            r.not_built(name, &Part::Distributed.how_to_build());
        }
    }
    r
}

/// [`registry`], its Zenoh nodes using `sessions` (the run's: a host's session, or
/// one opened from the command's Zenoh flags).
#[cfg(feature = "distributed")]
pub fn registry_with(sessions: std::sync::Arc<supple_zenoh::nodes::Sessions>) -> Registry {
    let mut r = Registry::default();
    register_core(&mut r);
    supple_zenoh::nodes::register(|p| r.register_boxed(p), sessions);
    r
}

/// What a front-end that hosts the command adds to every registry it makes: the Python
/// package registers its `py:` estimators (a Python callable as a stiffness estimator)
/// when its `supple.main` runs the command inside Python.
pub type FrontEndRegistration = fn(&mut Registry);

static FRONT_END: std::sync::OnceLock<FrontEndRegistration> = std::sync::OnceLock::new();

/// Sets the front-end's registration, once per process (a second call is ignored and
/// returns false).
pub fn set_front_end_registration(register: FrontEndRegistration) -> bool {
    FRONT_END.set(register).is_ok()
}

/// The `py:` estimators of a command that no Python hosts: the name is refused with how
/// to run it from the Python package, which has the interpreter.
fn register_python_unavailable(r: &mut Registry) {
    let refuse: supple_plugin_api::EstimatorFamily = std::sync::Arc::new(|rest: &str, _: &supple_plugin_api::Params| {
        Err(format!(
            "`py:{rest}` is a Python estimator, which runs where Python runs the command: install the Python \
             package (`pip install ./python`) and run the same command line as `supple` from that environment \
             (or `python -m supple`), or call `supple.fit(..., estimator=function)` in Python"
        ))
    });
    r.register_estimator_family("py:", "MODULE:FUNCTION", refuse);
}

/// Every built-in plugin and job that every build holds.
fn register_core(r: &mut Registry) {
    register_python_unavailable(r);
    supple_runtime::builtin::register(|p| r.register_boxed(p));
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
    if let Some(front_end) = FRONT_END.get() {
        front_end(r);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_build_without_the_distributed_part_names_its_plugins_as_left_out() {
        let r = registry_of(Parts { distributed: false, live: false, lab: false });
        let left: Vec<&str> = r.left_out_all().map(|(n, _)| n).collect();
        assert_eq!(left, DISTRIBUTED_PLUGINS);
        assert!(r.left_out("zenoh-sink").unwrap().contains("--features distributed"), "{:?}", r.left_out("zenoh-sink"));
        let p = supple_runtime::pipeline::parse_str(
            "spread.ron",
            r#"Pipeline(name: "spread", clock: Sim(rate_hz: 100, duration_s: 1.0), nodes: {
                "gen": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
                "out": (plugin: "zenoh-sink", params: (key: "lab/w", type: WrenchStamped)),
            }, links: ["gen.out -> out.in"])"#,
            ".".into(),
            &[],
        )
        .unwrap();
        let mut r = r;
        let d = supple_runtime::plan(p, &mut r).err().expect("not in this build").0.remove(0);
        assert_eq!(d.message, "plugin `zenoh-sink` is not in this build");
        assert!(d.expected.as_deref().unwrap_or("").contains("cargo run --release --features distributed"), "{d}");
    }

    #[cfg(feature = "distributed")]
    #[test]
    fn the_distributed_plugins_named_are_the_ones_supple_zenoh_registers() {
        let mut names = vec![];
        supple_zenoh::nodes::register(|p| names.push(p.info().name), Default::default());
        names.sort();
        assert_eq!(names, DISTRIBUTED_PLUGINS);
        let r = registry();
        assert_eq!(r.left_out_all().count(), 0);
        assert!(DISTRIBUTED_PLUGINS.iter().all(|n| r.get(n).is_some()));
    }
}
