//! End-to-end tests of the `supple` command: exit codes, diagnostics on stderr, outputs.

mod support;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use supple_testing::Scratch;
use support::{root, write_demo};

fn supple(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_supple")).args(args).current_dir(root()).output().expect("run supple")
}

fn tmp(name: &str) -> Scratch {
    Scratch::new("cli", name)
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

/// `--summary-every S`: a line of the run's late ticks and overruns every S s of its time;
/// a period that is not a number above 0 is refused before the run.
#[test]
fn summary_every_logs_the_run_s_health_and_refuses_a_bad_period() {
    let out = tmp("summary");
    let o = supple(&[
        "run",
        "pipelines/signals.ron",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "clock.duration_s=1.0",
        "--summary-every",
        "0.25",
        "-v",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let lines: Vec<String> = text(&o.stderr).lines().filter(|l| l.contains("run at ")).map(String::from).collect();
    assert_eq!(lines.len(), 4, "{lines:?}");
    for (line, t) in lines.iter().zip(["0.2", "0.5", "0.8", "1.0"]) {
        assert!(line.contains(&format!("run at {t} s: ")) && line.contains("late ticks and"), "{line}");
    }
    for bad in ["0", "-1", "nan", "inf"] {
        let flag = format!("--summary-every={bad}");
        let o = supple(&["run", "pipelines/signals.ron", "--out", out.to_str().unwrap(), &flag]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains("--summary-every") && text(&o.stderr).contains("expected a period above 0"),
            "{}",
            text(&o.stderr)
        );
    }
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
fn set_clock_replaces_the_whole_clock() {
    let o = supple(&["validate", "pipelines/signals.ron", "--set", "clock=Wall(rate_hz: 500, duration_s: Some(1.0))"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("clock 500 Hz"), "{}", text(&o.stdout));
    // what replaces it is checked as the file's own clock would be, at its place
    let o = supple(&["validate", "pipelines/signals.ron", "--set", "clock=Wall(rate_hz: 0)"]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("signals.ron (with --set)") && e.contains("rate_hz"), "{e}");
    let o = supple(&["validate", "pipelines/signals.ron", "--set", "clock=Wall(rate_hz: "]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("is not RON"), "{}", text(&o.stderr));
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
    // a spread pipeline: validate says what each host runs and what crosses
    let o = supple(&["validate", "pipelines/distributed/reproduce.ron"]);
    let v = text(&o.stdout);
    // each key with its delivery: best effort into a node, reliable where only recorded
    let effort = "best effort: a lost sample is not resent";
    assert!(
        v.contains(&format!("  host sensing: scene\n    publishes  supple/reproduce_distributed/scene/partner (WrenchStamped, {effort})")),
        "{v}"
    );
    assert!(
        v.contains("  host control: load, policy\n")
            && v.contains(&format!("    subscribes supple/reproduce_distributed/policy/cmd (Impedance, {effort})")),
        "{v}"
    );
    assert!(
        v.contains("    publishes  supple/reproduce_distributed/scene/truth (Impedance, reliable: each sample, resent when lost)"),
        "{v}"
    );
    // and graph draws hosts as clusters, the links between them bold with their key
    let o = supple(&["graph", "pipelines/distributed/reproduce.ron"]);
    let g = text(&o.stdout);
    assert!(g.contains("subgraph cluster_robot {\n    label=\"host robot\";\n    lwr ["), "{g}");
    assert!(
        g.contains("lwr -> policy [label=\"tool → pose (PoseStamped) over supple/reproduce_distributed/lwr/tool\", style=bold]"),
        "{g}"
    );
    assert!(g.contains("load -> policy [label=\"spring → wrench (WrenchStamped)\"]"), "{g}");
    let o = supple(&["graph", "pipelines/distributed/reproduce.ron", "--format", "mermaid"]);
    let g = text(&o.stdout);
    assert!(g.contains("subgraph host_sensing[\"host sensing\"]") && g.contains("lwr ==>"), "{g}");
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
    // the example libraries are dev-dependencies: cargo built their cdylibs beside this test
    let deps = std::env::current_exe().unwrap().parent().unwrap().to_path_buf();
    let lib = deps.join("libsupple_example_gain.so");
    let o = supple(&["plugins", "--load", lib.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let t = text(&o.stdout);
    assert!(t.contains("gain  [processor]") && t.contains("isotropic-ls  [estimator]"), "{t}");
    assert!(t.contains(&lib.display().to_string()), "origin shown: {t}");
    let bad = deps.join("libsupple_example_bad_abi.so");
    let o = supple(&["plugins", "--load", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("ABI version 999"), "{}", text(&o.stderr));
}

#[test]
fn fit_csv_demonstrations_with_an_estimator() {
    let dir = tmp("fit");
    std::fs::create_dir_all(dir.join("demos")).unwrap();
    for m in 0..4 {
        write_demo(&dir.join(format!("demos/demo{m}.csv")), m + 1, 150, 800.0);
    }
    let model = dir.join("model.ron");
    let o = supple(&[
        "fit",
        "--demos",
        dir.join("demos").to_str().unwrap(),
        "--components",
        "1..2",
        "--frames",
        "2",
        "--estimator",
        "wls-higham",
        "--out",
        model.to_str().unwrap(),
        "--json",
        dir.join("model.json").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let last = out.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    for key in
        ["components", "frames", "dim", "points", "iterations", "avg_log_likelihood", "bic", "em_seconds", "stiffness", "stiffness_trace"]
    {
        assert!(!v[key].is_null(), "{key} missing in {last}");
    }
    assert_eq!(v["dim"], 9);
    assert_eq!(v["frames"], 2);
    assert_eq!(v["points"], 600);
    let k = v["components"].as_u64().unwrap() as usize;
    assert_eq!(v["stiffness"].as_array().unwrap().len(), k);
    assert_eq!(v["stiffness"][0].as_array().unwrap().len(), 3);
    // one spring of 800 N/m in every demonstration: the trace is near 2400 N/m
    let tr = v["stiffness_trace"][0].as_f64().unwrap();
    assert!((tr - 2400.0).abs() < 240.0, "trace {tr}");
    assert!(model.exists() && dir.join("model.json").exists());
    // the model is a policy's input: it loads back
    supple_tpgmm::TpGmm::load(&model).unwrap();
}

/// `supple fit` hands the joint impedance estimator the demonstrations' motion: on a
/// static spring of 800 N/m (no damping, no inertia in the data) it finds the spring.
#[test]
fn fit_with_the_impedance_estimator() {
    let dir = tmp("fit-impedance");
    std::fs::create_dir_all(dir.join("demos")).unwrap();
    for m in 0..3 {
        write_demo(&dir.join(format!("demos/demo{m}.csv")), m + 11, 150, 800.0);
    }
    let model = dir.join("model.ron");
    let (demos, out) = (dir.join("demos"), model.to_str().unwrap().to_string());
    let args = ["fit", "--demos", demos.to_str().unwrap(), "--components", "1", "--frames", "2", "--estimator", "impedance", "--out", &out];
    let o = supple(&args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(text(&o.stdout).lines().last().unwrap()).unwrap();
    let tr = v["stiffness_trace"][0].as_f64().unwrap();
    assert!((tr / 2400.0 - 1.0).abs() < 0.05, "trace {tr}");
    assert_eq!(supple_tpgmm::TpGmm::load(&model).unwrap().stiffness.unwrap().estimator, "impedance");
}

#[test]
fn fit_with_the_convex_estimator_and_its_bounds() {
    let dir = tmp("fit-sdp");
    std::fs::create_dir_all(dir.join("demos")).unwrap();
    for m in 0..3 {
        write_demo(&dir.join(format!("demos/demo{m}.csv")), m + 11, 150, 800.0);
    }
    let fit = |params: &str, out: &str| {
        let model = dir.join(out);
        let o = supple(&[
            "fit",
            "--demos",
            dir.join("demos").to_str().unwrap(),
            "--components",
            "1",
            "--frames",
            "2",
            "--estimator",
            "sdp",
            "--estimator-params",
            params,
            "--out",
            model.to_str().unwrap(),
        ]);
        (o, model)
    };
    // one spring of 800 N/m: the trace is near 2400 N/m; an upper bound of 500 N/m holds
    for (params, lo, hi) in
        [("()", 2160.0, 2640.0), ("(k_max: Some(500.0))", 1499.0, 1500.0 + 1e-6), ("(objective: Spectral)", 2160.0, 2640.0)]
    {
        let (o, model) = fit(params, "model.ron");
        assert_eq!(o.status.code(), Some(0), "{params}: {}", text(&o.stderr));
        let v: serde_json::Value = serde_json::from_str(text(&o.stdout).lines().last().unwrap()).unwrap();
        let tr = v["stiffness_trace"][0].as_f64().unwrap();
        assert!(tr > lo && tr < hi, "{params}: trace {tr}");
        assert_eq!(v["estimator"], "sdp");
        let m = supple_tpgmm::TpGmm::load(&model).unwrap();
        assert_eq!(m.stiffness.unwrap().estimator, "sdp");
    }
    // an infeasible bound pair and an unknown objective are refused before any work, and
    // nothing is written
    for (params, expect) in
        [("(k_min: 100.0, k_max: Some(50.0))", "below k_min"), ("(objective: Nuclear)", "Nuclear"), ("(k_min: -3.0)", "k_min is -3")]
    {
        let (o, model) = fit(params, "refused.ron");
        assert_eq!(o.status.code(), Some(2), "{params}");
        let e = text(&o.stderr);
        assert!(e.contains("--estimator sdp") && e.contains(expect), "{params}: {e}");
        assert!(!model.exists(), "{params}: no model is written");
    }
}

fn bad_fit(case: &str, edit: impl Fn(&str) -> String, k: &str, expect: &[&str]) {
    let dir = tmp(&format!("badfit-{case}"));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.csv");
    write_demo(&good, 7, 20, 500.0);
    let bad = dir.join(format!("{case}.csv"));
    std::fs::write(&bad, edit(&std::fs::read_to_string(&good).unwrap())).unwrap();
    let model = dir.join("model.ron");
    let o = supple(&["fit", "--demos", bad.to_str().unwrap(), "--components", k, "--frames", "2", "--out", model.to_str().unwrap()]);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{case}: {e}");
    for x in expect {
        assert!(e.contains(x), "{case}: `{x}` not in: {e}");
    }
    assert!(!model.exists(), "{case}: no model file is written");
    assert!(std::fs::read_dir(&dir).unwrap().all(|f| !f.unwrap().path().to_string_lossy().contains("model")), "no temporary left");
}

fn replace_field(text: &str, line: usize, col: usize, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[line - 1].split(',').map(String::from).collect();
    f[col] = value.into();
    lines[line - 1] = f.join(",");
    lines.join("\n") + "\n"
}

#[test]
fn bad_demonstrations_are_clear_errors() {
    // header fields: t=0, xi_0..8 = 1..9, A0_0_0 = 10 ...
    bad_fit("missing", |t| t.replacen(",xi_4,", ",xi_x,", 1), "2", &["missing.csv", "row 1", "column `xi_4`"]);
    bad_fit("duplicated", |t| t.replacen(",xi_1,", ",xi_0,", 1), "2", &["duplicated.csv", "row 1", "column `xi_0`", "appears twice"]);
    bad_fit("nonnumber", |t| replace_field(t, 5, 3, "abc"), "2", &["nonnumber.csv", "row 5", "column `xi_2`", "`abc` is not a number"]);
    bad_fit("nan", |t| replace_field(t, 7, 4, "NaN"), "2", &["nan.csv", "row 7", "column `xi_3`", "not finite"]);
    bad_fit("inf", |t| replace_field(t, 3, 1, "inf"), "2", &["inf.csv", "row 3", "column `xi_0`", "not finite"]);
    // A1 is the identity; zero its first row at data row 4 (line 4)
    let a1_first = 1 + 9 + 81 + 9; // t, xi, A0, b0
    bad_fit(
        "singular",
        move |t| (0..9).fold(t.to_string(), |acc, c| replace_field(&acc, 4, a1_first + c, "0")),
        "2",
        &["singular.csv", "row 4", "column `A1_*`", "singular"],
    );
    bad_fit("few", |t| t.lines().take(3).collect::<Vec<_>>().join("\n") + "\n", "5", &["2 data points for 5 components"]);
    bad_fit(
        "identical",
        |t| {
            let l: Vec<&str> = t.lines().collect();
            let mut s = l[0].to_string() + "\n";
            for _ in 0..10 {
                s.push_str(l[1]);
                s.push('\n');
            }
            s
        },
        "2",
        &["identical"],
    );
    bad_fit("ragged", |t| t.replacen('\n', "\n1,2\n", 1), "2", &["ragged.csv", "row 2", "not a valid CSV row"]);
    // a bad estimator name fails before any work
    let dir = tmp("badest");
    std::fs::create_dir_all(&dir).unwrap();
    write_demo(&dir.join("d.csv"), 3, 30, 500.0);
    let o = supple(&[
        "fit",
        "--demos",
        dir.join("d.csv").to_str().unwrap(),
        "--components",
        "2",
        "--frames",
        "2",
        "--estimator",
        "magic",
        "--out",
        dir.join("m.ron").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("no estimator `magic`; the estimators are `impedance`, `inverse-covariance`, `sdp`, `wls-higham`"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn robot_inspect_prints_the_model_at_q() {
    let o = supple(&["robot", "inspect", "urdf/kuka_lwr4plus.urdf", "--q", "0,0.5,0,-1.2,0,0.8,0", "--link", "tool", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["pose"].as_array().unwrap().len(), 4);
    assert_eq!(v["pose"][3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 6);
    assert_eq!(v["jacobian"][0].as_array().unwrap().len(), 7);
    assert_eq!(v["gravity"].as_array().unwrap().len(), 7);
    assert_eq!(v["mass_matrix"].as_array().unwrap().len(), 7);
    let o = supple(&["robot", "inspect", "urdf/kuka_lwr4plus.urdf", "--q", "0,0,0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--q has 3 values"), "{}", text(&o.stderr));
    let o = supple(&["robot", "inspect", "urdf/kuka_lwr4plus.urdf", "--q", "0,0,0,x,0,0,0"]);
    assert_eq!(o.status.code(), Some(2));
    let o = supple(&["robot", "inspect", "README.md", "--q", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("does not parse"), "{}", text(&o.stderr));
}

#[test]
fn the_simulated_arm_floats_under_a_push() {
    let out = tmp("lwr");
    let o = supple(&["run", "pipelines/lwr_float.ron", "--out", out.to_str().unwrap(), "--set", "clock.duration_s=1.0", "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let o = supple(&["replay", out.join("lwr.mcap").to_str().unwrap(), "--summary"]);
    let s = text(&o.stdout);
    for t in ["/lwr/tool", "/lwr/wrench", "/lwr/joints"] {
        assert!(s.contains(t), "{s}");
    }
    assert!(s.contains("1000 messages"), "{s}");
}

#[test]
fn fit_reads_mcap_demonstrations() {
    // Two demonstrations recorded from the simulated arm pushed around, with a moving frame.
    let dir = tmp("mcapfit");
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf();
    for (m, amp) in [(0, 4.0), (1, 6.0)] {
        let pipeline = dir.join(format!("demo{m}.ron"));
        std::fs::write(
            &pipeline,
            format!(
                r#"Pipeline(name: "demo{m}", clock: Sim(rate_hz: 1000, duration_s: 1.0, seed: {m}),
    nodes: {{
        "push": (plugin: "signal", params: (shape: Sine, amplitude: [{amp}, {amp}, 2, 0, 0, 0], frequency_hz: 1.0)),
        "leg": (plugin: "signal", rate_hz: 100, params: (shape: Sine, output: Pose, amplitude: [0.1, 0.05, 0, 0, 0, 0], offset: [0.5, 0.0, 0.3, 0, 0, 0], noise_std: 0.001)),
        "lwr": (plugin: "lwr-sim", rate_hz: 1000, params: (urdf: {urdf:?}, payload: Some({payload:?}))),
    }},
    links: ["push.out -> lwr.external"],
    recordings: [(file: "demo{m}.mcap", ports: ["lwr.tool", "lwr.wrench", "leg.out"])],
)"#,
                urdf = root.join("urdf/kuka_lwr4plus.urdf").display().to_string(),
                payload = root.join("urdf/table_payload.urdf").display().to_string(),
            ),
        )
        .unwrap();
        let o = supple(&["run", pipeline.to_str().unwrap(), "--out", dir.join("rec").to_str().unwrap(), "--quiet"]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    }
    let o = supple(&[
        "fit",
        "--demos",
        dir.join("rec/demo0.mcap").to_str().unwrap(),
        dir.join("rec/demo1.mcap").to_str().unwrap(),
        "--components",
        "3",
        "--frames",
        "2",
        "--pose-topic",
        "/lwr/tool",
        "--wrench-topic",
        "/lwr/wrench",
        "--frame-topic",
        "/leg/out",
        "--out",
        dir.join("m.ron").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(text(&o.stdout).lines().last().unwrap()).unwrap();
    assert_eq!(v["dim"], 9);
    assert_eq!(v["demos"], 2);
    // every pose after the first leg pose is a time step
    assert!(v["points"].as_u64().unwrap() >= 1990, "{v}");
    // with the leg at 100 Hz, the frame pose a 1 kHz tool pose sees is 1-10 ms old (in a
    // tick the recording holds the tool pose before the leg's): a 5.5 ms limit leaves out
    // the steps 6-10 ms after each leg pose, one in two
    let args = |age: &str, out: &str| -> Vec<String> {
        [
            "fit",
            "--demos",
            dir.join("rec/demo0.mcap").to_str().unwrap(),
            dir.join("rec/demo1.mcap").to_str().unwrap(),
            "--components",
            "3",
            "--frames",
            "2",
            "--pose-topic",
            "/lwr/tool",
            "--wrench-topic",
            "/lwr/wrench",
            "--frame-topic",
            "/leg/out",
            &format!("--max-frame-age={age}"),
            "--out",
            dir.join(out).to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let a = args("0.0055", "aged.ron");
    let o = supple(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let w: serde_json::Value = serde_json::from_str(text(&o.stdout).lines().last().unwrap()).unwrap();
    let (all, kept) = (v["points"].as_u64().unwrap() as f64, w["points"].as_u64().unwrap() as f64);
    assert!((kept / all - 0.5).abs() < 0.02, "kept {kept} of {all}");
    for bad in ["0", "-1", "NaN"] {
        let a = args(bad, "bad.ron");
        let o = supple(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
        assert_eq!(o.status.code(), Some(2), "--max-frame-age {bad}");
        assert!(text(&o.stderr).contains(&format!("--max-frame-age {bad}: expected a positive number")), "{}", text(&o.stderr));
        assert!(!dir.join("bad.ron").exists());
    }
    // a topic that is not in the recording
    let o = supple(&[
        "fit",
        "--demos",
        dir.join("rec/demo0.mcap").to_str().unwrap(),
        "--components",
        "2",
        "--frames",
        "2",
        "--frame-topic",
        "/mocap/leg",
        "--pose-topic",
        "/lwr/tool",
        "--wrench-topic",
        "/lwr/wrench",
        "--out",
        dir.join("x.ron").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("no topic `/mocap/leg`"), "{}", text(&o.stderr));
    assert!(!dir.join("x.ron").exists());
}

/// The whole loop in one pipeline: the simulated arm's pose and wrist wrench feed the
/// learned policy, whose command drives the arm (through a delayed link that closes the
/// cycle). The model is made here with one stiff component around a point in the moving
/// frame and one compliant component elsewhere.
#[test]
fn the_policy_drives_the_simulated_arm() {
    use supple_tpgmm::model::{StiffnessSet, TpGmm};
    let dir = tmp("policy-loop");
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf();
    // where the arm's tool starts (q0 of lwr-sim)
    let mut robot = supple_robot::Robot::from_urdf(&root.join("urdf/kuka_lwr4plus.urdf")).unwrap();
    let x0 = robot.link_pose(&[0.0, 0.6, 0.0, -1.3, 0.0, -0.9, 0.0], "tool").unwrap().translation.vector;
    let d = 9;
    let mut sigma = vec![];
    let mut mu = vec![];
    // component 0: stiff, centred 2 cm beside the start in the base frame; component 1 far away
    for (i, centre) in [[x0.x + 0.02, x0.y, x0.z], [x0.x + 1.0, x0.y + 1.0, x0.z]].iter().enumerate() {
        for j in 0..2 {
            let mut m = vec![0.0; d];
            m[..3].copy_from_slice(centre);
            if j == 1 {
                m[0] -= 0.5; // seen from the leg frame, which sits at x = 0.5
            }
            m[5] = -34.3; // the table's weight, as the wrench input carries it
            mu.extend(m);
            let mut s = vec![0.0; d * d];
            for r in 0..d {
                s[r * d + r] = if r < 3 { 0.05 * 0.05 } else { 100.0 };
            }
            sigma.extend(s);
        }
        let _ = i;
    }
    let model = TpGmm {
        dim: d,
        frames: 2,
        components: 2,
        priors: vec![0.5, 0.5],
        mu,
        sigma,
        variables: (0..9).map(|c| format!("xi_{c}")).collect(),
        frame_names: vec!["base".into(), "leg".into()],
        position: vec![0, 1, 2],
        stiffness: Some(StiffnessSet {
            estimator: "test".into(),
            matrices: vec![[1200.0, 0.0, 0.0, 0.0, 1200.0, 0.0, 0.0, 0.0, 1200.0], [80.0, 0.0, 0.0, 0.0, 80.0, 0.0, 0.0, 0.0, 80.0]],
            made_by: None,
        }),
        training: None,
    };
    model.save(&dir.join("model.ron")).unwrap();
    let pipeline = dir.join("loop.ron");
    std::fs::write(
        &pipeline,
        format!(
            r#"Pipeline(name: "loop", clock: Sim(rate_hz: 1000, duration_s: 3.0, seed: 1),
    nodes: {{
        "lwr": (plugin: "lwr-sim", params: (urdf: {urdf:?}, payload: Some({payload:?}), force_noise: 0.0, torque_noise: 0.0)),
        "leg": (plugin: "signal", rate_hz: 100, params: (shape: Constant, output: Pose, amplitude: [0, 0, 0, 0, 0, 0], offset: [0.5, 0.0, 0.0, 0, 0, 0])),
        "policy": (plugin: "tpgmm-policy", params: (model: "model.ron", frames: [("base", Fixed), ("leg", Pose)], k_max: 2000.0, f_max: 60.0)),
    }},
    links: ["lwr.tool -> policy.pose", "lwr.wrench -> policy.wrench", "leg.out -> policy.frame_leg", "policy.cmd ~> lwr.cmd"],
    recordings: [(file: "loop.mcap", ports: ["lwr.tool", "policy.cmd"])],
)"#,
            urdf = root.join("urdf/kuka_lwr4plus.urdf").display().to_string(),
            payload = root.join("urdf/table_payload.urdf").display().to_string(),
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let o = supple(&["run", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let rec = supple_recording::read_recording(&out.join("loop.mcap")).unwrap();
    let tool = rec.topic("/lwr/tool").unwrap();
    let cmd = rec.topic("/policy/cmd").unwrap();
    let last_tool = match rec.of_topic(tool).last().unwrap().1 {
        supple_msgs::Msg::PoseStamped(p) => p.pose.position,
        _ => panic!(),
    };
    // the stiff component pulls the tool to its centre, 2 cm along x
    assert!((last_tool.x - (x0.x + 0.02)).abs() < 0.003, "tool x {} vs {}", last_tool.x, x0.x + 0.02);
    assert!((last_tool.y - x0.y).abs() < 0.003 && (last_tool.z - x0.z).abs() < 0.003);
    let last_cmd = match rec.of_topic(cmd).last().unwrap().1 {
        supple_msgs::Msg::Impedance(i) => i.clone(),
        _ => panic!(),
    };
    assert!(!last_cmd.safe_mode);
    assert!(last_cmd.activations[0] > 0.99, "{:?}", last_cmd.activations);
    assert!((last_cmd.stiffness[0] - 1200.0).abs() < 1.0, "{:?}", last_cmd.stiffness);
    // every input is fresh from the first tick on (the arm steps before the policy; the
    // command reaches the arm one tick later): the policy never fell back to safe mode
    assert!(rec.of_topic(cmd).all(|(_, m)| matches!(m, supple_msgs::Msg::Impedance(i) if !i.safe_mode)));
    assert_eq!(rec.of_topic(cmd).count(), 3000);
}

#[test]
fn an_assembly_demonstration_records_and_fits() {
    let out = tmp("assembly-demo");
    let o = supple(&["run", "pipelines/assembly_demo.ron", "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let file = out.join("demo.mcap");
    let o = supple(&["replay", file.to_str().unwrap(), "--summary"]);
    let s = text(&o.stdout);
    for t in ["/lwr/tool", "/load/spring", "/scene/leg", "/scene/truth"] {
        assert!(s.contains(t), "{s}");
    }
    // the episode ends the run (no duration set): 2-3 + 0.4-0.6 + 5-6 s of the scene's defaults
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
    let ticks = stats["ticks"].as_u64().unwrap();
    assert!((7400..=9600).contains(&ticks), "{ticks}");
    // and it is a demonstration `fit` reads
    let o = supple(&[
        "fit",
        "--demos",
        file.to_str().unwrap(),
        "--components",
        "2",
        "--frames",
        "2",
        "--pose-topic",
        "/lwr/tool",
        "--wrench-topic",
        "/load/spring",
        "--frame-topic",
        "/scene/leg",
        "--out",
        out.join("m.ron").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    // a scene parameter out of range is refused before anything runs
    let o = supple(&["run", "pipelines/assembly_demo.ron", "--out", out.to_str().unwrap(), "--set", "scene.situation=Leg(7)"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("leg 7; the table has legs 0 to 3"), "{}", text(&o.stderr));
    // a missing or corrupt model: a clear error when the policy is made, before the first
    // step, and no recording
    std::fs::write(out.join("corrupt.ron"), "(format_version: 1, dim: ").unwrap();
    for (model, expect) in [
        ("missing.ron".to_string(), "missing.ron: cannot read".to_string()),
        (out.join("corrupt.ron").display().to_string(), "corrupt.ron: does not parse at line 1, column 25".to_string()),
    ] {
        let run = out.join("repro");
        let o = supple(&[
            "run",
            "pipelines/assembly/reproduce.ron",
            "--out",
            run.to_str().unwrap(),
            "--set",
            &format!("policy.model={model:?}"),
        ]);
        assert_eq!(o.status.code(), Some(1));
        let e = text(&o.stderr);
        assert!(e.contains("node `policy` cannot be made") && e.contains(&expect), "{e}");
        assert!(!run.join("reproduction.mcap").exists() && !run.join("reproduction.mcap.tmp").exists());
    }
}

/// staged_small.ron with the fit's `components` and `select` set, its pipelines by
/// absolute path, as `staged.ron` in a folder of its own (returned).
fn staged_with(name: &str, components: &str) -> Scratch {
    let dir = tmp(name);
    let p = root().join("pipelines");
    let text = std::fs::read_to_string(p.join("assembly/staged_small.ron"))
        .unwrap()
        .replace("\"../assembly_demo.ron\"", &format!("{:?}", p.join("assembly_demo.ron")))
        .replace("\"reproduce.ron\"", &format!("{:?}", p.join("assembly/reproduce.ron")))
        .replace("components: 3,", components);
    std::fs::write(dir.join("staged.ron"), text).unwrap();
    dir
}

#[test]
fn a_fit_stage_sweeps_k_and_the_report_charts_it() {
    let dir = staged_with("sweep", "components: (2, 3), select: \"cv\",");
    let (file, out) = (dir.join("staged.ron"), dir.join("out"));
    let o = supple(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("fit/fit.json")).unwrap()).unwrap();
    assert_eq!(fit["selected_by"], "cv");
    let cv = fit["cv_by_components"].as_array().unwrap();
    assert_eq!(cv.iter().map(|c| c["components"].as_u64().unwrap()).collect::<Vec<_>>(), [2, 3]);
    // the chosen K is the one of the highest mean held-out log-likelihood, and the models have it
    let best = cv
        .iter()
        .max_by(|a, b| a["mean_heldout_log_likelihood"].as_f64().unwrap().total_cmp(&b["mean_heldout_log_likelihood"].as_f64().unwrap()))
        .unwrap();
    assert_eq!(fit["components"], best["components"]);
    assert_eq!(fit["estimators"]["sdp"]["stiffness_trace"].as_array().unwrap().len() as u64, best["components"].as_u64().unwrap());
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["fit"]["bic_by_components"].as_array().map(|a| a.len()), Some(2));
    assert_eq!(report["fit"]["cv_by_components"], fit["cv_by_components"]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("<h2>Choosing K</h2>") && html.contains("BIC over K") && html.contains("Held-out log-likelihood"),
        "no chart of K"
    );
    // refused before anything runs: a range the wrong way round, a criterion not known
    for (components, expect) in [("components: (3, 2),", "expected a range A ≤ B"), ("components: (2, 3), select: \"aic\",", "select")] {
        let dir = staged_with("sweep-bad", components);
        let (file, out) = (dir.join("staged.ron"), dir.join("out"));
        let o = supple(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(o.status.code(), Some(2), "{components}: {}", text(&o.stderr));
        assert!(text(&o.stderr).contains(expect), "{components}: {}", text(&o.stderr));
        assert!(!out.join("demos").exists(), "{components}: nothing ran");
    }
}

#[test]
fn a_staged_file_records_then_fits() {
    let out = tmp("staged");
    let o = supple(&["run", "pipelines/assembly/staged_small.ron", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("stage demos: run 2/2"), "{}", text(&o.stderr));
    assert!(out.join("demos/00/demo.mcap").exists() && out.join("demos/01/demo.mcap").exists());
    let fit: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("fit/fit.json")).unwrap()).unwrap();
    assert_eq!(fit["demos"], 2);
    for e in ["wls-higham", "inverse-covariance", "sdp"] {
        assert_eq!(fit["estimators"][e]["stiffness_trace"].as_array().unwrap().len(), 3);
        supple_tpgmm::TpGmm::load(&out.join(format!("fit/model-{e}.ron"))).unwrap();
    }
    let stages: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("stages.json")).unwrap()).unwrap();
    assert_eq!(stages.as_array().unwrap().len(), 4);
    // the report: stable keys, the reproduction's situation, and an HTML page with SVG
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    for k in ["stiffness_trace", "truth_trace", "relative_error", "stiff_to_compliant_ratio", "paper_stiff_to_compliant_ratio"] {
        assert!(!report["estimators"]["wls-higham"][k].is_null(), "{k}");
    }
    assert_eq!(report["estimators"]["wls-higham"]["paper_stiff_to_compliant_ratio"], 10.12);
    let r = &report["reproductions"][0];
    assert_eq!(r["situation"], "Leg(2)");
    for k in [
        "seconds_moving",
        "seconds_screwing",
        "stiffness_trace_moving",
        "stiffness_trace_screwing",
        "deflection_screwing_mm",
        "peak_push_moving_n",
        "safe_mode_fraction",
    ] {
        assert!(r[k].is_number(), "{k}: {r}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("Paper beside supple"));
    // the same seed, the same bytes; and `{run}` works for a relative output folder too
    let rel = format!("out/cli-test-{}", std::process::id());
    let o = supple(&["run", "pipelines/assembly/staged_small.ron", "--out", &rel, "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let again = root().join(&rel);
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), std::fs::read(again.join("report.json")).unwrap());
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn bad_staged_files_are_reported_before_any_stage_runs() {
    let dir = tmp("badstages");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("s.ron");
    std::fs::write(
        &f,
        format!(
            r#"Stages(
    name: "bad",
    stages: [
        Runs(name: "demos", pipeline: {p:?}, sweep: [("scene.situation", ["Leg(0)", "Leg(9)"])]),
        Runs(name: "nothing", pipeline: "missing.ron"),
        Job(name: "fit", job: "tpgmm-fot"),
        Job(name: "fit2", job: "tpgmm-fit", params: (components: 2)),
        Job(name: "fit3", job: "tpgmm-fit", params: (demos: (stage: "demos", file: "demo.mcap"), components: 2, frames: 1, max_frame_age_s: Some(0.0))),
    ],
)"#,
            p = root().join("pipelines/assembly_demo.ron").display().to_string()
        ),
    )
    .unwrap();
    let o = supple(&["run", f.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("s.ron:4:") && e.contains("scene.situation=Leg(9)") && e.contains("leg 9"), "{e}");
    assert!(e.contains("s.ron:5:") && e.contains("no pipeline file"), "{e}");
    assert!(e.contains("s.ron:6:") && e.contains("unknown job `tpgmm-fot`") && e.contains("`tpgmm-fit`"), "{e}");
    assert!(e.contains("s.ron:7:") && e.contains("invalid parameters for job `tpgmm-fit`") && e.contains("demos"), "{e}");
    assert!(e.contains("s.ron:8:") && e.contains("max_frame_age_s is 0; expected a positive number of seconds"), "{e}");
    // a repeat count that is not a count
    let f2 = dir.join("r.ron");
    std::fs::write(
        &f2,
        format!(
            "Stages(name: \"r\", stages: [Runs(name: \"a\", pipeline: {:?}, repeat: 0)])",
            root().join("pipelines/assembly_demo.ron").display().to_string()
        ),
    )
    .unwrap();
    let o = supple(&["run", f2.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("r.ron:1:") && e.contains("`repeat` is not a whole number from 1 to 10000"), "{e}");
    assert!(!dir.join("out/demos").exists(), "nothing ran");
    let o = supple(&["run", f.to_str().unwrap(), "--set", "a.b=1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--set applies to a single pipeline"));
    // `validate` reports a staged file's own errors, as `run` does (it used to read such a
    // file as a pipeline and say only that it holds `Stages`)
    let f3 = dir.join("schema.ron");
    std::fs::write(&f3, "Stages(name: \"s\", seed: -1, stages: [Other(name: \"z\")])").unwrap();
    let out3 = dir.join("out3");
    let validate = ["validate", f3.to_str().unwrap()];
    let run = ["run", f3.to_str().unwrap(), "--out", out3.to_str().unwrap()];
    for args in [&validate[..], &run[..]] {
        let (cmd, o) = (args[0], supple(args));
        assert_eq!(o.status.code(), Some(2), "{cmd}");
        let e = text(&o.stderr);
        assert!(
            e.contains("schema.ron:1:25") && e.contains("`seed` is not a whole number ≥ 0") && e.contains("unknown stage"),
            "{cmd}: {e}"
        );
        assert!(!e.contains("the file holds `Stages`"), "{cmd}: {e}");
    }
    assert!(!out3.exists(), "nothing ran");
    let o = supple(&["validate", f.to_str().unwrap(), "--set", "a.b=1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--set applies to a single pipeline"));
    // a sweep entry that is none, a stage named twice, a name that would be a path: each
    // said at its line, and nothing runs
    let f4 = dir.join("names.ron");
    let p = format!("{:?}", root().join("pipelines/assembly_demo.ron").display().to_string());
    std::fs::write(
        &f4,
        format!(
            "Stages(name: \"n\", stages: [\n  Runs(name: \"a\", pipeline: {p}, sweep: [(\"scene.situation\", [])]),\n  Runs(name: \"a\", pipeline: {p}),\n  Runs(name: \"x/y\", pipeline: {p}),\n])"
        ),
    )
    .unwrap();
    let out4 = dir.join("out4");
    let o = supple(&["run", f4.to_str().unwrap(), "--out", out4.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("names.ron:2:") && e.contains("not a sweep entry"), "{e}");
    assert!(e.contains("names.ron:3:") && e.contains("stage `a` named twice"), "{e}");
    assert!(e.contains("names.ron:4:") && e.contains("stage name `x/y`"), "{e}");
    assert!(!out4.exists(), "nothing ran");
}

/// The main job, reduced (pipelines/assembly/ci.ron): what it learns, by the figures in
/// report.json. The issue's goals that this checks: four stiff components, one per leg,
/// and one compliant; in each leg's reproduction its own component carries the screwing
/// and the commanded stiffness while screwing is at least 5× that while moving; a leg
/// offered at the centre and a leg held upside down at its thread leave the robot at the
/// compliant level. The estimates' errors against the truth are 6-11 % here (the goal is
/// 10 %, not met for every component, see the README): the bound of 20 % below only
/// guards against a regression.
#[test]
fn the_assembly_learns_when_to_be_stiff() {
    let out = tmp("assembly-ci");
    let o = supple(&["run", "pipelines/assembly/ci.ron", "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let wls = &report["estimators"]["wls-higham"];
    let compliant = wls["compliant_component"].as_u64().unwrap();
    // every demonstration's screwing is carried by its leg's component, one per leg
    let mut of_leg = [None::<u64>; 4];
    for d in report["demonstrations"].as_array().unwrap() {
        let s = d["situation"].as_str().unwrap();
        let leg: usize = s.trim_start_matches("Leg(").trim_end_matches(')').parse().unwrap();
        let c = d["stiff_component"].as_u64().unwrap();
        assert!(d["activation"].as_f64().unwrap() > 0.5, "{d}");
        assert_ne!(c, compliant, "{d}");
        assert!(of_leg[leg].is_none_or(|x| x == c), "leg {leg} shares components: {}", report["demonstrations"]);
        of_leg[leg] = Some(c);
    }
    let mut comps: Vec<u64> = of_leg.iter().map(|c| c.unwrap()).collect();
    comps.sort();
    comps.dedup();
    assert_eq!(comps.len(), 4, "four stiff components, one per leg: {of_leg:?}");
    for e in ["wls-higham", "inverse-covariance", "sdp", "impedance"] {
        for x in report["estimators"][e]["relative_error"].as_array().unwrap() {
            assert!(x.as_f64().unwrap().is_finite(), "{e}: {x}");
        }
    }
    // the convex estimate: the paper gave no ratio for it; where the truth is far above
    // k_min (every component here) it fits as WLS + Higham does, under K's symmetry
    let sdp = &report["estimators"]["sdp"];
    assert!(sdp["paper_stiff_to_compliant_ratio"].is_null(), "{sdp}");
    let traces =
        |e: &serde_json::Value| -> Vec<f64> { e["stiffness_trace"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
    for (a, b) in traces(sdp).iter().zip(traces(wls)) {
        assert!((a / b - 1.0).abs() < 0.05, "sdp {a} against wls-higham {b}: {sdp}");
    }
    for (a, b) in sdp["relative_error"].as_array().unwrap().iter().zip(wls["relative_error"].as_array().unwrap()) {
        assert!(a.as_f64().unwrap() < b.as_f64().unwrap() + 0.03, "sdp against the truth: {sdp}");
    }
    let ic = &report["estimators"]["inverse-covariance"];
    assert!(ic["scale_to_wls"].as_f64().is_some_and(|s| s.is_finite() && s > 0.0), "{ic}");
    assert_eq!(ic["scaled_relative_error"].as_array().map(|a| a.len()), Some(5), "{ic}");
    for x in wls["relative_error"].as_array().unwrap() {
        assert!(x.as_f64().unwrap() < 0.2, "WLS + Higham against the truth: {}", wls["relative_error"]);
    }
    assert!(wls["stiff_to_compliant_ratio"].as_f64().unwrap() >= 5.0, "{wls}");
    // the joint impedance estimate (issue 30's goal): every component within 10 % of the
    // teacher's steady stiffness (1.5-6.1 % here), the stiff-to-compliant ratio within 5 %
    // of the teacher's own, and the report's claim agreeing
    let imp = &report["estimators"]["impedance"];
    for x in imp["relative_error_steady"].as_array().unwrap() {
        assert!(x.as_f64().unwrap() < 0.10, "impedance against the steady truth: {}", imp["relative_error_steady"]);
    }
    let steady: Vec<f64> = imp["truth_trace_steady"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let c = imp["compliant_component"].as_u64().unwrap() as usize;
    let teacher = steady.iter().enumerate().filter(|(i, _)| *i != c).map(|(_, t)| t).sum::<f64>() / 4.0 / steady[c];
    let ratio = imp["stiff_to_compliant_ratio"].as_f64().unwrap();
    assert!((ratio / teacher - 1.0).abs() < 0.05, "impedance ratio {ratio} against the teacher's {teacher}");
    // the paper beside supple: every claim has both sides, and every disagreement a reason
    let rows = report["paper_comparison"].as_array().unwrap();
    assert!(rows.len() >= 7, "{rows:?}");
    for r in rows {
        assert!(r["claim"].is_string() && r["supple"].is_string() || r["supple"].is_number(), "{r}");
        match r["agrees"].as_bool() {
            Some(true) => {}
            Some(false) => assert!(r["why"].as_str().is_some_and(|w| !w.is_empty()), "a difference without a reason: {r}"),
            None => panic!("{r}"),
        }
    }
    let agrees = |claim: &str| rows.iter().find(|r| r["claim"].as_str().is_some_and(|c| c.starts_with(claim))).map(|r| r["agrees"] == true);
    assert_eq!(agrees("4 stiff components"), Some(true));
    assert_eq!(agrees("a leg held upside down"), Some(true));
    assert_eq!(agrees("a leg offered at the table's centre"), Some(true));
    assert_eq!(agrees("each impedance estimate within 10 %"), Some(true));
    for r in report["reproductions"].as_array().unwrap() {
        let s = r["situation"].as_str().unwrap();
        let ratio = r["screwing_to_moving_ratio"].as_f64().unwrap();
        if let Some(leg) = s.strip_prefix("Leg(") {
            let leg: usize = leg.trim_end_matches(')').parse().unwrap();
            assert_eq!(r["screwing_component"].as_u64(), of_leg[leg], "{r}");
            assert!(r["screwing_component_activation"].as_f64().unwrap() > 0.5, "{r}");
            assert!(ratio >= 5.0, "stiff while screwing: {r}");
        } else {
            // Center and UpsideDown(1): the stiffness while the leg is held at the table
            // stays at the level of moving it
            assert!(ratio < 2.0, "compliant in a situation never demonstrated: {r}");
            assert_eq!(r["screwing_component"].as_u64(), Some(compliant), "{r}");
        }
    }
}

/// The PbDlib demonstrations written as supple's CSV demonstrations (t, xi_0..2 with
/// xi_0 the time, A{j}_{r}_{c}, b{j}_{r}); None where the shared data is absent.
fn pbdlib_csv(dir: &Path) -> Option<Vec<PathBuf>> {
    let src = root().join("../shared/data/pbdlib-tpgmm");
    if !src.exists() {
        eprintln!("skipping: {} is absent", src.display());
        return None;
    }
    std::fs::create_dir_all(dir).unwrap();
    let nums =
        |f: &str| -> Vec<f64> { std::fs::read_to_string(src.join(f)).unwrap().split_whitespace().map(|v| v.parse().unwrap()).collect() };
    let mut files = vec![];
    for m in 1..=4 {
        let v = nums(&format!("Data0{m}.txt"));
        let par = nums(&format!("Param0{m}.txt"));
        let mut head = vec!["t".to_string(), "xi_0".into(), "xi_1".into(), "xi_2".into()];
        for j in 0..2 {
            for r in 0..3 {
                for c in 0..3 {
                    head.push(format!("A{j}_{r}_{c}"));
                }
            }
            for r in 0..3 {
                head.push(format!("b{j}_{r}"));
            }
        }
        let mut s = head.join(",") + "\n";
        for row in v.chunks(3) {
            let mut vals: Vec<String> = vec![row[0].to_string(), row[0].to_string(), row[1].to_string(), row[2].to_string()];
            for j in 0..2 {
                let f = &par[j * 12..(j + 1) * 12];
                vals.extend(f[3..12].iter().map(|x| x.to_string()));
                vals.extend(f[0..3].iter().map(|x| x.to_string()));
            }
            s += &(vals.join(",") + "\n");
        }
        let path = dir.join(format!("demo{m}.csv"));
        std::fs::write(&path, s).unwrap();
        files.push(path);
    }
    Some(files)
}

#[test]
fn retrieve_gives_the_trajectory_for_new_frames_or_refuses_saying_why() {
    let dir = tmp("retrieve");
    let Some(demos) = pbdlib_csv(&dir.join("demos")) else { return };
    let model = dir.join("model.ron");
    let o = supple(&[
        "fit",
        "--demos",
        dir.join("demos").to_str().unwrap(),
        "--components",
        "3",
        "--frames",
        "2",
        "--init",
        "time",
        "--reg",
        "1e-4",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "fit: {}", text(&o.stderr));
    let retrieve = |frames: &Path, input: &str, out: &Path| {
        supple(&[
            "retrieve",
            "--model",
            model.to_str().unwrap(),
            "--frames",
            frames.to_str().unwrap(),
            "--input",
            input,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let out = dir.join("traj.csv");
    let o = retrieve(&demos[1], "xi_0", &out);
    assert!(o.status.success(), "retrieve: {}", text(&o.stderr));
    assert!(text(&o.stdout).contains("retrieved 200 steps of xi_1, xi_2 from xi_0"), "{}", text(&o.stdout));
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "t,mean_xi_1,mean_xi_2,cov_xi_1_xi_1,cov_xi_1_xi_2,cov_xi_2_xi_2");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 200);
    // the same as the library's retrieval, number for number
    let m = supple_tpgmm::TpGmm::load(&model).unwrap();
    let mut data = supple_tpgmm::TaskData::new(0, 2);
    supple_tpgmm::read_csv(&demos[1], &mut data).unwrap();
    let r = supple_tpgmm::gmr::retrieve(&m, &[0], &data).unwrap();
    for (n, row) in rows.iter().enumerate() {
        assert_eq!((row[1], row[2]), (r.mean[n * 2], r.mean[n * 2 + 1]));
        assert!(row[3] > 0.0 && row[5] > 0.0 && row[4].powi(2) < row[3] * row[5], "a covariance at row {n}: {row:?}");
    }
    // refused, saying why, and nothing written
    let bad_out = dir.join("bad.csv");
    let o = retrieve(&demos[1], "xi_7", &bad_out);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("no variable `xi_7`") && text(&o.stderr).contains("xi_0, xi_1, xi_2"), "{}", text(&o.stderr));
    let o = retrieve(&demos[1], "t", &bad_out);
    assert_eq!(o.status.code(), Some(2), "the CSV model's variables are xi_*: `t` is none of them");
    let cut = dir.join("cut.csv");
    let first_line = std::fs::read_to_string(&demos[1]).unwrap().lines().next().unwrap().replace(",b1_2", "");
    std::fs::write(&cut, first_line + "\n").unwrap();
    let o = retrieve(&cut, "xi_0", &bad_out);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("column `b1_2`: missing"), "{}", text(&o.stderr));
    let nan = dir.join("nan.csv");
    let orig = std::fs::read_to_string(&demos[1]).unwrap();
    let mut ls: Vec<String> = orig.lines().map(String::from).collect();
    let mut fields: Vec<String> = ls[5].split(',').map(String::from).collect();
    fields[4] = "NaN".into();
    ls[5] = fields.join(",");
    std::fs::write(&nan, ls.join("\n") + "\n").unwrap();
    let o = retrieve(&nan, "xi_0", &bad_out);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("row 6") && text(&o.stderr).contains("not finite"), "{}", text(&o.stderr));
    assert!(!bad_out.exists() && !dir.join("bad.csv.tmp").exists(), "nothing written for a refused retrieval");
}

#[test]
fn fit_chooses_k_by_cross_validation_and_reports_the_curve() {
    let dir = tmp("select");
    let Some(_) = pbdlib_csv(&dir.join("demos")) else { return };
    let model = dir.join("model.ron");
    let args = |select: &str| -> Vec<String> {
        [
            "fit",
            "--demos",
            dir.join("demos").to_str().unwrap(),
            "--components",
            "2..4",
            "--frames",
            "2",
            "--init",
            "time",
            "--reg",
            "1e-4",
            "--select",
            select,
            "--out",
            model.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    let o = supple(&args("cv").iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(text(&o.stdout).lines().last().unwrap()).unwrap();
    assert_eq!(summary["selected_by"], "cv");
    let curve = summary["cv_by_components"].as_array().unwrap();
    assert_eq!(curve.iter().map(|c| c["components"].as_u64().unwrap()).collect::<Vec<_>>(), [2, 3, 4]);
    for c in curve {
        assert_eq!(c["per_demo"].as_array().unwrap().len(), 4, "one score per left-out demonstration");
    }
    let best = curve
        .iter()
        .max_by(|a, b| a["mean_heldout_log_likelihood"].as_f64().unwrap().total_cmp(&b["mean_heldout_log_likelihood"].as_f64().unwrap()))
        .unwrap();
    assert_eq!(summary["components"], best["components"], "the K of the highest held-out mean is the one fitted");
    assert_eq!(supple_tpgmm::TpGmm::load(&model).unwrap().components as u64, best["components"].as_u64().unwrap());
    eprintln!("PbDlib, K = 2..4: cross-validation {curve:?}; BIC {}", summary["bic_by_components"]);
    // a selection that is neither, refused saying what is
    let o = supple(&args("aic").iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("expected bic or cv"), "{}", text(&o.stderr));
}

#[test]
fn fit_flags_that_cannot_be_used_are_refused_before_anything_is_read() {
    let dir = tmp("fitflags");
    std::fs::create_dir_all(&dir).unwrap();
    let demo = dir.join("demo.csv");
    write_demo(&demo, 7, 20, 500.0);
    let model = dir.join("model.ron");
    let fit = |more: &[&str]| {
        let mut args =
            vec!["fit", "--demos", demo.to_str().unwrap(), "--components", "2", "--frames", "2", "--out", model.to_str().unwrap()];
        args.extend_from_slice(more);
        let o = supple(&args);
        (o.status.code(), text(&o.stderr))
    };
    // the force's variables are three indices
    let (code, e) = fit(&["--force-vars", "3,4"]);
    assert_eq!(code, Some(2), "{e}");
    assert!(e.contains("--force-vars 3,4: expected three variable indices"), "{e}");
    // an estimator that is a plugin of another role is named as such
    let (code, e) = fit(&["--estimator", "tpgmm-policy"]);
    assert_eq!(code, Some(2), "{e}");
    assert!(e.contains("plugin `tpgmm-policy` is a ") && e.contains("not an estimator"), "{e}");
    // a library that is none
    let (code, e) = fit(&["--load", dir.join("nothing.so").to_str().unwrap()]);
    assert_eq!(code, Some(2), "{e}");
    assert!(e.contains("nothing.so"), "{e}");
    assert!(!model.exists(), "no model is written");
}

#[test]
fn a_python_estimator_is_refused_by_the_binary_with_where_it_runs() {
    let dir = tmp("py-estimator");
    std::fs::create_dir_all(&dir).unwrap();
    write_demo(&dir.join("demo.csv"), 1, 50, 800.0);
    let model = dir.join("model.ron");
    let o = supple(&[
        "fit",
        "--demos",
        dir.join("demo.csv").to_str().unwrap(),
        "--components",
        "1",
        "--frames",
        "2",
        "--estimator",
        "py:lab_estimators:wls",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    assert!(
        e.contains("--estimator py:lab_estimators:wls: estimator `py:lab_estimators:wls`: `py:lab_estimators:wls` is a Python estimator"),
        "{e}"
    );
    assert!(e.contains("`pip install ./python`") && e.contains("python -m supple"), "{e}");
    assert!(!model.exists());
}
