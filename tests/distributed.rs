//! The assembly's reproduction spread over three processes (`pipelines/distributed/`:
//! sensing, control, robot) on the loopback interface, against the same file run in one
//! process; a sensing host killed mid-screwing and restarted; a host refused for a wrong
//! password. Every process is started by this test and killed by its id if it outlives
//! its bound; scouting is off and every endpoint is on 127.0.0.1.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::OnceLock;
use std::time::{Duration, Instant};
use supple_msgs::{Msg, MsgType};

mod support;
use support::{finish, free_port, signal, start, text};

const FILE: &str = "pipelines/distributed/reproduce.ron";
const PIPELINE: &str = "reproduce_distributed";

fn tmp(name: &str) -> PathBuf {
    support::tmp("distributed", name)
}

/// A model fitted by the main job's CI pipeline (its demonstrations and fit), once per
/// test process.
fn model() -> &'static Path {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL.get_or_init(|| {
        let dir = tmp("main_job");
        let o = finish(start(&["run", "pipelines/assembly/ci.ron", "--out", dir.to_str().unwrap(), "--quiet"]), Duration::from_secs(300)).0;
        assert!(o.status.success(), "the main job: {}", text(&o.stderr));
        dir.join("fit/model-wls-higham.ron")
    })
}

/// The three hosts' endpoints, free ports on 127.0.0.1 (over the file's, so tests can
/// run side by side).
struct Ports {
    robot: String,
    control: String,
    sensing: String,
}

impl Ports {
    fn new() -> Self {
        let e = || format!("tcp/127.0.0.1:{}", free_port());
        Ports { robot: e(), control: e(), sensing: e() }
    }
    /// The flags of one host: it listens on its endpoint and connects to those before it.
    fn flags(&self, host: &str) -> Vec<String> {
        let mut f = vec!["--listen".to_string()];
        match host {
            "robot" => f.push(self.robot.clone()),
            "control" => f.extend([self.control.clone(), "--connect".into(), self.robot.clone()]),
            _ => f.extend([self.sensing.clone(), "--connect".into(), self.robot.clone(), "--connect".into(), self.control.clone()]),
        }
        f
    }
}

fn host(host: &str, ports: &Ports, out: &Path, extra: &[&str]) -> Child {
    let model = format!("policy.model={:?}", model().display().to_string());
    let mut args: Vec<String> =
        ["run", FILE, "--host", host, "--set", &model, "--out", out.to_str().unwrap(), "--quiet", "-v"].map(String::from).to_vec();
    args.extend(ports.flags(host));
    args.extend(extra.iter().map(|s| s.to_string()));
    start(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

fn figures(recording: &Path) -> serde_json::Value {
    supple_assembly::report::reproduction_figures(recording, "Leg(0)").unwrap()
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

#[test]
fn the_reproduction_over_three_hosts_meets_the_one_process_figures() {
    let dir = tmp("three");
    let model = format!("policy.model={:?}", model().display().to_string());
    // one process: the same file, the same wall clock, every node here
    let one = dir.join("one");
    let o = finish(start(&["run", FILE, "--set", &model, "--out", one.to_str().unwrap(), "--quiet"]), Duration::from_secs(120)).0;
    assert!(o.status.success(), "one process: {}", text(&o.stderr));
    // three processes, started robot first, sensing (the scene, which ends the episode) last
    let ports = Ports::new();
    let robot = host("robot", &ports, &dir.join("robot"), &[]);
    let control = host("control", &ports, &dir.join("control"), &[]);
    let sensing = host("sensing", &ports, &dir.join("sensing"), &[]);
    let s = finish(sensing, Duration::from_secs(120)).0;
    assert!(s.status.success(), "sensing: {}", text(&s.stderr));
    // the episode is over: the others wind down on SIGINT (the arm ramps to its safe
    // stiffness) and keep what they recorded
    signal(&robot, "INT");
    signal(&control, "INT");
    let (r, c) = (finish(robot, Duration::from_secs(30)).0, finish(control, Duration::from_secs(30)).0);
    assert_eq!(r.status.code(), Some(130), "robot: {}", text(&r.stderr));
    assert_eq!(c.status.code(), Some(130), "control: {}", text(&c.stderr));
    let (a, b) = (figures(&one.join("reproduction.mcap")), figures(&dir.join("robot/reproduction.mcap")));
    eprintln!("one process: {a}\nthree hosts: {b}");
    // the same component carries the screwing, the arm is stiff while screwing and
    // compliant while moving in both, and the figures agree within what the extra
    // transport delay (one tick each way on the person-arm loop) and wall-clock jitter
    // move them: 15 % on the ratio, 1.5 mm on the deflection (of ~5 mm)
    assert_eq!(a["screwing_component"], b["screwing_component"], "{a}\n{b}");
    let (ra, rb) = (f(&a, "screwing_to_moving_ratio"), f(&b, "screwing_to_moving_ratio"));
    assert!(ra > 4.0 && rb > 4.0, "ratios {ra} and {rb}");
    assert!((rb / ra - 1.0).abs() < 0.15, "ratio {rb} over three hosts, {ra} in one process");
    let (da, db) = (f(&a, "deflection_screwing_mm"), f(&b, "deflection_screwing_mm"));
    assert!((da - db).abs() < 1.5, "deflection {db} mm over three hosts, {da} mm in one process");
    // stale inputs only at the very start (waiting for the other hosts) and the end
    assert!(f(&b, "safe_mode_fraction") < 0.1, "{b}");
    // the events: each host saw the others join, and sensing leave at the end
    let control_log = text(&c.stderr);
    assert!(control_log.contains("host robot is alive") && control_log.contains("host sensing is alive"), "{control_log}");
    assert!(control_log.contains("host sensing lost"), "{control_log}");
}

/// The commands on the wire, as the robot host receives them: (stamp s, trace, safe mode).
fn watch_commands(ports: &Ports) -> std::sync::mpsc::Receiver<(f64, f64, bool)> {
    let (tx, rx) = std::sync::mpsc::channel();
    let options = supple_zenoh::ZenohOptions {
        connect: vec![ports.robot.clone()],
        listen: vec![format!("tcp/127.0.0.1:{}", free_port())],
        connect_timeout_s: Some(30.0),
        ..Default::default()
    };
    std::thread::spawn(move || {
        let mut tap = supple_zenoh::tap::Tap::open(&options).expect("a session");
        let samples = tap.subscribe(&format!("supple/{PIPELINE}/policy/cmd")).expect("subscribed");
        // bounded: the test's own bound is shorter; this thread ends with the process
        let deadline = Instant::now() + Duration::from_secs(180);
        while let Some(s) = supple_zenoh::tap::recv_until(&samples, deadline) {
            if let Ok(Msg::Impedance(c)) = MsgType::Impedance.decode(&s.payload) {
                if tx.send((c.header.stamp.as_secs_f64(), c.stiffness[0] + c.stiffness[4] + c.stiffness[8], c.safe_mode)).is_err() {
                    break;
                }
            }
        }
    });
    rx
}

/// Waits (at most `bound`) for a command that satisfies `what`; returns it.
fn wait_for(
    rx: &std::sync::mpsc::Receiver<(f64, f64, bool)>,
    bound: Duration,
    what: impl Fn(f64, bool) -> bool,
) -> Option<(f64, f64, bool)> {
    let deadline = Instant::now() + bound;
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok(c) if what(c.1, c.2) => return Some(c),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
    None
}

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

#[test]
fn killing_the_sensing_host_mid_screwing_puts_the_commands_in_safe_mode_and_a_restart_brings_them_back() {
    let dir = tmp("kill");
    let ports = Ports::new();
    let long = ["--set", "clock=Wall(rate_hz: 1000, duration_s: Some(90.0))"];
    let robot = host("robot", &ports, &dir.join("robot"), &long);
    let control = host("control", &ports, &dir.join("control"), &long);
    let cmds = watch_commands(&ports);
    let sensing = host("sensing", &ports, &dir.join("sensing"), &[]);
    // mid-screwing: the policy stiff (trace above 3000 N/m; safe is 600, moving ~500)
    let stiff = wait_for(&cmds, Duration::from_secs(60), |trace, safe| !safe && trace > 3000.0);
    assert!(stiff.is_some(), "the policy never became stiff");
    std::thread::sleep(Duration::from_millis(500));
    let killed_at = unix_now();
    signal(&sensing, "KILL");
    let _ = finish(sensing, Duration::from_secs(10));
    // the leg's motion capture is gone: safe mode within max_age_s (0.35 s), at the safe
    // stiffness within max_age_s + ramp_s (0.85 s); 50 ms over each for the transport
    // and a loaded machine's late ticks
    let safe = wait_for(&cmds, Duration::from_secs(10), |_, safe| safe).expect("safe mode");
    let at_safe = wait_for(&cmds, Duration::from_secs(10), |trace, safe| safe && (trace - 600.0).abs() < 1.0).expect("the safe stiffness");
    // stamps are the control host's Unix time (this machine's clock)
    let (to_safe, to_floor) = (safe.0 - killed_at, at_safe.0 - killed_at);
    assert!(to_safe <= 0.35 + 0.05, "safe mode {to_safe:.3} s after the kill");
    assert!(to_floor <= 0.85 + 0.05, "at the safe stiffness {to_floor:.3} s after the kill");
    // the sensing host restarts: the others were not restarted; a new person comes, and
    // the stiff behaviour with them
    let sensing = host("sensing", &ports, &dir.join("sensing2"), &[]);
    let fresh = wait_for(&cmds, Duration::from_secs(30), |_, safe| !safe).expect("out of safe mode");
    let stiff_again = wait_for(&cmds, Duration::from_secs(60), |trace, safe| !safe && trace > 3000.0).expect("stiff again");
    eprintln!(
        "killed at {killed_at:.3}; safe mode +{to_safe:.3} s, safe stiffness +{to_floor:.3} s; fresh again at +{:.3} s, stiff at +{:.3} s",
        fresh.0 - killed_at,
        stiff_again.0 - killed_at
    );
    signal(&sensing, "INT");
    let _ = finish(sensing, Duration::from_secs(30));
    signal(&robot, "INT");
    signal(&control, "INT");
    let (r, c) = (finish(robot, Duration::from_secs(30)).0, finish(control, Duration::from_secs(30)).0);
    // every event logged with its time, on the host that saw it
    let (rl, cl) = (text(&r.stderr), text(&c.stderr));
    assert!(cl.contains("host sensing lost") && cl.matches("host sensing is alive").count() >= 2, "{cl}");
    assert!(cl.contains("policy input missing, stale or invalid") && cl.contains("policy inputs fresh again"), "{cl}");
    assert!(rl.contains("host sensing lost"), "{rl}");
    // the robot host recorded the commands it received through it all
    let rec = supple_recording::read_recording(&dir.join("robot/reproduction.mcap")).unwrap();
    let topic = rec.topic("/policy/cmd").unwrap();
    let safe_cmds = rec.of_topic(topic).filter(|(_, m)| matches!(m, Msg::Impedance(c) if c.safe_mode)).count();
    assert!(safe_cmds > 300, "{safe_cmds} safe commands recorded");
}

#[test]
fn a_host_with_a_wrong_password_is_refused() {
    let dir = tmp("password");
    std::fs::write(dir.join("users.txt"), "robot:s3cret\ncontrol:c0ntrol\n").unwrap();
    let conf = |name: &str, user: &str, password: &str, dictionary: bool| {
        let dict = if dictionary { format!(", dictionary_file: {:?}", dir.join("users.txt").display().to_string()) } else { String::new() };
        let path = dir.join(name);
        std::fs::write(&path, format!("{{ transport: {{ auth: {{ usrpwd: {{ user: {user:?}, password: {password:?}{dict} }} }} }} }}"))
            .unwrap();
        path.display().to_string()
    };
    let (robot_conf, good, bad) = (
        conf("robot.json5", "robot", "s3cret", true),
        conf("good.json5", "control", "c0ntrol", false),
        conf("bad.json5", "control", "wrong", false),
    );
    let spread = dir.join("spread.ron");
    std::fs::write(
        &spread,
        r#"Pipeline(
    name: "auth",
    clock: Wall(rate_hz: 100, duration_s: Some(6.0)),
    nodes: {
        "gen": (plugin: "signal", host: "robot", params: (shape: Constant, amplitude: [2, 0, 0, 0, 0, 0])),
        "show": (plugin: "printer", host: "control", rate_hz: 10),
    },
    links: ["gen.out -> show.in"],
)"#,
    )
    .unwrap();
    let (a, b) = (format!("tcp/127.0.0.1:{}", free_port()), format!("tcp/127.0.0.1:{}", free_port()));
    let f = spread.to_str().unwrap();
    let robot = start(&["run", f, "--host", "robot", "--listen", &a, "--config", &robot_conf, "--quiet"]);
    std::thread::sleep(Duration::from_millis(300));
    let refused =
        start(&["run", f, "--host", "control", "--connect", &a, "--listen", &b, "--config", &bad, "--connect-timeout", "2", "--quiet"]);
    let o = finish(refused, Duration::from_secs(20)).0;
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    assert!(e.contains("host control: cannot open the Zenoh session") && e.contains("refused the user or password"), "{e}");
    assert!(!text(&o.stdout).contains("show "), "a refused host ran its nodes: {}", text(&o.stdout));
    // the right password is let in, and its printer shows what the robot host sends
    let good_run = start(&["run", f, "--host", "control", "--connect", &a, "--listen", &b, "--config", &good, "--quiet"]);
    let c = finish(good_run, Duration::from_secs(30)).0;
    assert!(c.status.success(), "{}", text(&c.stderr));
    assert!(text(&c.stdout).contains("show "), "{}", text(&c.stdout));
    let r = finish(robot, Duration::from_secs(30)).0;
    assert!(r.status.success(), "{}", text(&r.stderr));
}
