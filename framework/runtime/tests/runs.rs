//! Running pipelines: sim-clock determinism, MCAP recording read back by the replay node,
//! rates and delays, NaN refusal, statistics.

mod common;
use common::*;
use supple_plugin_api::msgs::{Msg, WrenchStamped};
use supple_recording::read_recording;
use supple_runtime::{run, RunError, RunOptions};

const NOISY: &str = r#"Pipeline(
    name: "noisy",
    clock: Sim(rate_hz: 1000, duration_s: 0.5, seed: SEED),
    nodes: {
        "gen": (plugin: "signal", params: (shape: Sine, amplitude: [1, 2, 3, 0, 0, 0], frequency_hz: 3.0, noise_std: 0.1, frame_id: "ft")),
        "slow": (plugin: "test-gain", rate_hz: 100, params: (gain: 2.0)),
    },
    links: ["gen.out -> slow.in"],
    recordings: [(file: "rec.mcap", ports: ["gen.out", "slow.out"]), (file: "rec.csv", ports: ["gen.out", "slow.out"])],
)"#;

fn run_noisy(seed: u64, tag: &str) -> (Vec<u8>, supple_testing::Scratch) {
    let plan = plan_text("noisy.ron", &NOISY.replace("SEED", &seed.to_string())).unwrap();
    let out = tmpdir(tag);
    let report = run(&plan, RunOptions::new(&out)).unwrap();
    assert_eq!(report.ticks, 500);
    assert_eq!(report.clock, "sim");
    (std::fs::read(out.join("rec.mcap")).unwrap(), out)
}

#[test]
fn sim_clock_is_deterministic() {
    let (a, out) = run_noisy(7, "det-a");
    let (b, _) = run_noisy(7, "det-b");
    let (c, _) = run_noisy(8, "det-c");
    assert_eq!(a, b, "same pipeline and seed, same bytes");
    assert_ne!(a, c, "another seed, other noise");
    // statistics are written next to the outputs
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
    let nodes = stats["nodes"].as_array().unwrap();
    assert_eq!(nodes[0]["node"], "gen");
    assert_eq!(nodes[0]["exec"]["count"], 500);
    assert_eq!(nodes[1]["exec"]["count"], 50, "the 100 Hz node steps every 10th tick");
    for k in ["p50_us", "p99_us", "max_us"] {
        assert!(nodes[0]["exec"][k].as_f64().unwrap() >= 0.0);
    }
}

#[test]
fn the_csv_table_holds_what_the_mcap_recording_holds() {
    let (_, out) = run_noisy(5, "csv");
    let rec = read_recording(&out.join("rec.mcap")).unwrap();
    let text = std::fs::read_to_string(out.join("rec.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 6 + 6);
    assert_eq!(&header[..3], &["t", "gen/out.force.x", "gen/out.force.y"]);
    assert_eq!(header[7], "slow/out.force.x");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    // gen publishes every tick, slow every 10th from the first: a row per tick
    assert_eq!(rows.len(), 500);
    let gen = rec.topic("/gen/out").unwrap();
    let fx = forces_x(&rec, gen);
    for (r, f) in rows.iter().zip(&fx) {
        assert_eq!(r[1], *f, "the table's numbers are the recording's, exactly");
    }
    // slow's value is held between its messages
    assert_eq!(rows[3][7], rows[0][7]);
    assert!(!out.join("rec.csv.tmp").exists());
}

#[test]
fn recording_replays_into_a_pipeline() {
    let (_, out) = run_noisy(3, "replay-src");
    let rec = read_recording(&out.join("rec.mcap")).unwrap();
    assert_eq!(rec.topics.len(), 2);
    assert_eq!(rec.topics[0].name, "/gen/out");
    assert_eq!(rec.topics[1].name, "/slow/out");
    let original: Vec<WrenchStamped> =
        rec.of_topic(0).map(|(_, m)| if let Msg::WrenchStamped(w) = m { w.clone() } else { panic!() }).collect();
    assert_eq!(original.len(), 500);
    assert_eq!(rec.of_topic(1).count(), 50);
    assert_eq!(original[0].header.frame_id, "ft");

    let file = out.join("rec.mcap");
    for (speed, rate) in [(1.0f64, 1000), (2.0, 1000)] {
        let text = format!(
            r#"Pipeline(
    name: "replay",
    clock: Sim(rate_hz: {rate}, duration_s: 10.0),
    nodes: {{
        "play": (plugin: "replay", params: (file: {file:?}, speed: {speed},
                 outputs: [(port: "wrench", ty: WrenchStamped, topic: "/gen/out")])),
    }},
    recordings: [(file: "again.mcap", ports: ["play.wrench"])],
)"#
        );
        let plan = plan_text("replay.ron", &text).unwrap();
        let out2 = tmpdir(&format!("replay-{speed}"));
        let report = run(&plan, RunOptions::new(&out2)).unwrap();
        // ends when the replay is done, not after 10 s
        let expect_ticks = (499.0 / speed).ceil() as u64 + 1;
        assert_eq!(report.ticks, expect_ticks, "speed {speed}");
        let again = read_recording(&out2.join("again.mcap")).unwrap();
        let replayed: Vec<WrenchStamped> =
            again.of_topic(0).map(|(_, m)| if let Msg::WrenchStamped(w) = m { w.clone() } else { panic!() }).collect();
        if speed == 1.0 {
            assert_eq!(replayed, original, "every message comes back, stamps included");
            let times: Vec<u64> = again.of_topic(0).map(|(t, _)| t).collect();
            let orig_times: Vec<u64> = rec.of_topic(0).map(|(t, _)| t).collect();
            assert_eq!(times, orig_times, "at the recorded times");
        } else {
            // twice as fast on a 1 kHz clock: tick k publishes the latest message recorded
            // at or before 2k ms, so messages 0, 2, 4, ... and finally 499 come through
            assert_eq!(replayed.len(), 251);
            assert_eq!(replayed[1], original[2]);
            assert_eq!(replayed[249], original[498]);
            assert_eq!(replayed[250], original[499]);
        }
    }
}

#[test]
fn a_live_source_holds_no_run_open_but_runs_to_the_duration_alone() {
    let (_, out) = run_noisy(5, "replay-live");
    let file = out.join("rec.mcap");
    // beside a replay (it ends): the run ends with the replay, not at 10 s
    let text = format!(
        r#"Pipeline(
    name: "live", clock: Sim(rate_hz: 1000, duration_s: 10.0),
    nodes: {{
        "play": (plugin: "replay", params: (file: {file:?}, outputs: [(port: "wrench", ty: WrenchStamped, topic: "/gen/out")])),
        "device": (plugin: "test-live"),
    }},
)"#
    );
    let report = run(&plan_text("live.ron", &text).unwrap(), RunOptions::new(&tmpdir("live-with-replay"))).unwrap();
    assert_eq!(report.ticks, 500);
    // alone: nothing ends it but the duration
    let text = r#"Pipeline(name: "live", clock: Sim(rate_hz: 1000, duration_s: 0.3), nodes: { "device": (plugin: "test-live") })"#;
    let report = run(&plan_text("live.ron", text).unwrap(), RunOptions::new(&tmpdir("live-alone"))).unwrap();
    assert_eq!(report.ticks, 300);
}

#[test]
fn replay_with_a_missing_topic_fails_before_running() {
    let (_, out) = run_noisy(4, "replay-missing");
    let text = format!(
        r#"Pipeline(
    name: "replay", clock: Sim(rate_hz: 100, duration_s: 1.0),
    nodes: {{ "play": (plugin: "replay", params: (file: {:?}, outputs: [(port: "p", ty: WrenchStamped, topic: "/ft/wrench")])) }},
)"#,
        out.join("rec.mcap")
    );
    let plan = plan_text("replay.ron", &text).unwrap();
    match run(&plan, RunOptions::new(&tmpdir("replay-missing-out"))) {
        Err(RunError::Create { node, message }) => {
            assert_eq!(node, "play");
            assert!(message.contains("no messages on topic `/ft/wrench`"), "{message}");
            assert!(message.contains("`/gen/out` (WrenchStamped)"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    let text = text.replace("rec.mcap", "nothing.mcap");
    let plan = plan_text("replay.ron", &text).unwrap();
    let e = run(&plan, RunOptions::new(&tmpdir("replay-missing-file"))).unwrap_err();
    assert!(e.to_string().contains("cannot read"), "{e}");
    // a corrupt file
    let corrupt = tmpdir("corrupt");
    let bad = corrupt.join("bad.mcap");
    std::fs::write(&bad, b"\x89MCAP0\r\nnot really").unwrap();
    assert!(read_recording(&bad).is_err());
}

#[test]
fn delayed_link_reads_the_previous_tick() {
    // a -> b -> a (delayed): a reads b's output of the previous tick
    let text = r#"Pipeline(
    name: "loop", clock: Sim(rate_hz: 10, duration_s: 0.3),
    nodes: {
        "a": (plugin: "test-gain", params: (gain: 1.0)),
        "b": (plugin: "test-gain", params: (gain: 2.0)),
        "src": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
        "m": (plugin: "test-gain", params: (gain: 1.0)),
    },
    links: ["a.out -> b.in", "b.out ~> a.in", "src.out -> m.in"],
    recordings: [(file: "r.mcap", ports: ["b.out"])],
)"#;
    let plan = plan_text("loop.ron", text).unwrap();
    let names: Vec<&str> = plan.order.iter().map(|&i| plan.nodes[i].name.as_str()).collect();
    assert_eq!(&names[..4], &["a", "b", "src", "m"]);
    let out = tmpdir("delay");
    run(&plan, RunOptions::new(&out)).unwrap();
    // nothing ever enters the loop, so b never publishes
    assert_eq!(read_recording(&out.join("r.mcap")).unwrap().messages.len(), 0);
}

#[test]
fn an_input_is_fresh_once_after_each_write_whatever_its_link_and_rates() {
    // p reads: in0 a source stepping before it every tick; in1 one stepping every second
    // tick; in2 the first source over a delayed link (its producer steps before p); in3,
    // delayed, a node stepping after p (its copy of p's output); in4 nothing. q reads the
    // first source every fifth tick.
    let text = r#"Pipeline(
    name: "fresh", clock: Sim(rate_hz: 10, duration_s: 1.0),
    nodes: {
        "fast": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
        "slow": (plugin: "signal", rate_hz: 5, params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
        "p": (plugin: "test-probe"),
        "after": (plugin: "test-gain", params: (gain: 1.0)),
        "q": (plugin: "test-probe", rate_hz: 2),
    },
    links: ["fast.out -> p.in0", "slow.out -> p.in1", "fast.out ~> p.in2", "p.out -> after.in", "after.out ~> p.in3", "fast.out -> q.in0"],
    recordings: [(file: "r.mcap", ports: ["p.out", "q.out"])],
)"#;
    let plan = plan_text("fresh.ron", text).unwrap();
    let out = tmpdir("fresh");
    run(&plan, RunOptions::new(&out)).unwrap();
    let rec = read_recording(&out.join("r.mcap")).unwrap();
    let seen = |topic: &str| -> Vec<(u32, u32)> {
        rec.of_topic(rec.topic(topic).unwrap())
            .map(|(_, m)| match m {
                Msg::WrenchStamped(w) => (w.wrench.force.x as u32, w.wrench.force.y as u32),
                other => panic!("{other:?}"),
            })
            .collect()
    };
    let p = seen("/p/out");
    assert_eq!(p.len(), 10);
    for (tick, &(fresh, present)) in p.iter().enumerate() {
        // in0 every tick; in1 on the ticks slow steps; the delayed ones from the second
        // tick (the first copy is taken at the end of the first); in4 never
        let delayed = if tick == 0 { 0 } else { 0b1100 };
        let slow = if tick % 2 == 0 { 0b10 } else { 0 };
        assert_eq!(fresh, 0b1 | slow | delayed, "tick {tick}: fresh {fresh:05b}");
        assert_eq!(present, 0b11 | delayed, "tick {tick}: present {present:05b}");
    }
    // q steps at ticks 0 and 5: its input was written since each of its steps
    assert_eq!(seen("/q/out"), vec![(1, 1), (1, 1)]);
}

struct NanSource;
impl supple_plugin_api::Plugin for NanSource {
    fn info(&self) -> supple_plugin_api::PluginInfo {
        supple_plugin_api::PluginInfo { name: "nan".into(), role: supple_plugin_api::Role::Source, doc: String::new(), params: vec![] }
    }
    fn ports(&self, _: &supple_plugin_api::Params) -> Result<supple_plugin_api::Ports, supple_plugin_api::ParamError> {
        Ok(supple_plugin_api::Ports {
            inputs: vec![],
            outputs: vec![supple_plugin_api::Port::new("out", supple_plugin_api::msgs::MsgType::WrenchStamped, "")],
        })
    }
    fn create_node(
        &self,
        _: &supple_plugin_api::Params,
        _: &supple_plugin_api::NodeContext,
    ) -> Result<Box<dyn supple_plugin_api::Node>, supple_plugin_api::NodeError> {
        Ok(Box::new(NanNode))
    }
}
struct NanNode;
impl supple_plugin_api::Node for NanNode {
    fn step(&mut self, io: &mut supple_plugin_api::StepIo<'_>) -> Result<(), supple_plugin_api::NodeError> {
        io.output::<WrenchStamped>(0)?.wrench.force.y = if io.tick == 2 { f64::NAN } else { 1.0 };
        Ok(())
    }
}

#[test]
fn a_nan_never_reaches_a_sink() {
    let mut r = registry();
    r.register(NanSource);
    let text = r#"Pipeline(name: "nan", clock: Sim(rate_hz: 10, duration_s: 1.0),
        nodes: { "n": (plugin: "nan"), "g": (plugin: "test-gain", params: (gain: 1.0)) },
        links: ["n.out -> g.in"], recordings: [(file: "r.mcap", ports: ["n.out"])])"#;
    let p = supple_runtime::pipeline::parse_str("nan.ron", text, ".".into(), &[]).unwrap();
    let plan = supple_runtime::plan(p, &mut r).unwrap();
    let out = tmpdir("nan");
    let e = run(&plan, RunOptions::new(&out)).unwrap_err();
    assert_eq!(e, RunError::NonFinite { node: "n".into(), port: "out".into(), tick: 2 });
    let rec = read_recording(&out.join("r.mcap")).unwrap();
    assert_eq!(rec.messages.len(), 2, "ticks 0 and 1 only");
}

#[test]
fn wall_clock_keeps_its_period() {
    let text = r#"Pipeline(name: "wall", clock: Wall(rate_hz: 200, duration_s: 0.25),
        nodes: { "gen": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])) })"#;
    let plan = plan_text("wall.ron", text).unwrap();
    let report = run(&plan, RunOptions::new(&tmpdir("wall"))).unwrap();
    assert_eq!(report.clock, "wall");
    assert_eq!(report.ticks, 50);
    // paced, not as fast as possible (generous bounds: the machine is shared)
    assert!(report.wall_seconds > 0.2 && report.wall_seconds < 1.0, "{}", report.wall_seconds);
    let p50 = report.nodes[0].period.p50_us;
    assert!((p50 - 5000.0).abs() < 1000.0, "period p50 {p50} µs");
}

/// The steps are timed by the time-stamp counter in its own units: the report's figures
/// must still be microseconds of the monotonic clock, and a step longer than its node's
/// period an overrun. Every bound holds on a loaded machine (CI's runs this binary's tests
/// two at a time beside steal): a spin is never shorter than asked, the steps of one thread
/// never take longer together than the run, and a preempted step may be an overrun.
#[test]
fn step_times_and_overruns_are_reported_in_real_time() {
    let text = r#"Pipeline(name: "busy", clock: Sim(rate_hz: 1000, duration_s: 0.1, seed: 1),
        nodes: {
            "gen": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
            "quick": (plugin: "test-busy", params: (busy_us: 300)),
            "slow": (plugin: "test-busy", rate_hz: 250, params: (busy_us: 1500)),
        },
        links: ["gen.out -> quick.in", "quick.out -> slow.in"])"#;
    let plan = plan_text("busy.ron", text).unwrap();
    let report = run(&plan, RunOptions::new(&tmpdir("busy"))).unwrap();
    let node = |name: &str| report.nodes.iter().find(|n| n.node == name).unwrap();
    let (quick, slow) = (node("quick"), node("slow"));
    assert_eq!((quick.exec.count, slow.exec.count), (100, 25));
    for (n, us) in [(quick, 300.0), (slow, 1500.0)] {
        assert!(n.exec.p50_us >= us * 0.97 && n.exec.mean_us >= us * 0.97, "{}: {:?} for a {us} µs spin", n.node, n.exec);
        assert!(n.exec.max_us >= n.exec.p99_us && n.exec.p99_us >= n.exec.p50_us, "{}: {:?}", n.node, n.exec);
    }
    // the nodes step one after the other on one thread: their steps' sum is within the
    // run's wall time (a unit read as too long by more than the histograms' 1 % would show)
    let steps_us = quick.exec.mean_us * 100.0 + slow.exec.mean_us * 25.0;
    let wall_us = report.wall_seconds * 1e6;
    assert!(steps_us <= wall_us * 1.02, "steps {steps_us} µs in a run of {wall_us} µs");
    // an overrun is a step longer than its node's period (1 ms, 4 ms), and the histograms
    // say how many steps were: none over it, none counted; half under it, half at most
    for (n, period_us) in [(quick, 1000.0), (slow, 4000.0)] {
        let at_most = if n.exec.max_us < period_us * 0.98 {
            0
        } else if n.exec.p50_us < period_us * 0.98 {
            n.exec.count / 2
        } else {
            n.exec.count
        };
        assert!(n.overruns <= at_most, "{}: {} overruns of a {period_us} µs period, steps {:?}", n.node, n.overruns, n.exec);
    }
    assert!(slow.period.p50_us > 4.0 * 300.0 + 1500.0 * 0.9 && slow.period.p50_us < wall_us, "{:?}", slow.period);
    // a 1.2 ms step of a 1 kHz node is always an overrun, whatever the load
    let text = text.replace("busy_us: 300", "busy_us: 1200");
    let report = run(&plan_text("busy.ron", &text).unwrap(), RunOptions::new(&tmpdir("busy-over"))).unwrap();
    let quick = report.nodes.iter().find(|n| n.node == "quick").unwrap();
    assert_eq!(quick.overruns, 100, "every 1.2 ms step of a 1 kHz node is an overrun: {:?}", quick.exec);
}

#[test]
fn each_compression_a_recording_asks_for_is_written_and_reads_back_alike() {
    let mut recorded = vec![];
    for c in ["None", "Lz4", "Zstd", ""] {
        let with = if c.is_empty() { String::new() } else { format!(", compression: {c}") };
        let text = NOISY.replace("SEED", "3").replace(
            r#"(file: "rec.mcap", ports: ["gen.out", "slow.out"])"#,
            &format!(r#"(file: "rec.mcap", ports: ["gen.out", "slow.out"]{with})"#),
        );
        let plan = plan_text("noisy.ron", &text).unwrap();
        let out = tmpdir(&format!("compression-{c}"));
        run(&plan, RunOptions::new(&out)).unwrap();
        let bytes = std::fs::read(out.join("rec.mcap")).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let used: std::collections::BTreeSet<String> = summary.chunk_indexes.iter().map(|i| i.compression.clone()).collect();
        // no compression named: zstd, as Foxglove writes
        let want = match c {
            "None" => "",
            "Lz4" => "lz4",
            _ => "zstd",
        };
        assert_eq!(used.into_iter().collect::<Vec<_>>(), vec![want.to_string()], "{c:?}");
        recorded.push(read_recording(&out.join("rec.mcap")).unwrap().messages);
    }
    assert!(recorded.windows(2).all(|w| w[0] == w[1]), "the same messages whatever the compression");
}
