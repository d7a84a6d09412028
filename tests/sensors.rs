//! The lab's sensors on the wire: the reproduction with the leg's pose through the NatNet
//! simulator and the optitrack source, and the wrist wrench through the Net F/T simulator
//! and the netft source (`pipelines/assembly/sensors.ron`), over UDP on loopback, against
//! the same episode with both in the process (`pipelines/distributed/reproduce.ron`
//! without `--host`, the same wall clock). And the tools a user checks a setup with:
//! `supple natnet decode` on the Motive captures, `supple sim natnet-server` with
//! `supple natnet listen`, `supple sim netft` with `supple netft stream`, `supple calibrate
//! mocap` on a recording. Every process is killed by its id if it outlives its bound;
//! every address is on 127.0.0.1 (multicast out of 127.0.0.1, TTL 0).

use std::path::Path;
use std::time::Duration;

mod support;
use support::{counter, f, finish, free_port, root, sensor_ports, signal, start, text};

fn tmp(name: &str) -> supple_testing::Scratch {
    support::tmp("sensors", name)
}

fn model() -> &'static Path {
    support::main_job_model("sensors")
}

#[test]
fn the_reproduction_with_its_sensors_on_the_wire_meets_the_in_process_figures() {
    let dir = tmp("reproduce");
    let model = format!("policy.model={:?}", model().display().to_string());
    let (one, wire) = (dir.join("one"), dir.join("wire"));
    // side by side, on the same machine's wall clock
    let a = start(&["run", "pipelines/distributed/reproduce.ron", "--set", &model, "--out", one.to_str().unwrap(), "--quiet"]);
    let mut args: Vec<String> =
        ["run", "pipelines/assembly/sensors.ron", "--set", &model, "--out", wire.to_str().unwrap(), "--quiet"].map(String::from).to_vec();
    args.extend(sensor_ports());
    let b = start(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let (oa, ob) = (finish(a, Duration::from_secs(120)).0, finish(b, Duration::from_secs(120)).0);
    assert!(oa.status.success(), "in process: {}", text(&oa.stderr));
    assert!(ob.status.success(), "sensors on the wire: {}", text(&ob.stderr));
    let fa = supple_assembly::report::reproduction_figures(&one.join("reproduction.mcap"), "Leg(0)").unwrap();
    let fb = supple_assembly::report::reproduction_figures(&wire.join("reproduction.mcap"), "Leg(0)").unwrap();
    eprintln!("in process: {fa}\nsensors on the wire: {fb}");
    // the same task: the leg's own component carries the screwing, stiff while screwing and
    // compliant while moving. The wire adds a tick of delay to the wrench (the source reads
    // what the simulator sent after the arm's previous step) and samples the leg at 120 Hz
    // with Motive's 4 ms latency: 15 % on the ratio, 1.5 mm on the deflection (of 3–6 mm),
    // as for the reproduction spread over hosts
    assert_eq!(fa["screwing_component"], fb["screwing_component"], "{fa}\n{fb}");
    let (ra, rb) = (f(&fa, "screwing_to_moving_ratio"), f(&fb, "screwing_to_moving_ratio"));
    assert!(ra > 4.0 && rb > 4.0, "ratios {ra} and {rb}");
    assert!((rb / ra - 1.0).abs() < 0.15, "ratio {rb} on the wire, {ra} in process");
    let (da, db) = (f(&fa, "deflection_screwing_mm"), f(&fb, "deflection_screwing_mm"));
    assert!((da - db).abs() < 1.5, "deflection {db} mm on the wire, {da} mm in process");
    assert!(f(&fb, "safe_mode_fraction") < 0.1, "{fb}");
    // nothing lost or refused on loopback: every RDT record of the 7 kHz stream came
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(wire.join("stats.json")).unwrap()).unwrap();
    // the live sources do not hold the run open: it ends with the scene's episode, as the
    // in-process run does (the episode's length follows the person's pace, on the wall clock)
    let in_process: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(one.join("stats.json")).unwrap()).unwrap();
    let (ta, tb) = (in_process["ticks"].as_f64().unwrap(), stats["ticks"].as_f64().unwrap());
    assert!(tb < 30_000.0 && (tb / ta - 1.0).abs() < 0.1, "{tb} ticks on the wire, {ta} in process");
    assert_eq!(counter(&stats, "ft", "lost"), 0);
    assert_eq!(counter(&stats, "ft", "malformed"), 0);
    assert!(
        counter(&stats, "ft", "records") as f64 > 6_500.0 * tb / 1000.0,
        "7 kHz: {} records in {tb} ticks",
        counter(&stats, "ft", "records")
    );
    assert_eq!(counter(&stats, "mocap", "malformed"), 0);
    // the simulators' own counts: every record the source took was sent, and a frame sent
    // every 8.3 ms
    assert!(counter(&stats, "ftsim", "records_sent") >= counter(&stats, "ft", "records"));
    assert!(counter(&stats, "motive", "frames_sent") >= counter(&stats, "mocap", "frames"));
    assert!(
        counter(&stats, "mocap", "frames") as f64 > 110.0 * tb / 1000.0,
        "120 Hz: {} frames in {tb} ticks",
        counter(&stats, "mocap", "frames")
    );
}

#[test]
fn natnet_decode_prints_the_motive_captures_as_json() {
    let dir = root().join("../shared/data/natnet-motive21");
    if !dir.is_dir() {
        eprintln!("skipped: {} is absent", dir.display());
        return;
    }
    let files: Vec<String> =
        ["serverinfo", "modeldef", "mocapframe"].iter().map(|n| dir.join(format!("{n}_packet_v3.bin")).display().to_string()).collect();
    let mut args = vec!["natnet", "decode", "--json"];
    args.extend(files.iter().map(String::as_str));
    let o = finish(start(&args), Duration::from_secs(20)).0;
    assert!(o.status.success(), "{}", text(&o.stderr));
    let lines: Vec<serde_json::Value> = text(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines[0]["server_info"]["natnet"], "3.0");
    assert_eq!(lines[1]["model_definitions"][0]["name"], "RaceQuad");
    let frame = &lines[2];
    assert_eq!(frame["frame"], 162734);
    let body = &frame["rigid_bodies"][0];
    assert_eq!((body["id"].as_i64(), body["name"].as_str(), body["tracking_valid"].as_bool()), (Some(2), Some("RaceQuad"), Some(true)));
    let p: Vec<f64> = body["position"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((p[0] - 0.17).abs() < 0.005 && (p[1] - 1.45).abs() < 0.005 && (p[2] + 0.73).abs() < 0.005, "{p:?}");
    assert!(frame["latency_s"].as_f64().unwrap() > 0.0);
    // a frame alone cannot be read: its version is unknown, and the message says how
    let o = finish(start(&["natnet", "decode", &files[2]]), Duration::from_secs(20)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--version"), "{}", text(&o.stderr));
    // a file that is no datagram is refused with its name
    let junk = tmp("junk");
    std::fs::create_dir_all(&junk).unwrap();
    std::fs::write(junk.join("x.bin"), [7u8, 0, 9, 9, 1]).unwrap();
    let o = finish(start(&["natnet", "decode", "--version", "4.1", junk.join("x.bin").to_str().unwrap()]), Duration::from_secs(20)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("x.bin") && text(&o.stderr).contains("ends inside"), "{}", text(&o.stderr));
    // nor is a file longer than any datagram, refused before it is read
    std::fs::write(junk.join("big.bin"), vec![7u8; 70_000]).unwrap();
    let o = finish(start(&["natnet", "decode", "--version", "4.1", junk.join("big.bin").to_str().unwrap()]), Duration::from_secs(20)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("longer than a UDP datagram"), "{}", text(&o.stderr));
}

/// Waits for a simulator's first line, which it prints once its ports are bound; returns
/// the rest of its output to read after it ended.
fn ready(child: &mut std::process::Child) -> std::io::BufReader<std::process::ChildStdout> {
    use std::io::BufRead;
    let mut r = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    if !line.starts_with("a simulated") {
        let mut err = String::new();
        use std::io::Read;
        let _ = child.stderr.take().map(|mut e| e.read_to_string(&mut err));
        panic!("the simulator said {line:?}: {err}");
    }
    r
}

/// Runs a simulator (`sim` arguments) and, once it is up, a tool against it; stops the
/// simulator (SIGINT) when the tool is done. The tool's output, and the simulator's last
/// words.
fn against_simulator(sim: &[&str], tool: &[&str]) -> (std::process::Output, String) {
    use std::io::Read;
    let mut args = sim.to_vec();
    args.extend(["--duration", "20"]);
    let mut child = start(&args);
    let mut rest = ready(&mut child);
    let o = finish(start(tool), Duration::from_secs(20)).0;
    signal(&child, "INT");
    let s = finish(child, Duration::from_secs(10)).0;
    let mut said = String::new();
    rest.read_to_string(&mut said).unwrap();
    assert!(s.status.success(), "the simulator: {said}{}", text(&s.stderr));
    (o, said)
}

fn json_lines(o: &std::process::Output) -> Vec<serde_json::Value> {
    assert!(o.status.success(), "{}", text(&o.stderr));
    text(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn the_simulators_answer_the_tools_on_loopback() {
    let (cmd, data) = (format!("127.0.0.1:{}", free_port()), format!("239.255.42.99:{}", free_port()));
    let (o, said) = against_simulator(
        &["sim", "natnet-server", "--command", &cmd, "--multicast", &data, "--version", "3.1", "--body", "leg=1", "--body", "table=2"],
        &["natnet", "listen", "--server", &cmd, "--bind", "127.0.0.1", "--count", "5", "--json"],
    );
    assert!(said.contains("frames sent"), "{said}");
    let frames = json_lines(&o);
    assert_eq!(frames.len(), 5);
    assert!(frames.windows(2).all(|w| w[1]["frame"].as_i64() > w[0]["frame"].as_i64()));
    let names: Vec<&str> = frames[0]["rigid_bodies"].as_array().unwrap().iter().map(|b| b["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["leg", "table"]);
    // the built-in motion at Motive's 1.5 m height (Y up: no calibration applied)
    assert_eq!(frames[0]["rigid_bodies"][0]["position"][1], 1.5);
    assert_eq!(frames[0]["latency_s"], 0.004);

    let (rdt, page) = (format!("127.0.0.1:{}", free_port()), format!("127.0.0.1:{}", free_port()));
    // (300 lines: what a pipe holds, as finish reads the output only at the end)
    let (o, _) = against_simulator(
        &["sim", "netft", "--listen", &rdt, "--page", &page, "--counts-per-force", "1000000", "--status-every", "50"],
        &["netft", "stream", "--sensor", &rdt, "--page", &page, "--count", "300", "--json"],
    );
    let recs = json_lines(&o);
    assert_eq!(recs.len(), 300);
    assert!(recs.windows(2).all(|w| w[1]["rdt_sequence"].as_u64() == w[0]["rdt_sequence"].as_u64().map(|s| s + 1)));
    assert_eq!(recs.iter().filter(|r| r["status"] != 0).count(), 6, "a status every 50 records");
    // the built-in signal: 10 N along z at most
    assert!(recs.iter().all(|r| r["force"][2].as_f64().unwrap().abs() <= 10.0 + 1e-6));
    // nothing there: a clear message, exit 1
    let nobody = format!("127.0.0.1:{}", free_port());
    let o = finish(
        start(&["netft", "stream", "--sensor", &nobody, "--counts-per-force", "1e6", "--counts-per-torque", "1e6", "--timeout", "0.5"]),
        Duration::from_secs(20),
    )
    .0;
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("no record"), "{}", text(&o.stderr));
}

#[test]
fn calibrate_mocap_recovers_the_cells_transform_from_a_recording() {
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
    use supple_msgs::{Msg, MsgType, PoseStamped, Time};
    let dir = tmp("calibrate");
    std::fs::create_dir_all(&dir).unwrap();
    let truth = Isometry3::from_parts(
        Translation3::new(0.9, 0.2, -0.75),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5) * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    );
    let record = |path: &Path, stations: &[[f64; 3]]| {
        let topics = [("/lwr/tool".to_string(), MsgType::PoseStamped), ("/mocap/marker".to_string(), MsgType::PoseStamped)];
        let mut w = supple_recording::McapRecorder::create(path, &topics, supple_recording::Backpressure::Block).unwrap();
        let mut t = 0i64;
        let pose = |p: Vector3<f64>, t: i64| {
            let mut m = PoseStamped::default();
            m.header.stamp = Time::from_nanos(t);
            m.pose.position = supple_msgs::Point { x: p.x, y: p.y, z: p.z };
            m.pose.orientation.w = 1.0;
            Msg::PoseStamped(m)
        };
        // the arm holds each station 1 s and moves 0.5 s to the next; tool at 1 kHz, mocap at
        // 120 Hz with a 0.3 mm jitter
        let mut k = 0u64;
        for (s, next) in stations.iter().zip(stations.iter().skip(1).chain(std::iter::once(&stations[0]))) {
            for i in 0..1500 {
                let (a, b) = (Vector3::from(*s), Vector3::from(*next));
                let p = if i < 1000 { a } else { a + (b - a) * ((i - 1000) as f64 / 500.0) };
                w.write(0, &pose(p, t), t as u64).unwrap();
                if i % 8 == 0 {
                    k += 1;
                    let jitter = Vector3::new((k as f64 * 1.7).sin(), (k as f64 * 2.3).cos(), (k as f64 * 0.7).sin()) * 0.0003;
                    let m = truth.inverse() * Point3::from(p);
                    w.write(1, &pose(m.coords + jitter, t), t as u64).unwrap();
                }
                w.end_step().unwrap();
                t += 1_000_000;
            }
        }
        w.finish().unwrap();
    };
    let rec = dir.join("marker.mcap");
    record(&rec, &[[0.5, 0.0, 0.3], [0.7, 0.2, 0.5], [0.4, -0.3, 0.6], [0.6, 0.1, 0.2], [0.3, 0.25, 0.45]]);
    let out = dir.join("mocap_calibration.ron");
    let o = finish(start(&["calibrate", "mocap", rec.to_str().unwrap(), "--out", out.to_str().unwrap()]), Duration::from_secs(30)).0;
    assert!(o.status.success(), "{}\n{}", text(&o.stdout), text(&o.stderr));
    assert!(text(&o.stdout).contains("5 stations") && text(&o.stdout).contains("residual"), "{}", text(&o.stdout));
    let c = supple_optitrack::calibration::Calibration::read(&out).unwrap();
    let fit = c.isometry().unwrap();
    assert!((fit.translation.vector - truth.translation.vector).norm() < 1e-3, "{c:?}");
    assert!(fit.rotation.angle_to(&truth.rotation) < 2e-3, "{c:?}");
    assert_eq!(c.pairs, Some(5));
    // two stations cannot fix a rotation: refused, and nothing written
    let few = dir.join("few.mcap");
    record(&few, &[[0.5, 0.0, 0.3], [0.7, 0.2, 0.5]]);
    let out2 = dir.join("few.ron");
    let o = finish(start(&["calibrate", "mocap", few.to_str().unwrap(), "--out", out2.to_str().unwrap()]), Duration::from_secs(30)).0;
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("at least 3 non-collinear"), "{}", text(&o.stderr));
    assert!(!out2.exists());
}

#[test]
fn the_simulators_replay_a_demonstration_of_the_main_job() {
    use supple_msgs::Msg;
    let demo = model().parent().unwrap().parent().unwrap().join("demos/00/demo.mcap");
    let rec = supple_recording::read_recording(&demo).unwrap();
    let leg: Vec<[f64; 3]> = rec
        .of_topic(rec.topic("/scene/leg").unwrap())
        .filter_map(|(_, m)| match m {
            Msg::PoseStamped(p) => Some([p.pose.position.x, p.pose.position.y, p.pose.position.z]),
            _ => None,
        })
        .collect();
    let spring: Vec<[f64; 3]> = rec
        .of_topic(rec.topic("/load/spring").unwrap())
        .filter_map(|(_, m)| match m {
            Msg::WrenchStamped(w) => Some([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z]),
            _ => None,
        })
        .collect();
    let demo_s = demo.to_str().unwrap();
    // the leg through a Motive with the identity calibration: every pose heard is one of
    // the recording's, to f32
    let cmd = format!("127.0.0.1:{}", free_port());
    let (o, _) = against_simulator(
        &[
            "sim",
            "natnet-server",
            "--command",
            &cmd,
            "--unicast",
            "--body",
            "leg=1",
            "--recording",
            demo_s,
            "--topic",
            "leg=/scene/leg",
            "--calibration",
            "identity",
        ],
        &["natnet", "listen", "--server", &cmd, "--bind", "127.0.0.1", "--unicast", "--count", "60", "--json"],
    );
    let mut heard = 0;
    for v in json_lines(&o) {
        let b = &v["rigid_bodies"][0];
        if b["tracking_valid"] != true {
            continue; // the demonstration's motion capture dropped out here
        }
        let p: Vec<f64> = b["position"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert!(leg.iter().any(|q| (0..3).all(|i| (q[i] - p[i]).abs() < 1e-6)), "{p:?} is none of the recording's leg poses");
        heard += 1;
    }
    assert!(heard > 30, "{heard} tracked frames of 60");
    // the spring wrench through a Net F/T: every force one of the recording's, to a count
    let rdt = format!("127.0.0.1:{}", free_port());
    let (o, _) = against_simulator(
        &["sim", "netft", "--listen", &rdt, "--recording", demo_s, "--topic", "/load/spring"],
        &["netft", "stream", "--sensor", &rdt, "--counts-per-force", "1e6", "--counts-per-torque", "1e6", "--count", "200", "--json"],
    );
    for v in json_lines(&o) {
        let f: Vec<f64> = v["force"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert!(spring.iter().any(|q| (0..3).all(|i| (q[i] - f[i]).abs() <= 1e-6)), "{f:?} is none of the recording's spring forces");
    }
}
