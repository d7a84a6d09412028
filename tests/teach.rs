//! A lab's session as a person goes through it: `supple lab check` against the simulators
//! with one fault each (the verdict and the exit code), and `supple teach --rehearse`
//! driven in a terminal under tmux (send-keys, capture-pane): a redo, a keep, a discard,
//! a Ctrl-C in the middle of a demonstration and a `--resume` that finishes the plan and
//! learns; `supple reproduce --rehearse` with the model it learned, and its preflight
//! refusing a model the arm cannot render; the kept recordings read by Python's
//! `mcap-ros2-support`, the report's figures.
//! Every address is a free port on 127.0.0.1, every wait bounded, and every process
//! started is killed by its id (the tmux server by its socket) if it outlives its bound.

mod support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use support::{free_port, root, text};

fn tmp(name: &str) -> supple_testing::Scratch {
    support::tmp("teach", name)
}

/// The rehearsal's devices on free loopback ports (RON of the lab file's `krc`, `motive`,
/// `netft`), and the multicast group's port.
struct Ports {
    krc: u16,
    motive: u16,
    group: u16,
    rdt: u16,
    page: u16,
}

impl Ports {
    fn new() -> Ports {
        Ports { krc: free_port(), motive: free_port(), group: free_port(), rdt: free_port(), page: free_port() }
    }
    fn devices(&self, bodies: &str) -> String {
        format!(
            "krc: (listen: \"127.0.0.1:{}\", strategy: JointImpedance, cycle_ms: 1.0),\n    motive: (server: \"127.0.0.1:{}\", local: \"127.0.0.1\", multicast: Some(\"239.255.42.99:{}\"), bodies: [{bodies}], rate_hz: 120.0),\n    netft: (sensor: \"127.0.0.1:{}\", page: Some(\"127.0.0.1:{}\"), rate_hz: 7000.0)",
            self.krc, self.motive, self.group, self.rdt, self.page
        )
    }
}

/// A lab file in `dir`: the committed one's session and rehearsal files, with `devices`
/// for both the lab and the rehearsal, the calibration `calibration`, and `plan`.
fn lab_file(dir: &Path, devices: &str, calibration: &Path, learn: &Path, plan: &str) -> PathBuf {
    let p = |s: &str| root().join("pipelines").join(s).display().to_string();
    let u = |s: &str| root().join("urdf").join(s).display().to_string();
    let text = format!(
        r#"Lab(
    name: "test-lab",
    {devices},
    calibration: {calibration:?},
    payload: (mass_kg: 3.5, com_m: [0.0, 0.0, 0.009]),
    safe_spring: (stiffness: 300.0, damping: 60.0),
    session: (pipeline: {teach:?}, learn: {learn:?}, reproduce: {repro:?}, hold: {hold:?}, max_demonstration_s: 30.0, free_disk_mb: 10),
    rehearsal: (
        {devices},
        pipeline: {rteach:?}, learn: {learn:?}, reproduce: {rrepro:?}, hold: {rhold:?},
        urdf: {arm:?}, payload_urdf: {payload:?},
        seed: 3,
        set: ["scene.situation={{situation}}", "scene.episode_seed=Some({{seed}})"],
        // shorter episodes than the main job's (about 3.5 s): the test's time is the wall clock's
        takes: [("scene.scene", ["(place_corner: Some(0), compliant_s: (1.0, 1.2), stiff_s: (2.0, 2.2))", "(place_corner: Some(2), compliant_s: (1.0, 1.2), stiff_s: (2.0, 2.2))"])],
    ),
    plan: [{plan}],
)
"#,
        calibration = calibration.display().to_string(),
        learn = learn.display().to_string(),
        teach = p("lab/teach.ron"),
        repro = p("lab/reproduce.ron"),
        rteach = p("lab/teach-rehearsal.ron"),
        rrepro = p("assembly-lab.ron"),
        hold = p("lab/hold.ron"),
        rhold = p("lab/hold-rehearsal.ron"),
        arm = u("kuka_lwr4plus.urdf"),
        payload = u("table_payload.urdf"),
    );
    let path = dir.join("lab.ron");
    std::fs::write(&path, text).unwrap();
    path
}

fn calibration() -> PathBuf {
    root().join("pipelines/assembly/mocap_calibration.ron")
}

/// `supple lab check LAB --json`: its exit code and its JSON.
fn lab_check(lab: &Path, extra: &[&str]) -> (i32, Value) {
    let mut args = vec!["lab", "check", lab.to_str().unwrap(), "--json"];
    args.extend(extra);
    let (o, _) = support::finish(support::start(&args), Duration::from_secs(30));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {} / {}", text(&o.stdout), text(&o.stderr)));
    (o.status.code().unwrap_or(-1), v)
}

fn level(v: &Value, device: &str) -> String {
    v["devices"].as_array().unwrap().iter().find(|d| d["device"] == device).unwrap_or_else(|| panic!("no {device} in {v}"))["level"]
        .as_str()
        .unwrap()
        .to_string()
}

/// The three simulators on `ports` (from the libraries, in this process), each with its
/// fault if asked: the KRC left in monitor mode, Motive without the table, the Net F/T
/// reporting an error status every tenth record.
fn simulators(ports: &Ports, krc_monitor: bool, bodies: &[&str], netft_errors: bool) -> impl Drop {
    use supple_fri_sim::krc::{Krc, KrcConfig};
    let mut k = KrcConfig::new(
        "127.0.0.1:0".parse().unwrap(),
        format!("127.0.0.1:{}", ports.krc).parse().unwrap(),
        root().join("urdf/kuka_lwr4plus.urdf"),
    );
    k.payload = Some(root().join("urdf/table_payload.urdf"));
    k.start = !krc_monitor;
    let krc = Krc::start(k).unwrap();
    let named: Vec<(String, i32)> = bodies.iter().enumerate().map(|(i, b)| (b.to_string(), i as i32 + 1)).collect();
    let n = named.len();
    let mut m = supple_optitrack::server::ServerConfig::new(
        format!("127.0.0.1:{}", ports.motive).parse().unwrap(),
        "127.0.0.1".parse().unwrap(),
        named,
    );
    m.data = supple_optitrack::server::ServerData::Multicast {
        group: format!("239.255.42.99:{}", ports.group).parse().unwrap(),
        interface: "127.0.0.1".parse().unwrap(),
        ttl: 0,
    };
    let still = move |_t: f64| (0..n).map(|i| Some(([i as f32, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]))).collect();
    let motive = supple_optitrack::server::Server::start(m, supple_optitrack::server::Motion::Signal(Box::new(still))).unwrap();
    let mut f = supple_netft::simulator::SimConfig::new(format!("127.0.0.1:{}", ports.rdt).parse().unwrap());
    f.page = Some(format!("127.0.0.1:{}", ports.page).parse().unwrap());
    f.status_every = netft_errors.then_some(10);
    let weight = 3.5 * 9.81;
    let netft = supple_netft::simulator::Simulator::start(
        f,
        supple_netft::simulator::Drive::Signal(Box::new(move |_| [0.0, 0.0, -weight, 0.0, 0.0, 0.0])),
    )
    .unwrap();
    struct Sims(#[allow(dead_code)] (Krc, supple_optitrack::server::Server, supple_netft::simulator::Simulator));
    impl Drop for Sims {
        fn drop(&mut self) {}
    }
    Sims((krc, motive, netft))
}

#[test]
fn lab_check_gives_each_fault_its_verdict_and_exits_1_and_0_only_when_all_is_well() {
    let _one = support::one_at_a_time();
    let dir = tmp("check");
    let learn = root().join("pipelines/lab/learn.ron");
    let plan = "(situation: \"Leg(0)\", takes: 1, prompt: \"leg 1\")";
    // all well: exit 0, every device ok
    let ports = Ports::new();
    let lab = lab_file(&dir, &ports.devices("\"leg\", \"table\""), &calibration(), &learn, plan);
    {
        let _sims = simulators(&ports, false, &["leg", "table"], false);
        let (code, v) = lab_check(&lab, &[]);
        assert_eq!(code, 0, "{v}");
        for d in ["krc", "motive", "netft", "clocks", "disk"] {
            assert_eq!(level(&v, d), "ok", "{d}: {v}");
        }
        assert!(v["devices"][0]["figures"]["period_ms_p50"].as_f64().unwrap() > 0.8);
    }
    // each fault alone: the device's verdict FAIL with what to do, the others ok, exit 1
    // (the case, the KRC in monitor mode, Motive's bodies, the Net F/T's errors, the device that fails, its words)
    type Case<'a> = (&'a str, bool, &'a [&'a str], bool, &'a str, &'a str);
    let cases: [Case<'_>; 3] = [
        ("krc", true, &["leg", "table"], false, "krc", "friStart"),
        ("motive", false, &["leg"], false, "motive", "no rigid body \"table\""),
        ("netft", false, &["leg", "table"], true, "netft", "error status"),
    ];
    for (name, monitor, bodies, errors, device, says) in cases {
        let ports = Ports::new();
        let lab = lab_file(&dir, &ports.devices("\"leg\", \"table\""), &calibration(), &learn, plan);
        let _sims = simulators(&ports, monitor, bodies, errors);
        let (code, v) = lab_check(&lab, &[]);
        assert_eq!(code, 1, "{name}: {v}");
        assert_eq!(level(&v, device), "fail", "{name}: {v}");
        let d = v["devices"].as_array().unwrap().iter().find(|d| d["device"] == device).unwrap();
        let words = format!("{} {}", d["summary"].as_str().unwrap(), d["fix"].as_str().unwrap_or(""));
        assert!(words.contains(says), "{name}: {words}");
        // the others do not fail (a loaded machine may make a rate worth a warning)
        for other in ["krc", "motive", "netft"].into_iter().filter(|o| *o != device) {
            assert_ne!(level(&v, other), "fail", "{name}: {other}: {v}");
        }
    }
    // no calibration file: its verdict FAIL, saying how to make one
    let ports = Ports::new();
    let lab = lab_file(&dir, &ports.devices("\"leg\", \"table\""), &dir.join("nowhere.ron"), &learn, plan);
    let _sims = simulators(&ports, false, &["leg", "table"], false);
    let (code, v) = lab_check(&lab, &[]);
    assert_eq!(code, 1, "{v}");
    assert_eq!(level(&v, "calibration"), "fail", "{v}");
    assert!(v["devices"][3]["fix"].as_str().unwrap().contains("supple calibrate mocap"), "{v}");
}

#[test]
fn a_lab_file_with_mistakes_is_refused_with_each_at_its_line_and_column() {
    let dir = tmp("bad_lab");
    let bad = dir.join("bad.ron");
    std::fs::write(
        &bad,
        "Lab(\n    name: \"x\",\n    krc: (listen: \"nowhere\", strategy: Joint),\n    motive: (server: \"127.0.0.1\", local: \"127.0.0.1\", bodies: []),\n    netft: (sensor: \"127.0.0.1\", rate_hz: -1.0),\n    calibration: \"c.ron\",\n    payload: (mass_kg: 3.5),\n    safe_spring: (stiffness: 9000.0, damping: 60.0),\n    session: (pipeline: \"none.ron\", learn: \"none.ron\", reproduce: \"none.ron\"),\n    plan: [],\n)\n",
    )
    .unwrap();
    let (o, _) = support::finish(support::start(&["lab", "check", bad.to_str().unwrap()]), Duration::from_secs(20));
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    for said in [
        "bad.ron:3:19: the KRC's listen \"nowhere\" is not an address",
        "bad.ron:3:40: unknown control strategy",
        "bad.ron:4:63: the rigid bodies: none given",
        "bad.ron:5:43: the record rate is -1",
        "bad.ron:8:30: the safe spring's stiffness is 9000 N/m",
        "bad.ron:9:25: the session's pipeline \"none.ron\": no such file",
        "bad.ron:10:11: the plan is empty",
        "the lab has no `rehearsal`",
    ] {
        assert!(e.contains(said), "{said:?} not in:\n{e}");
    }
}

/// A tmux server of this test's own (its socket in the scratch folder), killed with it.
struct Tmux {
    socket: PathBuf,
}

impl Tmux {
    fn cmd(&self, args: &[&str]) -> std::process::Output {
        Command::new("tmux").arg("-S").arg(&self.socket).args(args).output().expect("tmux")
    }
    /// The screen now.
    fn screen(&self) -> String {
        text(&self.cmd(&["capture-pane", "-p", "-t", "s"]).stdout)
    }
    fn keys(&self, keys: &[&str]) {
        let mut a = vec!["send-keys", "-t", "s"];
        a.extend(keys);
        assert!(self.cmd(&a).status.success());
    }
    /// Waits (at most `bound`) until the screen shows `what`; fails with the screen.
    fn wait_for(&self, what: &str, bound: Duration) -> String {
        let t0 = Instant::now();
        loop {
            let s = self.screen();
            if s.contains(what) {
                return s;
            }
            assert!(t0.elapsed() < bound, "no {what:?} on the screen within {bound:?}:\n{s}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }
    /// Starts `supple` with `args` in a new session, its exit code written to `code`.
    fn start(&self, args: &str, code: &Path) {
        let line = format!("cd {} && {} {args}; echo $? > {}; sleep 600", root().display(), env!("CARGO_BIN_EXE_supple"), code.display());
        // a server killed a moment ago may still hold its socket: a few tries, 200 ms apart
        let mut tries = 0;
        loop {
            let o = self.cmd(&["new-session", "-d", "-s", "s", "-x", "110", "-y", "34", &line]);
            tries += 1;
            if o.status.success() {
                return;
            }
            assert!(tries < 10, "tmux: {}", text(&o.stderr));
            std::thread::sleep(Duration::from_millis(200));
        }
    }
    /// Kills the server and waits (at most 5 s) until it is gone.
    fn end(&self) {
        let _ = self.cmd(&["kill-server"]);
        let t0 = Instant::now();
        while self.cmd(&["has-session"]).status.success() && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = std::fs::remove_file(&self.socket);
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        self.end();
    }
}

fn wait_code(code: &Path, bound: Duration) -> i32 {
    let t0 = Instant::now();
    loop {
        if let Some(c) = std::fs::read_to_string(code).ok().and_then(|s| s.trim().parse().ok()) {
            return c;
        }
        assert!(t0.elapsed() < bound, "the session did not end within {bound:?}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn session(dir: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(dir.join("session.json")).unwrap()).unwrap()
}

/// A fit and report for the test's few demonstrations: the lab's rehearsal learning with
/// three components, one EM start, one reproduction.
fn test_learn(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("pipelines/lab/learn-rehearsal.ron")).unwrap();
    let text = text
        .replace("components: 5", "components: 3")
        .replace("restarts: 8", "restarts: 1")
        .replace(r#"["Leg(0)", "Leg(1)", "Leg(2)", "Leg(3)", "Center", "UpsideDown(1)"]"#, r#"["Leg(0)"]"#)
        .replace("\"../assembly/reproduce.ron\"", &format!("{:?}", root().join("pipelines/assembly/reproduce.ron").display().to_string()));
    let p = dir.join("learn.ron");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_rehearsed_session_in_a_terminal_with_a_redo_a_discard_a_ctrl_c_and_a_resume_learns_from_what_was_kept() {
    if Command::new("tmux").arg("-V").output().is_err() {
        eprintln!("skipping: no tmux (`apt-get install tmux`)");
        return;
    }
    let _one = support::one_at_a_time();
    let dir = tmp("session");
    let ports = Ports::new();
    let learn = test_learn(&dir);
    let plan = "(situation: \"Leg(0)\", takes: 2, prompt: \"leg 1: hold the table for the screwing\"), (situation: \"Leg(2)\", takes: 1, prompt: \"leg 3: hold the table for the screwing\")";
    let lab = lab_file(&dir, &ports.devices("\"leg\""), &calibration(), &learn, plan);
    let out = dir.join("session");
    let tmux = Tmux { socket: dir.join("tmux.sock") };
    let code = dir.join("code");
    let args = format!("teach {} --out {} --rehearse", lab.display(), out.display());
    tmux.start(&args, &code);
    let long = Duration::from_secs(60);
    // the first demonstration: recorded, stopped early with space, redone
    tmux.wait_for("1 of 3: Leg(0), take 1 of 2", long);
    let prompt = tmux.wait_for("space: start recording", long);
    assert!(prompt.contains("the devices were checked"), "{prompt}");
    tmux.keys(&["Space"]);
    let live = tmux.wait_for("● REC", long);
    std::thread::sleep(Duration::from_millis(1500));
    let live_later = tmux.screen();
    std::fs::write(dir.join("recording.txt"), &live_later).unwrap();
    assert!(live.contains("devices") && live_later.contains("/mocap/leg") && live_later.contains("KRC"), "{live_later}");
    tmux.keys(&["Space"]);
    let summary = tmux.wait_for("k: keep", long);
    assert!(summary.contains("/lwr/tool") && summary.contains("peak force"), "{summary}");
    tmux.keys(&["r"]);
    // again, to the scene's end this time, and kept
    tmux.wait_for("the same demonstration again", long);
    tmux.keys(&["Space"]);
    tmux.wait_for("● REC", long);
    let summary = tmux.wait_for("k: keep", long);
    std::fs::write(dir.join("summary.txt"), &summary).unwrap();
    tmux.keys(&["k"]);
    // the second: discarded
    tmux.wait_for("2 of 3: Leg(0), take 2 of 2", long);
    tmux.keys(&["Space"]);
    tmux.wait_for("● REC", long);
    tmux.wait_for("k: keep", long);
    tmux.keys(&["d"]);
    // the third: a while at its prompt (the arm held by the hold pipeline), then Ctrl-C in
    // the middle of its recording
    tmux.wait_for("3 of 3: Leg(2)", long);
    std::thread::sleep(Duration::from_millis(1500));
    tmux.keys(&["Space"]);
    tmux.wait_for("● REC", long);
    std::thread::sleep(Duration::from_millis(1500));
    tmux.keys(&["C-c"]);
    assert_eq!(wait_code(&code, long), 130, "{}", tmux.screen());
    let s = session(&out);
    let status: Vec<&str> = s["takes"].as_array().unwrap().iter().map(|t| t["status"].as_str().unwrap()).collect();
    assert_eq!(status, ["kept", "discarded", "pending"], "{s}");
    assert_eq!(s["takes"][0]["attempts"], 2);
    assert!(out.join("demos/01-leg-0/demo.mcap").is_file());
    assert!(out.join("demos/01-leg-0/overrides.txt").is_file());
    assert!(!out.join("demos/02-leg-0").exists());
    assert!(out.join("interrupted/03-leg-2-attempt-1/demo.mcap").is_file(), "the demonstration cut short is set aside, whole");
    // between demonstrations the arm was held: the hold's last run (1.5 s at the third
    // prompt) was in command mode at the sink's safe spring for most of it
    let hold: Value = serde_json::from_slice(&std::fs::read(out.join("hold/stats.json")).unwrap()).unwrap();
    assert!(support::counter(&hold, "lwr", "command_cycles") > 700, "{hold}");
    let said = tmux.screen();
    assert!(said.contains("interrupted: 1 demonstrations kept") && said.contains("--resume"), "{said}");
    tmux.end();
    // resumed: the third again, kept, then the fit and the report
    let _ = std::fs::remove_file(&code);
    tmux.start(&format!("{args} --resume"), &code);
    tmux.wait_for("3 of 3: Leg(2)", long);
    tmux.keys(&["Space"]);
    tmux.wait_for("● REC", long);
    tmux.wait_for("k: keep", long);
    tmux.keys(&["k"]);
    assert_eq!(wait_code(&code, Duration::from_secs(600)), 0, "{}", tmux.screen());
    let end = tmux.screen();
    assert!(end.contains("the model:") && end.contains("the report:"), "{end}");
    let s = session(&out);
    assert_eq!(s["takes"][2]["status"], "kept");
    assert!(out.join("fit/model-wls-higham.ron").is_file());
    let report: Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let fit: Value = serde_json::from_slice(&std::fs::read(out.join("fit/fit.json")).unwrap()).unwrap();
    assert_eq!(fit["demos"], 2, "the fit learned from the two kept demonstrations: {fit}");
    assert!(report["reproductions"].as_array().is_some_and(|r| r.len() == 1), "{report}");
    // the report's figures: three components' stiffness, each finite and positive, and
    // each against the simulated teacher's truth
    let wls = &report["estimators"]["wls-higham"];
    let traces: Vec<f64> = wls["stiffness_trace"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(traces.len() == 3 && traces.iter().all(|t| t.is_finite() && *t > 0.0), "{wls}");
    assert_eq!(wls["relative_error"].as_array().map(Vec::len), Some(3), "{wls}");
    assert!(wls["stiff_to_compliant_ratio"].as_f64().is_some_and(|r| r > 1.0), "{wls}");
    // the model on the (simulated) arm: the preflight, then the reproduction
    let model = out.join("fit/model-wls-higham.ron");
    let repro = dir.join("reproduce");
    let (o, _) = support::finish(
        support::start(&[
            "reproduce",
            lab.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "--rehearse",
            "--duration",
            "3",
            "--out",
            repro.to_str().unwrap(),
        ]),
        Duration::from_secs(120),
    );
    let said = text(&o.stderr);
    assert!(o.status.success(), "{said}");
    assert!(said.contains("ok   model        3 components by wls-higham, stiffness eigenvalues") && said.contains("ok   krc"), "{said}");
    let rec = supple_recording::read_recording(&repro.join("reproduction.mcap")).unwrap();
    let cmds = rec.topic("/policy/cmd").map_or(0, |i| rec.of_topic(i).count());
    assert!(cmds > 2000, "{cmds} commands in 3 s");
    // a model the arm cannot render is refused before anything runs
    let mut m = supple_tpgmm::TpGmm::load(&model).unwrap();
    m.stiffness.as_mut().unwrap().matrices[1] = [9000.0, 0.0, 0.0, 0.0, 9000.0, 0.0, 0.0, 0.0, 9000.0];
    let stiff = dir.join("too-stiff.ron");
    m.save(&stiff).unwrap();
    let (o, _) = support::finish(
        support::start(&["reproduce", lab.to_str().unwrap(), "--model", stiff.to_str().unwrap(), "--rehearse"]),
        Duration::from_secs(60),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("component 1's stiffness has an eigenvalue of 9000.0 N/m: outside 0 to the LWR's 5000 N/m"),
        "{}",
        text(&o.stderr)
    );
    // the kept recordings, as another tool reads them
    if let Err(why) = support::python_imports("mcap_ros2.reader", "mcap-ros2-support") {
        eprintln!("skipping the Python reading: {why}");
        return;
    }
    let script = r#"
import sys, glob
from mcap_ros2.reader import read_ros2_messages
for f in sorted(glob.glob(sys.argv[1] + "/demos/*/demo.mcap")):
    n = {}
    for m in read_ros2_messages(f):
        n[m.channel.topic] = n.get(m.channel.topic, 0) + 1
    print(f.split("/")[-2], n.get("/lwr/tool", 0), n.get("/load/spring", 0), n.get("/mocap/leg", 0))
"#;
    let o = Command::new("python3").args(["-c", script, out.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let lines: Vec<String> = text(&o.stdout).lines().map(str::to_string).collect();
    assert_eq!(lines.len(), 2, "{lines:?}");
    for l in &lines {
        let n: Vec<u64> = l.split_whitespace().skip(1).map(|x| x.parse().unwrap()).collect();
        // a demonstration of about 3.5 s: thousands of poses and wrenches, hundreds of frames
        assert!(n[0] > 2500 && n[1] > 2500 && n[2] > 250, "{l}");
    }
}
