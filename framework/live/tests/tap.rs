//! The live view's tap on the ticks' thread: after its start it allocates nothing, with a
//! client subscribed to every channel (scenes included); a queue the live thread cannot
//! empty drops and counts, never blocks; a recording's replay is served whole, and an
//! unfinished one up to where it ends, saying so. Clients connect to 127.0.0.1 only.

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use supple_live::{LiveOptions, LiveServer, LiveTap};
use supple_msgs::scene::{SceneEntity, ShapePrimitive};
use supple_msgs::{Impedance, JointState, Msg, MsgType, SceneUpdate, Time};
use supple_runtime::tap::{Tap, TapOutput};

mod common;

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;

fn messages() -> Vec<Msg> {
    let e = SceneEntity { id: "arm".into(), frame_id: "base".into(), spheres: vec![ShapePrimitive::default(); 10], ..Default::default() };
    vec![
        Msg::JointState(JointState { position: vec![0.1; 7], velocity: vec![0.0; 7], effort: vec![0.0; 7], ..Default::default() }),
        Msg::Impedance(Impedance { activations: vec![0.2; 5], ..Default::default() }),
        Msg::SceneUpdate(SceneUpdate { entities: vec![e; 5], ..Default::default() }),
    ]
}

/// One tick of a 1 kHz pipeline: `t` advanced by 1 ms, every message written.
fn tick(tap: &mut LiveTap, msgs: &[Msg], t: &mut i64) {
    *t += 1_000_000;
    for (k, m) in msgs.iter().enumerate() {
        tap.message(k, Time::from_nanos(*t), m);
    }
}

/// Ticks until the tap has sent a message (a client subscribed), within 10 s.
fn until_a_client_takes_one(tap: &mut LiveTap, msgs: &[Msg], t: &mut i64) {
    let t0 = Instant::now();
    while tap.sent() == 0 {
        assert!(t0.elapsed() < Duration::from_secs(10), "the client did not subscribe within 10 s");
        tick(tap, msgs, t);
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn outputs(msgs: &[Msg]) -> Vec<TapOutput> {
    msgs.iter().enumerate().map(|(k, m)| TapOutput { topic: format!("/n/p{k}"), ty: m.msg_type(), host: None }).collect()
}

#[test]
fn the_tap_allocates_nothing_after_its_start_with_a_client_subscribed() {
    let msgs = messages();
    let server = LiveServer::start("127.0.0.1:0", "test", 1024).unwrap();
    let port = server.port();
    // every sample served (no rate): the tap's busiest
    let mut tap = LiveTap::new(server, LiveOptions { rate_hz: None, ..Default::default() });
    tap.start(&outputs(&msgs)).unwrap();
    let reader = common::subscribing_reader(port, Duration::from_secs(30));
    let mut t = 0i64;
    until_a_client_takes_one(&mut tap, &msgs, &mut t);
    let before = supple_testing::allocations_on_this_thread();
    for _ in 0..2000 {
        tick(&mut tap, &msgs, &mut t);
        tap.end_tick(Time::from_nanos(t));
        std::thread::sleep(Duration::from_micros(200));
    }
    assert_eq!(supple_testing::allocations_on_this_thread() - before, 0, "2000 ticks of the tap allocated");
    // every message was encoded and handed on (sent, or dropped and counted where the live
    // thread, below every other, was behind on a loaded machine)
    assert!(tap.sent() + tap.dropped() >= 3 * 2000 && tap.sent() > 0, "sent {}, dropped {}", tap.sent(), tap.dropped());
    let counts: std::collections::BTreeMap<String, u64> = tap.stop().into_iter().collect();
    assert_eq!(counts["live.sent"], counts["live.logged"], "everything handed on was served: {counts:?}");
    assert!(reader.join().unwrap() > 0);
}

#[test]
fn a_queue_the_live_thread_cannot_empty_drops_and_counts() {
    let msgs = messages();
    let server = LiveServer::start("127.0.0.1:0", "test", 1024).unwrap();
    let port = server.port();
    let mut tap = LiveTap::new(server, LiveOptions { queue: 4, scene_queue: 1, rate_hz: None, ..Default::default() });
    tap.start(&outputs(&msgs)).unwrap();
    let reader = common::subscribing_reader(port, Duration::from_secs(30));
    let t0 = Instant::now();
    while tap.sent() == 0 {
        assert!(t0.elapsed() < Duration::from_secs(10), "the client did not subscribe within 10 s");
        tap.message(1, Time::from_nanos(1), &msgs[1]);
        std::thread::sleep(Duration::from_millis(5));
    }
    let (sent, dropped) = (tap.sent(), tap.dropped());
    // a burst of 1000 without a pause: the live thread looks every 2 ms, the queue holds 4
    let t1 = Instant::now();
    for _ in 0..1000 {
        tap.message(1, Time::from_nanos(2), &msgs[1]);
    }
    let took = t1.elapsed();
    let (sent, dropped) = (tap.sent() - sent, tap.dropped() - dropped);
    assert_eq!(sent + dropped, 1000);
    assert!(dropped > 900 && sent >= 4, "sent {sent}, dropped {dropped}");
    assert!(took < Duration::from_millis(100), "the burst never waited for the live thread: {took:?}");
    tap.stop();
    reader.join().unwrap();
}

/// `--live-rate`: each channel served at most so often by the pipeline's clock, the rest
/// left out and counted, nothing allocated.
#[test]
fn a_channel_is_served_at_its_live_rate_by_the_pipeline_s_clock() {
    let msgs = messages();
    let server = LiveServer::start("127.0.0.1:0", "test", 1024).unwrap();
    let port = server.port();
    let mut tap = LiveTap::new(server, LiveOptions { rate_hz: Some(60.0), ..Default::default() });
    tap.start(&outputs(&msgs)).unwrap();
    let reader = common::subscribing_reader(port, Duration::from_secs(30));
    let mut t = 0i64;
    let t0 = Instant::now();
    until_a_client_takes_one(&mut tap, &msgs, &mut t);
    // the subscription may reach the three channels at different times: count from a
    // window of 100 ticks in which every channel was watched
    loop {
        assert!(t0.elapsed() < Duration::from_secs(10), "the client did not subscribe to every channel within 10 s");
        let unwatched = tap.unwatched();
        for _ in 0..100 {
            tick(&mut tap, &msgs, &mut t);
        }
        if tap.unwatched() == unwatched {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let (handed, before) = (tap.sent() + tap.dropped(), supple_testing::allocations_on_this_thread());
    // 3 s of a 1 kHz pipeline, every channel written every tick
    for _ in 0..3000 {
        tick(&mut tap, &msgs, &mut t);
        tap.end_tick(Time::from_nanos(t));
    }
    assert_eq!(supple_testing::allocations_on_this_thread() - before, 0, "the decimation allocated");
    // 60 Hz is a message every 16.67 ms: every 17th tick of 1 kHz, 176 or 177 in 3 s a
    // channel (handed to the live thread: sent, or dropped when it was behind)
    let served = tap.sent() + tap.dropped() - handed;
    assert!((3 * 176..=3 * 178).contains(&served), "{served} messages for 3 channels over 3 s at 60 Hz");
    let counts: std::collections::BTreeMap<String, u64> = tap.stop().into_iter().collect();
    assert!(counts["live.decimated"] >= 3 * 3000 - served, "{counts:?}");
    reader.join().unwrap();
}

#[test]
fn a_recording_is_replayed_whole_and_an_unfinished_one_up_to_its_end() {
    let dir = supple_testing::Scratch::new("live", "replay");
    let path = dir.join("r.mcap");
    let topics = vec![("/policy/cmd".to_string(), MsgType::Impedance), ("/view/scene".to_string(), MsgType::SceneUpdate)];
    let mut rec = supple_recording::McapRecorder::create(&path, &topics, supple_recording::Backpressure::Block).unwrap();
    let msgs = messages();
    // 3 s of log time: three chunks (a chunk closes after 1 s)
    for k in 0..3000u64 {
        rec.write(0, &msgs[1], k * 1_000_000).unwrap();
        if k % 100 == 0 {
            rec.write(1, &msgs[2], k * 1_000_000).unwrap();
        }
        rec.end_step().unwrap();
    }
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let server = LiveServer::start("127.0.0.1:0", "test", 1024).unwrap();
    let stop = AtomicBool::new(false);
    let t0 = Instant::now();
    let r = supple_live::replay(&server, &bytes, 10.0, &stop).unwrap();
    assert_eq!((r.messages, r.channels, r.cut.is_none()), (3030, 2, true), "{r:?}");
    assert!((r.seconds - 2.999).abs() < 1e-9, "{r:?}");
    // 3 s at 10×
    let took = t0.elapsed().as_secs_f64();
    assert!((0.29..1.5).contains(&took), "3 s of recording at 10× took {took} s");
    // cut in the middle: served up to there, and said
    let r = supple_live::replay(&server, &bytes[..bytes.len() / 2], 100.0, &stop).unwrap();
    assert!(r.cut.is_some() && r.messages < 3030 && r.messages > 0, "{r:?}");
    // not an MCAP file, a bad speed
    assert!(supple_live::replay(&server, b"hello", 1.0, &stop).unwrap_err().0.contains("not an MCAP file"));
    assert!(supple_live::replay(&server, &bytes, f64::NAN, &stop).unwrap_err().0.contains("expected a finite number above 0"));
    server.stop();
}
