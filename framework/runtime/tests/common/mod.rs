#![allow(dead_code)]
//! Helpers shared by the runtime's integration tests.

use std::path::{Path, PathBuf};
use supple_plugin_api::msgs::{MsgType, WrenchStamped};
use supple_plugin_api::*;
use supple_runtime::{Diagnostics, Plan, Registry};

/// A processor for tests: `in` (WrenchStamped) → `out` (WrenchStamped) × gain.
pub struct TestGain;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct P {
    gain: f64,
}

impl Plugin for TestGain {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "test-gain".into(),
            role: Role::Processor,
            doc: "test".into(),
            params: vec![ParamSpec::required("gain", "f64", "factor")],
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let _: P = params.parse()?;
        Ok(Ports { inputs: vec![Port::new("in", MsgType::WrenchStamped, "")], outputs: vec![Port::new("out", MsgType::WrenchStamped, "")] })
    }
    fn create_node(&self, params: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p: P = params.parse()?;
        Ok(Box::new(G(p.gain)))
    }
}

struct G(f64);
impl Node for G {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if let Some(w) = io.input::<WrenchStamped>(0) {
            let x = w.wrench.force.x * self.0;
            let stamp = w.header.stamp;
            let o = io.output::<WrenchStamped>(0)?;
            o.wrench.force.x = x;
            o.header.stamp = stamp;
        }
        Ok(())
    }
}

/// A live source for tests (a device that never ends): `out` (WrenchStamped) every tick.
pub struct TestLive;

impl Plugin for TestLive {
    fn info(&self) -> PluginInfo {
        PluginInfo { name: "test-live".into(), role: Role::Source, doc: "test".into(), params: vec![] }
    }
    fn ports(&self, _: &Params) -> Result<Ports, ParamError> {
        Ok(Ports { inputs: vec![], outputs: vec![Port::new("out", MsgType::WrenchStamped, "")] })
    }
    fn create_node(&self, _: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(Live))
    }
}

struct Live;
impl Node for Live {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let now = io.now;
        io.output::<WrenchStamped>(0)?.header.stamp = now;
        Ok(())
    }
    fn live(&self) -> bool {
        true
    }
}

/// A processor for tests whose step takes `busy_us` µs of the monotonic clock (a spin),
/// passing its input on.
pub struct TestBusy;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BusyParams {
    busy_us: u64,
}

impl Plugin for TestBusy {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "test-busy".into(),
            role: Role::Processor,
            doc: "test".into(),
            params: vec![ParamSpec::required("busy_us", "u64", "how long a step takes, µs")],
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let _: BusyParams = params.parse()?;
        Ok(Ports { inputs: vec![Port::new("in", MsgType::WrenchStamped, "")], outputs: vec![Port::new("out", MsgType::WrenchStamped, "")] })
    }
    fn create_node(&self, params: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p: BusyParams = params.parse()?;
        Ok(Box::new(Busy(std::time::Duration::from_micros(p.busy_us))))
    }
}

struct Busy(std::time::Duration);
impl Node for Busy {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let t = std::time::Instant::now();
        while t.elapsed() < self.0 {
            std::hint::spin_loop();
        }
        if let Some(w) = io.input::<WrenchStamped>(0) {
            let w = w.clone();
            *io.output::<WrenchStamped>(0)? = w;
        }
        Ok(())
    }
}

/// A node that tells what it saw of its five inputs each step: `out`'s force x holds the
/// fresh ones as bits (input k: bit k), y those that hold a message.
pub struct TestProbe;

impl Plugin for TestProbe {
    fn info(&self) -> PluginInfo {
        PluginInfo { name: "test-probe".into(), role: Role::Processor, doc: "test".into(), params: vec![] }
    }
    fn ports(&self, _: &Params) -> Result<Ports, ParamError> {
        let inputs = (0..5).map(|k| Port::optional(&format!("in{k}"), MsgType::WrenchStamped, "")).collect();
        Ok(Ports { inputs, outputs: vec![Port::new("out", MsgType::WrenchStamped, "")] })
    }
    fn create_node(&self, _: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(Probe))
    }
}

struct Probe;
impl Node for Probe {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let (mut fresh, mut present) = (0u32, 0u32);
        for k in 0..5 {
            fresh |= (io.is_fresh(k) as u32) << k;
            present |= (io.input::<WrenchStamped>(k).is_some() as u32) << k;
        }
        let now = io.now;
        let o = io.output::<WrenchStamped>(0)?;
        (o.wrench.force.x, o.wrench.force.y, o.header.stamp) = (fresh as f64, present as f64, now);
        Ok(())
    }
}

pub fn registry() -> Registry {
    let mut r = Registry::default();
    supple_runtime::builtin::register(|p| r.register_boxed(p));
    r.register(TestGain);
    r.register(TestLive);
    r.register(TestBusy);
    r.register(TestProbe);
    r
}

pub fn plan_file(path: &Path) -> Result<Plan, Diagnostics> {
    let p = supple_runtime::load(path, &[])?;
    supple_runtime::plan(p, &mut registry())
}

pub fn plan_text(name: &str, text: &str) -> Result<Plan, Diagnostics> {
    let p = supple_runtime::pipeline::parse_str(name, text, PathBuf::from("."), &[])?;
    supple_runtime::plan(p, &mut registry())
}

pub fn bad(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad").join(name)
}

/// The path of an example plugin library. The examples are this crate's dev-dependencies,
/// so cargo has built their cdylibs, fresh and with the tests' features, beside this test
/// binary in `target/<profile>/deps` (a cdylib's name there carries no hash).
pub fn example_library(crate_name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let path = exe.with_file_name(format!("lib{}.so", crate_name.replace('-', "_")));
    assert!(path.exists(), "{} missing: {crate_name} is a dev-dependency, which cargo builds", path.display());
    path
}

/// This test's scratch folder, removed when it passes.
pub fn tmpdir(name: &str) -> supple_testing::Scratch {
    supple_testing::Scratch::new("test", name)
}

/// The force along x of every WrenchStamped a recording holds on topic `topic`.
pub fn forces_x(rec: &supple_recording::Recording, topic: usize) -> Vec<f64> {
    rec.of_topic(topic)
        .map(|(_, m)| match m {
            supple_plugin_api::msgs::Msg::WrenchStamped(w) => w.wrench.force.x,
            m => panic!("a WrenchStamped expected, found {m:?}"),
        })
        .collect()
}
