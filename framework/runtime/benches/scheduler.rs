//! Scheduler overhead: a chain of 10 in-process nodes passing a WrenchStamped each tick,
//! on the sim clock at 1 kHz. Beside it, the same 10 steps called directly in a loop
//! (no scheduler), so the difference is the runtime's own overhead; and the step clock's
//! reads alone, one a step as the scheduler times them (its floor, with the nodes' work).
//!
//! cargo bench -p supple-runtime --bench scheduler

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;
use supple_msgs::{Msg, MsgType, WrenchStamped};
use supple_plugin_api::*;
use supple_runtime::{run, Registry, RunOptions};

struct Relay;
impl Plugin for Relay {
    fn info(&self) -> PluginInfo {
        PluginInfo { name: "relay".into(), role: Role::Processor, doc: String::new(), params: vec![] }
    }
    fn ports(&self, _: &Params) -> Result<Ports, ParamError> {
        Ok(Ports { inputs: vec![Port::new("in", MsgType::WrenchStamped, "")], outputs: vec![Port::new("out", MsgType::WrenchStamped, "")] })
    }
    fn create_node(&self, _: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(RelayNode))
    }
}

struct RelayNode;
impl Node for RelayNode {
    #[inline(never)]
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let Some(w) = io.input::<WrenchStamped>(0) else { return Ok(()) };
        let (stamp, mut f) = (w.header.stamp, w.wrench.force);
        f.x += 1.0;
        let o = io.output::<WrenchStamped>(0)?;
        o.header.stamp = stamp;
        o.wrench.force = f;
        Ok(())
    }
}

fn chain(ticks: u64) -> supple_runtime::Plan {
    let mut nodes = String::from("\"n0\": (plugin: \"signal\", params: (shape: Sine, amplitude: [1, 2, 3, 0, 0, 0], frame_id: \"ft\")),\n");
    let mut links = String::new();
    for k in 1..10 {
        nodes.push_str(&format!("\"n{k}\": (plugin: \"relay\"),\n"));
        links.push_str(&format!("\"n{}.out -> n{k}.in\",", k - 1));
    }
    let text = format!(
        "Pipeline(name: \"chain\", clock: Sim(rate_hz: 1000, duration_s: {}, seed: 1), nodes: {{ {nodes} }}, links: [{links}])",
        ticks as f64 / 1000.0
    );
    let p = supple_runtime::pipeline::parse_str("chain.ron", &text, ".".into(), &[]).unwrap();
    let mut r = Registry::default();
    supple_runtime::builtin::register(|p| r.register_boxed(p));
    r.register(Relay);
    supple_runtime::plan(p, &mut r).unwrap()
}

/// The same work without a scheduler: ten slots, ten steps in a row, per tick.
struct Direct {
    slots: Vec<Msg>,
    nodes: Vec<Box<dyn Node>>,
}

struct DirectIo<'a> {
    input: Option<&'a Msg>,
    output: &'a mut Msg,
}
impl StepIoBackend for DirectIo<'_> {
    fn input(&self, _: usize) -> Option<&Msg> {
        self.input
    }
    fn input_fresh(&self, _: usize) -> bool {
        true
    }
    fn output(&mut self, _: usize) -> Option<&mut Msg> {
        Some(self.output)
    }
}

fn direct() -> Direct {
    let sig = supple_runtime::builtin::signal::SignalPlugin
        .create_node(&Params::from_ron("(shape: Sine, amplitude: [1, 2, 3, 0, 0, 0], frame_id: \"ft\")"), &NodeContext::for_test("n0"))
        .unwrap();
    let mut nodes: Vec<Box<dyn Node>> = vec![sig];
    for _ in 1..10 {
        nodes.push(Box::new(RelayNode));
    }
    Direct { slots: (0..10).map(|_| MsgType::WrenchStamped.default_msg()).collect(), nodes }
}

fn bench(c: &mut Criterion) {
    let ticks = 10_000u64;
    let plan = chain(ticks);
    let mut g = c.benchmark_group("chain10");
    g.sample_size(30);
    g.bench_function("scheduler_10k_ticks", |b| {
        b.iter(|| {
            let mut o = RunOptions::new(std::env::temp_dir().join("supple-bench"));
            o.write_stats = false;
            black_box(run(&plan, o).unwrap())
        })
    });
    g.bench_function("direct_calls_10k_ticks", |b| {
        b.iter_batched(
            direct,
            |mut d| {
                for tick in 0..ticks {
                    let now = supple_msgs::Time::from_nanos(tick as i64 * 1_000_000);
                    for k in 0..10 {
                        let (before, rest) = d.slots.split_at_mut(k);
                        let mut io = DirectIo { input: before.last(), output: &mut rest[0] };
                        d.nodes[k].step(&mut StepIo::new(now, tick, &mut io)).unwrap();
                    }
                }
                black_box(d.slots)
            },
            BatchSize::SmallInput,
        )
    });
    // one read a node-tick: the time-stamp counter behind the step clock
    g.bench_function("clock_reads_100k", |b| {
        let clock = quanta::Clock::new();
        b.iter(|| {
            let mut last = 0u64;
            for _ in 0..ticks * 10 {
                last = black_box(clock.raw());
            }
            last
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
