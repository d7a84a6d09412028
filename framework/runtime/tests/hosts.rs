//! A pipeline spread over hosts, each host's share run on its own with its links to the
//! others through a transport (here the in-memory `LoopbackTransport`, two threads as two
//! hosts; the Zenoh transport implements the same trait between processes).

mod common;
use common::*;
use supple_plugin_api::msgs::WrenchStamped;
use supple_recording::read_recording;
use supple_runtime::scheduler::HostRun;
use supple_runtime::transport::{key_for, LoopbackTransport, Transport};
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
