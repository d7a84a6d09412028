//! One pipeline, two processes: `supple run FILE --host NAME` for each host, their link
//! over Zenoh on the loopback interface (scouting off; the control host connects to the
//! sensing host's endpoint). Every wait is bounded and every process the test starts is
//! killed by its id if it outlives its bound.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::time::Duration;

mod support;
use support::{free_port, start, text};

fn tmp(name: &str) -> PathBuf {
    support::tmp("zenoh", name)
}

fn finish(child: std::process::Child, bound: Duration) -> std::process::Output {
    support::finish(child, bound).0
}

fn spread(dir: &Path, seconds: f64) -> PathBuf {
    let f = dir.join("spread.ron");
    std::fs::write(
        &f,
        format!(
            r#"Pipeline(
    name: "spread",
    clock: Wall(rate_hz: 1000, duration_s: Some({seconds})),
    nodes: {{
        "gen": (plugin: "signal", host: "sensing", params: (shape: Constant, amplitude: [2, 0, 0, 0, 0, 0])),
        "show": (plugin: "printer", host: "control", rate_hz: 10),
    }},
    links: ["gen.out -> show.in"],
    recordings: [(file: "gen.mcap", ports: ["gen.out"])],
)"#
        ),
    )
    .unwrap();
    f
}

#[test]
fn two_processes_run_one_pipeline_over_zenoh() {
    let dir = tmp("two");
    let f = spread(&dir, 3.0);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let (out_s, out_c) = (dir.join("sensing"), dir.join("control"));
    let sensing =
        start(&["run", f.to_str().unwrap(), "--host", "sensing", "--listen", &endpoint, "--out", out_s.to_str().unwrap(), "--quiet"]);
    // the control host listens on loopback too: a session's default (every interface)
    // would advertise the machine's other addresses to its peer
    let own = format!("tcp/127.0.0.1:{}", free_port());
    let control = start(&[
        "run",
        f.to_str().unwrap(),
        "--host",
        "control",
        "--connect",
        &endpoint,
        "--listen",
        &own,
        "--out",
        out_c.to_str().unwrap(),
        "--quiet",
    ]);
    let (s, c) = (finish(sensing, Duration::from_secs(20)), finish(control, Duration::from_secs(20)));
    assert!(s.status.success(), "sensing: {}", text(&s.stderr));
    assert!(c.status.success(), "control: {}", text(&c.stderr));
    // the recording runs on the host of its port's producer: the sensing host
    let rec = supple_recording::read_recording(&out_s.join("gen.mcap")).unwrap();
    // 3 s at 1 kHz, fewer ticks when a loaded machine starts some late
    assert!(rec.messages.len() > 1000, "{} messages", rec.messages.len());
    // the printer on the control host saw the sensing host's samples, decoded whole
    let shown: Vec<f64> = text(&c.stdout)
        .lines()
        .filter(|l| l.starts_with("show "))
        .filter_map(|l| l.splitn(3, ' ').nth(2))
        .map(|j| serde_json::from_str::<serde_json::Value>(j).unwrap()["WrenchStamped"]["wrench"]["force"]["x"].as_f64().unwrap())
        .collect();
    assert!(shown.len() >= 10 && shown.iter().all(|x| *x == 2.0), "{shown:?}: {}", text(&c.stdout));
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(out_c.join("stats.json")).unwrap()).unwrap();
    let nodes: Vec<&str> = stats["nodes"].as_array().unwrap().iter().map(|n| n["node"].as_str().unwrap()).collect();
    assert_eq!(nodes, ["show"]);
}

#[test]
fn a_host_that_cannot_open_its_session_exits_1_saying_why() {
    let dir = tmp("refused");
    let f = spread(&dir, 1.0);
    // the port is taken: the session cannot listen there
    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", taken.local_addr().unwrap().port());
    let o = finish(
        start(&["run", f.to_str().unwrap(), "--host", "sensing", "--listen", &endpoint, "--out", dir.join("o").to_str().unwrap()]),
        Duration::from_secs(20),
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("host sensing: cannot open the Zenoh session"), "{}", text(&o.stderr));
    drop(taken);
    // a host the file does not name, and a sim clock, are refused before any session
    let o = finish(start(&["run", f.to_str().unwrap(), "--host", "robot"]), Duration::from_secs(10));
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("expected one of control, sensing"), "{}", text(&o.stderr));
    let o = finish(
        start(&["run", f.to_str().unwrap(), "--host", "sensing", "--set", "clock=Sim(rate_hz: 1000, duration_s: 1.0, seed: 1)"]),
        Duration::from_secs(10),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("runs on the wall clock"), "{}", text(&o.stderr));
}
