//! What the optitrack tests share: a step harness for a source node, and the captures.

#![allow(dead_code)]

use std::path::PathBuf;
use std::time::{Duration, Instant};
use supple_msgs::{Msg, PoseStamped, Time};
use supple_plugin_api::{Node, NodeContext, NodeError, Params, Plugin, StepIo};

pub use supple_testing::Io;

/// An optitrack source made from `params` and started.
pub fn source(params: &str) -> (Box<dyn Node>, Io) {
    let p = Params::from_ron(params.to_string());
    let plugin = supple_optitrack::OptiTrackPlugin;
    let ports = plugin.ports(&p).unwrap_or_else(|e| panic!("{params}: {e}"));
    let mut n = plugin.create_node(&p, &NodeContext::for_test("mocap")).unwrap();
    n.start(&NodeContext::for_test("mocap")).unwrap();
    let io = Io::outputs(&ports.outputs.iter().map(|p| p.ty).collect::<Vec<_>>());
    (n, io)
}

/// The Unix time now, as the wall clock's StepIo::now would be.
pub fn now() -> Time {
    Time::from_nanos(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64)
}

/// Steps every millisecond for up to `bound` until output `port` is written and `until`
/// holds of it; returns it with the tick's time.
pub fn step_until(
    node: &mut Box<dyn Node>,
    io: &mut Io,
    port: usize,
    bound: Duration,
    mut until: impl FnMut(&PoseStamped) -> bool,
) -> Result<Option<(PoseStamped, Time)>, NodeError> {
    let t0 = Instant::now();
    let mut tick = 0u64;
    while t0.elapsed() < bound {
        io.clear_written();
        let t = now();
        node.step(&mut StepIo::new(t, tick, io))?;
        tick += 1;
        if io.written[port] {
            let Msg::PoseStamped(p) = &io.outputs[port] else { unreachable!() };
            if until(p) {
                return Ok(Some((p.clone(), t)));
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(None)
}

pub fn counter(node: &dyn Node, name: &str) -> u64 {
    node.counters().into_iter().find(|(k, _)| k == name).map(|(_, v)| v).unwrap_or_else(|| panic!("no counter {name}"))
}

/// The folder of the Motive 2.1 captures, or `None` (with a message) where it is absent.
pub fn captures() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/natnet-motive21");
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("skipped: {} is absent (the Motive captures live in shared/data)", d.display());
        None
    }
}

pub fn capture(name: &str) -> Vec<u8> {
    std::fs::read(captures().unwrap().join(name)).unwrap()
}
