//! A pipeline spread over hosts, each host's share run on its own with its links to the
//! others through a transport (here the in-memory `LoopbackTransport`, two threads as two
//! hosts; the Zenoh transport implements the same trait between processes).

mod common;
use common::*;
use supple_plugin_api::msgs::WrenchStamped;
use supple_recording::read_recording;
use supple_runtime::scheduler::HostRun;
use supple_runtime::transport::{key_for, Delivery, LoopbackTransport, Transport};
use supple_runtime::{run, RunError, RunOptions};

const SPREAD: &str = r#"Pipeline(
    name: "spread",
    clock: Wall(rate_hz: 1000, duration_s: Some(0.6)),
    nodes: {
        "gen": (plugin: "signal", host: "sensing", params: (shape: Constant, amplitude: [2, 0, 0, 0, 0, 0])),
        "x": (plugin: "test-gain", host: "control", params: (gain: 3.0)),
    },
    links: ["gen.out -> x.in"],
    recordings: [(file: "x.mcap", ports: ["x.out", "gen.out"])],
)"#;

fn forces(rec: &supple_recording::Recording, topic: &str) -> Vec<f64> {
    forces_x(rec, rec.topic(topic).unwrap())
}

fn run_host(
    text: &str,
    host: &str,
    transport: &mut dyn Transport,
    tag: &str,
) -> (Result<supple_runtime::RunReport, RunError>, supple_testing::Scratch) {
    let plan = plan_text("spread.ron", text).unwrap();
    let out = tmpdir(tag);
    let mut opts = RunOptions::new(&out);
    opts.host = Some(HostRun { name: host.into(), transport });
    (run(&plan, opts), out)
}

/// A tap that counts what it is handed, per output.
#[derive(Default)]
struct CountingTap {
    outputs: Vec<supple_runtime::tap::TapOutput>,
    seen: Vec<u64>,
    ticks: u64,
}

impl supple_runtime::tap::Tap for CountingTap {
    fn start(&mut self, outputs: &[supple_runtime::tap::TapOutput]) -> Result<(), String> {
        self.outputs = outputs.to_vec();
        self.seen = vec![0; outputs.len()];
        Ok(())
    }
    fn message(&mut self, index: usize, _now: supple_plugin_api::msgs::Time, msg: &supple_plugin_api::msgs::Msg) {
        assert_eq!(msg.msg_type(), self.outputs[index].ty);
        self.seen[index] += 1;
    }
    fn end_tick(&mut self, _now: supple_plugin_api::msgs::Time) {
        self.ticks += 1;
    }
    fn stop(&mut self) -> Vec<(String, u64)> {
        vec![("ticks".into(), self.ticks)]
    }
}

#[test]
fn a_host_s_tap_sees_its_own_outputs_and_the_links_it_receives_with_their_hosts() {
    let board = LoopbackTransport::default();
    let (mut a, mut b) = (board.clone(), board.clone());
    let sensing = std::thread::spawn(move || run_host(SPREAD, "sensing", &mut a, "tap-sensing"));
    let plan = plan_text("spread.ron", SPREAD).unwrap();
    let out = tmpdir("tap-control");
    let mut tap = CountingTap::default();
    let mut opts = RunOptions::new(&out);
    opts.host = Some(HostRun { name: "control".into(), transport: &mut b });
    opts.tap = Some(&mut tap);
    let report = run(&plan, opts).unwrap();
    sensing.join().unwrap().0.unwrap();
    let seen: Vec<(String, Option<String>)> = tap.outputs.iter().map(|o| (o.topic.clone(), o.host.clone())).collect();
    assert_eq!(seen, [("/gen/out".to_string(), Some("sensing".to_string())), ("/x/out".to_string(), Some("control".to_string()))]);
    assert!(tap.seen.iter().all(|&n| n > 100), "messages per output: {:?}", tap.seen);
    assert_eq!(report.tap["ticks"], report.ticks);
    let handing = report.handing.expect("a run with a tap times the handing");
    assert_eq!(handing.count, report.ticks);
}

#[test]
fn two_hosts_run_one_pipeline_through_a_transport() {
    let board = LoopbackTransport::default();
    let (mut a, mut b) = (board.clone(), board.clone());
    let sensing = std::thread::spawn(move || run_host(SPREAD, "sensing", &mut a, "host-sensing"));
    let (control, out) = run_host(SPREAD, "control", &mut b, "host-control");
    let control = control.unwrap();
    let (sensing, _) = sensing.join().unwrap();
    let sensing = sensing.unwrap();
    // each host made and stepped only its own nodes (the recording is the control host's:
    // its first port is there)
    let names = |r: &supple_runtime::RunReport| r.nodes.iter().map(|n| n.node.clone()).collect::<Vec<_>>();
    assert_eq!(names(&sensing), ["gen"]);
    assert_eq!(names(&control), ["x", "record:x.mcap"]);
    // what crossed arrived whole: the gain of what the other host sent, and the samples
    // themselves recorded on the receiving host
    let rec = read_recording(&out.join("x.mcap")).unwrap();
    let (x, gen) = (forces(&rec, "/x/out"), forces(&rec, "/gen/out"));
    // (0.6 s at 1 kHz: fewer ticks when a loaded machine starts some late)
    assert!(x.len() > 100 && gen.len() > 100, "{} and {} messages", x.len(), gen.len());
    assert!(x.iter().all(|f| *f == 6.0) && gen.iter().all(|f| *f == 2.0));
    // the host that reads a link timed taking it in every tick, apart from its nodes; the
    // one that reads none did not
    let receiving = control.receiving.expect("a host reading another's link times its receiving");
    assert_eq!(receiving.count, control.ticks);
    assert!(sensing.receiving.is_none());
}

#[test]
fn a_host_refuses_payloads_that_do_not_decode_or_hold_a_nan() {
    let board = LoopbackTransport::default();
    let mut b = board.clone();
    let mut other = board.clone();
    let key = key_for("spread", "gen", "out");
    // another "host" sends junk, then a NaN, then a good sample, as the run goes
    let feeder = std::thread::spawn(move || {
        let mut w = WrenchStamped::default();
        for k in 0..300 {
            match k % 3 {
                0 => other.publish(&key, b"not cdr at all").unwrap(),
                1 => {
                    w.wrench.force.x = f64::NAN;
                    other.publish(&key, &supple_plugin_api::msgs::Message::to_cdr(&w)).unwrap()
                }
                _ => {
                    w.wrench.force.x = 1.0;
                    other.publish(&key, &supple_plugin_api::msgs::Message::to_cdr(&w)).unwrap()
                }
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    });
    let (control, out) = run_host(SPREAD, "control", &mut b, "host-refuses");
    feeder.join().unwrap();
    // the run went on; nothing but the good samples reached the gain
    control.unwrap();
    let rec = read_recording(&out.join("x.mcap")).unwrap();
    let x = forces(&rec, "/x/out");
    assert!(!x.is_empty() && x.iter().all(|f| *f == 3.0), "{x:?}");
}

#[test]
fn a_spread_pipeline_must_name_every_host_and_run_on_the_wall_clock() {
    // a node without a host, beside nodes with one
    let text = SPREAD.replace(r#"host: "control", "#, "");
    let e = plan_text("spread.ron", &text).err().expect("refused").to_string();
    assert!(e.contains("node `x` names no host") && e.contains("`sensing`"), "{e}");
    // a sim clock cannot be split: refused by validation, naming the hosts
    let text = SPREAD.replace("Wall(rate_hz: 1000, duration_s: Some(0.6))", "Sim(rate_hz: 1000, duration_s: 0.6, seed: 1)");
    let e = plan_text("spread.ron", &text).err().expect("refused").to_string();
    assert!(e.contains("spread over hosts `control`, `sensing` and has a Sim clock") && e.contains("runs on the wall clock"), "{e}");
    let mut t = LoopbackTransport::default();
    // a host that runs nothing
    let (r, _) = run_host(SPREAD, "robot", &mut t, "host-none");
    let e = r.unwrap_err().to_string();
    assert!(e.contains("no node runs on host `robot`") && e.contains("control, sensing"), "{e}");
}

/// A transport that keeps what is published to it (the ROS 2 mirror's place).
#[derive(Default)]
struct Kept(Vec<(String, Vec<u8>)>);

impl Transport for Kept {
    fn publish(&mut self, key: &str, payload: &[u8]) -> Result<(), supple_runtime::transport::TransportError> {
        self.0.push((key.to_string(), payload.to_vec()));
        Ok(())
    }
    fn subscribe(
        &mut self,
        key: &str,
    ) -> Result<Box<dyn supple_runtime::transport::Subscription>, supple_runtime::transport::TransportError> {
        Err(supple_runtime::transport::TransportError(format!("{key}: publishes only")))
    }
}

#[test]
fn ros2_publishes_the_recorded_and_crossing_outputs_or_those_listed_and_the_mirror_gets_each_sample() {
    let with = |ros2: &str| SPREAD.replace("recordings:", &format!("{ros2}\n    recordings:"));
    let plan = plan_text("spread.ron", &with("ros2: (domain: 4),")).unwrap();
    let names = |host: Option<&str>, topics: Option<&[String]>| -> Vec<String> {
        plan.ros2_outputs(host, topics).into_iter().map(|o| o.ros_topic).collect()
    };
    // by default: on sensing, gen.out crosses to control; on control, x.out is recorded
    // (the recording runs there, with gen.out: a remote port is not control's to publish)
    assert_eq!(names(Some("sensing"), None), ["/gen/out"]);
    assert_eq!(names(Some("control"), None), ["/x/out"]);
    assert_eq!(names(None, None), ["/gen/out", "/x/out"]);
    assert_eq!(names(None, Some(&["/x/out".to_string()])), ["/x/out"]);
    assert_eq!(plan.ros2(Some("control")).unwrap().domain, Some(4));
    assert!(plan_text("spread.ron", SPREAD).unwrap().ros2(None).is_none(), "off unless asked for");

    // the mirror gets each sample of its outputs, the same CDR the transport carries
    let single = SPREAD.replace("host: \"sensing\", ", "").replace("host: \"control\", ", "");
    let plan = plan_text("single.ron", &single).unwrap();
    let outputs: Vec<(usize, usize, String)> = plan.ros2_outputs(None, None).into_iter().map(|o| (o.node, o.port, o.ros_topic)).collect();
    let mut kept = Kept::default();
    let out = tmpdir("ros2-mirror");
    let mut opts = RunOptions::new(&out);
    opts.mirror = Some(supple_runtime::scheduler::MirrorRun { outputs, transport: &mut kept });
    let report = run(&plan, opts).unwrap();
    let of = |t: &str| kept.0.iter().filter(|(k, _)| k == t).map(|(_, p)| p.clone()).collect::<Vec<_>>();
    assert_eq!(of("/gen/out").len() as u64, report.ticks, "a sample each tick");
    assert_eq!(of("/x/out").len() as u64, report.ticks);
    let w = <WrenchStamped as supple_plugin_api::msgs::Message>::from_cdr(&of("/x/out")[10]).unwrap();
    assert_eq!(w.wrench.force.x, 6.0, "gain 3 × 2");
}

const DELIVERY: &str = r#"Pipeline(
    name: "spread",
    clock: Wall(rate_hz: 1000, duration_s: Some(0.05)),
    nodes: {
        "gen": (plugin: "signal", host: "sensing", params: (shape: Constant, amplitude: [2, 0, 0, 0, 0, 0])),
        "x": (plugin: "test-gain", host: "control", params: (gain: 3.0)),
        "y": (plugin: "test-gain", host: "control", params: (gain: 1.0)),
    },
    links: ["gen.out -> x.in", "x.out -> y.in"],
    recordings: [(file: "x.mcap", host: "sensing", ports: ["x.out"])],
)"#;

/// A transport that says what was advertised, and how it was to cross.
#[derive(Default)]
struct Advertised {
    board: LoopbackTransport,
    said: Vec<(String, Delivery)>,
}

impl Transport for Advertised {
    fn advertise(
        &mut self,
        key: &str,
        _: supple_msgs::MsgType,
        delivery: Delivery,
    ) -> Result<(), supple_runtime::transport::TransportError> {
        self.said.push((key.to_string(), delivery));
        Ok(())
    }
    fn publish(&mut self, key: &str, payload: &[u8]) -> Result<(), supple_runtime::transport::TransportError> {
        self.board.publish(key, payload)
    }
    fn subscribe(
        &mut self,
        key: &str,
    ) -> Result<Box<dyn supple_runtime::transport::Subscription>, supple_runtime::transport::TransportError> {
        self.board.subscribe(key)
    }
}

#[test]
fn a_link_into_a_node_of_another_host_is_best_effort_unless_it_says_and_only_recorded_outputs_are_reliable() {
    let crossing = |text: &str, host: &str| {
        let links = plan_text("delivery.ron", text).unwrap().host_links(host);
        let d = |l: &[supple_runtime::plan::CrossingKey]| l.iter().map(|c| (c.key.clone(), c.delivery)).collect::<Vec<_>>();
        (d(&links.publishes), d(&links.subscribes))
    };
    let (gen, x) = (key_for("spread", "gen", "out"), key_for("spread", "x", "out"));
    // by default: a node reads the latest sample (best effort); x.out is only recorded on
    // sensing (reliable); x.out -> y.in stays on control
    assert_eq!(crossing(DELIVERY, "sensing"), (vec![(gen.clone(), Delivery::BestEffort)], vec![(x.clone(), Delivery::Reliable)]));
    assert_eq!(crossing(DELIVERY, "control"), (vec![(x.clone(), Delivery::Reliable)], vec![(gen.clone(), Delivery::BestEffort)]));
    let reliable = DELIVERY.replace(r#""gen.out -> x.in""#, r#"(link: "gen.out -> x.in", delivery: Reliable)"#);
    assert_eq!(crossing(&reliable, "sensing").0, [(gen.clone(), Delivery::Reliable)]);
    // the transport is told, as the host advertises what it publishes
    let mut t = Advertised::default();
    let (r, _) = run_host(DELIVERY, "sensing", &mut t, "delivery-sensing");
    r.unwrap();
    assert_eq!(t.said, [(gen.clone(), Delivery::BestEffort)]);
    let mut t = Advertised::default();
    let (r, _) = run_host(&reliable, "sensing", &mut t, "delivery-reliable");
    r.unwrap();
    assert_eq!(t.said, [(gen, Delivery::Reliable)]);
}

#[test]
fn a_delivery_is_checked_where_it_is_written() {
    let errs = |from: &str, to: &str| {
        let text = DELIVERY.replace(from, to);
        plan_text("delivery.ron", &text).err().unwrap_or_else(|| panic!("{to} should not validate")).0
    };
    let one = |from: &str, to: &str, msg: &str, expected: &str| {
        let e = errs(from, to);
        assert_eq!(e.len(), 1, "{e:#?}");
        assert!(e[0].message.contains(msg), "{}", e[0]);
        assert!(e[0].expected.as_deref().unwrap_or("").contains(expected), "{}", e[0]);
        e.into_iter().next().unwrap()
    };
    let d = one(
        r#""x.out -> y.in""#,
        r#"(link: "x.out -> y.in", delivery: BestEffort)"#,
        "both ends of this one run on host `control`",
        "no `delivery` on a link within one host",
    );
    assert_eq!((d.line, d.column), (9, 66), "{d}");
    one(r#""gen.out -> x.in""#, r#"(link: "gen.out -> x.in", delivery: Fast)"#, "unknown delivery", "`BestEffort`");
    one(r#""gen.out -> x.in""#, r#"(link: "gen.out -> x.in", delivery: "Reliable")"#, "unknown delivery", "`Reliable`");
    one(r#""gen.out -> x.in""#, r#"(link: "gen.out -> x.in", reliable: true)"#, "unknown field `reliable` in a link", "`delivery`");
    one(r#""gen.out -> x.in""#, r#"(delivery: Reliable)"#, "the link has no `link`", "`link:");
    one(r#""gen.out -> x.in""#, r#"(link: "gen.out => x.in")"#, "has no arrow", "`~>`");
    // two links from one output to other hosts: one publisher, so one delivery
    let two = DELIVERY
        .replace(r#""y": (plugin: "test-gain", host: "control","#, r#""y": (plugin: "test-gain", host: "robot","#)
        .replace(r#""x.out -> y.in""#, r#""gen.out -> y.in""#);
    let text = two.replace(
        r#""gen.out -> x.in", "gen.out -> y.in""#,
        r#"(link: "gen.out -> x.in", delivery: Reliable), (link: "gen.out -> y.in", delivery: BestEffort)"#,
    );
    let e = plan_text("delivery.ron", &text).err().expect("two deliveries of one output").0;
    assert_eq!(e.len(), 1, "{e:#?}");
    assert!(e[0].message.contains("`gen.out` crosses to other hosts as Reliable on another link"), "{}", e[0]);
    // one written, the other by default: the written one holds for both
    let text = two.replace(r#""gen.out -> x.in""#, r#"(link: "gen.out -> x.in", delivery: Reliable)"#);
    assert_eq!(crossing_of(&text, "sensing"), [(key_for("spread", "gen", "out"), Delivery::Reliable)]);
}

fn crossing_of(text: &str, host: &str) -> Vec<(String, Delivery)> {
    plan_text("delivery.ron", text).unwrap().host_links(host).publishes.into_iter().map(|c| (c.key, c.delivery)).collect()
}

/// A transport whose one subscription holds a burst of `n` good samples (force x = 0, 1,
/// ...) from the start, handing them as a queue does, and says how many each take asked
/// for and got.
struct Burst {
    n: usize,
    takes: std::sync::Arc<std::sync::Mutex<Vec<(usize, usize)>>>,
}

struct BurstSubscription {
    queue: std::collections::VecDeque<Vec<u8>>,
    takes: std::sync::Arc<std::sync::Mutex<Vec<(usize, usize)>>>,
}

impl Transport for Burst {
    fn publish(&mut self, _: &str, _: &[u8]) -> Result<(), supple_runtime::transport::TransportError> {
        Ok(())
    }
    fn subscribe(
        &mut self,
        _: &str,
    ) -> Result<Box<dyn supple_runtime::transport::Subscription>, supple_runtime::transport::TransportError> {
        let mut w = WrenchStamped::default();
        let queue = (0..self.n)
            .map(|k| {
                w.wrench.force.x = k as f64;
                supple_plugin_api::msgs::Message::to_cdr(&w)
            })
            .collect();
        Ok(Box::new(BurstSubscription { queue, takes: self.takes.clone() }))
    }
}

impl supple_runtime::transport::Subscription for BurstSubscription {
    fn take_latest(&mut self, buf: &mut Vec<u8>) -> Result<bool, supple_runtime::transport::TransportError> {
        let Some(last) = self.queue.pop_back() else { return Ok(false) };
        self.queue.clear();
        *buf = last;
        Ok(true)
    }
    fn take_each(&mut self, most: usize, each: &mut dyn FnMut(&[u8])) -> Result<usize, supple_runtime::transport::TransportError> {
        // as a queue does: the newest `most`, oldest first
        let n = most.min(self.queue.len());
        let older = self.queue.len() - n;
        for p in self.queue.drain(..).skip(older) {
            each(&p);
        }
        self.takes.lock().unwrap().push((most, n));
        Ok(n)
    }
}

#[test]
fn a_burst_on_a_recorded_link_costs_a_tick_a_bounded_share_and_the_newest_are_recorded() {
    // 1,000 samples at once on a link the control host records (a stall's backlog, a
    // flood): the tick takes the newest 256, in order, the rest passed over (a flood
    // cannot take the tick, and the slot holds the newest at once)
    let takes = std::sync::Arc::default();
    let mut burst = Burst { n: 1000, takes: std::sync::Arc::clone(&takes) };
    let (control, out) = run_host(&SPREAD.replace("0.6", "0.05"), "control", &mut burst, "host-burst");
    control.unwrap();
    let takes = takes.lock().unwrap().clone();
    assert!(takes.iter().all(|&(most, _)| most == 256), "{takes:?}");
    assert_eq!(takes.iter().take(2).map(|&(_, n)| n).collect::<Vec<_>>(), [256, 0]);
    let rec = read_recording(&out.join("x.mcap")).unwrap();
    assert_eq!(forces(&rec, "/gen/out"), (744..1000).map(|k| k as f64).collect::<Vec<_>>());
    assert!(forces(&rec, "/x/out").iter().all(|&f| f == 3.0 * 999.0), "the gain read the newest");
}
