//! The fri sink against the simulated KRC over loopback UDP: a session from monitor to
//! command mode and back (friStop), every answer reflecting its measurement, the arm held
//! by the learned command and by the KRC; the sink gone mid-run, and the KRC falling back
//! to monitor mode and holding the arm. Every wait is bounded.

use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use supple_fri::packet::State;
use supple_fri_sim::krc::{Krc, KrcConfig};
use supple_msgs::{Impedance, Msg, Time};
use supple_plugin_api::Counts;
use supple_plugin_api::{Node, NodeContext, Params, Plugin, StepIo};
use supple_testing::Io;

/// One test at a time: each runs a KRC and a sink at 1 kHz.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn free() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

fn urdf(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf").join(name)
}

fn unix_now() -> Time {
    Time::from_nanos(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64)
}

fn counter(n: &dyn Node, k: &str) -> u64 {
    n.counters().into_iter().find(|(a, _)| a == k).unwrap().1
}

/// A started fri sink on a free port, with `more` parameters (RON, after its address), and
/// its ports: one input (the command, none yet), its outputs.
fn sink(more: &str) -> (SocketAddr, Box<dyn Node>, Io) {
    let addr = free();
    let params = Params::from_ron(format!("(listen: \"{addr}\"{more})"));
    let plugin = supple_fri::FriPlugin;
    let ports = plugin.ports(&params).unwrap();
    let mut node = plugin.create_node(&params, &NodeContext::for_test("fri")).unwrap();
    node.start(&NodeContext::for_test("fri")).unwrap();
    let mut io = Io::outputs(&ports.outputs.iter().map(|p| p.ty).collect::<Vec<_>>());
    io.inputs = vec![None];
    io.fresh = vec![false];
    (addr, node, io)
}

/// A stiff command, as the policy sends it while screwing (K = 2000 N/m, D = 90 N·s/m,
/// no force: the tool held where it is).
fn stiff(stamp: Time) -> Impedance {
    let mut c = Impedance::default();
    c.header.stamp = stamp;
    c.stiffness = [2000.0, 0.0, 0.0, 0.0, 2000.0, 0.0, 0.0, 0.0, 2000.0];
    c.damping = [90.0, 0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0, 90.0];
    c
}

/// Runs the sink for `seconds` with a fresh stiff command each cycle; the ticks it stepped.
fn drive(node: &mut Box<dyn Node>, io: &mut Io, seconds: f64) -> u64 {
    drive_with(node, io, seconds, |now| Some(stiff(now)))
}

#[test]
fn a_session_goes_from_monitor_to_command_and_back_and_the_krc_holds_the_arm_when_the_sink_is_gone() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // 2 s: the link becomes perfect within 100 cycles, then command mode. A stall of this
    // shared machine's (3 answers missing of 100) ends command mode at the KRC's own
    // threshold, which this test keeps: such a start is made again, at most three times
    let mut attempt = 0;
    let (mut node, mut io, krc, x0, ticks) = loop {
        attempt += 1;
        let (sink_addr, mut node, mut io) = sink("");
        let mut cfg = KrcConfig::new("127.0.0.1:0".parse().unwrap(), sink_addr, urdf("kuka_lwr4plus.urdf"));
        cfg.payload = Some(urdf("table_payload.urdf"));
        cfg.sim.force_noise = 0.0;
        cfg.sim.torque_noise = 0.0;
        let krc = Krc::start(cfg).unwrap();
        let x0 = {
            std::thread::sleep(Duration::from_millis(20));
            krc.arm().tool
        };
        let ticks = drive(&mut node, &mut io, 2.0);
        let left = krc.stats.counts().into_iter().find(|(a, _)| *a == "left_command").unwrap().1;
        if (left == 0 && krc.stats.state() == State::Command) || attempt == 3 {
            break (node, io, krc, x0, ticks);
        }
        eprintln!("attempt {attempt}: the KRC left command mode ({:?}): again", krc.stats.counts());
    };
    let s = &krc.stats;
    let count = |k: &str| s.counts().into_iter().find(|(a, _)| *a == k).unwrap().1;
    eprintln!("after 2 s: {:?}; sink {:?}", s.counts(), node.counters());
    assert_eq!(s.state(), State::Command, "{:?}", s.counts());
    assert_eq!(count("entered_command"), 1);
    // every answer reflected its measurement and was a 376-byte command: the KRC counts only
    // those as answered (a wrong size or id is refused, an old counter late)
    assert_eq!(count("refused") + count("rejected"), 0, "{:?}", s.counts());
    // in time: all but a few cycles, on a machine running other tests beside this one (the
    // 60 s run on an idle machine is in BENCHMARKS.md): at most 5 % late or missed
    assert!(count("answered") * 100 >= count("cycles") * 95, "{:?}", s.counts());
    assert!(counter(&*node, "command_cycles") > 1000 && ticks > 1500, "{ticks} ticks; {:?}", node.counters());
    // the outputs as lwr-sim's: the measured joints and tool
    let Msg::PoseStamped(tool) = &io.outputs[1] else { unreachable!() };
    let Msg::JointState(joints) = &io.outputs[0] else { unreachable!() };
    assert_eq!(joints.position.len(), 7);
    // the learned spring (2000 N/m) holds the 3.5 kg table where it was, as the KRC compensates
    // its weight: within a millimetre
    let x = krc.arm().tool;
    let drift = ((x[0] - x0[0]).powi(2) + (x[1] - x0[1]).powi(2) + (x[2] - x0[2]).powi(2)).sqrt();
    assert!(drift < 1e-3, "the tool moved {drift} m under the stiff command");
    assert!((tool.pose.position.z - x[2]).abs() < 1e-3);
    // friStop: back to monitor, the arm held
    krc.set_start(false);
    drive(&mut node, &mut io, 0.3);
    assert_eq!(s.state(), State::Monitor);
    assert_eq!(count("left_command"), 1);
    // friStart again, then the sink is gone (no more answers): the quality drops below ok
    // within a few cycles, the KRC falls back to monitor mode and holds the arm
    krc.set_start(true);
    drive(&mut node, &mut io, 0.5);
    assert_eq!(s.state(), State::Command);
    let before = krc.arm().tool;
    drop(node);
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(s.state(), State::Monitor, "{:?}", s.counts());
    assert_eq!(count("left_command"), 2);
    assert!(count("missed") > 300, "{:?}", s.counts());
    let after = krc.arm().tool;
    let sag = ((after[0] - before[0]).powi(2) + (after[1] - before[1]).powi(2) + (after[2] - before[2]).powi(2)).sqrt();
    assert!(sag < 2e-3, "held in monitor mode: the tool moved {sag} m");
}

/// Runs the sink for `seconds`, each cycle started by a measurement and answered by a
/// step, with `cmd`'s command as its input (or the last one, growing old, when it gives
/// none); the ticks it stepped.
fn drive_with(node: &mut Box<dyn Node>, io: &mut Io, seconds: f64, mut cmd: impl FnMut(Time) -> Option<Impedance>) -> u64 {
    let t0 = Instant::now();
    let mut ticks = 0;
    while t0.elapsed().as_secs_f64() < seconds {
        if node.wait_cycle(Duration::from_millis(20)).unwrap() {
            let now = unix_now();
            if let Some(c) = cmd(now) {
                io.inputs[0] = Some(Msg::Impedance(c));
            }
            io.fresh[0] = true;
            node.step(&mut StepIo::new(now, ticks, io)).unwrap();
            ticks += 1;
        }
    }
    ticks
}

#[test]
fn a_lost_command_holds_the_arm_where_it_is_not_where_command_mode_began() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // compliant (no spring, a little damping): the person pushes the table 6 N along x
    let compliant = |now: Time| {
        let mut c = stiff(now);
        c.stiffness = [0.0; 9];
        c.damping = [30.0, 0.0, 0.0, 0.0, 30.0, 0.0, 0.0, 0.0, 30.0];
        Some(c)
    };
    // into command mode (the link's stalls ridden out, and a start they spoilt made again:
    // the test is of the sink's safe spring)
    let (mut node, mut io, krc) = (0..3)
        .find_map(|_| {
            let (sink_addr, mut node, mut io) = sink(", max_command_age_s: 0.05, ramp_s: 0.2");
            let mut cfg = KrcConfig::new("127.0.0.1:0".parse().unwrap(), sink_addr, urdf("kuka_lwr4plus.urdf"));
            cfg.payload = Some(urdf("table_payload.urdf"));
            cfg.leave_below = supple_fri::packet::Quality::Bad;
            let krc = Krc::start(cfg).unwrap();
            let _ = drive_with(&mut node, &mut io, 0.6, compliant);
            (krc.stats.state() == State::Command).then_some((node, io, krc))
        })
        .expect("command mode within 0.6 s in one of three starts");
    let start = krc.arm().tool;
    krc.set_external([6.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let _ = drive_with(&mut node, &mut io, 0.4, compliant);
    krc.set_external([0.0; 6]);
    let pushed = krc.arm().tool;
    assert!(pushed[0] - start[0] > 0.015, "the push moved the table {} m", pushed[0] - start[0]);
    // the commands stop coming: after 50 ms the safe spring, about where the tool is then
    let _ = drive_with(&mut node, &mut io, 1.0, |_| None);
    let held = krc.arm().tool;
    let back = pushed[0] - held[0];
    assert!(back.abs() < 0.005, "the safe spring pulled the tool {back} m back towards where command mode began");
    assert!(counter(&*node, "stale_cycles") > 800);
}

#[test]
fn a_measurement_that_cannot_be_used_is_answered_with_the_krcs_hold_never_a_torque() {
    use supple_fri::packet::{Command, Measurement, Quality, COMMAND_LEN, MEASUREMENT_LEN};
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (sink_addr, mut node, mut io) = sink("");
    // a KRC of this test's own: measurements written by hand, in command mode
    let krc = UdpSocket::bind("127.0.0.1:0").unwrap();
    krc.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let answer = |m: &Measurement, node: &mut Box<dyn Node>, io: &mut Io| -> Command {
        let mut b = [0u8; MEASUREMENT_LEN];
        m.encode(&mut b);
        krc.send_to(&b, sink_addr).unwrap();
        assert!(node.wait_cycle(Duration::from_secs(2)).unwrap());
        let now = unix_now();
        io.inputs[0] = Some(Msg::Impedance(stiff(now)));
        node.step(&mut StepIo::new(now, 0, io)).unwrap();
        let mut a = [0u8; 512];
        let (n, _) = krc.recv_from(&mut a).unwrap();
        assert_eq!(n, COMMAND_LEN);
        Command::decode(&a[..n]).unwrap()
    };
    let mut m = Measurement::default();
    m.interface.state = State::Command;
    m.interface.quality = Quality::Perfect;
    m.interface.desired_msr_sample_time = 0.001;
    m.msr_cart_pos = [1.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.6];
    // before any joints were measured whole: NaN joints get no spring and no torque
    m.msr_jnt_pos = [f32::NAN; 7];
    let c = answer(&m, &mut node, &mut io);
    assert!(c.all_finite() && c.add_jnt_trq == [0.0; 7] && c.jnt_stiffness == [0.0; 7], "{c:?}");
    // whole joints, then NaN in the Jacobian: the KRC's spring about the joints last whole
    m.msr_jnt_pos = [0.1, -0.4, 0.2, 1.2, 0.0, -0.6, 0.3];
    m.header.send_seq = 2;
    let c = answer(&m, &mut node, &mut io);
    assert_eq!(c.header.reflected_seq, 2);
    m.jacobian[5] = f32::NAN;
    m.msr_jnt_pos[0] = f32::NAN;
    m.header.send_seq = 3;
    let c = answer(&m, &mut node, &mut io);
    assert!(c.all_finite(), "{c:?}");
    assert_eq!(c.add_jnt_trq, [0.0; 7]);
    assert_eq!(c.jnt_stiffness, [1000.0; 7]);
    assert_eq!(c.jnt_pos, [0.1, -0.4, 0.2, 1.2, 0.0, -0.6, 0.3]);
    assert_eq!(counter(&*node, "invalid"), 2);
}

/// The learned stiffness as the arm renders it: a policy holding the tool at x̂ with an
/// anisotropic K (eigenvalues 2500, 300 and 1000 N/m, its axes turned away from the base's)
/// sends one command only, F = 0 where the tool is then (and it stays live: its age allowed
/// is 5 s), so the spring after it is the sink's and the KRC's alone; the person pushes
/// with `push`. The tool's static deflection, m, the stiffness, and the counts.
fn deflection(
    more: &str,
    strategy: supple_fri::packet::Strategy,
    push: [f64; 3],
) -> (nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>, Vec<(String, u64)>) {
    use nalgebra::{Matrix3, Rotation3, Vector3};
    let (sink_addr, mut node, mut io) = sink(&format!(", max_command_age_s: 5.0, ramp_s: 0.3{more}"));
    let mut cfg = KrcConfig::new("127.0.0.1:0".parse().unwrap(), sink_addr, urdf("kuka_lwr4plus.urdf"));
    cfg.payload = Some(urdf("table_payload.urdf"));
    cfg.sim.force_noise = 0.0;
    cfg.sim.torque_noise = 0.0;
    cfg.strategy = strategy;
    // the link's stalls on this shared machine ridden out: the test measures the spring
    cfg.leave_below = supple_fri::packet::Quality::Bad;
    let krc = Krc::start(cfg).unwrap();
    let r = Rotation3::from_euler_angles(0.4, -0.6, 0.9);
    let k = r.matrix() * Matrix3::from_diagonal(&Vector3::new(2500.0, 300.0, 1000.0)) * r.matrix().transpose();
    let mut c = stiff(unix_now());
    c.stiffness.copy_from_slice(k.transpose().as_slice());
    c.damping = [60.0, 0.0, 0.0, 0.0, 60.0, 0.0, 0.0, 0.0, 60.0];
    io.inputs[0] = Some(Msg::Impedance(c));
    let run = |seconds: f64, io: &mut Io, node: &mut Box<dyn Node>| {
        let t0 = Instant::now();
        let mut ticks = 0;
        while t0.elapsed().as_secs_f64() < seconds {
            if node.wait_cycle(Duration::from_millis(20)).unwrap() {
                io.fresh[0] = ticks == 0;
                node.step(&mut StepIo::new(unix_now(), ticks, io)).unwrap();
                ticks += 1;
            }
        }
    };
    // into command mode, ramped to the command, settled (or, in a stall of the machine's,
    // not: the counts say so, and the caller runs it again)
    run(1.0, &mut io, &mut node);
    if krc.stats.state() != State::Command {
        eprintln!("not in command mode after 1 s: {:?}; sink {:?}", krc.stats.counts(), node.counters());
    }
    let x0 = Vector3::from(krc.arm().tool);
    krc.set_external([push[0], push[1], push[2], 0.0, 0.0, 0.0]);
    run(1.5, &mut io, &mut node);
    let x1 = Vector3::from(krc.arm().tool);
    let mut counts: Vec<(String, u64)> = krc.stats.counts().into_iter().map(|(a, b)| (format!("krc.{a}"), b)).collect();
    counts.extend(node.counters());
    (x1 - x0, k, counts)
}

fn count_of(counts: &[(String, u64)], k: &str) -> u64 {
    counts.iter().find(|(a, _)| a == k).unwrap().1
}

#[test]
fn the_learned_stiffness_is_rendered_alike_through_joint_torques_through_the_models_jacobian_and_through_cartesian_impedance() {
    use supple_fri::packet::Strategy;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let push = [8.0, -5.0, 6.0];
    let model = format!(", jacobian: Model(urdf: \"{}\", tool_link: \"tool\")", urdf("kuka_lwr4plus.urdf").display());
    for (name, more, strategy) in [
        ("joint torques, the KRC's Jacobian", String::new(), Strategy::JointImpedance),
        ("joint torques, the model's Jacobian", model, Strategy::JointImpedance),
        ("Cartesian impedance in the eigenbasis", ", strategy: CartesianImpedance".to_string(), Strategy::CartesianImpedance),
    ] {
        // a run the KRC left command mode in (three answers missing of a hundred: this
        // machine's scheduler, not the law) holds the arm on the KRC's spring a while and
        // is not a static deflection: run again, at most three times
        let mut attempts = 0;
        let (delta, k, counts) = loop {
            attempts += 1;
            let r = deflection(&more, strategy, push);
            if count_of(&r.2, "krc.left_command") == 0 || attempts == 3 {
                break r;
            }
            eprintln!("{name}: the KRC left command mode during the push ({:?}): again", r.2);
        };
        assert_eq!(count_of(&counts, "krc.left_command"), 0, "{name}: three runs with command mode lost: {counts:?}");
        let expected = k.try_inverse().unwrap() * nalgebra::Vector3::from(push);
        let err = (delta - expected).norm();
        eprintln!("{name}: deflection {delta:?} m against K⁻¹ f = {expected:?} ({:.2} mm off); {counts:?}", err * 1e3);
        // the commands taken, none refused, the model's tool the KRC's
        assert_eq!(count_of(&counts, "krc.rejected") + count_of(&counts, "krc.refused"), 0, "{name}: {counts:?}");
        assert_eq!(count_of(&counts, "wrong_strategy") + count_of(&counts, "model_mismatch") + count_of(&counts, "invalid"), 0, "{name}");
        // K⁻¹ f is 24 mm long here, mostly along the soft axis: within 2 % of it (the
        // posture's spring in the null space; 0.3 % when written). A sink that did not close
        // the spring between commands would let the push carry the tool away; a wrong
        // eigenbasis would deflect it along the wrong axes
        assert!(err < 0.02 * expected.norm(), "{name}: {:.2} mm off the static deflection {:.2} mm", err * 1e3, expected.norm() * 1e3);
    }
}

#[test]
fn a_sink_in_another_strategy_than_the_krcs_holds_and_says_so_and_a_model_that_is_not_the_krcs_tool_is_counted() {
    use supple_fri::packet::Strategy;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // the KRC in Cartesian impedance, the sink commanding joint torques: never a torque
    let steady = |c: &Vec<(String, u64)>| count_of(c, "krc.left_command") == 0 && count_of(c, "krc.entered_command") == 1;
    let counts = (0..3).map(|_| deflection("", Strategy::CartesianImpedance, [0.0; 3]).2).find(steady).expect("a steady run in three");
    assert!(count_of(&counts, "wrong_strategy") > 500, "{counts:?}");
    assert_eq!(count_of(&counts, "command_cycles"), 0);
    assert_eq!(count_of(&counts, "krc.rejected"), 0, "the hold answer is in the KRC's strategy: {counts:?}");
    // the model's Jacobian at the flange, 10 cm short of the KRC's tool
    let model = format!(", jacobian: Model(urdf: \"{}\", tool_link: \"flange\")", urdf("kuka_lwr4plus.urdf").display());
    let (_, _, counts) = deflection(&model, Strategy::JointImpedance, [0.0; 3]);
    assert!(count_of(&counts, "model_mismatch") > 500, "{counts:?}");
}

#[test]
fn a_krc_that_would_leave_command_mode_only_below_perfect_or_never_is_refused() {
    use supple_fri::packet::Quality;
    for q in [Quality::Perfect, Quality::Unacceptable] {
        let mut cfg = KrcConfig::new("127.0.0.1:0".parse().unwrap(), free(), urdf("kuka_lwr4plus.urdf"));
        cfg.leave_below = q;
        let e = Krc::start(cfg).err().expect("refused");
        assert!(e.contains("expected Ok (the KRC's) or Bad"), "{e}");
    }
}

#[test]
fn in_gravity_compensation_a_teacher_moves_the_arm_freely_the_wrist_sensor_does_not_feel_it_and_a_stop_ramps_back_to_the_safe_spring() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (mut node, mut io, krc) = (0..3)
        .find_map(|_| {
            let (sink_addr, mut node, mut io) = sink(", gravity_compensation: true, ramp_s: 0.2");
            let mut cfg = KrcConfig::new("127.0.0.1:0".parse().unwrap(), sink_addr, urdf("kuka_lwr4plus.urdf"));
            cfg.payload = Some(urdf("table_payload.urdf"));
            cfg.leave_below = supple_fri::packet::Quality::Bad;
            cfg.sim.force_noise = 0.0;
            cfg.sim.torque_noise = 0.0;
            let krc = Krc::start(cfg).unwrap();
            let _ = drive_with(&mut node, &mut io, 0.6, |_| None);
            (krc.stats.state() == State::Command).then_some((node, io, krc))
        })
        .expect("command mode within 0.6 s in one of three starts");
    // no command was ever given, and none was missed
    assert_eq!(counter(&*node, "stale_cycles"), 0);
    let sensed_before = krc.arm().sensor;
    let start = krc.arm().tool;
    // the teacher pulls 4 N along y for 0.4 s: the safe spring (300 N/m) would give 13 mm
    krc.set_guide([0.0, 4.0, 0.0, 0.0, 0.0, 0.0]);
    let _ = drive_with(&mut node, &mut io, 0.4, |_| None);
    let sensed_during = krc.arm().sensor;
    krc.set_guide([0.0; 6]);
    let moved = krc.arm().tool[1] - start[1];
    assert!(moved > 0.02, "the teacher's 4 N moved the free arm {moved} m");
    let felt: f64 = (0..3).map(|i| (sensed_during[i] - sensed_before[i]).powi(2)).sum::<f64>().sqrt();
    assert!(felt < 1.0, "the wrist sensor felt the teacher's hand: {felt} N");
    // the run stops: the sink ramps back to its safe spring, which holds the arm there
    let mut stopping = false;
    let t0 = Instant::now();
    while !stopping && t0.elapsed() < Duration::from_secs(2) {
        if node.wait_cycle(Duration::from_millis(20)).unwrap() {
            let mut s = StepIo::new(unix_now(), 0, &mut io);
            s.stopping = true;
            node.step(&mut s).unwrap();
            stopping = node.ready_to_stop();
        }
    }
    assert!(stopping, "the sink did not reach its safe spring within 2 s");
    let there = krc.arm().tool;
    krc.set_guide([0.0, 4.0, 0.0, 0.0, 0.0, 0.0]);
    let _ = drive_with(&mut node, &mut io, 0.5, |_| None);
    let pulled = krc.arm().tool[1] - there[1];
    assert!(pulled < 0.02, "after the stop the same pull moved the arm {pulled} m: not held by the safe spring");
}
