//! The `lwr-sim` node does not trust a silent controller: a command older than
//! `max_command_age_s` is lost, the arm ramps to its safe stiffness about where it is and
//! holds there, and a fresh command brings the commanded behaviour back.

use supple_msgs::{Impedance, Msg, PoseStamped, Time, WrenchStamped};
use supple_plugin_api::{Node, NodeContext, Params, Plugin, StepIo, StepIoBackend};

/// Inputs cmd, external, guide; outputs joints, tool, wrench, truth.
struct Io {
    inputs: [Option<Msg>; 3],
    fresh: [bool; 3],
    outputs: Vec<Msg>,
}

impl StepIoBackend for Io {
    fn input(&self, port: usize) -> Option<&Msg> {
        self.inputs.get(port).and_then(|m| m.as_ref())
    }
    fn input_fresh(&self, port: usize) -> bool {
        self.fresh[port]
    }
    fn output(&mut self, port: usize) -> Option<&mut Msg> {
        self.outputs.get_mut(port)
    }
}

fn urdf() -> String {
    format!("{}/../../urdf/kuka_lwr4plus.urdf", env!("CARGO_MANIFEST_DIR"))
}

fn stiff(stamp: Time) -> Msg {
    let mut c = Impedance::default();
    c.header.stamp = stamp;
    c.stiffness = [3000.0, 0.0, 0.0, 0.0, 3000.0, 0.0, 0.0, 0.0, 3000.0];
    c.damping = [150.0, 0.0, 0.0, 0.0, 150.0, 0.0, 0.0, 0.0, 150.0];
    Msg::Impedance(c)
}

/// The arm with `params` (after its URDF) and a scene pushing 20 N along x at the tool.
fn arm_pushed(params: &str) -> (Box<dyn Node>, Io) {
    let params = Params::from_ron(format!("(urdf: {:?}, {params}, force_noise: 0.0, torque_noise: 0.0)", urdf()));
    let plugin = supple_lwr_sim::LwrSimPlugin;
    let ports = plugin.ports(&params).unwrap();
    let node = plugin.create_node(&params, &NodeContext::for_test("lwr")).unwrap();
    let mut push = WrenchStamped::default();
    push.wrench.force.x = 20.0;
    let io = Io {
        inputs: [None, Some(Msg::WrenchStamped(push)), None],
        fresh: [false, true, false],
        outputs: ports.outputs.iter().map(|p| p.ty.default_msg()).collect(),
    };
    (node, io)
}

/// The tool's position.
fn tool(io: &Io) -> [f64; 3] {
    match &io.outputs[1] {
        Msg::PoseStamped(PoseStamped { pose, .. }) => [pose.position.x, pose.position.y, pose.position.z],
        _ => unreachable!(),
    }
}

/// Step `ms` (ms of pipeline time), with a fresh stiff command if `command`; the scene
/// pushes on, its wrench fresh every step. Returns the tool's position.
fn step(node: &mut Box<dyn Node>, io: &mut Io, ms: i64, command: bool) -> [f64; 3] {
    let now = Time::from_nanos(ms * 1_000_000);
    if command {
        io.inputs[0] = Some(stiff(now));
    }
    io.fresh[0] = command;
    if let Some(Msg::WrenchStamped(w)) = io.inputs[1].as_mut() {
        w.header.stamp = now;
    }
    node.step(&mut StepIo::new(now, ms as u64, io)).unwrap();
    tool(io)
}

#[test]
fn a_command_older_than_its_age_is_lost_and_the_arm_holds_at_its_safe_stiffness() {
    // the spring pulls to where the tool began (Initial), so the push's deflection shows
    // the stiffness acting: 20 N against 3000 N/m is 6.7 mm, against the safe 200 N/m 10 cm
    let (mut node, mut io) =
        arm_pushed("setpoint: Initial, max_command_age_s: 0.05, stop_ramp_s: 0.2, safe_stiffness: 200.0, safe_damping: 60.0");
    let start = step(&mut node, &mut io, 0, true);
    // fresh stiff commands for 1.5 s: the arm settles about 6.7 mm along the push
    for ms in 1..1500 {
        step(&mut node, &mut io, ms, true);
    }
    let held = tool(&io);
    let stiff_deflection = held[0] - start[0];
    assert!((0.004..0.010).contains(&stiff_deflection), "deflection under the stiff command {stiff_deflection}");
    // the controller falls silent: the command ages; within its age (50 ms) the arm holds
    for ms in 1500..1540 {
        step(&mut node, &mut io, ms, false);
    }
    assert!((tool(&io)[0] - held[0]).abs() < 0.001, "moved {} m before the command was lost", tool(&io)[0] - held[0]);
    // lost: ramp (0.2 s) to 200 N/m about where the tool was, then hold: the push moves it
    // about 20/200 − 20/3000 ≈ 9 cm further, and the payload-free arm does not sink
    for ms in 1540..5000 {
        step(&mut node, &mut io, ms, false);
    }
    let safe = tool(&io);
    let moved = safe[0] - held[0];
    assert!((0.06..0.12).contains(&moved), "moved {moved} m along the push at the safe stiffness");
    assert!((safe[2] - held[2]).abs() < 0.01, "sank {} m", held[2] - safe[2]);
    let counters = node.counters();
    assert!(counters.contains(&("commands_lost".to_string(), 1)), "{counters:?}");
    // the controller is back: its spring pulls the tool back to the stiff deflection
    for ms in 5000..7000 {
        step(&mut node, &mut io, ms, true);
    }
    let back = tool(&io)[0] - start[0];
    assert!((back - stiff_deflection).abs() < 0.002, "deflection {back} after the commands returned, {stiff_deflection} before");
}

#[test]
fn a_command_age_that_is_not_positive_is_refused() {
    let plugin = supple_lwr_sim::LwrSimPlugin;
    for bad in ["0.0", "-1.0", "inf"] {
        let e = plugin.ports(&Params::from_ron(format!("(urdf: {:?}, max_command_age_s: {bad})", urdf()))).unwrap_err();
        assert!(e.to_string().contains("max_command_age_s"), "{e}");
    }
}

/// `before_command: SafeSpring`: until its first command the arm holds its safe spring
/// about where it starts (20 N against 200 N/m: 10 cm), where `Float` lets the push carry
/// it off; the first command's spring takes over.
#[test]
fn before_its_first_command_the_arm_holds_its_safe_spring_or_floats() {
    let moved_by_push = |before: &str| {
        let (mut node, mut io) =
            arm_pushed(&format!("setpoint: Initial, before_command: {before}, safe_stiffness: 200.0, safe_damping: 60.0"));
        let start = step(&mut node, &mut io, 0, false)[0];
        for ms in 1..3000 {
            step(&mut node, &mut io, ms, false);
        }
        let before_cmd = step(&mut node, &mut io, 3000, false)[0] - start;
        for ms in 3001..5000 {
            step(&mut node, &mut io, ms, true);
        }
        (before_cmd, step(&mut node, &mut io, 5000, true)[0] - start)
    };
    let (held, commanded) = moved_by_push("SafeSpring");
    assert!((0.08..0.12).contains(&held), "moved {held} m on the safe spring before any command");
    assert!((0.004..0.010).contains(&commanded), "deflection {commanded} m under the first commands");
    let (floated, _) = moved_by_push("Float");
    assert!(floated > 0.2, "floating, the push moved the arm {floated} m only");
}
