//! The cost per sample of publishing an output as a ROS 2 topic (rmw_zenoh's format)
//! beside publishing it in supple's own format, side by side in one run, in two settings:
//! `linked`, one session with a subscriber of both in a second session over loopback TCP
//! (each put is serialised into a batch for a real link; at this rate the link's queue
//! fills and Zenoh drops some puts, which then cost less: compare with care), and
//! `alone`, a session no one subscribes to (the formatting and routing only):
//! - `supple`: `ZenohTransport::publish`: the 8-byte sequence attachment;
//! - `ros2`: `Ros2Mirror::publish`: the topic looked up, the 33-byte attachment
//!   (sequence number, `SystemTime::now`, GID), the put;
//! - `ros2_attachment`: the attachment alone (what the ROS 2 format adds before the put).
//!
//! The payload is a policy command (Impedance, 5 components: 237 bytes of CDR).
//!
//! `cargo bench -p supple-zenoh --bench ros2_publish`

use criterion::{criterion_group, Criterion};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use supple_msgs::{Impedance, Message, MsgType};
use supple_runtime::transport::{Delivery, Transport};
use supple_zenoh::ros2::{Attachment, Ros2Graph, Ros2Mirror, Ros2Options};
use supple_zenoh::{ZenohOptions, ZenohTransport};
use zenoh::Wait;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn bench(c: &mut Criterion) {
    let port = free_port();
    let mut transport = ZenohTransport::open(&ZenohOptions {
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        connect_timeout_s: Some(10.0),
        ..Default::default()
    })
    .unwrap();
    let sub_session = zenoh::open(
        ZenohOptions { connect: vec![format!("tcp/127.0.0.1:{port}")], connect_timeout_s: Some(10.0), ..Default::default() }
            .config()
            .unwrap(),
    )
    .wait()
    .unwrap();
    let received = Arc::new(AtomicU64::new(0));
    let r = received.clone();
    let _sub = sub_session
        .declare_subscriber("**")
        .callback(move |_| {
            r.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    let graph = Ros2Graph::new(transport.session().clone(), Ros2Options::default()).unwrap();
    let mut mirror = Ros2Mirror::new(graph, &[("policy".into(), "/policy/cmd".into(), MsgType::Impedance)]).unwrap();
    let key = "supple/bench/policy/cmd";
    transport.advertise(key, MsgType::Impedance, Delivery::Reliable).unwrap();
    // the subscriber's declaration reaches the publisher's session
    std::thread::sleep(Duration::from_millis(500));

    let cmd = Impedance { stiffness: [800.0; 9], damping: [60.0; 9], activations: vec![0.2; 5], ..Default::default() };
    let payload = cmd.to_cdr();
    let mut g = c.benchmark_group("linked");
    g.measurement_time(Duration::from_secs(5));
    g.bench_function("supple", |b| b.iter(|| transport.publish(key, std::hint::black_box(&payload)).unwrap()));
    g.bench_function("ros2", |b| b.iter(|| mirror.publish("/policy/cmd", std::hint::black_box(&payload)).unwrap()));
    g.finish();
    eprintln!("linked: the subscriber received {} samples", received.load(Ordering::Relaxed));
    drop(mirror);
    drop(transport);

    let mut alone =
        ZenohTransport::open(&ZenohOptions { listen: vec![format!("tcp/127.0.0.1:{}", free_port())], ..Default::default() }).unwrap();
    alone.advertise(key, MsgType::Impedance, Delivery::Reliable).unwrap();
    let graph = Ros2Graph::new(alone.session().clone(), Ros2Options::default()).unwrap();
    let mut mirror = Ros2Mirror::new(graph, &[("policy".into(), "/policy/cmd".into(), MsgType::Impedance)]).unwrap();
    let mut g = c.benchmark_group("alone");
    g.measurement_time(Duration::from_secs(5));
    g.bench_function("supple", |b| b.iter(|| alone.publish(key, std::hint::black_box(&payload)).unwrap()));
    g.bench_function("ros2", |b| b.iter(|| mirror.publish("/policy/cmd", std::hint::black_box(&payload)).unwrap()));
    let mut seq = 0i64;
    g.bench_function("ros2_attachment", |b| {
        b.iter(|| {
            seq += 1;
            let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
            std::hint::black_box(Attachment { sequence_number: seq, source_timestamp: now, gid: [7; 16] }.encode())
        })
    });
    g.finish();
    eprintln!("payload {} bytes", payload.len());
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
