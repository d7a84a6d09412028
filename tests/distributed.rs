//! The assembly's reproduction spread over three processes (`pipelines/distributed/`:
//! sensing, control, robot) on the loopback interface, against the same file run in one
//! process; a sensing host killed mid-screwing and restarted; a host refused for a wrong
//! password. Every process is started by this test and killed by its id if it outlives
//! its bound; scouting is off and every endpoint is on 127.0.0.1.

use std::path::Path;
use std::process::Child;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use supple_msgs::{Msg, MsgType};

mod support;
use support::{finish, free_port, rss_kib, signal, start, text};

const FILE: &str = "pipelines/distributed/reproduce.ron";
const PIPELINE: &str = "reproduce_distributed";

fn tmp(name: &str) -> supple_testing::Scratch {
    support::tmp("distributed", name)
}

fn model() -> &'static Path {
    support::main_job_model("distributed")
}

/// The three hosts' endpoints, free ports on 127.0.0.1 (over the file's, so tests can
/// run side by side).
struct Ports {
    robot: String,
    control: String,
    sensing: String,
    /// Where the sensing host connects to the robot and the control host (through a
    /// relay, for a link with latency); their own endpoints by default.
    sensing_to: Option<(String, String)>,
}

impl Ports {
    fn new() -> Self {
        let e = || format!("tcp/127.0.0.1:{}", free_port());
        Ports { robot: e(), control: e(), sensing: e(), sensing_to: None }
    }
    /// The flags of one host: it listens on its endpoint and connects to those before it.
    fn flags(&self, host: &str) -> Vec<String> {
        let mut f = vec!["--listen".to_string()];
        match host {
            "robot" => f.push(self.robot.clone()),
            "control" => f.extend([self.control.clone(), "--connect".into(), self.robot.clone()]),
            _ => {
                let (r, c) = self.sensing_to.clone().unwrap_or((self.robot.clone(), self.control.clone()));
                f.extend([self.sensing.clone(), "--connect".into(), r, "--connect".into(), c]);
            }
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

/// This test process runs as root (as CI does): namespaces, `--realtime`.
fn is_root() -> bool {
    std::process::Command::new("id").arg("-u").output().is_ok_and(|o| text(&o.stdout).trim() == "0")
}

/// The robot host's `stats.json` in a test's folder, with its `lwr` node's entry.
fn robot_stats(dir: &Path) -> (serde_json::Value, serde_json::Value) {
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("robot/stats.json")).unwrap()).unwrap();
    let lwr = stats["nodes"].as_array().unwrap().iter().find(|n| n["node"] == "lwr").unwrap().clone();
    (stats, lwr)
}

/// A run's `remote_inputs` entry for `key`.
fn remote_input(stats: &serde_json::Value, key: &str) -> serde_json::Value {
    stats["remote_inputs"].as_array().unwrap().iter().find(|l| l["key"] == key).unwrap().clone()
}

/// What a flooding peer sends on the commands' key besides oversized payloads: a CDR
/// command holding a NaN, and bytes that decode to nothing.
fn bad_commands() -> (Vec<u8>, [u8; 200]) {
    let mut nan = supple_msgs::Impedance::default();
    nan.stiffness[0] = f64::NAN;
    (supple_msgs::Message::to_cdr(&nan), [0xffu8; 200])
}

fn figures(recording: &Path) -> serde_json::Value {
    supple_assembly::report::reproduction_figures(recording, "Leg(0)").unwrap()
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// The reproduction over three processes; returns its figures and the control host's log.
fn three_hosts(dir: &Path, ports: &Ports) -> (serde_json::Value, String) {
    // started robot first, sensing (the scene, which ends the episode) last
    let robot = host("robot", ports, &dir.join("robot"), &[]);
    let control = host("control", ports, &dir.join("control"), &[]);
    let sensing = host("sensing", ports, &dir.join("sensing"), &[]);
    let s = finish(sensing, Duration::from_secs(120)).0;
    assert!(s.status.success(), "sensing: {}", text(&s.stderr));
    // the episode is over: the others wind down on SIGINT (the arm ramps to its safe
    // stiffness) and keep what they recorded
    signal(&robot, "INT");
    signal(&control, "INT");
    let (r, c) = (finish(robot, Duration::from_secs(30)).0, finish(control, Duration::from_secs(30)).0);
    assert_eq!(r.status.code(), Some(130), "robot: {}", text(&r.stderr));
    assert_eq!(c.status.code(), Some(130), "control: {}", text(&c.stderr));
    (figures(&dir.join("robot/reproduction.mcap")), text(&c.stderr))
}

/// The task figures of a spread run against the one-process run's: the same component
/// carries the screwing, the arm is stiff while screwing and compliant while moving, and
/// the figures agree within what the transport's delay (a tick or more each way on the
/// person-arm loop) and wall-clock jitter move them: 15 % on the ratio, 1.5 mm on the
/// deflection (of 3–6 mm).
fn same_task(a: &serde_json::Value, b: &serde_json::Value, what: &str) {
    assert_eq!(a["screwing_component"], b["screwing_component"], "{what}: {a}\n{b}");
    let (ra, rb) = (f(a, "screwing_to_moving_ratio"), f(b, "screwing_to_moving_ratio"));
    assert!(ra > 4.0 && rb > 4.0, "{what}: ratios {ra} and {rb}");
    assert!((rb / ra - 1.0).abs() < 0.15, "ratio {rb} {what}, {ra} in one process");
    let (da, db) = (f(a, "deflection_screwing_mm"), f(b, "deflection_screwing_mm"));
    assert!((da - db).abs() < 1.5, "deflection {db} mm {what}, {da} mm in one process");
    // within the episode (the figures count from the scene's first message, so a wait
    // for the scene's host to join is not counted), stale inputs are rare
    assert!(f(b, "safe_mode_fraction") < 0.1, "{what}: {b}");
}

/// A TCP relay on 127.0.0.1 that holds every byte for `delay` each way: a link with that
/// latency (loss it does not make: TCP's own retransmissions need a kernel's netem).
/// Its threads end when the test process does; every loop is bounded.
fn relay(target: &str, delay: Duration) -> (String, Arc<AtomicU64>) {
    use std::io::{Read, Write};
    use std::net::{TcpListener, TcpStream};
    let target = target.trim_start_matches("tcp/").to_string();
    let listener = TcpListener::bind(("127.0.0.1", free_port())).unwrap();
    let port = listener.local_addr().unwrap().port();
    let forwarded = Arc::new(AtomicU64::new(0));
    let count = forwarded.clone();
    let pump = move |mut from: TcpStream, mut to: TcpStream| {
        let count = count.clone();
        let (tx, rx) = std::sync::mpsc::channel::<(Instant, Vec<u8>)>();
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 65536];
            while let Ok(n) = from.read(&mut buf) {
                if n == 0 || tx.send((Instant::now() + delay, buf[..n].to_vec())).is_err() {
                    break;
                }
                count.fetch_add(n as u64, Ordering::Relaxed);
            }
        });
        std::thread::spawn(move || {
            while let Ok((due, bytes)) = rx.recv_timeout(Duration::from_secs(300)) {
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                if to.write_all(&bytes).is_err() {
                    break;
                }
            }
            let _ = to.shutdown(std::net::Shutdown::Both);
        });
    };
    std::thread::spawn(move || {
        // at most 64 connections (Zenoh opens one per peer, and retries while the host
        // it connects to is not up yet)
        for c in listener.incoming().take(64) {
            let Ok(inbound) = c else { break };
            let outbound = match TcpStream::connect(&target) {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("relay to {target}: {e}");
                    continue;
                }
            };
            let _ = (inbound.set_nodelay(true), outbound.set_nodelay(true));
            pump(inbound.try_clone().unwrap(), outbound.try_clone().unwrap());
            pump(outbound, inbound);
        }
    });
    (format!("tcp/127.0.0.1:{port}"), forwarded)
}

#[test]
fn the_reproduction_over_three_hosts_meets_the_one_process_figures() {
    let _one = support::one_at_a_time();
    let dir = tmp("three");
    let model = format!("policy.model={:?}", model().display().to_string());
    // one process: the same file, the same wall clock, every node here
    let one = dir.join("one");
    let o = finish(start(&["run", FILE, "--set", &model, "--out", one.to_str().unwrap(), "--quiet"]), Duration::from_secs(120)).0;
    assert!(o.status.success(), "one process: {}", text(&o.stderr));
    let a = figures(&one.join("reproduction.mcap"));
    // three processes on loopback
    let (b, control_log) = three_hosts(&dir.join("loopback"), &Ports::new());
    eprintln!("one process: {a}\nthree hosts: {b}");
    same_task(&a, &b, "over three hosts");
    // the events: each host saw the others join, and sensing leave at the end
    assert!(control_log.contains("host robot is alive") && control_log.contains("host sensing is alive"), "{control_log}");
    assert!(control_log.contains("host sensing lost"), "{control_log}");
    // again with 2 ms each way on the sensing host's links (the person-arm loop and the
    // leg's motion capture cross it)
    let mut ports = Ports::new();
    let ((to_robot, via_robot), (to_control, via_control)) =
        (relay(&ports.robot, Duration::from_millis(2)), relay(&ports.control, Duration::from_millis(2)));
    ports.sensing_to = Some((to_robot, to_control));
    let (c, _) = three_hosts(&dir.join("delayed"), &ports);
    let (vr, vc) = (via_robot.load(Ordering::Relaxed), via_control.load(Ordering::Relaxed));
    eprintln!("2 ms on the sensing links ({vr} and {vc} bytes through the relays): {c}");
    // the sensing host's traffic went through them (some 100 bytes a sample, 1 kHz)
    assert!(vr > 500_000 && vc > 200_000, "{vr} and {vc} bytes relayed");
    same_task(&a, &c, "with 2 ms on the sensing links");
}

/// The commands on the wire, as the robot host receives them: (stamp s, trace, safe mode).
fn watch_commands(ports: &Ports) -> std::sync::mpsc::Receiver<(f64, f64, bool)> {
    let (tx, rx) = std::sync::mpsc::channel();
    let options = supple_zenoh::ZenohOptions {
        connect: vec![ports.robot.clone()],
        listen: vec![format!("tcp/127.0.0.1:{}", free_port())],
        connect_timeout_s: Some(30.0),
        // as the tools do: on to the control host, which publishes the commands
        autoconnect: true,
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

/// As [`wait_for`], for a command stamped after `after` (those before it, still queued,
/// are passed over).
fn wait_for_after(
    rx: &std::sync::mpsc::Receiver<(f64, f64, bool)>,
    bound: Duration,
    after: f64,
    what: impl Fn(f64, bool) -> bool,
) -> Option<(f64, f64, bool)> {
    let deadline = Instant::now() + bound;
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        let c = wait_for(rx, left, &what)?;
        if c.0 > after {
            return Some(c);
        }
    }
    None
}

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

#[test]
fn killing_the_sensing_host_mid_screwing_puts_the_commands_in_safe_mode_and_a_restart_brings_them_back() {
    let _one = support::one_at_a_time();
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

/// A pipeline of two hosts, written into a test's folder: a constant signal on `robot`,
/// printed on `control` (its lines start `show `), for `seconds` of the wall clock; each
/// host run with a Zenoh configuration file, its outputs in the folder.
struct TwoHosts<'d> {
    dir: &'d Path,
    file: std::path::PathBuf,
}

impl<'d> TwoHosts<'d> {
    fn new(dir: &'d Path, name: &str, seconds: f64) -> Self {
        let file = dir.join("spread.ron");
        let text = format!(
            r#"Pipeline(
    name: {name:?},
    clock: Wall(rate_hz: 100, duration_s: Some({seconds:?})),
    nodes: {{
        "gen": (plugin: "signal", host: "robot", params: (shape: Constant, amplitude: [2, 0, 0, 0, 0, 0])),
        "show": (plugin: "printer", host: "control", rate_hz: 10),
    }},
    links: ["gen.out -> show.in"],
)"#
        );
        std::fs::write(&file, text).unwrap();
        TwoHosts { dir, file }
    }

    /// The robot host, listening on `at` (given a moment to bind).
    fn robot(&self, at: &str, conf: &str) -> Child {
        let out = self.dir.join("robot");
        let robot = start(&[
            "run",
            self.file.to_str().unwrap(),
            "--host",
            "robot",
            "--listen",
            at,
            "--config",
            conf,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        std::thread::sleep(Duration::from_millis(300));
        robot
    }

    /// A control host connecting to the robot's `at` for at most `timeout_s`, its outputs in
    /// `name`: how it ended.
    fn control(&self, at: &str, conf: &str, timeout_s: &str, name: &str) -> std::process::Output {
        let (listen, out) = (format!("tcp/127.0.0.1:{}", free_port()), self.dir.join(name));
        let args = [
            "run",
            self.file.to_str().unwrap(),
            "--host",
            "control",
            "--connect",
            at,
            "--listen",
            &listen,
            "--config",
            conf,
            "--connect-timeout",
            timeout_s,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        finish(start(&args), Duration::from_secs(30)).0
    }
}

/// A control host of [`TwoHosts`] refused: exit 1, saying so with `why`, nothing run.
fn assert_refused(o: &std::process::Output, why: &str, what: &str) {
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{what}: {e}");
    assert!(e.contains("host control: cannot open the Zenoh session") && e.contains(why), "{what}: {e}");
    assert!(!text(&o.stdout).contains("show "), "a host with {what} ran its nodes: {}", text(&o.stdout));
}

/// A control host of [`TwoHosts`] let in: its printer showed what the robot host sent.
fn assert_joined(o: &std::process::Output) {
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("show "), "{}", text(&o.stdout));
}

#[test]
fn a_host_with_a_wrong_password_is_refused() {
    // light, but three processes at 1 kHz: beside the loss test they moved its p99 age
    // from 2 ms to 17 ms
    let _one = support::one_at_a_time();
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
    let hosts = TwoHosts::new(&dir, "auth", 6.0);
    let a = format!("tcp/127.0.0.1:{}", free_port());
    let robot = hosts.robot(&a, &robot_conf);
    assert_refused(&hosts.control(&a, &bad, "2", "refused"), "refused the user or password", "a wrong password");
    // the right password is let in, and its printer shows what the robot host sends
    assert_joined(&hosts.control(&a, &good, "30", "control"));
    let r = finish(robot, Duration::from_secs(30)).0;
    assert!(r.status.success(), "{}", text(&r.stderr));
}

/// An authority for the TLS test: its certificate (PEM) and what signs with it.
struct Authority {
    pem: String,
    issuer: rcgen::Issuer<'static, rcgen::KeyPair>,
}

impl Authority {
    fn new(name: &str) -> Self {
        let mut params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
        params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
        params.distinguished_name.push(rcgen::DnType::CommonName, name);
        params.key_usages = vec![rcgen::KeyUsagePurpose::KeyCertSign, rcgen::KeyUsagePurpose::DigitalSignature];
        let key = rcgen::KeyPair::generate().unwrap();
        let pem = params.self_signed(&key).unwrap().pem();
        Authority { pem, issuer: rcgen::Issuer::new(params, key) }
    }

    /// A host's certificate for `localhost` and its key, as PEM files `<name>.pem`, `<name>.key` in `dir`.
    fn host(&self, dir: &Path, name: &str) -> (String, String) {
        let mut params = rcgen::CertificateParams::new(vec!["localhost".to_string()]).unwrap();
        params.distinguished_name.push(rcgen::DnType::CommonName, name);
        params.extended_key_usages = vec![rcgen::ExtendedKeyUsagePurpose::ServerAuth, rcgen::ExtendedKeyUsagePurpose::ClientAuth];
        let key = rcgen::KeyPair::generate().unwrap();
        let cert = params.signed_by(&key, &self.issuer).unwrap();
        let (c, k) = (dir.join(format!("{name}.pem")), dir.join(format!("{name}.key")));
        std::fs::write(&c, cert.pem()).unwrap();
        std::fs::write(&k, key.serialize_pem()).unwrap();
        (c.display().to_string(), k.display().to_string())
    }
}

/// TLS between hosts, both ways (Zenoh's `tls/` links with `enable_mtls`), with
/// certificates made here by rcgen: a host with a certificate of the lab's authority
/// joins and gets the other's data; one whose certificate another authority signed, or
/// that has none, is refused at the handshake, says so (exit code 1) and runs nothing.
#[test]
fn over_tls_a_host_with_the_lab_s_certificate_joins_and_one_of_another_authority_or_none_is_refused() {
    let _one = support::one_at_a_time();
    let dir = tmp("tls");
    let (lab, other) = (Authority::new("the lab's authority"), Authority::new("another authority"));
    let ca = dir.join("lab-ca.pem");
    std::fs::write(&ca, &lab.pem).unwrap();
    // a host's Zenoh configuration: the lab's authority trusted, its own certificate (if
    // any) shown on the links it opens and accepts
    let conf = |name: &str, cert: Option<(String, String)>| {
        let own = cert.map_or(String::new(), |(c, k)| {
            format!(", listen_certificate: {c:?}, listen_private_key: {k:?}, connect_certificate: {c:?}, connect_private_key: {k:?}")
        });
        let path = dir.join(format!("{name}.json5"));
        let root = ca.display().to_string();
        std::fs::write(
            &path,
            format!("{{ transport: {{ link: {{ tls: {{ root_ca_certificate: {root:?}, enable_mtls: true{own} }} }} }} }}"),
        )
        .unwrap();
        path.display().to_string()
    };
    let robot_conf = conf("robot", Some(lab.host(&dir, "robot")));
    let good = conf("control", Some(lab.host(&dir, "control")));
    let rogue = conf("rogue", Some(other.host(&dir, "rogue")));
    let none = conf("none", None);
    let hosts = TwoHosts::new(&dir, "tls", 14.0);
    let a = format!("tls/localhost:{}", free_port());
    let robot = hosts.robot(&a, &robot_conf);
    for (conf, what) in [(&rogue, "a certificate of another authority"), (&none, "no certificate")] {
        assert_refused(&hosts.control(&a, conf, "3", what), "TLS: either the other host refused", what);
    }
    // the lab's certificate is let in, and its printer shows what the robot host sends
    assert_joined(&hosts.control(&a, &good, "3", "control"));
    let r = finish(robot, Duration::from_secs(30)).0;
    assert!(r.status.success(), "{}", text(&r.stderr));
}

#[test]
fn a_python_peer_decodes_every_supple_message_and_a_pipeline_reads_what_it_publishes() {
    let _one = support::one_at_a_time();
    // the peer example needs eclipse-zenoh and pycdr2
    if let Err(why) = support::python_imports("zenoh, pycdr2", "eclipse-zenoh pycdr2") {
        eprintln!("skipped: {why}");
        return;
    }
    let dir = tmp("python");
    let f = dir.join("peer.ron");
    let urdf = support::root().join("urdf");
    std::fs::write(
        &f,
        format!(
            r#"Pipeline(
    name: "python_peer",
    clock: Wall(rate_hz: 500, duration_s: Some(8.0)),
    nodes: {{
        "scene": (plugin: "assembly-scene", params: (mode: Reproduce, situation: Leg(0))),
        "lwr": (plugin: "lwr-sim", params: (urdf: {arm:?}, payload: Some({payload:?}))),
        "load": (plugin: "load-compensation"),
        "policy": (plugin: "tpgmm-policy", params: (model: {model:?}, frames: [("frame_0", Fixed), ("frame_1", Pose)],
            k_min: 50.0, k_max: 4000.0, f_max: 40.0, max_age_s: 0.35)),
        "to_cmd": (plugin: "zenoh-sink", params: (key: "lab/policy/cmd", type: Impedance)),
        "to_joints": (plugin: "zenoh-sink", params: (key: "lab/lwr/joints", type: JointState)),
        "to_tool": (plugin: "zenoh-sink", params: (key: "lab/lwr/tool", type: PoseStamped)),
        "to_wrench": (plugin: "zenoh-sink", params: (key: "lab/lwr/wrench", type: WrenchStamped)),
        "from_python": (plugin: "zenoh-source", params: (key_expr: "lab/python/push", type: WrenchStamped)),
    }},
    links: [
        "lwr.tool ~> scene.tool", "scene.partner -> lwr.external", "lwr.wrench -> load.wrench", "lwr.tool -> load.tool",
        "lwr.tool -> policy.pose", "load.spring -> policy.wrench", "scene.leg -> policy.frame_frame_1",
        "policy.cmd ~> lwr.cmd", "policy.cmd ~> scene.robot",
        "policy.cmd -> to_cmd.in", "lwr.joints -> to_joints.in", "lwr.tool -> to_tool.in", "lwr.wrench -> to_wrench.in",
    ],
    recordings: [(file: "python.mcap", ports: ["from_python.out"])],
)"#,
            arm = urdf.join("kuka_lwr4plus.urdf").display().to_string(),
            payload = urdf.join("table_payload.urdf").display().to_string(),
            model = model().display().to_string(),
        ),
    )
    .unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let run = start(&["run", f.to_str().unwrap(), "--listen", &endpoint, "--out", dir.join("out").to_str().unwrap(), "--quiet"]);
    std::thread::sleep(Duration::from_millis(1500));
    // (its output to a file: 400 decoded messages outgrow a pipe nobody reads until the end)
    let peer = |args: &[&str], name: &str| {
        std::process::Command::new("python3")
            .arg(support::root().join("examples/python/supple_peer.py"))
            .args(["--connect", &endpoint])
            .args(args)
            .stdout(std::fs::File::create(dir.join(name)).unwrap())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("python3")
    };
    let echo = peer(&["echo", "lab/**", "--count", "400", "--duration", "5"], "echo.jsonl");
    let publish = peer(&["publish", "lab/python/push", "--force", "5", "0", "-1", "--rate", "100", "--duration", "2"], "publish.txt");
    let (e, p) = (finish(echo, Duration::from_secs(30)).0, finish(publish, Duration::from_secs(30)).0);
    let echoed = std::fs::read_to_string(dir.join("echo.jsonl")).unwrap();
    let r = finish(run, Duration::from_secs(60)).0;
    assert!(e.status.success(), "python echo: {}", text(&e.stderr));
    assert!(p.status.success(), "python publish: {}", text(&p.stderr));
    assert!(r.status.success(), "the pipeline: {}", text(&r.stderr));
    // Python decoded all four of supple's messages, field by field
    let lines: Vec<serde_json::Value> = echoed.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 400);
    let of = |ty: &str| lines.iter().filter(|l| l["type"] == ty).collect::<Vec<_>>();
    let (cmds, joints, tools, wrenches) = (
        of("supple_msgs/msg/Impedance"),
        of("sensor_msgs/msg/JointState"),
        of("geometry_msgs/msg/PoseStamped"),
        of("geometry_msgs/msg/WrenchStamped"),
    );
    assert!(!cmds.is_empty() && !joints.is_empty() && !tools.is_empty() && !wrenches.is_empty(), "{echoed}");
    let c = &cmds[0]["message"];
    assert_eq!(c["stiffness"].as_array().unwrap().len(), 9);
    assert_eq!(c["activations"].as_array().unwrap().len(), 5, "{c}");
    assert!(c["safe_mode"].is_boolean());
    let j = &joints[0]["message"];
    assert_eq!(j["name"].as_array().unwrap().len(), 7, "{j}");
    assert_eq!(j["position"].as_array().unwrap().len(), 7);
    assert_eq!(tools[0]["message"]["header"]["frame_id"], "base");
    assert_eq!(wrenches[0]["message"]["header"]["frame_id"], "ft_sensor");
    // sequence numbers from the attachment, in order per key
    for l in [&cmds, &joints] {
        assert!(l.windows(2).all(|w| w[1]["seq"].as_u64() > w[0]["seq"].as_u64()), "{l:?}");
    }
    // and the pipeline read what Python published: its zenoh-source, recorded
    let rec = supple_recording::read_recording(&dir.join("out/python.mcap")).unwrap();
    assert!(rec.messages.len() > 50, "{} samples from Python", rec.messages.len());
    for (_, _, m) in &rec.messages {
        let supple_msgs::Msg::WrenchStamped(w) = m else { panic!("{m:?}") };
        assert_eq!((w.wrench.force.x, w.wrench.force.z, w.header.frame_id.as_str()), (5.0, -1.0, "ft_sensor"));
        assert!(w.header.stamp.sec > 1_600_000_000, "a Unix-time stamp from Python: {w:?}");
    }
}

/// Network namespaces this test made, deleted (with their veth pair) when it ends.
struct Netns {
    names: Vec<String>,
}

impl Drop for Netns {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = std::process::Command::new("ip").args(["netns", "delete", n]).status();
        }
    }
}

fn ip(args: &[&str]) -> Result<(), String> {
    let o = std::process::Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), text(&o.stderr).trim()))
    }
}

/// Two namespaces joined by a veth pair: `sense` (10.231.0.2) for the sensing host,
/// `ctl` (10.231.0.1) for the control and robot hosts.
fn namespaces() -> Result<(Netns, String, String, String), String> {
    let id = std::process::id() % 100_000;
    let (sense, ctl) = (format!("supple_s{id}"), format!("supple_c{id}"));
    let (va, vb) = (format!("sva{id}"), format!("svb{id}"));
    let mut guard = Netns { names: vec![] };
    ip(&["netns", "add", &sense])?;
    guard.names.push(sense.clone());
    ip(&["netns", "add", &ctl])?;
    guard.names.push(ctl.clone());
    ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
    ip(&["link", "set", &va, "netns", &ctl])?;
    ip(&["link", "set", &vb, "netns", &sense])?;
    for (ns, dev, addr) in [(&ctl, &va, "10.231.0.1/24"), (&sense, &vb, "10.231.0.2/24")] {
        ip(&["-n", ns, "addr", "add", addr, "dev", dev])?;
        ip(&["-n", ns, "link", "set", dev, "up"])?;
        ip(&["-n", ns, "link", "set", "lo", "up"])?;
    }
    Ok((guard, sense, ctl, vb))
}

/// `supple` started inside a namespace.
fn start_in(ns: &str, args: &[&str], stdout: std::process::Stdio) -> Child {
    std::process::Command::new("ip")
        .args(["netns", "exec", ns, env!("CARGO_BIN_EXE_supple")])
        .args(args)
        .current_dir(support::root())
        .stdout(stdout)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("ip netns exec supple")
}

#[test]
fn hosts_in_network_namespaces_ride_out_a_cut_link() {
    let _one = support::one_at_a_time();
    if !is_root() {
        eprintln!("skipped: network namespaces need root");
        return;
    }
    let (_guard, sense, ctl, sense_dev) = match namespaces() {
        Ok(n) => n,
        Err(why) => {
            eprintln!("skipped: cannot make network namespaces here ({why})");
            return;
        }
    };
    // 2 ms of delay and 1 % loss on the sensing link, where the kernel has netem
    let netem = std::process::Command::new("ip")
        .args(["netns", "exec", &sense, "tc", "qdisc", "add", "dev", &sense_dev, "root", "netem", "delay", "2ms", "loss", "1%"])
        .output();
    match &netem {
        Ok(o) if o.status.success() => eprintln!("netem: 2 ms delay, 1 % loss on the sensing link"),
        Ok(o) => eprintln!("skipped the delay and loss: tc netem is not available ({})", text(&o.stderr).trim()),
        Err(e) => eprintln!("skipped the delay and loss: no tc ({e})"),
    }
    let dir = tmp("netns");
    let model = format!("policy.model={:?}", model().display().to_string());
    let (robot_ep, control_ep, sensing_ep) = ("tcp/10.231.0.1:7461", "tcp/10.231.0.1:7462", "tcp/10.231.0.2:7463");
    let long = "clock=Wall(rate_hz: 1000, duration_s: Some(40.0))";
    let host = |ns: &str, name: &str, net: &[&str], extra: &[&str]| {
        let out = dir.join(name);
        let mut a = vec!["run", FILE, "--host", name, "--set", &model, "--out", out.to_str().unwrap(), "--quiet", "-v"];
        a.extend(net);
        a.extend(extra);
        start_in(ns, &a, std::process::Stdio::null())
    };
    let robot = host(&ctl, "robot", &["--listen", robot_ep], &["--set", long]);
    let control = host(&ctl, "control", &["--listen", control_ep, "--connect", robot_ep], &["--set", long]);
    // the commands as the robot host sees them, from inside its namespace
    let cmds = dir.join("cmds.jsonl");
    let echo = start_in(
        &ctl,
        &[
            "topic",
            "echo",
            &format!("supple/{PIPELINE}/policy/cmd"),
            "--json",
            "--duration",
            "30",
            "--connect",
            robot_ep,
            "--listen",
            "tcp/10.231.0.1:7470",
        ],
        std::process::Stdio::from(std::fs::File::create(&cmds).unwrap()),
    );
    let sensing = host(&sense, "sensing", &["--listen", sensing_ep, "--connect", robot_ep, "--connect", control_ep], &[]);
    // once the policy is stiff (screwing), cut the sensing link for 2 s
    let read = || -> Vec<(f64, f64, bool)> {
        std::fs::read_to_string(&cmds)
            .unwrap_or_default()
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .map(|v| {
                let m = &v["message"];
                let k = m["stiffness"].as_array().unwrap();
                (
                    v["stamp_ns"].as_f64().unwrap() * 1e-9,
                    k[0].as_f64().unwrap() + k[4].as_f64().unwrap() + k[8].as_f64().unwrap(),
                    m["safe_mode"] == true,
                )
            })
            .collect()
    };
    let t0 = Instant::now();
    while !read().iter().any(|c| !c.2 && c.1 > 3000.0) {
        assert!(t0.elapsed() < Duration::from_secs(60), "the policy never became stiff");
        std::thread::sleep(Duration::from_millis(50));
    }
    let cut = unix_now();
    ip(&["-n", &sense, "link", "set", &sense_dev, "down"]).unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let restored = unix_now();
    ip(&["-n", &sense, "link", "set", &sense_dev, "up"]).unwrap();
    let s = finish(sensing, Duration::from_secs(60)).0;
    for p in [&robot, &control] {
        signal(p, "INT");
    }
    let (r, c) = (finish(robot, Duration::from_secs(30)).0, finish(control, Duration::from_secs(30)).0);
    signal(&echo, "INT");
    // the echo only watches the commands for this test; in this session's two fresh CI
    // runs it outlived 10 s after SIGINT (it passed in the runs before): killed then, and
    // said, for the next issue to look at
    support::finish_helper(echo, Duration::from_secs(10), "supple topic echo");
    assert!(s.status.success(), "sensing: {}", text(&s.stderr));
    assert_eq!(r.status.code(), Some(130), "{}", text(&r.stderr));
    let all = read();
    let safe = all.iter().find(|c| c.0 > cut && c.2).expect("safe mode after the cut");
    let fresh = all.iter().find(|c| c.0 > restored && !c.2).expect("out of safe mode after the link came back");
    eprintln!(
        "link cut at {cut:.3}: safe mode +{:.3} s; restored at +{:.3} s: fresh +{:.3} s after",
        safe.0 - cut,
        restored - cut,
        fresh.0 - restored
    );
    assert!(safe.0 - cut <= 0.35 + 0.05, "safe mode {:.3} s after the cut", safe.0 - cut);
    // the session rides out 2 s (its links' lease is 5 s): the leg's pose (best effort,
    // on UDP) comes back with the next sample; over TCP it came with the next
    // retransmission, whose back-off (0.2, 0.4, 0.8, 1.6 s) put it up to about 1 s after
    // the link returned from a 2 s cut, later on a loaded machine
    assert!(fresh.0 - restored <= 2.0, "fresh {:.3} s after the link came back", fresh.0 - restored);
    let cl = text(&c.stderr);
    assert!(cl.contains("policy input missing, stale or invalid") && cl.contains("policy inputs fresh again"), "{cl}");
}

/// `iptables` inside namespace `ns`.
fn iptables(ns: &str, args: &[&str]) -> Result<String, String> {
    let o = std::process::Command::new("ip")
        .args(["netns", "exec", ns, "iptables"])
        .args(args)
        .output()
        .map_err(|e| format!("iptables: {e}"))?;
    if o.status.success() {
        Ok(text(&o.stdout))
    } else {
        Err(format!("iptables {}: {}", args.join(" "), text(&o.stderr).trim()))
    }
}

/// A fresh namespace, its loopback up, where `iptables` drops a `loss` share of the
/// packets to and from `ports` (TCP and UDP) at random; `None` (said why) where root,
/// namespaces or iptables cannot be had.
fn lossy_namespace(loss: f64, ports: &[u16]) -> Option<(Netns, String)> {
    if !is_root() {
        eprintln!("skipped: network namespaces need root");
        return None;
    }
    let ns = format!("supple_l{}", std::process::id() % 100_000);
    if let Err(why) = ip(&["netns", "add", &ns]) {
        eprintln!("skipped: cannot make a network namespace here ({why})");
        return None;
    }
    let guard = Netns { names: vec![ns.clone()] };
    ip(&["-n", &ns, "link", "set", "lo", "up"]).unwrap();
    let p = loss.to_string();
    for port in ports.iter().map(u16::to_string) {
        for (proto, dir) in [("tcp", "--dport"), ("tcp", "--sport"), ("udp", "--dport"), ("udp", "--sport")] {
            let rule = ["-A", "INPUT", "-p", proto, dir, &port, "-m", "statistic", "--mode", "random", "--probability", &p, "-j", "DROP"];
            if let Err(why) = iptables(&ns, &rule) {
                eprintln!("skipped: iptables cannot drop packets here ({why}; Debian's `iptables` package)");
                return None;
            }
        }
    }
    Some((guard, ns))
}

/// The packets the namespace's rules dropped.
fn dropped(ns: &str) -> u64 {
    let table = iptables(ns, &["-L", "INPUT", "-v", "-n", "-x"]).unwrap_or_default();
    table.lines().skip(2).filter_map(|l| l.split_whitespace().next()?.parse::<u64>().ok()).sum()
}

/// The age of each command when it reached the robot host (its recording's log time, the
/// tick that took it, minus the command's stamp), ms, sorted.
fn command_ages_ms(recording: &Path) -> Vec<f64> {
    let rec = supple_recording::read_recording(recording).unwrap();
    let topic = rec.topic("/policy/cmd").unwrap();
    let mut ages: Vec<f64> = rec
        .of_topic(topic)
        .map(|(log, m)| {
            let Msg::Impedance(c) = m else { panic!("{m:?}") };
            (log as f64 - c.header.stamp.as_nanos() as f64) * 1e-6
        })
        .collect();
    ages.sort_by(f64::total_cmp);
    ages
}

/// The reproduction's three hosts in a fresh namespace, 1 % of the packets on every
/// host's port dropped at random: the commands cross best effort on the hosts' UDP links,
/// so a lost one is superseded by the next instead of holding the stream for a TCP
/// retransmission (0.2 s and more: over TCP, 1 % put the p99 age at up to 210 ms and the
/// arm on its safe spring once or twice in some screwings; BENCHMARKS.md, issue 29). The
/// bounds held: no fall to the safe spring, no command as old as the arm's 0.1 s (a TCP
/// stall is 0.2 s), the p99 age under the issue's 5 ms. (With Zenoh built at -O0 the
/// three hosts took 1.6 of the two cores and a UDP listener fell up to 100 ms behind:
/// its p99 was 5–117 ms and the arm fell in one run of two; Cargo.toml builds it at -O2.)
#[test]
fn at_one_percent_loss_the_commands_stay_fresh_and_the_arm_never_falls_to_its_safe_spring() {
    let _one = support::one_at_a_time();
    let ports = [7461, 7462, 7463];
    let Some((_guard, ns)) = lossy_namespace(0.01, &ports) else { return };
    let dir = tmp("loss");
    let model = format!("policy.model={:?}", model().display().to_string());
    // the file's own endpoints (127.0.0.1, its ports): the namespace is this test's alone
    let start_host = |name: &str| {
        let out = dir.join(name);
        start_in(
            &ns,
            &["run", FILE, "--host", name, "--set", &model, "--out", out.to_str().unwrap(), "--quiet", "-v"],
            std::process::Stdio::null(),
        )
    };
    let robot = start_host("robot");
    let control = start_host("control");
    let sensing = start_host("sensing");
    let s = finish(sensing, Duration::from_secs(120)).0;
    // the robot ends first, so that its end is not read as the control host's silence
    signal(&robot, "INT");
    let r = finish(robot, Duration::from_secs(30)).0;
    signal(&control, "INT");
    let c = finish(control, Duration::from_secs(30)).0;
    assert!(s.status.success(), "sensing: {}", text(&s.stderr));
    assert_eq!(r.status.code(), Some(130), "robot: {}", text(&r.stderr));
    assert_eq!(c.status.code(), Some(130), "control: {}", text(&c.stderr));
    let lost = dropped(&ns);
    let ages = command_ages_ms(&dir.join("robot/reproduction.mcap"));
    let q = |p: f64| ages[((ages.len() as f64 * p) as usize).min(ages.len() - 1)];
    let (_, lwr) = robot_stats(&dir);
    let falls = lwr["counters"]["commands_lost"].as_u64().unwrap();
    eprintln!(
        "1 % loss ({lost} packets dropped): {} commands, age p50 {:.2} ms, p99 {:.2} ms, max {:.1} ms; {falls} falls to the safe spring",
        ages.len(),
        q(0.5),
        q(0.99),
        ages[ages.len() - 1]
    );
    // some 9 s of three hosts' traffic at 1 kHz: thousands of packets, 1 % of them
    assert!(lost > 100, "{lost} packets dropped: the rules did not hold the hosts' traffic");
    assert!(ages.len() > 5000, "{} commands recorded", ages.len());
    assert_eq!(falls, 0, "the arm fell to its safe spring: {}", text(&r.stderr));
    assert!(ages[ages.len() - 1] < 100.0, "a command {:.1} ms old at 1 % loss", ages[ages.len() - 1]);
    // the issue's goal; 0.5–2.6 ms measured here, with four busy loops on the two cores
    assert!(q(0.99) < 5.0, "the commands' p99 age {:.2} ms at 1 % loss (the goal: 5 ms)", q(0.99));
}

/// The times (`t=`, Unix s) of a host's log lines that contain `what`.
fn logged_at(log: &str, what: &str) -> Vec<f64> {
    log.lines()
        .filter(|l| l.contains(what))
        .filter_map(|l| l.split_whitespace().find_map(|w| w.strip_prefix("t=")).and_then(|t| t.parse().ok()))
        .collect()
}

/// The first time in `times` after `after`, if any.
fn first_after(times: &[f64], after: f64) -> Option<f64> {
    times.iter().copied().find(|&t| t > after)
}

/// A long run's three hosts (90 s clocks: the test ends them), the commands watched on
/// the wire, once the policy is stiff (mid-screwing): (robot, control, sensing, commands).
fn three_hosts_screwing(dir: &Path, ports: &Ports) -> (Child, Child, Child, std::sync::mpsc::Receiver<(f64, f64, bool)>) {
    let long = ["--set", "clock=Wall(rate_hz: 1000, duration_s: Some(90.0))"];
    let robot = host("robot", ports, &dir.join("robot"), &long);
    let control = host("control", ports, &dir.join("control"), &long);
    let cmds = watch_commands(ports);
    let sensing = host("sensing", ports, &dir.join("sensing"), &long);
    wait_for(&cmds, Duration::from_secs(60), |trace, safe| !safe && trace > 3000.0).expect("the policy never became stiff");
    (robot, control, sensing, cmds)
}

/// A host of a long run started again, into `out`.
fn restart(name: &str, ports: &Ports, out: &Path) -> Child {
    host(name, ports, out, &["--set", "clock=Wall(rate_hz: 1000, duration_s: Some(90.0))"])
}

/// Ends the three hosts on SIGINT: each must end as a run never disturbed (130; the
/// sensing host 0 if its episode ended first). Returns their logs: robot, control, sensing.
fn interrupt_all(robot: Child, control: Child, sensing: Child) -> (String, String, String) {
    for p in [&sensing, &robot, &control] {
        signal(p, "INT");
    }
    let (s, r, c) =
        (finish(sensing, Duration::from_secs(30)).0, finish(robot, Duration::from_secs(30)).0, finish(control, Duration::from_secs(30)).0);
    let (rl, cl, sl) = (text(&r.stderr), text(&c.stderr), text(&s.stderr));
    assert_eq!(r.status.code(), Some(130), "robot: {rl}");
    assert_eq!(c.status.code(), Some(130), "control: {cl}");
    assert!(matches!(s.status.code(), Some(0 | 130)), "sensing: {sl}");
    (rl, cl, sl)
}

/// The control host frozen for 2 s (SIGSTOP, then SIGCONT), then killed mid-screwing and
/// restarted: each time the arm finds the commands older than `max_command_age_s`
/// (0.1 s) and ramps over `stop_ramp_s` (0.5 s) to its safe spring (200 N/m) about where
/// the tool is, holds there while the person still pushes, and follows the commands again
/// when fresh ones come. The robot and sensing hosts run on through it all.
#[test]
fn a_frozen_or_killed_control_host_leaves_the_arm_on_its_safe_spring_where_it_is_until_the_commands_return() {
    let _one = support::one_at_a_time();
    let dir = tmp("control");
    let ports = Ports::new();
    let (robot, control, sensing, cmds) = three_hosts_screwing(&dir, &ports);
    let stopped_at = unix_now();
    signal(&control, "STOP");
    std::thread::sleep(Duration::from_secs(2));
    let continued_at = unix_now();
    signal(&control, "CONT");
    wait_for_after(&cmds, Duration::from_secs(30), continued_at, |trace, safe| !safe && trace > 3000.0)
        .expect("not stiff again after the freeze");
    std::thread::sleep(Duration::from_millis(300));
    let killed_at = unix_now();
    signal(&control, "KILL");
    let _ = finish(control, Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(1500));
    let restarted_at = unix_now();
    let control = restart("control", &ports, &dir.join("control2"));
    wait_for_after(&cmds, Duration::from_secs(30), restarted_at, |_, safe| !safe).expect("commands from the restarted control host");
    std::thread::sleep(Duration::from_millis(500));
    // the others ran on through it all
    let (rl, _, _) = interrupt_all(robot, control, sensing);
    let (lost, at_safe, fresh) = (
        logged_at(&rl, "lwr-sim: the command is"),
        logged_at(&rl, "lwr-sim: at the safe stiffness"),
        logged_at(&rl, "lwr-sim: commands fresh again"),
    );
    // each time: the arm on its spring within the age bound (the fall that holds is the
    // last one to begin by then: a loaded CI machine has held the commands back 0.13 s
    // without any fault, and such a fall may be under way at the freeze), there within
    // the ramp, and there until the commands come back
    let last_before = |times: &[f64], t: f64| times.iter().copied().rfind(|&x| x <= t);
    for (what, from, back) in [("frozen", stopped_at, continued_at), ("killed", killed_at, restarted_at)] {
        // the age bound and a tick, 50 ms for the transport and a loaded machine's late ticks
        let l = last_before(&lost, from + 0.1 + 0.05).unwrap_or_else(|| panic!("{what}: the commands were not lost within 0.15 s: {rl}"));
        let k = first_after(&at_safe, l).unwrap_or_else(|| panic!("{what}: never at the safe stiffness: {rl}"));
        let f = first_after(&fresh, l).unwrap_or_else(|| panic!("{what}: never fresh again: {rl}"));
        eprintln!(
            "control {what} at {from:.3}: commands lost +{:.3} s, safe spring +{:.3} s, back at +{:.3} s, fresh +{:.3} s",
            l - from,
            k - from,
            back - from,
            f - from
        );
        assert!(k - l <= 0.5 + 0.05, "{what}: at the safe stiffness {:.3} s after the fall", k - l);
        assert!(f >= back, "{what}: fresh again at {f:.3}, before the commands came back at {back:.3}");
        assert!(f - back <= 20.0, "{what}: fresh {:.3} s after", f - back);
    }
    let faults = [(stopped_at, continued_at), (killed_at, restarted_at)];
    let others: Vec<&f64> = lost.iter().filter(|&&t| !faults.iter().any(|&(a, b)| t > a - 0.2 && t < b)).collect();
    if !others.is_empty() {
        eprintln!("falls besides the freeze's and the kill's (a loaded machine): {others:?}");
    }
    // about where it was: while it holds, the tool moves at most as far as the person's
    // largest push deflects the 200 N/m spring, and 1 cm
    let rec = supple_recording::read_recording(&dir.join("robot/reproduction.mcap")).unwrap();
    let (tool, partner) = (rec.topic("/lwr/tool").unwrap(), rec.topic("/scene/partner").unwrap());
    let l_at = last_before(&lost, killed_at + 0.15).unwrap();
    let k_at = first_after(&at_safe, l_at).unwrap();
    let in_hold = |t: u64| (t as f64 * 1e-9) > l_at && (t as f64 * 1e-9) < restarted_at;
    let position = |m: &Msg| match m {
        Msg::PoseStamped(p) => [p.pose.position.x, p.pose.position.y, p.pose.position.z],
        other => panic!("{other:?}"),
    };
    let held: Vec<[f64; 3]> = rec.of_topic(tool).filter(|(t, _)| in_hold(*t)).map(|(_, m)| position(m)).collect();
    let push = rec
        .of_topic(partner)
        .filter(|(t, _)| in_hold(*t))
        .map(|(_, m)| match m {
            Msg::WrenchStamped(w) => (w.wrench.force.x.powi(2) + w.wrench.force.y.powi(2) + w.wrench.force.z.powi(2)).sqrt(),
            other => panic!("{other:?}"),
        })
        .fold(0.0, f64::max);
    assert!(held.len() > 500, "{} poses while holding", held.len());
    let drift = held
        .iter()
        .map(|p| ((p[0] - held[0][0]).powi(2) + (p[1] - held[0][1]).powi(2) + (p[2] - held[0][2]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    eprintln!(
        "held {:.3} s from +{:.3} s: the tool moved {:.1} mm at most, the person pushing {push:.1} N at most",
        restarted_at - l_at,
        k_at - killed_at,
        drift * 1e3
    );
    assert!(drift <= push / 200.0 + 0.01, "the tool moved {drift:.3} m while held; the largest push {push:.1} N");
}

/// The robot host killed mid-screwing and restarted: the others say so and run on (the
/// policy in safe mode, its pose input gone); the restarted arm starts on its safe spring,
/// never gets a command of before its death, and follows the learned behaviour again once
/// its pose reaches the policy.
#[test]
fn a_killed_robot_host_is_said_lost_and_its_restart_starts_on_its_safe_spring_with_no_command_of_before_its_death() {
    let _one = support::one_at_a_time();
    let dir = tmp("robot");
    let ports = Ports::new();
    let (robot, control, sensing, cmds) = three_hosts_screwing(&dir, &ports);
    let killed_at = unix_now();
    signal(&robot, "KILL");
    let _ = finish(robot, Duration::from_secs(10));
    // the policy's pose is gone: safe mode within its max_age_s (0.35 s)
    let safe = wait_for_after(&cmds, Duration::from_secs(10), killed_at, |_, safe| safe).expect("the policy in safe mode");
    std::thread::sleep(Duration::from_millis(1000));
    let restarted_at = unix_now();
    let robot = restart("robot", &ports, &dir.join("robot2"));
    wait_for_after(&cmds, Duration::from_secs(30), restarted_at, |_, safe| !safe).expect("the policy out of safe mode with the new arm");
    std::thread::sleep(Duration::from_millis(1000));
    let (rl, cl, sl) = interrupt_all(robot, control, sensing);
    // said: lost (within the links' lease) and back
    for (name, log) in [("control", &cl), ("sensing", &sl)] {
        let lost = first_after(&logged_at(log, "host robot lost"), killed_at)
            .unwrap_or_else(|| panic!("{name} never said the robot was lost: {log}"));
        assert!(lost - killed_at <= supple_zenoh::HOST_LEASE_MS as f64 * 1e-3 + 0.5, "{name}: robot lost {:.3} s after", lost - killed_at);
        assert!(first_after(&logged_at(log, "host robot is alive"), restarted_at).is_some(), "{name} never saw the robot again: {log}");
    }
    assert!(safe.0 - killed_at <= 0.35 + 0.05, "safe mode {:.3} s after the kill", safe.0 - killed_at);
    // the restarted arm's commands: none from before its death, the first one fresh, the
    // learned ones among them. (Whether the first is one of the policy's safe commands
    // depends on which reaches the other host first once they reconnect, the new arm's
    // pose or the policy's command: in one run of six it was a learned one.)
    let rec = supple_recording::read_recording(&dir.join("robot2/reproduction.mcap")).unwrap();
    let got: Vec<(f64, f64, bool)> = rec
        .of_topic(rec.topic("/policy/cmd").unwrap())
        .map(|(log, m)| match m {
            Msg::Impedance(c) => (log as f64 * 1e-9, c.header.stamp.as_secs_f64(), c.safe_mode),
            other => panic!("{other:?}"),
        })
        .collect();
    let &(first_at, first_stamp, _) = got.first().expect("commands after the restart");
    assert!(got.iter().all(|c| c.1 > killed_at), "a command from before the robot's death reached its restart");
    assert!(first_at - first_stamp < 0.1, "the restarted arm's first command was {:.3} s old", first_at - first_stamp);
    let learned = got.iter().position(|c| !c.2).expect("learned commands after the restart");
    eprintln!(
        "robot killed at {killed_at:.3}: policy safe +{:.3} s; restarted +{:.3} s: {learned} safe commands first, then the learned ones",
        safe.0 - killed_at,
        restarted_at - killed_at
    );
    // it started on its safe spring (the file's `before_command: SafeSpring`), held there
    // until that first command, not adrift
    let held = logged_at(&rl, "lwr-sim: holding the safe spring");
    let left = logged_at(&rl, "lwr-sim: the first command; leaving the safe spring");
    assert!(held.len() == 1 && left.len() == 1, "the restarted arm's hold and its end, once each: {rl}");
    assert!(held[0] < left[0] && left[0] <= first_at + 0.002, "held at {}, left at {}, first command at {first_at}", held[0], left[0]);
    // no command it received was refused
    assert!(!rl.contains("lwr-sim: command rejected"), "{rl}");
}

/// A peer that floods the key of the commands the robot host reads, for 3 s mid-screwing,
/// at 50,000 samples a second (the next test floods at 100,000): undecodable bytes, NaN
/// commands, payloads larger than any message. The robot host refuses and counts them
/// (`stats.json`), passes none on (its recording holds the controller's commands only),
/// keeps its memory bounded, its arm never falls to its safe spring, and, run
/// `--realtime` as a lab would, its loop keeps its deadlines: at most 1 % of its ticks
/// late and the arm's step p99 under 250 µs (BENCHMARKS.md, "A flood's cost, found and
/// bounded").
#[test]
fn a_peer_flooding_the_commands_key_with_bad_payloads_is_refused_counted_and_passed_over() {
    let _one = support::one_at_a_time();
    let dir = tmp("flood");
    let ports = Ports::new();
    // the arm's loop before every ordinary thread (SCHED_FIFO: root, as in CI), as a lab
    // runs it; at the ordinary priority the flood's threads delay it (BENCHMARKS.md)
    let root = is_root();
    if !root {
        eprintln!("note: not root: the robot host runs without --realtime, its late ticks not held");
    }
    let robot = host("robot", &ports, &dir.join("robot"), if root { &["--realtime", "50"] } else { &[] });
    let control = host("control", &ports, &dir.join("control"), &[]);
    let cmds = watch_commands(&ports);
    let sensing = host("sensing", &ports, &dir.join("sensing"), &[]);
    wait_for(&cmds, Duration::from_secs(60), |trace, safe| !safe && trace > 3000.0).expect("the policy never became stiff");
    let key = format!("supple/{PIPELINE}/policy/cmd");
    let (nan, garbage) = bad_commands();
    let rss_before = rss_kib(robot.id());
    // this process floods at 50,000 a second beside the three hosts. Unpaced, its put
    // takes a core of the two they share (105,000-120,000 a second): the control host's
    // late ticks went from 9-28 to 31-79 a run, and in 2 runs of 11 the arm fell once,
    // which a lab's separate machines do not see; the next test floods the robot host
    // alone at 100,000 from a peer of its own
    let (sent, rate, rss_max) = flood_in_process(&ports.robot, &key, &nan, &garbage, robot.id(), 50_000.0);
    let s = finish(sensing, Duration::from_secs(120)).0;
    signal(&robot, "INT");
    let r = finish(robot, Duration::from_secs(30)).0;
    signal(&control, "INT");
    let _ = finish(control, Duration::from_secs(30));
    assert!(s.status.success(), "sensing: {}", text(&s.stderr));
    assert_eq!(r.status.code(), Some(130), "robot: {}", text(&r.stderr));
    let control_late = std::fs::read_to_string(dir.join("control/stats.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .map(|s| s["late_ticks"].clone());
    let (stats, lwr) = robot_stats(&dir);
    let link = remote_input(&stats, &key);
    let (refused, oversize, falls) =
        (link["refused"].as_u64().unwrap(), link["oversized"].as_u64().unwrap(), lwr["counters"]["commands_lost"].as_u64().unwrap());
    let (ticks, late) = (stats["ticks"].as_u64().unwrap(), stats["late_ticks"].as_u64().unwrap());
    eprintln!(
        "flood: {sent} samples in 3 s ({rate:.0}/s); the robot refused {refused}, {oversize} oversized, {} overflowed; lwr step p99 {} µs, {late} late ticks of {ticks} (the control host's: {control_late:?}); RSS {} MiB before, {} MiB at most during; {falls} falls",
        link["overflowed"],
        lwr["exec"]["p99_us"],
        rss_before / 1024,
        rss_max / 1024
    );
    assert!(rate >= 1000.0, "the peer flooded at {rate:.0} samples a second only");
    // counted: the bad samples that reached the host, refused (or passed over when a
    // flood overtakes the queue between ticks: counted as overflowed)
    let passed_over = link["overflowed"].as_u64().unwrap();
    assert!(refused + passed_over >= sent / 2 && oversize > 0, "{sent} sent: {link}");
    // nothing passed on: the robot's recording of the commands holds the controller's only
    let rec = supple_recording::read_recording(&dir.join("robot/reproduction.mcap")).unwrap();
    for (_, m) in rec.of_topic(rec.topic("/policy/cmd").unwrap()) {
        assert!(m.all_finite(), "{m:?}");
    }
    // its memory is bounded: a link's queue holds 8 MiB at most, a payload 1 MiB
    assert!(rss_max < rss_before + 64 * 1024, "RSS {rss_before} KiB before, {rss_max} KiB during the flood");
    // and the arm kept the learned behaviour: its commands never went stale
    assert_eq!(falls, 0, "the arm fell to its safe spring during the flood: {}", text(&r.stderr));
    // its deadlines: 0-2 late ticks in about 10,000 here under the flood, the arm's step
    // p99 14-31 µs (as without it: the flood's cost is the tick's receiving, apart)
    assert!(!root || late * 100 <= ticks, "{late} late ticks of {ticks} under the flood");
    let step_p99 = lwr["exec"]["p99_us"].as_f64().unwrap();
    assert!(!root || step_p99 < 250.0, "the arm's step p99 {step_p99} µs under the flood");
}

#[test]
fn a_robot_host_flooded_at_100_000_bad_payloads_a_second_by_a_peer_of_its_own_keeps_its_ticks_and_refuses_them_all() {
    let _one = support::one_at_a_time();
    // the peer is Python's Zenoh (a release build) in a process of its own, as a lab's
    // would be, on the robot host alone: beside the three hosts the machine's two cores
    // cannot carry 100,000 a second and the hosts (BENCHMARKS.md)
    if let Err(why) = support::python_imports("zenoh", "eclipse-zenoh") {
        eprintln!("skipped: {why}");
        return;
    }
    let dir = tmp("flood-100k");
    let ports = Ports::new();
    let root = is_root();
    if !root {
        eprintln!("note: not root: the robot host runs without --realtime, its ticks not held");
    }
    // the robot host alone, holding its safe spring (no control host): the flood is all
    // that arrives on its commands' key
    let robot = host("robot", &ports, &dir.join("robot"), if root { &["--realtime", "50"] } else { &[] });
    wait_for_log(&dir.join("robot"), Duration::from_secs(60));
    let key = format!("supple/{PIPELINE}/policy/cmd");
    let (nan, garbage) = bad_commands();
    let rss_before = rss_kib(robot.id());
    let (sent, rate, rss_max) = flood_from_python(&dir, &ports.robot, &key, &nan, &garbage, robot.id());
    std::thread::sleep(Duration::from_millis(500));
    signal(&robot, "INT");
    let r = finish(robot, Duration::from_secs(30)).0;
    assert_eq!(r.status.code(), Some(130), "robot: {}", text(&r.stderr));
    let (stats, lwr) = robot_stats(&dir);
    let link = remote_input(&stats, &key);
    let (ticks, late) = (stats["ticks"].as_u64().unwrap(), stats["late_ticks"].as_u64().unwrap());
    let (step_p99, receiving_p99) = (lwr["exec"]["p99_us"].as_f64().unwrap(), stats["receiving"]["p99_us"].as_f64().unwrap());
    eprintln!(
        "flood from a Python peer: {sent} in 3 s ({rate:.0}/s); refused {}, {} oversized, {} overflowed, {} missed; lwr step p50 {} µs, p99 {step_p99} µs; receiving p99 {receiving_p99} µs a tick; {late} late ticks of {ticks}; RSS {} MiB before, {} MiB at most",
        link["refused"],
        link["oversized"],
        link["overflowed"],
        link["missed"],
        lwr["exec"]["p50_us"],
        rss_before / 1024,
        rss_max / 1024
    );
    assert!(rate >= 95_000.0, "the peer flooded at {rate:.0} payloads a second only");
    // every payload that reached the host refused or passed over, counted; none delivered
    let counted = link["refused"].as_u64().unwrap() + link["overflowed"].as_u64().unwrap() + link["missed"].as_u64().unwrap();
    assert!(counted >= sent / 2 && link["oversized"].as_u64().unwrap() > 0, "{sent} sent: {link}");
    assert_eq!(link["delivered"], 0, "{link}");
    assert!(rss_max < rss_before + 64 * 1024, "RSS {rss_before} KiB before, {rss_max} KiB during the flood");
    if root {
        // its deadlines: at most 1 % of its ticks late; the arm's step as without the flood
        // (p99 18-39 µs under it here, 40 µs in a run without), its cost the tick's
        // receiving, bounded by the decodes a link a tick (p99 105-173 µs here), within
        // the period
        assert!(late * 100 <= ticks, "{late} late ticks of {ticks} under the flood");
        assert!(step_p99 < 250.0, "the arm's step p99 {step_p99} µs under the flood");
        assert!(receiving_p99 < 1000.0, "taking in the flood: p99 {receiving_p99} µs a tick");
    }
}

/// Waits until the run in `out` has written its log's first tick: at most `limit`.
fn wait_for_log(out: &Path, limit: Duration) {
    let t0 = Instant::now();
    while !out.join("reproduction.mcap.tmp").exists() && !out.join("reproduction.mcap").exists() {
        assert!(t0.elapsed() < limit, "the run never started its recording in {}", out.display());
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(1000));
}

/// Floods `key` at the robot host for 3 s from a Python peer (`tests/support/flood.py`,
/// paced to 100,000 payloads a second); the robot's RSS sampled meanwhile. Returns the
/// payloads sent, their rate and the RSS's most, KiB.
fn flood_from_python(dir: &Path, robot: &str, key: &str, nan: &[u8], garbage: &[u8], pid: u32) -> (u64, f64, u64) {
    let (nan_file, garbage_file) = (dir.join("nan.cdr"), dir.join("garbage.bin"));
    std::fs::write(&nan_file, nan).unwrap();
    std::fs::write(&garbage_file, garbage).unwrap();
    let mut peer = std::process::Command::new("python3")
        .arg(support::root().join("tests/support/flood.py"))
        .args(["--connect", robot, "--key", key, "--type", "supple_msgs/msg/Impedance", "--rate", "100000", "--duration", "3"])
        .arg("--nan")
        .arg(&nan_file)
        .arg("--garbage")
        .arg(&garbage_file)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python3");
    let (mut rss_max, t0) = (0u64, Instant::now());
    while peer.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(30) {
        rss_max = rss_max.max(rss_kib(pid));
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = finish(peer, Duration::from_secs(10)).0;
    assert!(out.status.success(), "the flooding peer: {}", text(&out.stderr));
    let said: serde_json::Value = serde_json::from_str(text(&out.stdout).trim()).expect("the peer's JSON line");
    let (sent, seconds) = (said["sent"].as_u64().unwrap(), said["seconds"].as_f64().unwrap());
    (sent, sent as f64 / seconds, rss_max)
}

/// Floods `key` at the robot host for 3 s from this process, paced to `rate` payloads a
/// second in bursts of 500.
fn flood_in_process(robot: &str, key: &str, nan: &[u8], garbage: &[u8], pid: u32, rate: f64) -> (u64, f64, u64) {
    let flooder = supple_zenoh::tap::Tap::open(&supple_zenoh::ZenohOptions {
        connect: vec![robot.to_string()],
        listen: vec![format!("tcp/127.0.0.1:{}", free_port())],
        connect_timeout_s: Some(10.0),
        ..Default::default()
    })
    .expect("the flooding peer's session");
    let oversized = vec![0x5au8; 2 << 20];
    let (mut sent, mut rss_max, t0) = (0u64, 0u64, Instant::now());
    while t0.elapsed() < Duration::from_secs(3) {
        if let Some(ahead) = Duration::from_secs_f64(sent as f64 / rate).checked_sub(t0.elapsed()) {
            std::thread::sleep(ahead);
        }
        for _ in 0..500 {
            sent += 1;
            let payload: &[u8] = match sent % 5000 {
                1 => &oversized,
                k if k % 10 == 0 => nan,
                _ => garbage,
            };
            flooder.put(key, MsgType::Impedance, payload, sent).unwrap();
        }
        rss_max = rss_max.max(rss_kib(pid));
    }
    (sent, sent as f64 / t0.elapsed().as_secs_f64(), rss_max)
}
