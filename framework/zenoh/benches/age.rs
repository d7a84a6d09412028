//! The end-to-end age of a sample when the consuming node sees it: two processes, each
//! running its host's share of one pipeline on a 1 kHz wall clock through the real
//! scheduler and `ZenohTransport` (loopback TCP). The producing host's `signal` stamps a
//! WrenchStamped with its tick's time (Unix time) and publishes it after its step; the
//! consuming host's probe node, at each of its ticks where the input is fresh, takes
//! `now − stamp`: the one-way transport, plus the wait for the consumer's next tick
//! (uniform over one period, the hosts' ticks not being in phase).
//!
//! Criterion's "time" here is that age: each iteration is one fresh sample, and the
//! duration it returns is the sample's age. The goal: within one tick (1 ms) plus the
//! one-way transport time (half the round trip of `benches/rtt.rs`). The p50, p99 and max
//! of every age seen are printed after the case.
//!
//! `cargo bench -p supple-zenoh --bench age`

use criterion::{criterion_group, Criterion};
use std::process::{Child, Command};
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use supple_msgs::{MsgType, WrenchStamped};
use supple_plugin_api::*;
use supple_runtime::{Registry, RunOptions};
use supple_zenoh::{ZenohOptions, ZenohTransport};

const PIPELINE: &str = r#"Pipeline(
    name: "age",
    clock: Wall(rate_hz: 1000, duration_s: Some(DURATION)),
    nodes: {
        "gen": (plugin: "signal", host: "producer", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
        "probe": (plugin: "age-probe", host: "consumer"),
    },
    links: ["gen.out -> probe.in"],
)"#;

/// Sends `now − stamp` of each fresh input, ns.
struct ProbePlugin(Arc<Mutex<Option<Sender<i64>>>>);

impl Plugin for ProbePlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo { name: "age-probe".into(), role: Role::Sink, doc: "the age of each fresh sample".into(), params: vec![] }
    }
    fn ports(&self, _: &Params) -> Result<Ports, ParamError> {
        Ok(Ports { inputs: vec![Port::new("in", MsgType::WrenchStamped, "the sample")], outputs: vec![] })
    }
    fn create_node(&self, _: &Params, _: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        Ok(Box::new(Probe(self.0.lock().unwrap().take().expect("one probe"))))
    }
}

struct Probe(Sender<i64>);

impl Node for Probe {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if io.is_fresh(0) {
            if let Some(w) = io.input::<WrenchStamped>(0) {
                let _ = self.0.send(io.now.as_nanos() - w.header.stamp.as_nanos());
            }
        }
        Ok(())
    }
}

fn plan(duration_s: f64, probe: Option<Sender<i64>>) -> supple_runtime::Plan {
    let mut r = Registry::default();
    supple_runtime::builtin::register(|p| r.register_boxed(p));
    r.register(ProbePlugin(Arc::new(Mutex::new(probe))));
    let text = PIPELINE.replace("DURATION", &format!("{duration_s:.1}"));
    let p = supple_runtime::pipeline::parse_str("age.ron", &text, ".".into(), &[]).expect("the pipeline");
    supple_runtime::plan(p, &mut r).expect("planned")
}

fn options(listen: u16, connect: Option<u16>) -> ZenohOptions {
    ZenohOptions {
        listen: vec![format!("tcp/127.0.0.1:{listen}")],
        connect: connect.map(|p| vec![format!("tcp/127.0.0.1:{p}")]).unwrap_or_default(),
        connect_timeout_s: Some(10.0),
        ..Default::default()
    }
}

/// One host's share, run to its end.
fn run_host(host: &str, plan: &supple_runtime::Plan, options: &ZenohOptions, stop: Option<&AtomicBool>) {
    let mut t = ZenohTransport::open(options).expect("a session");
    let out = std::env::temp_dir().join(format!("supple-bench-age-{host}-{}", std::process::id()));
    let mut opts = RunOptions::new(&out);
    opts.write_stats = false;
    opts.stop = stop;
    opts.host = Some(supple_runtime::scheduler::HostRun { name: host.into(), transport: &mut t });
    supple_runtime::run(plan, opts).expect("the run");
    let _ = std::fs::remove_dir_all(out);
}

struct Peer(Child);
impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn next(rx: &Receiver<i64>) -> i64 {
    rx.recv_timeout(Duration::from_secs(10)).expect("a sample within 10 s")
}

fn age(c: &mut Criterion) {
    let (tx, rx) = channel();
    let (mine, theirs) = (free_port(), free_port());
    // the consumer here, on a thread; the producer in a second process (this executable)
    let stop = Arc::new(AtomicBool::new(false));
    let consumer = {
        let stop = stop.clone();
        let plan = plan(600.0, Some(tx));
        std::thread::spawn(move || run_host("consumer", &plan, &options(mine, None), Some(&stop)))
    };
    let exe = std::env::current_exe().unwrap();
    let _producer = Peer(Command::new(exe).env("SUPPLE_AGE_PRODUCER", format!("{theirs}:{mine}")).spawn().unwrap());
    for _ in 0..1000 {
        next(&rx); // a second to settle
    }
    let all: Arc<Mutex<Vec<i64>>> = Arc::default();
    let mut g = c.benchmark_group("age_at_the_consumer_1khz_loopback_tcp");
    g.measurement_time(Duration::from_secs(10));
    g.bench_function("wrench_stamped", |b| {
        b.iter_custom(|n| {
            let mut v = all.lock().unwrap();
            let mut total = Duration::ZERO;
            for _ in 0..n {
                let a = next(&rx);
                v.push(a);
                total += Duration::from_nanos(a.max(0) as u64);
            }
            total
        })
    });
    g.finish();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let mut v = all.lock().unwrap();
    v.sort();
    let p = |q: f64| v[((v.len() as f64 - 1.0) * q).round() as usize] as f64 * 1e-3;
    println!("age: {} samples, p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs, min {:.1} µs", v.len(), p(0.5), p(0.99), p(1.0), p(0.0));
    drop(v);
    let _ = consumer.join();
}

criterion_group!(benches, age);

fn main() {
    if let Ok(spec) = std::env::var("SUPPLE_AGE_PRODUCER") {
        let (listen, connect) = spec.split_once(':').expect("listen:connect");
        let o = options(listen.parse().unwrap(), Some(connect.parse().unwrap()));
        run_host("producer", &plan(600.0, None), &o, None);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
