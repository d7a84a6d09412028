//! The stopping phase (`RunOptions::stop`): once asked, the scheduler steps every node with
//! `StepIo::stopping` until each is `ready_to_stop`, within `stop_timeout_s`, then stops
//! them; the recordings are whole and hold the wind-down.

mod common;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use supple_plugin_api::msgs::{MsgType, WrenchStamped};
use supple_plugin_api::*;
use supple_recording::read_recording;
use supple_runtime::{run, Registry, RunOptions};

/// Writes its stopping-step count on `out.force.x`; ready after `ticks_to_stop` such steps
/// (never, for `None`). The log is what the scheduler did: (tick, stopping) per step.
struct Winder {
    ticks_to_stop: Option<u64>,
    log: Arc<Mutex<Vec<(u64, bool)>>>,
}

impl Plugin for Winder {
    fn info(&self) -> PluginInfo {
        PluginInfo { name: "winder".into(), role: Role::Source, doc: "test".into(), params: vec![] }
    }
    fn ports(&self, _: &Params) -> Result<Ports, ParamError> {
        Ok(Ports { inputs: vec![], outputs: vec![Port::new("out", MsgType::WrenchStamped, "")] })
    }
    fn create_node(&self, _: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(WinderNode { ticks_to_stop: self.ticks_to_stop, stopping_steps: 0, log: self.log.clone() }))
    }
}

struct WinderNode {
    ticks_to_stop: Option<u64>,
    stopping_steps: u64,
    log: Arc<Mutex<Vec<(u64, bool)>>>,
}

impl Node for WinderNode {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        self.log.lock().unwrap().push((io.tick, io.stopping));
        if io.stopping {
            self.stopping_steps += 1;
        }
        let now = io.now;
        let o = io.output::<WrenchStamped>(0)?;
        o.header.stamp = now;
        o.wrench.force.x = self.stopping_steps as f64;
        Ok(())
    }
    fn ready_to_stop(&self) -> bool {
        self.ticks_to_stop.is_some_and(|n| self.stopping_steps >= n)
    }
}

const PIPE: &str = r#"Pipeline(
    name: "wind",
    clock: Sim(rate_hz: 1000, duration_s: 10.0, seed: 1),
    nodes: { "w": (plugin: "winder") },
    recordings: [(file: "w.mcap", ports: ["w.out"])],
)"#;

fn run_with(
    ticks_to_stop: Option<u64>,
    stop_after: u64,
    tag: &str,
) -> (supple_runtime::RunReport, Vec<(u64, bool)>, supple_testing::Scratch) {
    let log = Arc::new(Mutex::new(vec![]));
    let mut r = Registry::default();
    supple_runtime::builtin::register(|p| r.register_boxed(p));
    r.register(Winder { ticks_to_stop, log: log.clone() });
    let p = supple_runtime::pipeline::parse_str("wind.ron", PIPE, ".".into(), &[]).unwrap();
    let plan = supple_runtime::plan(p, &mut r).unwrap();
    let out = common::tmpdir(tag);
    let stop = AtomicBool::new(false);
    // the flag is raised from the progress callback, as a signal thread would, mid-run
    let mut progress = |done: u64, _: u64| {
        if done >= stop_after {
            stop.store(true, Ordering::Relaxed);
        }
    };
    let mut opts = RunOptions::new(&out);
    opts.stop = Some(&stop);
    opts.stop_timeout_s = 0.2;
    opts.progress = Some(&mut progress);
    let report = run(&plan, opts).unwrap();
    let log = log.lock().unwrap().clone();
    (report, log, out)
}

#[test]
fn a_stopping_run_steps_its_nodes_until_they_are_ready() {
    let (report, log, out) = run_with(Some(40), 1000, "wind-ready");
    assert!(report.interrupted);
    assert_eq!(report.stopping_ticks, 40);
    assert!(report.not_ready_to_stop.is_empty());
    // the stop came at a tick boundary; every step after it was a stopping one
    let first = log.iter().position(|x| x.1).unwrap();
    assert!(log[..first].iter().all(|x| !x.1) && log[first..].iter().all(|x| x.1));
    assert_eq!(log.len() - first, 40);
    assert_eq!(report.ticks, log.len() as u64);
    // the recording is whole and holds the wind-down, one message a tick
    let rec = read_recording(&out.join("w.mcap")).unwrap();
    assert_eq!(rec.messages.len(), log.len());
    assert_eq!(common::forces_x(&rec, 0).last(), Some(&40.0));
    let stats: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["interrupted"], true);
    assert_eq!(stats["stopping_ticks"], 40);
}

#[test]
fn a_node_that_never_winds_down_is_stopped_at_the_bound_and_named() {
    let (report, log, _) = run_with(None, 500, "wind-never");
    assert!(report.interrupted);
    // 0.2 s at 1 kHz
    assert_eq!(report.stopping_ticks, 200);
    assert_eq!(report.not_ready_to_stop, vec!["w".to_string()]);
    assert_eq!(log.iter().filter(|x| x.1).count(), 200);
}

#[test]
fn a_run_not_asked_to_stop_ends_at_its_duration_without_winding_down() {
    let (report, log, _) = run_with(Some(40), u64::MAX, "wind-none");
    assert!(!report.interrupted);
    assert_eq!(report.ticks, 10_000);
    assert!(log.iter().all(|x| !x.1));
}
