//! End-to-end tests of the `supple` command: exit codes, diagnostics on stderr, outputs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn supple(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_supple")).args(args).current_dir(root()).output().expect("run supple")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("supple-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn run_the_example_pipeline() {
    let out = tmp("run");
    let o = supple(&["run", "pipelines/signals.ron", "--out", out.to_str().unwrap(), "--set", "clock.duration_s=1.0"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains(&format!("outputs in {}", out.display())));
    assert!(text(&o.stderr).contains("exec p50"), "the statistics table is printed");
    assert!(out.join("signals.mcap").exists());
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["ticks"], 1000);
    // and the recording reads back
    let o = supple(&["replay", out.join("signals.mcap").to_str().unwrap(), "--summary"]);
    assert_eq!(o.status.code(), Some(0));
    assert!(text(&o.stdout).contains("/push/out"), "{}", text(&o.stdout));
    assert!(text(&o.stdout).contains("1000 messages"), "{}", text(&o.stdout));
}

#[test]
fn invalid_pipeline_exits_2_with_diagnostics() {
    let o = supple(&["validate", "framework/runtime/tests/bad/many.ron"]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("many.ron:7:23: unknown plugin `nope`"), "{e}");
    assert!(e.contains("4 errors found"), "{e}");
    let o = supple(&["run", "framework/runtime/tests/bad/cycle.ron"]);
    assert_eq!(o.status.code(), Some(2));
    let o = supple(&["validate", "pipelines/does-not-exist.ron"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("cannot read the pipeline file"));
    let o = supple(&["run", "pipelines/signals.ron", "--set", "push"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("expected node.param=value"));
    let o = supple(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn failure_while_running_exits_1() {
    let dir = tmp("fail");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("replay.ron");
    std::fs::write(
        &file,
        r#"Pipeline(name: "r", clock: Sim(rate_hz: 10, duration_s: 1.0),
            nodes: { "p": (plugin: "replay", params: (file: "missing.mcap", outputs: [(port: "w", ty: WrenchStamped, topic: "/w")])) })"#,
    )
    .unwrap();
    let o = supple(&["run", file.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("node `p` cannot be made"), "{}", text(&o.stderr));
}

#[test]
fn validate_and_graph() {
    let o = supple(&["validate", "pipelines/signals.ron"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("is valid"));
    let o = supple(&["graph", "pipelines/signals.ron"]);
    let g = text(&o.stdout);
    assert!(g.starts_with("digraph \"signals\""), "{g}");
    assert!(g.contains("push -> show"), "{g}");
    let o = supple(&["graph", "pipelines/signals.ron", "--format", "mermaid"]);
    assert!(text(&o.stdout).starts_with("flowchart LR"));
}

#[test]
fn plugins_lists_built_ins_and_libraries() {
    let o = supple(&["plugins", "--json"]);
    assert_eq!(o.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let names: Vec<&str> = v.as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    for n in ["signal", "printer", "record", "replay"] {
        assert!(names.contains(&n), "{names:?}");
    }
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_supple"));
    let lib = exe.parent().unwrap().join("libsupple_example_gain.so");
    if lib.exists() {
        let o = supple(&["plugins", "--load", lib.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
        let t = text(&o.stdout);
        assert!(t.contains("gain  [processor]") && t.contains("isotropic-ls  [estimator]"), "{t}");
        assert!(t.contains(&lib.display().to_string()), "origin shown: {t}");
    } else {
        eprintln!("skipping the library part: {} is not built (cargo test --workspace builds it)", lib.display());
    }
    let bad = exe.parent().unwrap().join("libsupple_example_bad_abi.so");
    if bad.exists() {
        let o = supple(&["plugins", "--load", bad.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2));
        assert!(text(&o.stderr).contains("ABI version 999"), "{}", text(&o.stderr));
    }
}
