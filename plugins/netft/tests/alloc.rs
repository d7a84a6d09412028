//! The netft source allocates nothing per step: 2 s of a 7 kHz stream from the simulated
//! sensor, stepped at 1 kHz on this thread, make no allocation on it, with either hand-on.

use std::alloc::{GlobalAlloc, Layout, System};

struct Counting;
thread_local! {
    // counted per thread: the simulator's threads (which encode with allocations) and the
    // tests beside this one do not add to it
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}
fn count() {
    let _ = MINE.try_with(|c| c.set(c.get() + 1));
}
fn mine() -> usize {
    MINE.with(|c| c.get())
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;

use std::time::Duration;
use supple_msgs::{Msg, Time, WrenchStamped};
use supple_netft::simulator::{builtin_signal, Drive, SimConfig, Simulator};
use supple_plugin_api::{NodeContext, Params, Plugin, StepIo, StepIoBackend};

struct Io(Vec<Msg>);
impl StepIoBackend for Io {
    fn input(&self, _: usize) -> Option<&Msg> {
        None
    }
    fn input_fresh(&self, _: usize) -> bool {
        false
    }
    fn output(&mut self, port: usize) -> Option<&mut Msg> {
        self.0.get_mut(port)
    }
}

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
        let mut io = Io(vec![Msg::WrenchStamped(WrenchStamped::default())]);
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
