//! The netft source allocates nothing per step: 2 s of a 7 kHz stream from the simulated
//! sensor, stepped at 1 kHz on this thread, make no allocation on it, with either hand-on.

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;
use supple_testing::allocations_on_this_thread as mine;

use std::time::Duration;
use supple_msgs::{MsgType, Time};
use supple_netft::simulator::{builtin_signal, Drive, SimConfig, Simulator};
use supple_plugin_api::{NodeContext, Params, Plugin, StepIo};
use supple_testing::Io;

#[test]
fn stepping_the_source_allocates_nothing() {
    for hand_on in ["Latest", "Mean"] {
        let sim = Simulator::start(SimConfig::new("127.0.0.1:0".parse().unwrap()), Drive::Signal(Box::new(builtin_signal))).unwrap();
        let p = Params::from_ron(format!(
            "(sensor: \"{}\", counts_per_force: 1e6, counts_per_torque: 1e6, hand_on: {hand_on})",
            sim.local_addr()
        ));
        let mut node = supple_netft::NetFtPlugin.create_node(&p, &NodeContext::for_test("ft")).unwrap();
        node.start(&NodeContext::for_test("ft")).unwrap();
        let mut io = Io::outputs(&[MsgType::WrenchStamped]);
        let mut step = |tick: u64| {
            node.step(&mut StepIo::new(Time::from_nanos(tick as i64 * 1_000_000), tick, &mut io)).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        };
        for t in 0..300 {
            step(t);
        }
        let before = mine();
        for t in 300..2300 {
            step(t);
        }
        let made = mine() - before;
        let records = node.counters().into_iter().find(|(k, _)| k == "records").unwrap().1;
        assert!(records > 5000, "{records} records");
        assert_eq!(made, 0, "{hand_on}: {made} allocations in 2000 steps");
    }
}
