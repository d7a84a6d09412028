//! The cost, on the control step, of recording one step of the assembly reproduction with
//! every port recorded (11 messages: joints, poses, wrenches, impedances): the recorder
//! that queues the step's batch to its writer thread, beside a writer that encodes and
//! writes each message in the step itself (how supple recorded before: mcap's own 1 MiB
//! chunks, written from the step when full).
//! Then the writer thread's own work for each chunk compression: a second of those steps
//! (11,000 messages) written and finished into a file, off the control step.
//! `cargo bench -p supple-recording --bench record`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::collections::BTreeMap;
use std::hint::black_box;
use std::io::BufWriter;
use std::time::{Duration, Instant};
use supple_msgs::{Impedance, JointState, Msg, MsgType, PoseStamped, Time, WrenchStamped};
use supple_recording::{Backpressure, Compression, McapRecorder};

/// The reproduction's recorded ports, one message each.
fn step_messages() -> Vec<(String, Msg)> {
    let joints = JointState {
        name: (1..=7).map(|j| format!("lwr_joint_{j}")).collect(),
        position: vec![0.1; 7],
        velocity: vec![0.0; 7],
        effort: vec![1.0; 7],
        ..Default::default()
    };
    let imp = Impedance { activations: vec![0.2; 5], ..Default::default() };
    let mut out = vec![("/lwr/joints".to_string(), Msg::JointState(joints))];
    for t in ["/lwr/tool", "/scene/leg"] {
        out.push((t.into(), Msg::PoseStamped(PoseStamped::default())));
    }
    for t in ["/lwr/wrench", "/lwr/truth", "/scene/partner", "/scene/teacher", "/load/spring"] {
        out.push((t.into(), Msg::WrenchStamped(WrenchStamped::default())));
    }
    for t in ["/scene/truth", "/policy/cmd"] {
        out.push((t.into(), Msg::Impedance(imp.clone())));
    }
    out
}

/// Each message's stamp moved to step k (as the nodes write their slots in place).
fn advance(msgs: &mut [(String, Msg)], k: u64) {
    for (_, m) in msgs.iter_mut() {
        let stamp = Time::from_nanos(k as i64 * 1_000_000);
        m.header_mut().stamp = stamp;
    }
}

/// Steps timed one by one, with a pause (not timed) of 1 ms every 10 steps (ten times a
/// 1 kHz pipeline's rate): what is measured is the step with room in the queue.
fn paced(step: &mut dyn FnMut(u64), iters: u64) -> Duration {
    let mut total = Duration::ZERO;
    for i in 0..iters {
        if i % 10 == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
        let t0 = Instant::now();
        step(i);
        total += t0.elapsed();
    }
    total
}

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("supple-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut msgs = step_messages();
    let topics: Vec<(String, MsgType)> = msgs.iter().map(|(t, m)| (t.clone(), m.msg_type())).collect();
    let mut g = c.benchmark_group("record one step of 11 ports");
    {
        let mut r = McapRecorder::create(&dir.join("queued.mcap"), &topics, Backpressure::Drop).unwrap();
        let mut k = 0u64;
        g.bench_function("batch queued to the writer thread", |b| {
            b.iter_custom(|iters| {
                paced(
                    &mut |_| {
                        k += 1;
                        advance(&mut msgs, k);
                        for (i, (_, m)) in msgs.iter().enumerate() {
                            r.write(i, black_box(m), k * 1_000_000).unwrap();
                        }
                        r.end_step().unwrap();
                    },
                    iters,
                )
            })
        });
        eprintln!("queued: {} messages dropped (0 expected: the pace leaves the writer time)", r.dropped());
        r.finish().unwrap();
    }
    {
        let file = std::fs::File::create(dir.join("in-step.mcap")).unwrap();
        let mut w = mcap::WriteOptions::new().compression(None).profile("ros2").create(BufWriter::new(file)).unwrap();
        let mut channels = vec![];
        for (t, ty) in &topics {
            let sid = w.add_schema(ty.ros_name(), "ros2msg", b"").unwrap();
            channels.push(w.add_channel(sid, t, "cdr", &BTreeMap::new()).unwrap());
        }
        let mut buf = Vec::with_capacity(1024);
        let mut k = 0u64;
        g.bench_function("encoded and written in the step", |b| {
            b.iter_custom(|iters| {
                paced(
                    &mut |_| {
                        k += 1;
                        advance(&mut msgs, k);
                        for (i, (_, m)) in msgs.iter().enumerate() {
                            black_box(m).encode_into(&mut buf);
                            let h = mcap::records::MessageHeader {
                                channel_id: channels[i],
                                sequence: k as u32,
                                log_time: k * 1_000_000,
                                publish_time: 0,
                            };
                            w.write_to_known_channel(&h, &buf).unwrap();
                        }
                    },
                    iters,
                )
            })
        });
        w.finish().unwrap();
    }
    g.finish();
    let mut g = c.benchmark_group("a second of 11 ports at 1 kHz written by the writer thread");
    g.sample_size(10);
    for comp in [Compression::None, Compression::Lz4, Compression::Zstd] {
        let path = dir.join(format!("second-{}.mcap", comp.name()));
        g.bench_function(comp.name(), |b| {
            b.iter(|| {
                let mut r = McapRecorder::create_compressed(&path, &topics, Backpressure::Block, comp).unwrap();
                for k in 0..1000u64 {
                    advance(&mut msgs, k);
                    for (i, (_, m)) in msgs.iter().enumerate() {
                        r.write(i, black_box(m), k * 1_000_000).unwrap();
                    }
                    r.end_step().unwrap();
                }
                r.finish().unwrap();
            })
        });
        eprintln!("{}: {} bytes for the second", comp.name(), std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0));
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
