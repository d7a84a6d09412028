//! The fri sink allocates nothing per cycle: a second of command mode against the simulated
//! KRC (whose own threads allocate as they like), waited for and stepped on this thread,
//! makes no allocation on it; in each strategy, and with the model's Jacobian.

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;
use supple_plugin_api::Counts;
use supple_testing::allocations_on_this_thread as mine;

use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use supple_fri::packet::{State, Strategy};
use supple_fri_sim::krc::{Krc, KrcConfig};
use supple_msgs::{Impedance, Msg, Time};
use supple_plugin_api::{NodeContext, Params, Plugin, StepIo};
use supple_testing::Io;

#[test]
fn a_cycle_of_the_sink_allocates_nothing() {
    let urdf = |n: &str| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf").join(n);
    let model = format!(", jacobian: Model(urdf: \"{}\")", urdf("kuka_lwr4plus.urdf").display());
    for (more, strategy) in [
        ("", Strategy::JointImpedance),
        (", strategy: CartesianImpedance", Strategy::CartesianImpedance),
        (&model, Strategy::JointImpedance),
    ] {
        // a second the KRC was not in command mode throughout (this machine's scheduler)
        // logs the mode change, and a log's first use registers its call site, once: run
        // again; the count is of a second in command mode
        let made = (0..5).find_map(|_| a_second_of_cycles(more, strategy));
        assert_eq!(made, Some(0), "allocations in a second of command mode ({more:?}; None: never a steady second in five)");
    }
}

/// The allocations on this thread in a second of command mode, if it was in command mode
/// throughout.
fn a_second_of_cycles(more: &str, strategy: Strategy) -> Option<usize> {
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let urdf = |n: &str| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf").join(n);
    let params = Params::from_ron(format!("(listen: \"{sink}\"{more})"));
    let plugin = supple_fri::FriPlugin;
    let ports = plugin.ports(&params).unwrap();
    let mut node = plugin.create_node(&params, &NodeContext::for_test("fri")).unwrap();
    node.start(&NodeContext::for_test("fri")).unwrap();
    let mut io = Io::outputs(&ports.outputs.iter().map(|p| p.ty).collect::<Vec<_>>());
    let cmd = Impedance {
        stiffness: [2000.0, 0.0, 0.0, 0.0, 2000.0, 0.0, 0.0, 0.0, 2000.0],
        damping: [90.0, 0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0, 90.0],
        activations: vec![0.2; 5],
        ..Default::default()
    };
    io.inputs = vec![Some(Msg::Impedance(cmd))];
    io.fresh = vec![true];
    let mut cfg = KrcConfig::new("127.0.0.1:0".parse().unwrap(), sink, urdf("kuka_lwr4plus.urdf"));
    cfg.payload = Some(urdf("table_payload.urdf"));
    cfg.strategy = strategy;
    // the link's stalls ridden out (the test counts allocations, not the link)
    cfg.leave_below = supple_fri::packet::Quality::Bad;
    let krc = Krc::start(cfg).unwrap();
    let mut tick = 0;
    let mut run = |seconds: f64, io: &mut Io| {
        let t0 = Instant::now();
        while t0.elapsed().as_secs_f64() < seconds {
            if node.wait_cycle(Duration::from_millis(20)).unwrap() {
                // the command's stamp kept fresh in place, as the runtime's slot is
                let now = Time::from_nanos(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64);
                if let Some(Msg::Impedance(c)) = io.inputs[0].as_mut() {
                    c.header.stamp = now;
                }
                node.step(&mut StepIo::new(now, tick, io)).unwrap();
                tick += 1;
            }
        }
    };
    // into command mode, every output written once
    run(0.6, &mut io);
    if krc.stats.state() != State::Command {
        eprintln!("{more:?}: not in command mode after 0.6 s: {:?}", krc.stats.counts());
        return None;
    }
    let before = mine();
    run(1.0, &mut io);
    let made = mine() - before;
    eprintln!("{more:?}: {made} allocations; KRC {:?}", krc.stats.counts());
    assert_eq!(node.counters().into_iter().find(|(k, _)| k == "wrong_strategy").unwrap().1, 0);
    let count = |k: &str| krc.stats.counts().into_iter().find(|(a, _)| *a == k).unwrap().1;
    (count("left_command") == 0 && count("entered_command") == 1).then_some(made)
}
