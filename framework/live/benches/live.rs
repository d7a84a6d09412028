//! What `--live` costs the ticks' thread: handing one tick of the reproduction's outputs
//! (10 messages: joint state, poses, wrenches, impedance commands) to the live view,
//! with nobody subscribed, then with one Foxglove client subscribed to every channel and
//! reading (a thread of this benchmark, over 127.0.0.1). The ticks come at 1 kHz, as a
//! pipeline's: each timed tick is followed by an untimed millisecond, so the live thread
//! keeps up as it does in a run. Beside them, one scene (a SceneUpdate of 5 entities).
//!
//! cargo bench -p supple-live --bench live

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::{Duration, Instant};
use supple_live::{LiveOptions, LiveServer, LiveTap};
use supple_msgs::scene::{SceneEntity, ShapePrimitive};
use supple_msgs::{Impedance, JointState, Msg, MsgType, PoseStamped, SceneUpdate, Time, WrenchStamped};
use supple_runtime::tap::{Tap, TapOutput};

#[path = "../tests/common/mod.rs"]
mod common;

fn tick() -> Vec<Msg> {
    let js = JointState {
        name: (1..=7).map(|i| format!("a{i}")).collect(),
        position: vec![0.1; 7],
        velocity: vec![0.0; 7],
        effort: vec![1.0; 7],
        ..Default::default()
    };
    let imp = Impedance { stiffness: [500.0; 9], damping: [20.0; 9], activations: vec![0.2; 5], ..Default::default() };
    vec![
        Msg::JointState(js),
        Msg::PoseStamped(PoseStamped::default()),
        Msg::WrenchStamped(WrenchStamped::default()),
        Msg::WrenchStamped(WrenchStamped::default()),
        Msg::WrenchStamped(WrenchStamped::default()),
        Msg::WrenchStamped(WrenchStamped::default()),
        Msg::PoseStamped(PoseStamped::default()),
        Msg::Impedance(imp.clone()),
        Msg::Impedance(imp),
        Msg::WrenchStamped(WrenchStamped::default()),
    ]
}

fn scene() -> Msg {
    let e = SceneEntity { id: "arm".into(), frame_id: "base".into(), spheres: vec![ShapePrimitive::default(); 10], ..Default::default() };
    Msg::SceneUpdate(SceneUpdate { entities: vec![e; 5], ..Default::default() })
}

fn bench(c: &mut Criterion) {
    let msgs = tick();
    let mut outputs: Vec<TapOutput> =
        msgs.iter().enumerate().map(|(k, m)| TapOutput { topic: format!("/n/p{k}"), ty: m.msg_type(), host: None }).collect();
    outputs.push(TapOutput { topic: "/view/scene".into(), ty: MsgType::SceneUpdate, host: None });
    let server = LiveServer::start("127.0.0.1:0", "bench", 1024).unwrap();
    let port = server.port();
    let mut tap = LiveTap::new(server, LiveOptions { rate_hz: None, ..Default::default() });
    tap.start(&outputs).unwrap();
    let scene = scene();
    let mut g = c.benchmark_group("live");
    g.sample_size(30).measurement_time(Duration::from_secs(6));
    let mut t_ns = 0i64;
    let mut one_tick = |tap: &mut LiveTap, iters: u64, with_scene: bool| {
        let mut spent = Duration::ZERO;
        for _ in 0..iters {
            t_ns += 1_000_000;
            let now = Time::from_nanos(t_ns);
            let t0 = Instant::now();
            if with_scene {
                tap.message(msgs.len(), now, &scene);
            } else {
                for (k, m) in msgs.iter().enumerate() {
                    tap.message(k, now, m);
                }
                tap.end_tick(now);
            }
            spent += t0.elapsed();
            std::thread::sleep(Duration::from_millis(1));
        }
        spent
    };
    g.bench_function("a tick of 10 outputs, nobody subscribed", |b| b.iter_custom(|n| one_tick(&mut tap, n, false)));
    let reader = common::subscribing_reader(port, Duration::from_secs(600));
    // until the client's subscriptions are in
    let t0 = Instant::now();
    while tap.sent() == 0 && t0.elapsed() < Duration::from_secs(5) {
        one_tick(&mut tap, 10, false);
    }
    assert!(tap.sent() > 0, "the client did not subscribe");
    g.bench_function("a tick of 10 outputs, one client subscribed and reading", |b| b.iter_custom(|n| one_tick(&mut tap, n, false)));
    g.bench_function("one scene, one client subscribed and reading", |b| b.iter_custom(|n| one_tick(&mut tap, n, true)));
    g.finish();
    let counts = tap.stop();
    let got = reader.join().unwrap_or(0);
    eprintln!("live view: {counts:?}; the client read {got} messages");
}

criterion_group!(benches, bench);
criterion_main!(benches);
