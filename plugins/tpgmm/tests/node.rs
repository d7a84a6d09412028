//! The `tpgmm-policy` node: ports from its parameters, a bad model refused when made,
//! stale inputs ramping to the safe stiffness.

mod common;
use common::*;
use supple_msgs::{Impedance, Msg, PoseStamped, Time, WrenchStamped};
use supple_plugin_api::{NodeContext, Params, Plugin, StepIo, StepIoBackend};
use supple_tpgmm::{fit, FitOptions, StiffnessSet};

struct Io {
    inputs: Vec<Option<Msg>>,
    out: Msg,
}

impl StepIoBackend for Io {
    fn input(&self, port: usize) -> Option<&Msg> {
        self.inputs.get(port).and_then(|m| m.as_ref())
    }
    fn input_fresh(&self, _: usize) -> bool {
        true
    }
    fn output(&mut self, _: usize) -> Option<&mut Msg> {
        Some(&mut self.out)
    }
}

fn model_file(dir: &std::path::Path) -> std::path::PathBuf {
    let (data, _) = sample(9, 2, 3, 3, 100, 4);
    let mut m = fit(&data, &FitOptions { components: 3, max_iter: 20, ..Default::default() }, |_, _| {}).unwrap().model;
    m.frame_names = vec!["base".into(), "leg".into()];
    m.stiffness =
        Some(StiffnessSet { estimator: "t".into(), matrices: vec![[800.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0, 0.0, 800.0]; 3], made_by: None });
    let path = dir.join("model.ron");
    m.save(&path).unwrap();
    path
}

fn pose_at(t: Time, x: [f64; 3]) -> Msg {
    let mut p = PoseStamped::default();
    p.header.stamp = t;
    p.pose.position = supple_msgs::Point::from_array(x);
    Msg::PoseStamped(p)
}

#[test]
fn stale_inputs_ramp_to_the_safe_stiffness() {
    let dir = supple_testing::Scratch::new("node", "policy");
    let path = model_file(&dir);
    let params = Params::from_ron(format!(
        "(model: {:?}, frames: [(\"base\", Fixed), (\"leg\", Pose)], safe_stiffness: 150.0, max_age_s: 0.05, ramp_s: 0.1, k_max: 1000.0)",
        path.display().to_string()
    ));
    let plugin = supple_tpgmm::node::PolicyPlugin;
    let ports = plugin.ports(&params).unwrap();
    let names: Vec<&str> = ports.inputs.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["pose", "wrench", "frame_leg"]);
    let mut node = plugin.create_node(&params, &NodeContext::for_test("policy")).unwrap();
    let mut io = Io { inputs: vec![None, None, None], out: supple_msgs::MsgType::Impedance.default_msg() };
    let step = |node: &mut Box<dyn supple_plugin_api::Node>, io: &mut Io, ms: i64| -> Impedance {
        let now = Time::from_nanos(ms * 1_000_000);
        node.step(&mut StepIo::new(now, ms as u64, io)).unwrap();
        match &io.out {
            Msg::Impedance(i) => i.clone(),
            _ => unreachable!(),
        }
    };
    // nothing received yet: safe
    let c = step(&mut node, &mut io, 0);
    assert!(c.safe_mode);
    assert_eq!(c.stiffness[0], 150.0);
    // fresh inputs for 100 ms: the learned stiffness (800 N/m everywhere)
    for ms in 1..=100 {
        let t = Time::from_nanos(ms * 1_000_000);
        io.inputs[0] = Some(pose_at(t, [0.1, 0.2, 0.3]));
        let mut w = WrenchStamped::default();
        w.header.stamp = t;
        io.inputs[1] = Some(Msg::WrenchStamped(w));
        io.inputs[2] = Some(pose_at(t, [0.0, 0.1, 0.0]));
        let c = step(&mut node, &mut io, ms);
        assert!(!c.safe_mode, "fresh at {ms} ms");
        assert!((c.stiffness[0] - 800.0).abs() < 1e-6 && (c.stiffness[4] - 800.0).abs() < 1e-6);
        assert!(c.all_finite_check());
    }
    // the leg's marker is lost at 100 ms: still fresh until 150 ms, then a 100 ms ramp
    let mut ks = vec![];
    for ms in 101..=300 {
        let t = Time::from_nanos(ms * 1_000_000);
        io.inputs[0] = Some(pose_at(t, [0.1, 0.2, 0.3]));
        if let Some(Msg::WrenchStamped(w)) = io.inputs[1].as_mut() {
            w.header.stamp = t;
        }
        let c = step(&mut node, &mut io, ms);
        assert_eq!(c.safe_mode, ms > 150, "at {ms} ms");
        ks.push(c.stiffness[0]);
    }
    let at = |ms: usize| ks[ms - 101];
    assert!((at(151) - 800.0).abs() < 10.0, "the ramp starts at the last command: {}", at(151));
    assert!((at(201) - 475.0).abs() < 10.0, "halfway after 50 ms: {}", at(201));
    assert!((at(300) - 150.0).abs() < 1e-9, "safe after the ramp: {}", at(300));
    assert!(ks.windows(2).all(|w| w[1] <= w[0] + 1e-9), "monotone ramp");
}

trait Finite {
    fn all_finite_check(&self) -> bool;
}
impl Finite for Impedance {
    fn all_finite_check(&self) -> bool {
        use supple_msgs::Message;
        self.all_finite()
    }
}

#[test]
fn bad_models_are_refused_when_the_node_is_made() {
    let dir = supple_testing::Scratch::new("node", "bad");
    let plugin = supple_tpgmm::node::PolicyPlugin;
    let ctx = NodeContext::for_test("policy");
    let mk = |model: &str, frames: &str| Params::from_ron(format!("(model: {model:?}, frames: {frames})"));
    let e = plugin.create_node(&mk(&dir.join("none.ron").display().to_string(), "[(\"base\", Fixed)]"), &ctx).err().unwrap();
    assert!(e.message.contains("cannot read"), "{e}");
    std::fs::write(dir.join("corrupt.ron"), "(format_version: 1, dim: ").unwrap();
    let e = plugin.create_node(&mk(&dir.join("corrupt.ron").display().to_string(), "[(\"base\", Fixed)]"), &ctx).err().unwrap();
    assert!(e.message.contains("does not parse"), "{e}");
    let path = model_file(&dir).display().to_string();
    let e = plugin.create_node(&mk(&path, "[(\"base\", Fixed)]"), &ctx).err().unwrap();
    assert!(e.message.contains("the model has 2 frames"), "{e}");
    let e = plugin.create_node(&mk(&path, "[(\"base\", Fixed), (\"table\", Pose)]"), &ctx).err().unwrap();
    assert!(e.message.contains("frame 1 of the model is `leg`"), "{e}");
    assert!(plugin.ports(&Params::from_ron("(model: \"m.ron\", frames: [], k_min: 5.0)")).is_err());
    assert!(plugin.ports(&Params::from_ron("(model: \"m.ron\", frames: [(\"a\", Fixed)], k_min: 500.0, k_max: 100.0)")).is_err());
}
