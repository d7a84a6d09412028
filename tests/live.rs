//! `supple run --live` and `supple replay --live` against a Foxglove WebSocket client
//! written here from the protocol's specification (ws-protocol, `foxglove.sdk.v1`):
//! the server's info and channel advertisements, a subscription, the binary message
//! frames (opcode 1: subscription id, log time, payload) and time frames (opcode 2), the
//! payloads' CDR decoded. Every connection is to 127.0.0.1, every wait is bounded, every
//! process started is killed by its id if it outlives its bound.

#[path = "../framework/live/tests/common/mod.rs"]
mod foxglove;
mod support;

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use supple_msgs::{Impedance, Message, SceneUpdate};
use support::*;
use tungstenite::{Message as Ws, WebSocket};

type Socket = WebSocket<TcpStream>;

/// The tests here measure a run's timing: one at a time, so that they do not load the
/// machine for each other.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Connects to the live view at `port`, retrying while the server starts (at most
/// `bound`), offering the SDK's subprotocol.
fn connect(port: u16, bound: Duration) -> Socket {
    let t0 = Instant::now();
    loop {
        if let Ok(stream) = TcpStream::connect(("127.0.0.1", port)) {
            stream.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
            match tungstenite::client(foxglove::request(port), stream) {
                Ok((ws, resp)) => {
                    let proto = resp.headers().get("Sec-WebSocket-Protocol").map(|v| v.to_str().unwrap().to_string());
                    assert_eq!(proto.as_deref(), Some("foxglove.sdk.v1"), "the server takes the SDK's subprotocol");
                    return ws;
                }
                Err(e) => eprintln!("handshake: {e}"),
            }
        }
        assert!(t0.elapsed() < bound, "no live view on 127.0.0.1:{port} within {bound:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// One frame, or `None` when none came within the socket's read timeout.
fn read(ws: &mut Socket) -> Option<Ws> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e)) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => None,
        Err(e) => panic!("the live view's connection: {e}"),
    }
}

/// A channel as advertised: id, topic, encoding, schema name, schema text.
#[derive(Clone, Debug)]
struct Channel {
    id: u64,
    encoding: String,
    schema_name: String,
    schema: String,
}

/// Reads until the server's info and the advertisement of every topic in `want` came
/// (at most `bound`): the channels by topic, and the server's capabilities.
fn handshake(ws: &mut Socket, want: &[&str], bound: Duration) -> (BTreeMap<String, Channel>, Vec<String>) {
    let t0 = Instant::now();
    let mut channels = BTreeMap::new();
    let mut caps = None;
    while caps.is_none() || !want.iter().all(|t| channels.contains_key(*t)) {
        assert!(t0.elapsed() < bound, "within {bound:?}: server info {caps:?}, channels {:?}", channels.keys().collect::<Vec<_>>());
        let Some(Ws::Text(t)) = read(ws) else { continue };
        let v: serde_json::Value = serde_json::from_str(&t).unwrap();
        match v["op"].as_str() {
            Some("serverInfo") => {
                caps = Some(v["capabilities"].as_array().unwrap().iter().map(|c| c.as_str().unwrap().to_string()).collect::<Vec<_>>());
            }
            Some("advertise") => {
                for c in v["channels"].as_array().unwrap() {
                    let ch = Channel {
                        id: c["id"].as_u64().unwrap(),
                        encoding: c["encoding"].as_str().unwrap().into(),
                        schema_name: c["schemaName"].as_str().unwrap().into(),
                        schema: c["schema"].as_str().unwrap_or("").into(),
                    };
                    channels.insert(c["topic"].as_str().unwrap().to_string(), ch);
                }
            }
            _ => {}
        }
    }
    (channels, caps.unwrap())
}

fn subscribe(ws: &mut Socket, ids: &[(u32, u64)]) {
    ws.send(Ws::Text(foxglove::subscribe_op(ids).into())).unwrap();
}

/// A message frame: (subscription id, log time, payload).
fn message_frame(b: &[u8]) -> Option<(u32, u64, &[u8])> {
    if b.len() < 13 || b[0] != 1 {
        return None;
    }
    Some((u32::from_le_bytes(b[1..5].try_into().unwrap()), u64::from_le_bytes(b[5..13].try_into().unwrap()), &b[13..]))
}

fn reproduce_args<'a>(model: &'a str, out: &'a str) -> Vec<String> {
    let m = format!("policy.model={model:?}");
    let v = format!("view.model=Some({model:?})");
    ["run", "pipelines/assembly/reproduce.ron", "--set", &m, "--set", &v, "--out", out, "--quiet"].map(String::from).to_vec()
}

#[test]
fn a_foxglove_client_sees_the_reproduction_and_its_scene_live() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let model = main_job_model("live").display().to_string();
    let dir = tmp("live", "client");
    let port = free_port();
    let mut args = reproduce_args(&model, dir.to_str().unwrap());
    args.extend(["--live".into(), format!("127.0.0.1:{port}")]);
    let child = start(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let t0 = Instant::now();
    let mut ws = connect(port, Duration::from_secs(20));
    let (channels, caps) = handshake(&mut ws, &["/policy/cmd", "/view/scene", "/view/tf", "/lwr/joints"], Duration::from_secs(10));
    assert!(caps.iter().any(|c| c == "time"), "the server tells the pipeline's time: {caps:?}");
    // every output port, with its ros2msg schema and CDR: as the MCAP recorder
    for (topic, ty) in [
        ("/policy/cmd", "supple_msgs/msg/Impedance"),
        ("/view/scene", "foxglove_msgs/msg/SceneUpdate"),
        ("/view/tf", "foxglove_msgs/msg/FrameTransforms"),
        ("/lwr/tool", "geometry_msgs/msg/PoseStamped"),
        ("/scene/partner", "geometry_msgs/msg/WrenchStamped"),
    ] {
        let c = &channels[topic];
        assert_eq!((c.encoding.as_str(), c.schema_name.as_str()), ("cdr", ty), "{topic}");
    }
    assert!(channels["/view/scene"].schema.contains("MSG: foxglove_msgs/SceneEntity"), "the schema text travels with its dependencies");
    // the layout to import (foxglove/supple.json) names only topics the run serves
    let layout: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(root().join("foxglove/supple.json")).unwrap()).unwrap();
    let mut named = vec![];
    for (id, panel) in layout["configById"].as_object().unwrap() {
        if let Some(t) = panel["topics"].as_object() {
            named.extend(t.keys().cloned());
        }
        for p in panel["paths"].as_array().into_iter().flatten() {
            named.push(p["value"].as_str().unwrap().split('.').next().unwrap().to_string());
        }
        if let Some(t) = panel["topicPath"].as_str() {
            named.push(t.to_string());
        }
        assert!(layout["layout"].to_string().contains(id.as_str()), "panel {id} is placed in the layout");
    }
    assert!(named.len() >= 10, "{named:?}");
    for t in &named {
        assert!(
            channels.contains_key(t),
            "the layout names {t}, which the run does not serve; it serves {:?}",
            channels.keys().collect::<Vec<_>>()
        );
    }
    subscribe(&mut ws, &[(1, channels["/policy/cmd"].id), (2, channels["/view/scene"].id)]);
    let (mut cmds, mut scenes, mut times, mut last_log, mut first_log) = (0usize, 0usize, 0usize, 0u64, None);
    while (cmds < 200 || scenes < 10) && t0.elapsed() < Duration::from_secs(60) {
        let Some(Ws::Binary(b)) = read(&mut ws) else { continue };
        if b.first() == Some(&2) {
            times += 1;
            continue;
        }
        let Some((sub, log_time, payload)) = message_frame(&b) else { panic!("an unknown binary frame, opcode {:?}", b.first()) };
        match sub {
            1 => {
                let c = Impedance::from_cdr(payload).expect("an Impedance in CDR");
                assert!((c.stiffness[1] - c.stiffness[3]).abs() < 1e-9 && c.all_finite(), "a symmetric, finite stiffness");
                let h: f64 = c.activations.iter().sum();
                assert!(c.safe_mode || (h - 1.0).abs() < 1e-6, "activations sum to {h}");
                assert_eq!(log_time, c.header.stamp.as_nanos() as u64, "log time is the pipeline's time");
                assert!(log_time >= last_log, "in time order");
                last_log = log_time;
                first_log.get_or_insert(log_time);
                cmds += 1;
            }
            2 => {
                let s = SceneUpdate::from_cdr(payload).expect("a SceneUpdate in CDR");
                let ids: Vec<&str> = s.entities.iter().map(|e| e.id.as_str()).collect();
                assert_eq!(ids, ["arm", "stiffness", "forces", "gaussians", "task"]);
                assert!(s.entities[0].cylinders.len() >= 4, "the arm's links");
                // the model's 5 Gaussians, from the first scene that knows the leg's frame
                // on (the one at t = 0, before the scene's first leg pose, has none)
                let gaussians = s.entities[3].spheres.len();
                assert!(gaussians == 5 || (gaussians == 0 && scenes == 0), "{gaussians} Gaussians after {scenes} scenes with 5");
                scenes += (gaussians == 5) as usize;
            }
            s => panic!("a message for subscription {s}, which this client never made"),
        }
    }
    assert!(cmds >= 200 && scenes >= 10, "in 60 s: {cmds} commands and {scenes} scenes decoded");
    assert!(times > 0, "time frames came");
    // served at the live rate (50 Hz by default) of the 1 kHz command
    let served_hz = (cmds - 1) as f64 / ((last_log - first_log.unwrap()) as f64 * 1e-9);
    assert!((45.0..=50.5).contains(&served_hz), "/policy/cmd served at {served_hz:.1} Hz");
    // disconnect: the close handshake, or the server's reset, within a second
    ws.close(None).unwrap();
    let t_close = Instant::now();
    while t_close.elapsed() < Duration::from_secs(1) && ws.read().is_ok() {}
    drop(ws);
    let (o, _) = finish(child, Duration::from_secs(120));
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains(&format!("live view on ws://127.0.0.1:{port}")), "{}", text(&o.stderr));
    // paced to real time on the sim clock: 8 s of the scene took about 8 s
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("stats.json")).unwrap()).unwrap();
    let rtf = stats["real_time_factor"].as_f64().unwrap();
    assert!((0.8..=1.05).contains(&rtf), "the sim clock paced to real time: ×{rtf}");
    // what the client took was served; the channels nobody subscribed to were not encoded
    assert!(stats["tap"]["live.logged"].as_u64().unwrap() >= (cmds + scenes) as u64, "{}", stats["tap"]);
    assert!(stats["tap"]["live.unwatched"].as_u64().unwrap() > 0, "{}", stats["tap"]);
    assert!(stats["tap"]["live.decimated"].as_u64().unwrap() > 0, "{}", stats["tap"]);
    // the recording keeps every sample, whatever the live rate: the command at 1 kHz
    let rec = supple_recording::read_recording(&dir.join("reproduction.mcap")).unwrap();
    let stamps: Vec<f64> = rec.of_topic(rec.topic("/policy/cmd").unwrap()).map(|(_, m)| m.header().stamp.as_secs_f64()).collect();
    let recorded_hz = (stamps.len() - 1) as f64 / (stamps[stamps.len() - 1] - stamps[0]);
    assert!((recorded_hz - 1000.0).abs() < 1.0, "/policy/cmd recorded at {recorded_hz:.1} Hz");
}

/// The control nodes' step p99 (µs), summed, and the run's overruns and late ticks.
fn control(stats: &serde_json::Value) -> (f64, u64, u64) {
    let mut p99 = 0.0;
    let mut overruns = 0;
    for n in stats["nodes"].as_array().unwrap() {
        if ["scene", "lwr", "load", "policy"].contains(&n["node"].as_str().unwrap()) {
            p99 += n["exec"]["p99_us"].as_f64().unwrap();
            overruns += n["overruns"].as_u64().unwrap();
        }
    }
    (p99, overruns, stats["late_ticks"].as_u64().unwrap())
}

#[test]
fn a_client_that_does_not_read_does_not_slow_the_control_loop() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // the reproduction on the 1 kHz wall clock, without a live view, then with one and a
    // client that subscribes to every channel and never reads a byte (its socket fills,
    // then the SDK's queue for it): the control steps' p99 and the late ticks stay within
    // a stated bound of the run without
    let model = main_job_model("live").display().to_string();
    let dir = tmp("live", "slow");
    let wall = "clock=Wall(rate_hz: 1000, duration_s: Some(6.0))";
    let run = |name: &str, live: Option<u16>| -> serde_json::Value {
        let out = dir.join(name);
        let mut args = reproduce_args(&model, out.to_str().unwrap());
        args.extend(["--set".into(), wall.into()]);
        if let Some(port) = live {
            // every sample (the clock's rate): the tap's cost at its most
            args.extend(["--live".into(), format!("127.0.0.1:{port}"), "--live-rate".into(), "1000".into()]);
        }
        let child = start(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let slow = live.map(|port| {
            let mut ws = connect(port, Duration::from_secs(20));
            let (channels, _) = handshake(&mut ws, &["/policy/cmd", "/view/scene", "/lwr/joints"], Duration::from_secs(10));
            let ids: Vec<(u32, u64)> = channels.values().enumerate().map(|(k, c)| (k as u32 + 1, c.id)).collect();
            subscribe(&mut ws, &ids);
            ws // held, never read, until the run ends
        });
        let (o, _) = finish(child, Duration::from_secs(120));
        drop(slow);
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap()
    };
    let without = run("without", None);
    let with = run("with", Some(free_port()));
    let ((p_without, o_without, l_without), (p_with, o_with, l_with)) = (control(&without), control(&with));
    let ticks = with["ticks"].as_u64().unwrap();
    eprintln!(
        "without a viewer: p99 sum {p_without:.1} µs, {o_without} overruns, {l_without} late; with a client that does not read: {p_with:.1} µs, {o_with} overruns, {l_with} late; live {}; handing the outputs on, per tick: {}",
        with["tap"], with["handing"]
    );
    // the bounds: the four control steps' p99, summed, within 1.5× + 30 µs of the run
    // without (this shared machine's noise between two runs is of that order); and the
    // ticks' thread never waits on the client (handing on, below). Late ticks are not
    // compared between runs: on this 2-vCPU VM they are the host's and the live view's
    // threads' (2 to 381 late of 6,000 without a view, 186 to 1,120 with a client that
    // reads, 602 to 862 with one that does not, in runs an hour apart); a ticks' thread
    // that waited on the client would be late on most ticks, which the quarter catches
    assert!(p_with <= 1.5 * p_without + 30.0, "p99 {p_with:.1} µs with the slow client, {p_without:.1} µs without");
    assert!(
        (l_with + o_with) * 4 < ticks,
        "late {l_with} + overruns {o_with} of {ticks} ticks (without a view: {l_without} + {o_without})"
    );
    assert!(with["tap"]["live.sent"].as_u64().unwrap() > 10_000);
    // what the live view costs the ticks' thread (handing every output on), not charged
    // to a node: the bound is a quarter of the 1 ms tick at p99 in this debug build
    let handing = with["handing"]["p99_us"].as_f64().unwrap();
    assert!(handing < 250.0, "handing the outputs to the live view: p99 {handing} µs a tick");
}

#[test]
fn a_recording_replays_live_at_its_speed() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // a recording of the reproduction (with its scene) served by `replay --live` at 4×:
    // the channels are the recording's, with its schemas; a client decodes the scene
    let model = main_job_model("live").display().to_string();
    let dir = tmp("live", "replay");
    let o = finish(
        start(&reproduce_args(&model, dir.to_str().unwrap()).iter().map(String::as_str).collect::<Vec<_>>()),
        Duration::from_secs(120),
    )
    .0;
    assert!(o.status.success(), "{}", text(&o.stderr));
    let rec = dir.join("reproduction.mcap");
    // Python's readers (mcap, mcap-ros2-support) decode the scene from its schema text
    match python_imports("mcap, mcap_ros2", "mcap mcap-ros2-support") {
        Err(why) => eprintln!("skipping the Python check of the scene: {why}"),
        Ok(()) => {
            let py = r#"
import sys
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
n, t, ids, frames = 0, 0, None, None
with open(sys.argv[1], "rb") as f:
    for _, ch, _, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/view/scene", "/view/tf"]):
        if ch.topic == "/view/scene":
            n += 1
            ids = [e.id for e in d.entities]
            g = len(d.entities[3].spheres)
        else:
            t += 1
            frames = len(d.transforms)
print(n, t, ",".join(ids), g, frames)
"#;
            let o = std::process::Command::new("python3").args(["-c", py, rec.to_str().unwrap()]).output().unwrap();
            assert!(o.status.success(), "python: {}", text(&o.stderr));
            let out = text(&o.stdout);
            let f: Vec<&str> = out.split_whitespace().collect();
            assert!(f[0].parse::<u32>().unwrap() > 100 && f[0] == f[1], "{out}");
            assert_eq!(&f[2..], ["arm,stiffness,forces,gaussians,task", "5", "10"], "{out}");
        }
    }
    let port = free_port();
    let t0 = Instant::now();
    let child = start(&["replay", rec.to_str().unwrap(), "--live", &format!("127.0.0.1:{port}"), "--speed", "4"]);
    let mut ws = connect(port, Duration::from_secs(20));
    let (channels, _) = handshake(&mut ws, &["/policy/cmd", "/view/scene"], Duration::from_secs(10));
    assert_eq!(channels["/view/scene"].schema_name, "foxglove_msgs/msg/SceneUpdate");
    subscribe(&mut ws, &[(7, channels["/view/scene"].id)]);
    let mut scenes = 0;
    while scenes < 20 && t0.elapsed() < Duration::from_secs(30) {
        if let Some(Ws::Binary(b)) = read(&mut ws) {
            if let Some((7, _, payload)) = message_frame(&b) {
                SceneUpdate::from_cdr(payload).expect("a SceneUpdate");
                scenes += 1;
            }
        }
    }
    assert!(scenes >= 20, "{scenes} scenes in 30 s");
    drop(ws);
    let (o, took) = finish(child, Duration::from_secs(60));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.contains("served") && out.contains("channels"), "{out}");
    // about 8 s of recording at 4×: 2 s, give or take the start
    assert!(took < Duration::from_secs(8), "replay at 4× took {took:?}");
    // a bad speed and a missing file are refused, saying what was expected
    let o = finish(start(&["replay", rec.to_str().unwrap(), "--live", "127.0.0.1:0", "--speed", "0"]), Duration::from_secs(20)).0;
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("expected a finite multiple"), "{}", text(&o.stderr));
    let o = finish(start(&["run", "pipelines/assembly.ron", "--live"]), Duration::from_secs(20)).0;
    assert!(text(&o.stderr).contains("staged file"), "{}", text(&o.stderr));
    let o = finish(start(&["replay", rec.to_str().unwrap(), "--live", "nowhere"]), Duration::from_secs(20)).0;
    assert!(text(&o.stderr).contains("expected HOST:PORT"), "{}", text(&o.stderr));
}

/// A seconds figure from the environment, else `default`.
fn env_seconds(name: &str, default: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).filter(|s: &f64| s.is_finite() && *s > 0.0).unwrap_or(default)
}

/// A lab's long run, shortened: the reproduction on the 1 kHz wall clock for
/// `SUPPLE_SOAK_S` seconds (60 here; `scripts/hour.sh` runs 3,600), the scene repeating
/// its episode, recording, with a live client attached and reading throughout. Every
/// `SUPPLE_SOAK_SAMPLE_S` seconds (10; the hour's 60) the process's RSS is read and the
/// run logs its late ticks and overruns (`--summary-every`). Held: after the first
/// sample the RSS grows by 16 MiB at most (the recorder's chunks and the live view's
/// queues are bounded: nothing grows with the run's length), a summary for every period,
/// the recording complete and readable to within a second of the run's end, the client
/// served to the end.
#[test]
fn a_long_run_keeps_its_memory_flat_its_recording_whole_and_its_live_client_served() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (secs, every) = (env_seconds("SUPPLE_SOAK_S", 60.0), env_seconds("SUPPLE_SOAK_SAMPLE_S", 10.0));
    let model = main_job_model("live").display().to_string();
    let dir = tmp("live", "soak");
    let port = free_port();
    let mut args = reproduce_args(&model, dir.to_str().unwrap());
    args.extend([
        "--set".into(),
        format!("clock=Wall(rate_hz: 1000, duration_s: Some({secs:?}))"),
        "--set".into(),
        "scene.repeat=true".into(),
        "--live".into(),
        format!("127.0.0.1:{port}"),
        "--summary-every".into(),
        format!("{every}"),
        "-v".into(),
    ]);
    // the log to a file: an hour of it would fill a pipe nobody reads until the end
    let log = dir.join("run.log");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_supple"))
        .args(&args)
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("start supple");
    let t0 = Instant::now();
    let bound = Duration::from_secs_f64(secs + 120.0);
    let mut ws = connect(port, Duration::from_secs(20));
    let (channels, _) = handshake(&mut ws, &["/policy/cmd", "/view/scene"], Duration::from_secs(10));
    let ids: Vec<(u32, u64)> = channels.values().enumerate().map(|(i, c)| (i as u32, c.id)).collect();
    subscribe(&mut ws, &ids);
    // the client reads until the server closes (or the bound), counting what it is served
    let reader = std::thread::spawn(move || {
        let (mut frames, mut last_ns) = (0u64, 0u64);
        while t0.elapsed() < bound {
            match ws.read() {
                Ok(Ws::Binary(b)) => {
                    if let Some((_, t, _)) = message_frame(&b) {
                        frames += 1;
                        last_ns = last_ns.max(t);
                    }
                }
                Ok(Ws::Close(_)) => break,
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(_) => break,
            }
        }
        (frames, last_ns)
    });
    // RSS each period, until the run ends
    let mut rss = vec![];
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > bound {
            let _ = child.kill();
            panic!("the run did not end within {bound:?}: {}", std::fs::read_to_string(&log).unwrap_or_default());
        }
        if t0.elapsed().as_secs_f64() >= every * (rss.len() + 1) as f64 {
            rss.push(rss_kib(child.id()));
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let (frames, client_last_ns) = reader.join().unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{text}");
    let rss: Vec<u64> = rss.into_iter().filter(|&k| k > 0).collect();
    let periods: Vec<&str> = text.lines().filter(|l| l.contains("run at ")).collect();
    eprintln!("{secs} s at 1 kHz, a summary every {every} s; RSS MiB at each: {:?}", rss.iter().map(|k| k / 1024).collect::<Vec<_>>());
    for p in &periods {
        eprintln!("  {}", p.split("run at ").nth(1).unwrap_or(p).split(" tick=").next().unwrap_or(p));
    }
    let n = (secs / every).floor() as usize;
    assert!(periods.len() >= n, "{} summaries for {n} periods: {text}", periods.len());
    assert!(rss.len() + 1 >= n, "{} RSS samples for {n} periods", rss.len());
    let growth = rss.iter().skip(1).map(|&k| k.saturating_sub(rss[0])).max().unwrap_or(0);
    assert!(growth <= 16 * 1024, "RSS grew {growth} KiB after the first sample: {rss:?}");
    // the recording: whole (summary and index written) and to within a second of the end
    let rec = supple_recording::read_recording(&dir.join("reproduction.mcap")).expect("the recording reads back");
    let cmds: Vec<u64> = rec.of_topic(rec.topic("/policy/cmd").unwrap()).map(|(log, _)| log).collect();
    let span_s = (cmds[cmds.len() - 1] - cmds[0]) as f64 * 1e-9;
    assert!(span_s > secs - 1.0 && cmds.len() as f64 > secs * 900.0, "{} commands over {span_s:.1} s of a {secs} s run", cmds.len());
    // the client was served to the end: at the live rate (50 a second a channel), all along
    let served_s = (client_last_ns.saturating_sub(cmds[0])) as f64 * 1e-9;
    assert!(
        frames as f64 > secs * 50.0 && served_s > secs - 2.0,
        "the client got {frames} frames, its last at {served_s:.1} s of {secs} s"
    );
}
