//! The C ABI: a library plugin runs in a pipeline, a wrong ABI version is refused with
//! both versions named, a panic becomes an error and the runtime lives on.

mod common;
use common::*;
use supple_plugin_api::ComponentData;
use supple_runtime::{run, RunError, RunOptions};

fn pipeline_with(lib: &std::path::Path, nodes: &str, links: &str) -> String {
    format!(
        r#"Pipeline(
    name: "abi",
    clock: Sim(rate_hz: 100, duration_s: 0.5, seed: 1),
    plugins: [{lib:?}],
    nodes: {{
        "gen": (plugin: "signal", params: (shape: Constant, amplitude: [2, 0, 0, 0, 0, 0])),
        {nodes}
    }},
    links: [{links}],
    recordings: [(file: "out.mcap", ports: ["x.out"])],
)"#
    )
}

#[test]
fn a_library_node_sees_the_stop_and_is_waited_for_across_the_abi() {
    let lib = example_library("supple-example-gain");
    let text = pipeline_with(&lib, r#""x": (plugin: "gain", params: (gain: 3.0, fade_steps: 10)),"#, r#""gen.out -> x.in""#);
    let plan = plan_text("abi.ron", &text).unwrap();
    let out = tmpdir("abi-fade");
    // asked to stop before the first tick: the gain fades over 10 steps, then all stop
    let stop = std::sync::atomic::AtomicBool::new(true);
    let mut opts = RunOptions::new(&out);
    opts.stop = Some(&stop);
    let report = run(&plan, opts).unwrap();
    assert!(report.interrupted && report.not_ready_to_stop.is_empty());
    assert_eq!((report.ticks, report.stopping_ticks), (10, 10));
    let rec = supple_recording::read_recording(&out.join("out.mcap")).unwrap();
    let forces = forces_x(&rec, 0);
    let expect: Vec<f64> = (1..=10).map(|k| 6.0 * (1.0 - k as f64 / 10.0)).collect();
    assert_eq!(forces.len(), 10);
    for (f, e) in forces.iter().zip(&expect) {
        assert!((f - e).abs() < 1e-12, "{forces:?}");
    }
}

#[test]
fn library_plugin_runs_in_a_pipeline() {
    let lib = example_library("supple-example-gain");
    let text = pipeline_with(&lib, r#""x": (plugin: "gain", params: (gain: 3.0)),"#, r#""gen.out -> x.in""#);
    let plan = plan_text("abi.ron", &text).unwrap();
    let out = tmpdir("abi-gain");
    let report = run(&plan, RunOptions::new(&out)).unwrap();
    assert_eq!(report.ticks, 50);
    let rec = supple_recording::read_recording(&out.join("out.mcap")).unwrap();
    let forces = forces_x(&rec, 0);
    assert_eq!(forces.len(), 50);
    assert!(forces.iter().all(|&f| f == 6.0), "{forces:?}");
}

#[test]
fn library_estimator_answers() {
    let lib = example_library("supple-example-gain");
    let mut r = registry();
    let names = r.load(&lib).unwrap();
    assert_eq!(names, vec!["gain".to_string(), "isotropic-ls".to_string()]);
    let e = r.get("isotropic-ls").unwrap().plugin.create_estimator(&Default::default()).unwrap();
    let offsets = [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0]];
    let forces = [[5.0, 0.0, 0.0], [0.0, 10.0, 0.0]];
    let k = e.estimate(&ComponentData { offsets: &offsets, forces: &forces, weights: &[1.0, 1.0], covariances: &[[0.0; 9]; 2] }).unwrap();
    assert!((k[0] - 500.0).abs() < 1e-9 && (k[4] - 500.0).abs() < 1e-9 && k[1] == 0.0, "{k:?}");
    let err =
        e.estimate(&ComponentData { offsets: &[[0.0; 3]], forces: &[[1.0; 3]], weights: &[1.0], covariances: &[[0.0; 9]] }).unwrap_err();
    assert!(err.0.contains("not observable"), "{err}");
}

#[test]
fn wrong_abi_version_is_refused_naming_both_versions() {
    let lib = example_library("supple-example-bad-abi");
    let err = registry().load(&lib).expect_err("refused");
    let msg = err.to_string();
    assert!(msg.contains("ABI version 999"), "{msg}");
    let abi = supple_plugin_api::abi::ABI_VERSION;
    assert!(msg.contains(&format!("this supple speaks ABI version {abi}")), "{msg}");
    // the version to build against, which the crate's version follows (0.N.x for ABI N)
    assert!(msg.contains(&format!("rebuild the plugin against supple-plugin-api 0.{abi}.x")), "{msg}");
    let api = supple_plugin_api::abi::API_VERSION;
    let api = std::str::from_utf8(&api[..api.len() - 1]).unwrap();
    assert!(api.starts_with(&format!("0.{abi}.")) && msg.contains(&format!("(its supple-plugin-api is {api})")), "{msg}");
    // through a pipeline file it is a diagnostic at the library's path
    let text = pipeline_with(&lib, "", "");
    let d = plan_text("abi.ron", &text).err().expect("invalid").0;
    assert!(d.iter().any(|d| d.line == 4 && d.message.contains("ABI version 999")), "{d:#?}");
}

#[test]
fn not_a_plugin_library() {
    let err = registry().load(std::path::Path::new("/nonexistent/libnothing.so")).err().unwrap();
    assert_eq!(err.message, "no such file", "{err}");
    let err = registry().load(std::path::Path::new("nothing/libnothing.so")).err().unwrap();
    assert!(err.message.contains("a `--load` path is relative to the working folder, a `plugins:` path to its file's folder"), "{err}");
    // a file that is not a library: the system's reason is kept (libloading says only
    // "dlopen failed" and holds dlerror's text as the error's source)
    let dir = tmpdir("not-a-library");
    let fake = dir.join("libfake.so");
    std::fs::write(&fake, b"not an ELF file").unwrap();
    let err = registry().load(&fake).err().unwrap();
    assert!(err.message.starts_with("cannot be loaded: dlopen failed: "), "{err}");
    assert!(
        err.message.contains("libfake.so") && (err.message.contains("file too short") || err.message.contains("invalid ELF header")),
        "{err}"
    );
}

/// The stiffness contract holds where a library's answer crosses into supple: an
/// asymmetric, indefinite answer, a panic and an error each name the estimator, its
/// library and the component.
#[test]
fn a_library_estimator_is_held_to_the_stiffness_contract() {
    let lib = example_library("supple-example-panicky");
    let mut r = registry();
    r.load(&lib).unwrap();
    let estimators = r.estimators();
    let offsets = [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0]];
    let forces = [[5.0, 0.0, 0.0], [0.0, 10.0, 0.0]];
    let data = ComponentData { offsets: &offsets, forces: &forces, weights: &[1.0, 1.0], covariances: &[[0.0; 9]; 2] };
    let who = format!("estimator `wrong-stiffness` (library {}), component 2: ", lib.display());
    for (params, expect) in [
        ("()", "was refused: it is not symmetric: K[0][1] = 300 but K[1][0] = 0 N/m"),
        ("(stiffness: [-500, 0, 0, 0, 100, 0, 0, 0, 100])", "it is not positive semi-definite: its smallest eigenvalue is -500"),
        ("(panic: true)", "wrong-stiffness was asked to panic"),
        ("(fail: true)", "wrong-stiffness was asked to fail"),
    ] {
        let e = estimators.create("wrong-stiffness", &supple_plugin_api::Params::from_ron(params)).unwrap();
        let err = e.estimate(2, &data).unwrap_err();
        assert!(err.starts_with(&who) && err.contains(expect), "{params}: {err}");
    }
    // a good answer passes, made exactly symmetric, and the estimator says where it is from
    let e = estimators
        .create("wrong-stiffness", &supple_plugin_api::Params::from_ron("(stiffness: [800, 1e-7, 0, 0, 800, 0, 0, 0, 800])"))
        .unwrap();
    let k = e.estimate(0, &data).unwrap();
    assert_eq!(k[1], k[3]);
    let sha = match &e.provenance().source {
        supple_plugin_api::EstimatorSource::Library { path, sha256 } => {
            assert_eq!(path, &lib.display().to_string());
            sha256.clone()
        }
        other => panic!("{other:?}"),
    };
    assert_eq!(sha.len(), 64);
    // and the arm's limit, where the caller knows it
    let e = estimators
        .create("wrong-stiffness", &supple_plugin_api::Params::from_ron("(stiffness: [6000, 0, 0, 0, 800, 0, 0, 0, 800])"))
        .unwrap();
    assert!(e.estimate(0, &data).is_ok());
    let err = e.with_max_eigenvalue(5000.0).estimate(0, &data).unwrap_err();
    assert!(err.contains("its largest eigenvalue, 6000.000 N/m, is above the arm's limit of 5000 N/m"), "{err}");
    // an unknown name lists the known ones and says how a plugin's is loaded
    let err = estimators.create("diagonal-ls", &supple_plugin_api::Params::from_ron("()")).err().unwrap();
    assert!(
        err.contains("no estimator `diagonal-ls`; the estimators are") && err.contains("`wrong-stiffness`") && err.contains("--load LIB"),
        "{err}"
    );
}

#[test]
fn panics_become_errors_and_the_runtime_lives_on() {
    let lib = example_library("supple-example-panicky");
    // in step
    let text = pipeline_with(&lib, r#""x": (plugin: "panicky", params: (after_steps: 3)),"#, r#""gen.out -> x.in""#);
    let plan = plan_text("panic.ron", &text).unwrap();
    let out = tmpdir("abi-panic");
    match run(&plan, RunOptions::new(&out)) {
        Err(RunError::Node { node, phase, tick, message }) => {
            assert_eq!((node.as_str(), phase, tick), ("x", "step", 3));
            assert!(message.contains("plugin panicked in step: panicky panics at tick 3"), "{message}");
        }
        other => panic!("expected a step error, got {other:?}"),
    }
    // the recording of the failed run is still a whole, readable file
    supple_recording::read_recording(&out.join("out.mcap")).unwrap();
    // in create
    let text = pipeline_with(&lib, r#""x": (plugin: "panicky", params: (panic_in_create: true)),"#, r#""gen.out -> x.in""#);
    let plan = plan_text("panic.ron", &text).unwrap();
    match run(&plan, RunOptions::new(&tmpdir("abi-panic-create"))) {
        Err(RunError::Create { node, message }) => {
            assert_eq!(node, "x");
            assert!(message.contains("plugin panicked in create: panicky was asked to panic when made"), "{message}");
        }
        other => panic!("expected a create error, got {other:?}"),
    }
    // and the same process runs a good pipeline afterwards
    let good = pipeline_with(&lib, r#""x": (plugin: "panicky", params: (after_steps: 1000)),"#, r#""gen.out -> x.in""#);
    let report = run(&plan_text("ok.ron", &good).unwrap(), RunOptions::new(&tmpdir("abi-after"))).unwrap();
    assert_eq!(report.ticks, 50);
}
