//! One pipeline, two processes: `supple run FILE --host NAME` for each host, their link
//! over Zenoh on the loopback interface (scouting off; the control host connects to the
//! sensing host's endpoint). Every wait is bounded and every process the test starts is
//! killed by its id if it outlives its bound.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::time::Duration;

mod support;
use support::{free_port, start, text};

fn tmp(name: &str) -> supple_testing::Scratch {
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
    recordings: [
        (file: "gen.mcap", ports: ["gen.out"]),
        // on the receiving host: every sample that arrived
        (file: "seen.mcap", ports: ["gen.out"], host: "control"),
    ],
)"#
        ),
    )
    .unwrap();
    f
}

/// The control host of `spread`, connecting to the sensing host's endpoint. It listens on
/// loopback too: a session's default (every interface) would advertise the machine's
/// other addresses to its peer.
fn control_host(file: &Path, sensing: &str, out: &Path) -> std::process::Child {
    let own = format!("tcp/127.0.0.1:{}", free_port());
    let f = file.to_str().unwrap();
    start(&["run", f, "--host", "control", "--connect", sensing, "--listen", &own, "--out", out.to_str().unwrap(), "--quiet"])
}

#[test]
fn two_processes_run_one_pipeline_over_zenoh() {
    let dir = tmp("two");
    let f = spread(&dir, 3.0);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let (out_s, out_c) = (dir.join("sensing"), dir.join("control"));
    let sensing =
        start(&["run", f.to_str().unwrap(), "--host", "sensing", "--listen", &endpoint, "--out", out_s.to_str().unwrap(), "--quiet"]);
    let control = control_host(&f, &endpoint, &out_c);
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
    assert_eq!(nodes, ["show", "record:seen.mcap"]);
    // the receiving host recorded every sample that arrived, not one a tick: each sample
    // the sensing host sent is there, once, in order, from 50 ms after the first that
    // arrived to the last (in its first milliseconds a link that joins a running
    // publisher may miss a few: a Zenoh start-up transient, seen as a gap of 3 to 7
    // samples after the first one or two)
    let seen = supple_recording::read_recording(&out_c.join("seen.mcap")).unwrap();
    let stamps = |r: &supple_recording::Recording| -> Vec<i64> { r.messages.iter().map(|m| m.2.header().stamp.as_nanos()).collect() };
    let (sent, got) = (stamps(&rec), stamps(&seen));
    assert!(got.len() > 1000, "{} samples recorded on the receiving host", got.len());
    let from = got[0] + 50_000_000;
    let (got, sent): (Vec<i64>, Vec<i64>) =
        (got.into_iter().filter(|t| *t >= from).collect(), sent.into_iter().filter(|t| *t >= from).collect());
    let b = sent.iter().position(|t| t == got.last().unwrap()).unwrap();
    let missing: Vec<usize> = (0..=b).filter(|k| !got.contains(&sent[*k])).collect();
    assert_eq!(got, sent[..=b], "every sample once settled; missing: {missing:?}");
    let link = &stats["remote_inputs"][0];
    assert_eq!(
        (link["key"].as_str(), link["refused"].as_u64(), link["overflowed"].as_u64()),
        (Some("supple/spread/gen/out"), Some(0), Some(0))
    );
    assert_eq!(link["delivered"].as_u64(), Some(seen.messages.len() as u64), "{link}");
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

#[test]
fn topic_list_echo_and_hz_see_a_running_deployment() {
    let dir = tmp("topic");
    let f = spread(&dir, 6.0);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let fs = f.to_str().unwrap();
    let sensing = start(&["run", fs, "--host", "sensing", "--listen", &endpoint, "--out", dir.join("s").to_str().unwrap(), "--quiet"]);
    let control = control_host(&f, &endpoint, &dir.join("c"));
    // the tools connect to the sensing host, listening on loopback themselves
    let tool = |args: &[&str]| {
        let mine = format!("tcp/127.0.0.1:{}", free_port());
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--connect", &endpoint, "--listen", &mine]);
        finish(start(&a), Duration::from_secs(20))
    };
    // both hosts alive (the control host may still be opening its session: ask again)
    let mut hosts = serde_json::Value::Null;
    for _ in 0..20 {
        let o = tool(&["topic", "list", "--json"]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        hosts = serde_json::from_slice(&o.stdout).unwrap();
        if hosts.as_array().unwrap().len() == 2 {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let hs = hosts.as_array().unwrap();
    assert_eq!(hs.len(), 2, "{hosts}");
    assert_eq!((hs[0]["host"].as_str(), hs[1]["host"].as_str()), (Some("control"), Some("sensing")), "{hosts}");
    assert_eq!(hs[1]["nodes"], serde_json::json!(["gen", "record:gen.mcap"]));
    assert_eq!(hs[1]["publishes"], serde_json::json!([{"key": "supple/spread/gen/out", "type": "geometry_msgs/msg/WrenchStamped"}]));
    assert_eq!(hs[0]["subscribes"], hs[1]["publishes"]);
    // echo: five decoded messages, one JSON object a line, sequence numbers in order
    let o = tool(&["topic", "echo", "supple/spread/**", "--count", "5", "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let lines: Vec<serde_json::Value> = text(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 5, "{}", text(&o.stdout));
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(l["key"], "supple/spread/gen/out");
        assert_eq!(l["type"], "geometry_msgs/msg/WrenchStamped");
        assert_eq!(l["message"]["wrench"]["force"]["x"], 2.0);
        assert!(l["stamp_ns"].as_i64().unwrap() > 1_600_000_000_000_000_000, "a Unix-time stamp: {l}");
        if k > 0 {
            assert!(l["seq"].as_u64().unwrap() > lines[k - 1]["seq"].as_u64().unwrap(), "{l}");
        }
    }
    // hz: about the clock's 1 kHz (fewer on a loaded machine), nothing lost on loopback
    let o = tool(&["topic", "hz", "supple/spread/**", "--duration", "1", "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let rates: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = &rates[0];
    assert_eq!(r["key"], "supple/spread/gen/out", "{rates}");
    assert!(r["rate_hz"].as_f64().unwrap() > 500.0 && r["samples"].as_u64().unwrap() > 500, "{rates}");
    assert_eq!(r["lost"], 0, "{rates}");
    let (s, c) = (finish(sensing, Duration::from_secs(20)), finish(control, Duration::from_secs(20)));
    assert!(s.status.success() && c.status.success(), "{} {}", text(&s.stderr), text(&c.stderr));
}

#[test]
fn a_pipeline_file_gives_each_host_its_session_and_bad_settings_are_refused_where_they_stand() {
    let dir = tmp("hosts_section");
    let f = dir.join("h.ron");
    let text_of = |hosts: &str| {
        format!(
            r#"Pipeline(
    name: "h",
    clock: Wall(rate_hz: 100, duration_s: Some(1.0)),
    nodes: {{
        "gen": (plugin: "signal", host: "sensing", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
        "show": (plugin: "printer", host: "control", rate_hz: 10),
    }},
    links: ["gen.out -> show.in"],
    hosts: {hosts},
)"#
        )
    };
    for (hosts, says) in [
        (r#"{ "sensing": (listen: ["127.0.0.1:7447"]) }"#, "endpoint `127.0.0.1:7447`"),
        (r#"{ "sensing": (mode: "router") }"#, "mode `router`"),
        (r#"{ "robot": (listen: ["tcp/127.0.0.1:7447"]) }"#, "host `robot` in `hosts` runs no node"),
        (r#"{ "sensing": (lissen: []) }"#, "unknown field `lissen` in host `sensing`"),
    ] {
        std::fs::write(&f, text_of(hosts)).unwrap();
        let o = finish(start(&["validate", f.to_str().unwrap()]), Duration::from_secs(10));
        assert_eq!(o.status.code(), Some(2), "{hosts}");
        assert!(text(&o.stderr).contains(says), "{hosts}: {}", text(&o.stderr));
    }
    // the file's endpoints are used: the sensing host listens where the file says, and
    // a port that is taken there fails its session
    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    std::fs::write(&f, text_of(&format!(r#"{{ "sensing": (listen: ["tcp/127.0.0.1:{port}"]) }}"#))).unwrap();
    let o = finish(
        start(&["run", f.to_str().unwrap(), "--host", "sensing", "--out", dir.join("o").to_str().unwrap()]),
        Duration::from_secs(20),
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains(&format!("127.0.0.1:{port}")), "{}", text(&o.stderr));
}

#[test]
fn zenoh_source_and_sink_bring_data_in_and_out_and_refuse_bad_payloads() {
    let dir = tmp("source_sink");
    let (out_f, in_f) = (dir.join("out.ron"), dir.join("in.ron"));
    std::fs::write(
        &out_f,
        r#"Pipeline(
    name: "to_outside",
    clock: Wall(rate_hz: 200, duration_s: Some(4.0)),
    nodes: {
        "gen": (plugin: "signal", params: (shape: Constant, amplitude: [3, 0, 0, 0, 0, 0])),
        "out": (plugin: "zenoh-sink", params: (key: "lab/ft/wrench", type: WrenchStamped)),
    },
    links: ["gen.out -> out.in"],
)"#,
    )
    .unwrap();
    std::fs::write(
        &in_f,
        r#"Pipeline(
    name: "from_outside",
    clock: Wall(rate_hz: 200, duration_s: Some(3.0)),
    nodes: {
        "ft": (plugin: "zenoh-source", params: (key_expr: "lab/ft/*", type: WrenchStamped)),
    },
    recordings: [(file: "ft.mcap", ports: ["ft.out"])],
)"#,
    )
    .unwrap();
    let a = format!("tcp/127.0.0.1:{}", free_port());
    let b = format!("tcp/127.0.0.1:{}", free_port());
    let outside = start(&["run", out_f.to_str().unwrap(), "--listen", &a, "--out", dir.join("o").to_str().unwrap(), "--quiet"]);
    let inside =
        start(&["run", in_f.to_str().unwrap(), "--connect", &a, "--listen", &b, "--out", dir.join("i").to_str().unwrap(), "--quiet"]);
    // a third party publishes bad payloads on a key the source reads: cut bytes, a NaN
    std::thread::sleep(Duration::from_millis(1000));
    let tap = supple_zenoh::tap::Tap::open(&supple_zenoh::ZenohOptions {
        connect: vec![b.clone()],
        listen: vec![format!("tcp/127.0.0.1:{}", free_port())],
        connect_timeout_s: Some(10.0),
        ..Default::default()
    })
    .unwrap();
    let mut nan = supple_msgs::WrenchStamped::default();
    nan.wrench.force.x = f64::NAN;
    let cdr = supple_msgs::Message::to_cdr(&nan);
    // for 1 s (the source's run has 2 s left): the tap's first puts may go before its
    // session has heard of the source's subscriber, and are dropped at the tap
    for k in 0..100u64 {
        tap.put("lab/ft/bad", supple_msgs::MsgType::WrenchStamped, &cdr[..cdr.len() - 5], k).unwrap();
        tap.put("lab/ft/bad", supple_msgs::MsgType::WrenchStamped, &cdr, k).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    let (i, o) = (finish(inside, Duration::from_secs(20)), finish(outside, Duration::from_secs(20)));
    assert!(i.status.success(), "{}", text(&i.stderr));
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&i.stderr).contains("zenoh-source lab/ft/*: a payload was refused"), "{}", text(&i.stderr));
    let rec = supple_recording::read_recording(&dir.join("i/ft.mcap")).unwrap();
    let xs: Vec<f64> = rec.messages.iter().map(|m| m.2.header().stamp.as_nanos() as f64).collect();
    assert!(xs.len() > 100, "{} samples came in", xs.len());
    assert!(
        rec.messages.iter().all(|m| matches!(&m.2, supple_msgs::Msg::WrenchStamped(w) if w.wrench.force.x == 3.0)),
        "only the good samples, none of the bad"
    );
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("i/stats.json")).unwrap()).unwrap();
    let c = &stats["nodes"][0]["counters"];
    // (a source takes the latest sample of each tick: a bad one counts where it was that)
    assert!(c["refused"].as_u64().unwrap() >= 1 && c["received"].as_u64().unwrap() > 100, "{c}");
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("o/stats.json")).unwrap()).unwrap();
    assert!(stats["nodes"][1]["counters"]["published"].as_u64().unwrap() > 500, "{stats}");
}

#[test]
fn a_sink_with_a_wildcard_key_or_an_unknown_type_is_refused_by_validate() {
    let dir = tmp("sink_bad");
    let f = dir.join("bad.ron");
    for (params, says) in [
        (r#"(key: "lab/**", type: WrenchStamped)"#, "key `lab/**` has a wildcard"),
        (r#"(key: "lab/x", type: Twist)"#, "Twist"),
        (r#"(key: "lab//x", type: WrenchStamped)"#, "key `lab//x` is not a Zenoh key expression"),
    ] {
        std::fs::write(
            &f,
            format!(
                r#"Pipeline(name: "b", clock: Wall(rate_hz: 10, duration_s: Some(1.0)),
    nodes: {{ "gen": (plugin: "signal"), "out": (plugin: "zenoh-sink", params: {params}) }},
    links: ["gen.out -> out.in"])"#
            ),
        )
        .unwrap();
        let o = finish(start(&["validate", f.to_str().unwrap()]), Duration::from_secs(10));
        assert_eq!(o.status.code(), Some(2), "{params}");
        assert!(text(&o.stderr).contains(says), "{params}: {}", text(&o.stderr));
    }
}
