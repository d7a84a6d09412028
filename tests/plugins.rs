//! Third-party plugins as their authors meet them: `supple new plugin` makes a crate that
//! builds outside the repository and loads; an estimator's answer is held to the stiffness
//! contract; plugins load from a staged file and `--load` on every command; a staged
//! file's parameters are all checked before anything runs; a model records what made its
//! stiffness.

mod support;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use support::{root, text, tmp, write_demo};

fn supple(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_supple")).args(args).current_dir(root()).output().expect("run supple")
}

/// An example plugin library, built by cargo beside this test (a dev-dependency).
fn example(crate_name: &str) -> PathBuf {
    let path = std::env::current_exe().unwrap().with_file_name(format!("lib{}.so", crate_name.replace('-', "_")));
    assert!(path.exists(), "{} missing: {crate_name} is a dev-dependency", path.display());
    path
}

fn sha256sum(file: &Path) -> String {
    let o = Command::new("sha256sum").arg(file).output().expect("sha256sum (coreutils)");
    text(&o.stdout).split_whitespace().next().unwrap().to_string()
}

/// Four CSV demonstrations of an 800 N/m spring in `dir/demos`.
fn demos(dir: &Path) -> PathBuf {
    let d = dir.join("demos");
    std::fs::create_dir_all(&d).unwrap();
    for m in 0..4 {
        write_demo(&d.join(format!("demo{m}.csv")), m + 1, 150, 800.0);
    }
    d
}

/// `supple fit` of the demonstrations in `demos` with P = 2 into `out`, and `args` (K, the
/// estimator, the library).
fn fit(demos: &Path, out: &Path, args: &[&str]) -> Output {
    let mut all = vec!["fit", "--demos", demos.to_str().unwrap(), "--frames", "2", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    supple(&all)
}

/// A fit with K = 2 and a library's estimator.
fn fit_with(demos: &Path, lib: &Path, estimator: &str, params: &str, out: &Path) -> Output {
    fit(demos, out, &["--components", "2", "--load", lib.to_str().unwrap(), "--estimator", estimator, "--estimator-params", params])
}

/// cargo, as the tests' own build ran it, on a crate outside the workspace, sharing one
/// target folder between the skeletons (and between runs) to keep CI's time.
fn cargo(manifest: &Path, args: &[&str]) -> Output {
    let target = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plugin-skeletons");
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(args)
        .arg("--manifest-path")
        .arg(manifest)
        .args(["--release", "--offline", "--quiet"])
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .expect("run cargo")
}

#[test]
fn a_plugin_made_by_supple_new_builds_outside_the_repository_and_loads() {
    let dir = tmp("plugins", "new");
    let target = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plugin-skeletons/release");
    for role in ["estimator", "processor", "source", "sink"] {
        let name = format!("my-{role}");
        let at = dir.join(&name);
        let o = supple(&["new", "plugin", &name, "--role", role, "--path", at.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{role}: {}", text(&o.stderr));
        let said = text(&o.stdout);
        let so = at.join("target/release").join(format!("libmy_{role}.so"));
        assert!(said.contains(&format!("supple plugins --load {}", so.display())), "{said}");
        let toml = std::fs::read_to_string(at.join("Cargo.toml")).unwrap();
        let api = root().join("framework/plugin-api");
        assert!(toml.contains(&format!("supple-plugin-api = {{ path = \"{}\", version = \"0.3\" }}", api.display())), "{toml}");
        // as it stands: its unit test passes and it builds, lints and all (CI's clippy
        // wrapper reaches it through the environment)
        let manifest = at.join("Cargo.toml");
        let t = cargo(&manifest, &["test"]);
        assert!(t.status.success(), "{role}: cargo test: {}{}", text(&t.stdout), text(&t.stderr));
        let b = cargo(&manifest, &["build"]);
        assert!(b.status.success(), "{role}: cargo build: {}", text(&b.stderr));
        let lib = target.join(format!("libmy_{role}.so"));
        let o = supple(&["plugins", "--load", lib.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{role}: {}", text(&o.stderr));
        assert!(text(&o.stdout).contains(&format!("{name}  [{role}]")), "{role}: {}", text(&o.stdout));
    }
    // the estimator in a fit, nothing edited: the model records its library and hash
    let lib = target.join("libmy_estimator.so");
    let model = dir.join("model.ron");
    let o = fit_with(&demos(&dir), &lib, "my-estimator", "(k_min: 10.0)", &model);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(text(&o.stdout).lines().last().unwrap()).unwrap();
    let library = &summary["made_by"]["source"]["Library"];
    assert_eq!(library["path"], lib.display().to_string());
    assert_eq!(library["sha256"], sha256sum(&lib));
    assert_eq!(summary["made_by"]["params"], "(k_min: 10.0)");
    // an 800 N/m spring along each axis
    let trace = summary["stiffness_trace"][0].as_f64().unwrap();
    assert!((trace - 2400.0).abs() < 240.0, "{trace}");
    let m = supple_tpgmm::TpGmm::load(&model).unwrap();
    let made_by = m.stiffness.unwrap().made_by.unwrap();
    assert_eq!(made_by.source, supple_plugin_api::EstimatorSource::Library { path: lib.display().to_string(), sha256: sha256sum(&lib) });
    // not into a folder that holds something, not under a name cargo would refuse
    let o = supple(&["new", "plugin", "again", "--role", "sink", "--path", dir.join("my-sink").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("exists and is not empty"), "{}", text(&o.stderr));
    let o = supple(&["new", "plugin", "My_Est", "--role", "estimator", "--path", dir.join("x").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("expected lower-case letters"), "{}", text(&o.stderr));
    assert!(!dir.join("x").exists());
}

#[test]
fn a_git_dependency_is_written_with_its_revision() {
    let dir = tmp("plugins", "git");
    let at = dir.join("est");
    let o = supple(&[
        "new",
        "plugin",
        "est",
        "--role",
        "estimator",
        "--path",
        at.to_str().unwrap(),
        "--git",
        "https://example.org/supple.git",
        "--rev",
        "abc123",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let toml = std::fs::read_to_string(at.join("Cargo.toml")).unwrap();
    assert!(toml.contains(r#"supple-plugin-api = { git = "https://example.org/supple.git", rev = "abc123", version = "0.3" }"#), "{toml}");
    assert!(!at.join("Cargo.lock").exists(), "the checkout's lock goes with a path dependency only");
}

#[test]
fn a_fit_refuses_a_stiffness_that_breaks_the_contract_and_writes_nothing() {
    let dir = tmp("plugins", "contract");
    let (d, lib) = (demos(&dir), example("supple-example-panicky"));
    let who = format!("estimator `wrong-stiffness` (library {}), component 0", lib.display());
    for (params, expect) in [
        ("()", "it is not symmetric: K[0][1] = 300 but K[1][0] = 0 N/m"),
        ("(stiffness: [-500, 0, 0, 0, 100, 0, 0, 0, 100])", "it is not positive semi-definite"),
        ("(stiffness: [800, 0, 0, 0, 800, 0, 0, 0, NaN])", "K[2][2] is NaN"),
        ("(panic: true)", "wrong-stiffness was asked to panic"),
        ("(fail: true)", "wrong-stiffness was asked to fail"),
    ] {
        let model = dir.join("model.ron");
        let o = fit_with(&d, &lib, "wrong-stiffness", params, &model);
        assert_eq!(o.status.code(), Some(1), "{params}");
        let e = text(&o.stderr);
        assert!(e.contains(&who) && e.contains(expect), "{params}: {e}");
        assert!(!model.exists() && std::fs::read_dir(&dir).unwrap().count() == 1, "{params}: nothing written");
    }
    // the arm's limit, where the fit is told it
    let model = dir.join("model.ron");
    let o = fit(
        &d,
        &model,
        &[
            "--components",
            "1",
            "--load",
            lib.to_str().unwrap(),
            "--estimator",
            "wrong-stiffness",
            "--estimator-params",
            "(stiffness: [6000, 0, 0, 0, 800, 0, 0, 0, 800])",
            "--max-stiffness",
            "5000",
        ],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("above the arm's limit of 5000 N/m"), "{}", text(&o.stderr));
    assert!(!model.exists());
}

#[test]
fn a_library_that_does_not_load_says_why() {
    let dir = tmp("plugins", "dlopen");
    let fake = dir.join("libfake.so");
    std::fs::write(&fake, b"\x7fELF but not really").unwrap();
    for cmd in [&["plugins"][..], &["validate", "pipelines/signals.ron"][..], &["run", "pipelines/signals.ron", "--quiet"][..]] {
        let mut args = cmd.to_vec();
        args.extend(["--load", fake.to_str().unwrap()]);
        let o = supple(&args);
        assert_eq!(o.status.code(), Some(2), "{cmd:?}");
        let e = text(&o.stderr);
        assert!(e.contains(&format!("--load {}: cannot be loaded: dlopen failed: {}", fake.display(), fake.display())), "{cmd:?}: {e}");
    }
}

/// A fit stage's file (recording one short demonstration first) that loads `libs` and
/// fits with `estimators`.
fn staged(dir: &Path, plugins: &str, estimators: &str) -> PathBuf {
    let demo = root().join("pipelines/assembly_demo.ron");
    let text = format!(
        r#"Stages(
    name: "plugin_fit",
    seed: 3,
    plugins: [{plugins}],
    stages: [
        Runs(
            name: "demos",
            pipeline: {demo:?},
            sweep: [
                ("scene.situation", ["Leg(1)"]),
                ("scene.scene", ["(compliant_s: (1.0, 1.0), transition_s: (0.3, 0.3), stiff_s: (1.0, 1.0))"]),
            ],
        ),
        Job(
            name: "fit",
            job: "tpgmm-fit",
            params: (
                demos: (stage: "demos", file: "demo.mcap"),
                components: 2,
                frames: 2,
                wrench_topic: "/load/spring",
                frame_topics: ["/scene/leg"],
                estimators: [{estimators}],
                sample_hz: Some(50.0),
            ),
        ),
    ],
)"#
    );
    let f = dir.join("fit.ron");
    std::fs::write(&f, text).unwrap();
    f
}

#[test]
fn a_staged_file_loads_plugins_and_a_job_s_failure_names_the_job_and_the_estimator() {
    let dir = tmp("plugins", "staged");
    let (gain, panicky) = (example("supple-example-gain"), example("supple-example-panicky"));
    let file = staged(&dir, &format!("{gain:?}, {panicky:?}"), r#"("isotropic-ls", "()"), ("wrong-stiffness", "()")"#);
    let out = dir.join("out");
    let o = supple(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    let expect = format!("stage `fit` (job `tpgmm-fit`) failed: estimator `wrong-stiffness` (library {}), component 0:", panicky.display());
    assert!(e.contains(&expect) && e.contains("not symmetric"), "{e}");
    assert!(!e.contains("at tick"), "{e}");
    // the plugin estimator before it made its model, which says where it came from
    let m = supple_tpgmm::TpGmm::load(&out.join("fit/model-isotropic-ls.ron")).unwrap();
    let made_by = m.stiffness.unwrap().made_by.unwrap();
    assert_eq!(made_by.source, supple_plugin_api::EstimatorSource::Library { path: gain.display().to_string(), sha256: sha256sum(&gain) });
    assert!(!out.join("fit/model-wrong-stiffness.ron").exists() && !out.join("fit/fit.json").exists());
    // without `plugins:` the estimator is unknown; `--load` on validate (and run) brings it
    let bare = staged(&dir, "", r#"("isotropic-ls", "()")"#);
    let o = supple(&["validate", bare.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("no estimator `isotropic-ls`; the estimators are `impedance`, `inverse-covariance`, `sdp`, `wls-higham`"), "{e}");
    assert!(e.contains("`--load LIB`, or `plugins: [\"LIB\"]`"), "{e}");
    // said at the estimator's name, its line shown
    assert!(
        e.contains("fit.ron:23:31: invalid parameters for job `tpgmm-fit`") && e.contains(r#"estimators: [("isotropic-ls", "()")],"#),
        "{e}"
    );
    let o = supple(&["validate", bare.to_str().unwrap(), "--load", gain.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    // a `plugins:` path that is not there is said at its place
    let missing = staged(&dir, "\"libnot_here.so\"", r#"("wls-higham", "()")"#);
    let o = supple(&["validate", missing.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("fit.ron:4:15") && e.contains("no such file") && e.contains("relative to this file"), "{e}");
}

#[test]
fn a_staged_file_s_estimator_parameters_are_checked_before_anything_runs() {
    let dir = tmp("plugins", "early");
    for (estimators, expect) in [
        (r#"("sdp", "(k_min: 1.0, objective: Nuclear)")"#, "estimator `sdp` (built-in)"),
        (r#"("sdp", "(kmin: 1.0)")"#, "kmin"),
        (r#"("wls-higham", "()"), ("diagonal_ls", "()")"#, "no estimator `diagonal_ls`"),
    ] {
        let file = staged(&dir, "", estimators);
        let out = dir.join("out");
        let t0 = Instant::now();
        let o = supple(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        let took = t0.elapsed();
        assert_eq!(o.status.code(), Some(2), "{estimators}: {}", text(&o.stderr));
        let e = text(&o.stderr);
        assert!(e.contains("invalid parameters for job `tpgmm-fit`: estimators:") && e.contains(expect), "{estimators}: {e}");
        assert!(!out.exists(), "{estimators}: nothing ran, nothing was made");
        assert!(took < Duration::from_secs(1), "{estimators}: refused after {took:?}");
    }
}

#[test]
fn a_fit_s_output_folder_is_made_or_refused_before_the_fit_runs() {
    let dir = tmp("plugins", "out");
    let d = demos(&dir);
    let wls_into = |out: &Path| fit(&d, out, &["--components", "1", "--estimator", "wls-higham"]);
    let nested = dir.join("models/today/model.ron");
    let o = wls_into(&nested);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(nested.exists());
    std::fs::write(dir.join("a-file"), b"").unwrap();
    for (out, expect) in [(dir.join("a-file/model.ron"), "cannot make the folder"), (dir.join("models"), "is a folder")] {
        let o = wls_into(&out);
        assert_eq!(o.status.code(), Some(2), "{}", out.display());
        let e = text(&o.stderr);
        assert!(e.contains("--out") && e.contains(expect) && !e.contains("EM"), "{e}");
    }
}
