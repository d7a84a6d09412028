//! The bus allocates nothing per tick for fixed-size messages: a run of 2 s and a run of
//! 4 s of the same pipeline make the same number of allocations. And a wall clock driven
//! by a node that owns the cycle.

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;
use supple_testing::allocations_on_this_thread as mine;

mod common;
use common::*;
use std::time::Duration;
use supple_plugin_api::*;
use supple_runtime::{run, RunOptions};

fn chain(duration: f64) -> String {
    format!(
        r#"Pipeline(name: "alloc", clock: Sim(rate_hz: 1000, duration_s: {duration}, seed: 1),
        nodes: {{
            "gen": (plugin: "signal", params: (shape: Sine, amplitude: [1, 2, 3, 0, 0, 0], noise_std: 0.1, frame_id: "ft")),
            "a": (plugin: "test-gain", params: (gain: 2.0)),
            "b": (plugin: "test-gain", rate_hz: 100, params: (gain: 0.5)),
            "c": (plugin: "test-gain", params: (gain: 1.0)),
        }},
        links: ["gen.out -> a.in", "a.out -> b.in", "b.out ~> c.in"])"#
    )
}

#[test]
fn ticks_allocate_nothing() {
    let mut counts = vec![];
    for d in [2.0, 4.0] {
        let plan = plan_text("alloc.ron", &chain(d)).unwrap();
        let out = tmpdir(&format!("alloc-{d}"));
        let mut o = RunOptions::new(&out);
        o.write_stats = false;
        let before = mine();
        let r = run(&plan, o).unwrap();
        counts.push(mine() - before);
        assert_eq!(r.ticks, (d * 1000.0) as u64);
    }
    assert_eq!(counts[0], counts[1], "allocations of a 2 s and a 4 s run: {counts:?}");
}

/// A source whose device starts each cycle: `wait_cycle` blocks 2 ms, like a KRC sending
/// FRI packets every 2 ms.
struct Driver;
impl Plugin for Driver {
    fn info(&self) -> PluginInfo {
        PluginInfo { name: "driver".into(), role: Role::Source, doc: String::new(), params: vec![] }
    }
    fn ports(&self, _: &Params) -> Result<Ports, ParamError> {
        Ok(Ports { inputs: vec![], outputs: vec![Port::new("out", supple_msgs::MsgType::WrenchStamped, "")] })
    }
    fn create_node(&self, _: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(DriverNode(0)))
    }
}
struct DriverNode(u64);
impl Node for DriverNode {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        self.0 += 1;
        io.output::<supple_msgs::WrenchStamped>(0)?.wrench.force.x = self.0 as f64;
        Ok(())
    }
    fn wait_cycle(&mut self, timeout: Duration) -> Result<bool, NodeError> {
        let cycle = Duration::from_millis(2);
        std::thread::sleep(cycle.min(timeout));
        Ok(cycle <= timeout)
    }
}

#[test]
fn a_node_can_drive_the_wall_clock() {
    let mut r = registry();
    r.register(Driver);
    let text = r#"Pipeline(name: "driven", clock: Wall(rate_hz: 500, duration_s: 0.2, driven_by: Some("krc")),
        nodes: { "krc": (plugin: "driver"), "g": (plugin: "test-gain", params: (gain: 1.0)) },
        links: ["krc.out -> g.in"])"#;
    let p = supple_runtime::pipeline::parse_str("driven.ron", text, ".".into(), &[]).unwrap();
    let plan = supple_runtime::plan(p, &mut r).unwrap();
    let rep = run(&plan, RunOptions::new(&tmpdir("driven"))).unwrap();
    assert_eq!(rep.ticks, 100);
    let p50 = rep.nodes[0].period.p50_us;
    assert!(p50 > 1800.0 && p50 < 4000.0, "the driver's 2 ms cycle sets the period: {p50} µs");
    // a driver that does not exist is a validation error
    let bad = text.replace("driven_by: Some(\"krc\")", "driven_by: Some(\"kcr\")");
    let p = supple_runtime::pipeline::parse_str("driven.ron", &bad, ".".into(), &[]).unwrap();
    let e = supple_runtime::plan(p, &mut r).err().unwrap();
    assert!(e.to_string().contains("`driven_by` names no node `kcr`"), "{e}");
}
