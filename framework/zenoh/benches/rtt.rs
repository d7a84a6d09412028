//! The round trip of an Impedance message between two processes on loopback TCP, side by
//! side in one run:
//! - `supple_transport`: encode into the publisher's buffer, `Transport::publish`, the
//!   consumer's `Subscription::take_latest` and decode into its slot, then the same back
//!   (the consumer polls, so its next tick's wait is not counted);
//! - `bare_zenoh`: a put of the same number of bytes, echoed by the peer's callback;
//! - `bare_zenoh_handoff`: the same, but the peer's callback hands the sample to the
//!   peer's main thread, which echoes it: the thread crossing every consumer of a
//!   subscription makes (the scheduler's thread is not Zenoh's), without supple's code.
//!
//! Both sides poll, yielding the CPU between polls (two cores: a spinning poller would
//! starve Zenoh's own threads). The peer is this benchmark's own executable, started again
//! with `SUPPLE_RTT_PEER` set.
//! Criterion gives the median time per round trip; the p50 and p99 of the individual
//! round trips are printed after each case.
//!
//! `cargo bench -p supple-zenoh --bench rtt`

use criterion::{criterion_group, Criterion};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use supple_msgs::{Impedance, Message, Msg, MsgType};
use supple_runtime::transport::{Delivery, Transport};
use supple_zenoh::{ZenohOptions, ZenohTransport};
use zenoh::Wait;

const PING: &str = "supple/bench/ping/cmd";
const PONG: &str = "supple/bench/pong/cmd";

fn options(listen: Option<u16>, connect: Option<u16>) -> ZenohOptions {
    ZenohOptions {
        listen: listen.map(|p| vec![format!("tcp/127.0.0.1:{p}")]).unwrap_or_default(),
        connect: connect.map(|p| vec![format!("tcp/127.0.0.1:{p}")]).unwrap_or_default(),
        connect_timeout_s: Some(10.0),
        ..Default::default()
    }
}

fn command() -> Impedance {
    Impedance {
        stiffness: [800.0, 1.0, 2.0, 1.0, 900.0, 3.0, 2.0, 3.0, 1000.0],
        damping: [60.0; 9],
        activations: vec![0.2, 0.3, 0.1, 0.3, 0.1],
        ..Default::default()
    }
}

/// The peer: echoes each ping, through supple's transport or bare Zenoh, for at most 300 s.
fn peer(mode: &str, port: u16) {
    let deadline = Instant::now() + Duration::from_secs(300);
    if mode == "handoff" {
        let session = zenoh::open(options(None, Some(port)).config().unwrap()).wait().unwrap();
        let back = session.declare_publisher(PONG).wait().unwrap();
        let latest: Arc<Mutex<Option<zenoh::bytes::ZBytes>>> = Arc::default();
        let into = latest.clone();
        let _sub = session
            .declare_subscriber(PING)
            .callback(move |s| {
                *into.lock().unwrap() = Some(s.payload().clone());
            })
            .wait()
            .unwrap();
        while Instant::now() < deadline {
            let got = latest.lock().unwrap().take();
            match got {
                Some(p) => back.put(p).wait().unwrap(),
                None => std::thread::yield_now(),
            }
        }
        return;
    }
    if mode == "bare" {
        let session = zenoh::open(options(None, Some(port)).config().unwrap()).wait().unwrap();
        let back = session.declare_publisher(PONG).wait().unwrap();
        let _sub = session
            .declare_subscriber(PING)
            .callback(move |s| {
                let _ = back.put(s.payload().clone()).wait();
            })
            .wait()
            .unwrap();
        while Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(100));
        }
        return;
    }
    let mut t = ZenohTransport::open(&options(None, Some(port))).unwrap();
    t.advertise(PONG, MsgType::Impedance, Delivery::Reliable).unwrap();
    let mut sub = t.subscribe(PING).unwrap();
    let (mut buf, mut out) = (Vec::with_capacity(1024), Vec::with_capacity(1024));
    let (mut slot, mut scratch) = (MsgType::Impedance.default_msg(), MsgType::Impedance.default_msg());
    while Instant::now() < deadline {
        if sub.take_latest(&mut buf).unwrap() {
            // delivered into the consumer's slot, as the scheduler does
            MsgType::Impedance.decode_into(&buf, &mut scratch).unwrap();
            assert!(scratch.all_finite());
            slot.assign(&scratch);
            slot.encode_into(&mut out);
            t.publish(PONG, &out).unwrap();
        } else {
            std::thread::yield_now();
        }
    }
}

struct Peer(Child);
impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_peer(mode: &str, port: u16) -> Peer {
    let exe = std::env::current_exe().unwrap();
    Peer(Command::new(exe).env("SUPPLE_RTT_PEER", format!("{mode}:{port}")).spawn().unwrap())
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn percentiles(name: &str, rtts: &mut [Duration]) {
    rtts.sort();
    let p = |q: f64| rtts[((rtts.len() as f64 - 1.0) * q).round() as usize].as_secs_f64() * 1e6;
    println!("{name}: {} round trips, p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs", rtts.len(), p(0.5), p(0.99), p(1.0));
}

fn rtt(c: &mut Criterion) {
    let mut g = c.benchmark_group("rtt_impedance_loopback_tcp");
    g.measurement_time(Duration::from_secs(5));
    let payload = command().to_cdr();
    let bound = Duration::from_secs(2);

    // supple's transport, both ways
    {
        let port = free_port();
        let mut t = ZenohTransport::open(&options(Some(port), None)).unwrap();
        t.advertise(PING, MsgType::Impedance, Delivery::Reliable).unwrap();
        let mut sub = t.subscribe(PONG).unwrap();
        let _peer = start_peer("supple", port);
        let msg = Msg::Impedance(command());
        let (mut out, mut buf) = (Vec::with_capacity(1024), Vec::with_capacity(1024));
        let (mut slot, mut scratch) = (MsgType::Impedance.default_msg(), MsgType::Impedance.default_msg());
        let mut one = |t: &mut ZenohTransport| -> Option<Duration> {
            let t0 = Instant::now();
            msg.encode_into(&mut out);
            t.publish(PING, &out).unwrap();
            while !sub.take_latest(&mut buf).unwrap() {
                if t0.elapsed() > bound {
                    return None;
                }
                std::thread::yield_now();
            }
            MsgType::Impedance.decode_into(&buf, &mut scratch).unwrap();
            assert!(scratch.all_finite());
            slot.assign(&scratch);
            Some(t0.elapsed())
        };
        // the peer is up once a ping comes back
        let up = Instant::now();
        while one(&mut t).is_none() {
            assert!(up.elapsed() < Duration::from_secs(30), "the supple peer never answered");
        }
        let all: Arc<Mutex<Vec<Duration>>> = Arc::default();
        g.bench_function("supple_transport", |b| {
            b.iter_custom(|n| {
                let mut total = Duration::ZERO;
                let mut v = all.lock().unwrap();
                for _ in 0..n {
                    let d = one(&mut t).expect("a lost round trip");
                    v.push(d);
                    total += d;
                }
                total
            })
        });
        percentiles("supple_transport", &mut all.lock().unwrap());
    }

    // bare Zenoh: the same bytes put and echoed, by the callback or by the main thread
    for (name, mode) in [("bare_zenoh", "bare"), ("bare_zenoh_handoff", "handoff")] {
        let port = free_port();
        let session = zenoh::open(options(Some(port), None).config().unwrap()).wait().unwrap();
        let publisher = session.declare_publisher(PING).wait().unwrap();
        let got = Arc::new(AtomicU64::new(0));
        let g2 = got.clone();
        let _sub = session
            .declare_subscriber(PONG)
            .callback(move |_| {
                g2.fetch_add(1, Ordering::Release);
            })
            .wait()
            .unwrap();
        let _peer = start_peer(mode, port);
        let one = || -> Option<Duration> {
            let before = got.load(Ordering::Acquire);
            let t0 = Instant::now();
            publisher.put(payload.clone()).wait().unwrap();
            while got.load(Ordering::Acquire) == before {
                if t0.elapsed() > bound {
                    return None;
                }
                std::thread::yield_now();
            }
            Some(t0.elapsed())
        };
        let up = Instant::now();
        while one().is_none() {
            assert!(up.elapsed() < Duration::from_secs(30), "the {mode} peer never answered");
        }
        let all: Arc<Mutex<Vec<Duration>>> = Arc::default();
        g.bench_function(name, |b| {
            b.iter_custom(|n| {
                let mut total = Duration::ZERO;
                let mut v = all.lock().unwrap();
                for _ in 0..n {
                    let d = one().expect("a lost round trip");
                    v.push(d);
                    total += d;
                }
                total
            })
        });
        percentiles(name, &mut all.lock().unwrap());
    }
    g.finish();
}

criterion_group!(benches, rtt);

fn main() {
    if let Ok(spec) = std::env::var("SUPPLE_RTT_PEER") {
        let (mode, port) = spec.split_once(':').expect("mode:port");
        peer(mode, port.parse().expect("a port"));
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
