//! `scene-view`: what the robot is doing, as Foxglove's 3-D scene, every step it runs.
//!
//! A processor that turns the pipeline's messages into `foxglove_msgs/msg/SceneUpdate`
//! and `foxglove_msgs/msg/FrameTransforms` ([`supple_msgs::scene`]), so that the scene is
//! a port like any other: recorded to MCAP, served live by `supple run --live`, sent
//! between hosts. What it draws, all in the arm's base frame:
//!
//! - **the arm**: every URDF link's frame posed from the joint states by `supple-robot`'s
//!   forward kinematics (the `tf` output: base → link), and a cylinder from each link's
//!   origin to the next one's, with a sphere at each joint;
//! - **the commanded stiffness** K of `cmd` as an ellipsoid at the tool: its axes are K's
//!   eigenvectors and its radius along eigenvector i is `stiffness_scale` × λ_i (by
//!   default 5·10⁻⁵ m per N/m: 1000 N/m is a 5 cm radius, 4000 N/m 20 cm), gold with a
//!   black outline of its three principal sections (grey in safe mode), a colour no
//!   component has, so it is never taken for a Gaussian;
//! - **the forces**: the commanded force F of `cmd` and the person's force (`person`) as
//!   arrows from the tool, `force_scale` m per N (by default 5 mm per N);
//! - **the model's Gaussians**: with a `model`, each component's position part of the
//!   product of Eq. (1) for the current frames, N(µ̂_i, Σ̂_i), as a translucent ellipsoid
//!   of `sigmas` standard deviations (2 by default) in its component's colour, opacity
//!   0.2 + 0.5 h_i, so an inactive one stays visible and the one that takes over stands out;
//! - **the task**: with a `table`, the table top (a box in the tool frame) and its
//!   threads; the `leg` (its motion capture) as a cylinder.
//!
//! A step allocates nothing once the first scene is made: the output slots are written
//! in place. It costs a forward kinematics, one 3×3 eigendecomposition per ellipsoid and
//! one Gaussian product; run it at a viewer's rate (`rate_hz: 50` on the node) rather
//! than the control rate.
#![deny(missing_docs)]

pub mod snapshot;

use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use serde::Deserialize;
use supple_msgs::scene::{ArrowPrimitive, Color, CylinderPrimitive, LinePrimitive, ShapePrimitive};
use supple_msgs::{
    FrameTransforms, Impedance, JointState, MsgType, Point, Pose, PoseStamped, Quaternion, SceneUpdate, Time, WrenchStamped,
};
use supple_plugin_api::*;
use supple_robot::Robot;
use supple_tpgmm::gauss::{kernel_for, StepKernel};
use supple_tpgmm::TpGmm;

/// Hands this crate's plugin (`scene-view`) to a registry.
pub fn register(mut add: impl FnMut(Box<dyn Plugin>)) {
    add(Box::new(SceneViewPlugin));
}

/// Where a model's frame comes from: `tpgmm-policy`'s `frames`, read alike.
pub use supple_tpgmm::node::FrameSource;

/// The table top, in the tool frame (the arm holds it there).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Its full extent, m.
    pub size: [f64; 3],
    /// Its centre in the tool frame, m.
    #[serde(default)]
    pub offset: [f64; 3],
    /// The threads the legs screw into, in the tool frame, m.
    #[serde(default)]
    pub threads: Vec<[f64; 3]>,
}

#[supple_plugin_api::params]
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// the arm's URDF, relative to the pipeline file
    urdf: String,
    /// a payload URDF attached at the tool (drawn as the arm's last link)
    #[param(default)]
    payload: Option<String>,
    /// where the stiffness and forces are drawn (None: the URDF's last link)
    #[param(default)]
    tool_link: Option<String>,
    /// a TP-GMM model file: its Gaussians are drawn for the current frames
    #[param(default)]
    model: Option<String>,
    /// the model's frames in order; Pose frames get an input `frame_<name>`
    #[param(default, ty = "[(String, Fixed | Pose)]")]
    frames: Vec<(String, FrameSource)>,
    /// the stiffness ellipsoid's radius per N/m of eigenvalue, m
    #[param(default = DEFAULT_STIFFNESS_SCALE)]
    stiffness_scale: f64,
    /// arrow length per N, m
    #[param(default = 0.005)]
    force_scale: f64,
    /// the Gaussians' ellipsoids, in standard deviations
    #[param(default = 2.0)]
    sigmas: f64,
    /// the links' cylinders, m
    #[param(default = 0.1)]
    link_diameter: f64,
    /// the table top in the tool frame, m
    #[param(default, ty = "Option<(size: (f64, f64, f64), offset: (f64, f64, f64), threads: [(f64, f64, f64)])>")]
    table: Option<TableSpec>,
    /// the leg's cylinder, m
    #[param(default = 0.4)]
    leg_length: f64,
}

/// The stiffness ellipsoid's radius per N/m of eigenvalue, m (the README's legend).
pub const DEFAULT_STIFFNESS_SCALE: f64 = 5e-5;

/// Component colours (Tableau 10), by component index.
pub const PALETTE: [[f64; 3]; 10] = [
    [0.122, 0.467, 0.706],
    [1.0, 0.498, 0.055],
    [0.173, 0.627, 0.173],
    [0.839, 0.153, 0.157],
    [0.580, 0.404, 0.741],
    [0.549, 0.337, 0.294],
    [0.890, 0.467, 0.761],
    [0.498, 0.498, 0.498],
    [0.737, 0.741, 0.133],
    [0.090, 0.745, 0.812],
];

/// The colour of component `i`, with opacity `a`.
pub fn component_color(i: usize, a: f64) -> Color {
    let [r, g, b] = PALETTE[i % PALETTE.len()];
    Color::rgba(r, g, b, a)
}

fn parse(params: &supple_plugin_api::Params) -> Result<Params, ParamError> {
    let p: Params = params.parse()?;
    for (name, v) in [
        ("stiffness_scale", p.stiffness_scale),
        ("force_scale", p.force_scale),
        ("sigmas", p.sigmas),
        ("link_diameter", p.link_diameter),
        ("leg_length", p.leg_length),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ParamError::new(format!("{name} is {v}; expected a finite number above 0")));
        }
    }
    if p.frames.iter().filter(|f| f.1 == FrameSource::Pose).count() > MAX_MOVING {
        return Err(ParamError::new(format!("more than {MAX_MOVING} Pose frames; expected at most {MAX_MOVING}")));
    }
    if p.model.is_none() && !p.frames.is_empty() {
        return Err(ParamError::new("frames are named but there is no model; expected `model: Some(\"model.ron\")` with them"));
    }
    if p.model.is_some() && p.frames.is_empty() {
        return Err(ParamError::new("a model needs its frames; expected `frames: [(name, Fixed | Pose), ...]` in the model's order"));
    }
    if let Some(t) = &p.table {
        if !t.size.iter().chain(&t.offset).chain(t.threads.iter().flatten()).all(|v| v.is_finite()) || t.size.iter().any(|&s| s <= 0.0) {
            return Err(ParamError::new("table: expected a size above 0 and finite offset and threads, m"));
        }
    }
    Ok(p)
}

/// The most moving (Pose) frames a model drawn here can have.
const MAX_MOVING: usize = 8;

/// The `scene-view` plugin.
pub struct SceneViewPlugin;

// The fixed ports; then an input `frame_<name>` per Pose frame.
supple_plugin_api::ports! {
    inputs {
        joints: JointState => "the arm's joint positions, in the URDF's joint order";
        cmd: Impedance, optional => "the commanded stiffness, force and activations";
        person: WrenchStamped, optional => "the person's wrench at the tool, base frame";
        leg: PoseStamped, optional => "the leg's pose (its middle, z along it), base frame";
    }
    outputs {
        scene: SceneUpdate => "the arm, stiffness, forces, Gaussians and task (Foxglove 3-D)";
        tf: FrameTransforms => "base → every link of the arm";
    }
}

impl Plugin for SceneViewPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "scene-view".into(),
            role: Role::Processor,
            doc: "the arm, its commanded stiffness, the forces and the model's Gaussians as a Foxglove 3-D scene (SceneUpdate, FrameTransforms)".into(),
            params: Params::specs(),
        }
    }
    fn ports(&self, params: &supple_plugin_api::Params) -> Result<Ports, ParamError> {
        let p = parse(params)?;
        let mut ports = declared_ports();
        for (name, src) in &p.frames {
            if *src == FrameSource::Pose {
                ports.inputs.push(Port::optional(&format!("frame_{name}"), MsgType::PoseStamped, "pose of a moving model frame"));
            }
        }
        Ok(ports)
    }
    fn create_node(&self, params: &supple_plugin_api::Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        let urdf = ctx.resolve(&p.urdf);
        let mut robot = Robot::from_urdf(&urdf).map_err(|e| NodeError::new(e.to_string()))?;
        if let Some(payload) = &p.payload {
            let last = robot.bodies().last().map(|b| b.link.clone()).ok_or("the URDF has no moving link")?;
            robot.attach_payload_urdf(&last, &ctx.resolve(payload)).map_err(|e| NodeError::new(e.to_string()))?;
        }
        let model = match &p.model {
            Some(m) => {
                // the same model as the policy's: say how to set both, or to draw none
                let model = TpGmm::load(&ctx.resolve(m)).map_err(|e| {
                    NodeError::new(format!(
                        "{e} (scene-view draws the model's Gaussians: give it the policy's model, `--set '{}.model=Some(\"…\")'`, or `{}.model=None`)",
                        ctx.name, ctx.name
                    ))
                })?;
                check_model(&model, &p.frames)?;
                Some(model)
            }
            None => None,
        };
        SceneView::new(robot, model, p).map(|v| Box::new(v) as Box<dyn Node>)
    }
}

fn check_model(model: &TpGmm, frames: &[(String, FrameSource)]) -> Result<(), NodeError> {
    if model.position.len() != 3 {
        return Err(NodeError::new(format!("the model's position variables are {:?}; expected three (x, y, z)", model.position)));
    }
    model.check_frame_names(frames.iter().map(|f| f.0.as_str())).map_err(NodeError::new)?;
    Ok(())
}

/// The model's Gaussians under the current frames (Eq. 1).
struct Gaussians {
    kernel: Box<dyn StepKernel>,
    dim: usize,
    position: [usize; 3],
    moving: Vec<bool>,
    xi: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
}

/// The node (public for the benchmark and the tests: [`SceneView::from_parts`]).
pub struct SceneView {
    robot: Robot,
    p: Params,
    tool: usize,
    gaussians: Option<Gaussians>,
    q: Vec<f64>,
}

// entity order in the scene
const E_ARM: usize = 0;
const E_STIFFNESS: usize = 1;
const E_FORCES: usize = 2;
const E_GAUSSIANS: usize = 3;
const E_TASK: usize = 4;
const ENTITIES: [&str; 5] = ["arm", "stiffness", "forces", "gaussians", "task"];

impl SceneView {
    fn new(robot: Robot, model: Option<TpGmm>, p: Params) -> Result<Self, NodeError> {
        let tool = match &p.tool_link {
            Some(l) => robot.frame_index(l).map_err(|e| NodeError::new(e.to_string()))?,
            None => robot.frames().len() - 1,
        };
        let gaussians = match model {
            Some(m) => {
                let kernel = kernel_for(&m).map_err(NodeError::new)?;
                let (d, pp) = (m.dim, m.frames);
                let mut a = vec![0.0; pp * d * d];
                for j in 0..pp {
                    for r in 0..d {
                        a[j * d * d + r * d + r] = 1.0;
                    }
                }
                Some(Gaussians {
                    kernel,
                    dim: d,
                    position: [m.position[0], m.position[1], m.position[2]],
                    moving: p.frames.iter().map(|f| f.1 == FrameSource::Pose).collect(),
                    xi: vec![0.0; d],
                    a,
                    b: vec![0.0; pp * d],
                })
            }
            None => None,
        };
        let q = vec![0.0; robot.dof()];
        Ok(SceneView { robot, p, tool, gaussians, q })
    }

    /// A view of `robot` (and `model`) from the same parameters a pipeline gives, for
    /// tests and benchmarks outside a pipeline.
    pub fn from_parts(robot: Robot, model: Option<TpGmm>, params: &supple_plugin_api::Params) -> Result<Self, NodeError> {
        let p = parse(params)?;
        if let Some(m) = &model {
            check_model(m, &p.frames)?;
        }
        SceneView::new(robot, model, p)
    }
}

/// What one scene is drawn from (the node's inputs).
#[derive(Clone, Copy)]
pub struct SceneInputs<'a> {
    /// The joint positions, in the URDF's joint order.
    pub joints: &'a JointState,
    /// The commanded stiffness, force and activations.
    pub cmd: Option<&'a Impedance>,
    /// The person's wrench at the tool, base frame.
    pub person: Option<&'a WrenchStamped>,
    /// The leg's pose.
    pub leg: Option<&'a PoseStamped>,
    /// The Pose frames' poses, in the model's order.
    pub frames: &'a [Option<&'a PoseStamped>],
}

fn pose_of(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose { position: Point { x: t.x, y: t.y, z: t.z }, orientation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w } }
}

/// An ellipsoid for a symmetric 3×3 matrix `m` centred at `at`: its axes are `m`'s
/// eigenvectors (a proper rotation), its radius along eigenvector i is `radius(λ_i)`.
pub fn ellipsoid(m: &Matrix3<f64>, at: Vector3<f64>, radius: impl Fn(f64) -> f64, color: Color) -> ShapePrimitive {
    let (v, lambda) = supple_stiffness::eigenbasis(m);
    let d = |i: usize| {
        let r = radius(lambda[i]);
        if r.is_finite() {
            2.0 * r
        } else {
            0.0
        }
    };
    ShapePrimitive {
        pose: pose_of(&Isometry3::from_parts(at.into(), UnitQuaternion::from_rotation_matrix(&v))),
        size: supple_msgs::Vector3 { x: d(0), y: d(1), z: d(2) },
        color,
    }
}

/// The commanded stiffness ellipsoid's fill: gold, a colour no component has.
pub const STIFFNESS_FILL: Color = Color { r: 1.0, g: 0.84, b: 0.0, a: 0.45 };
/// Its outline (three principal sections).
pub const STIFFNESS_EDGE: Color = Color { r: 0.0, g: 0.0, b: 0.0, a: 1.0 };
/// The ellipsoid's fill in safe mode (the safe spring commanded).
pub const SAFE_FILL: Color = Color { r: 0.6, g: 0.6, b: 0.6, a: 0.45 };
/// Its outline in safe mode.
pub const SAFE_EDGE: Color = Color { r: 0.35, g: 0.35, b: 0.35, a: 1.0 };
/// Points on each outline loop.
const OUTLINE_POINTS: usize = 48;

/// A Gaussian's opacity at activation `h`: 0.2 at h = 0, so an inactive component stays
/// visible, up to 0.7 when it carries the motion alone.
pub fn gaussian_alpha(h: f64) -> f64 {
    0.2 + 0.5 * h.clamp(0.0, 1.0)
}

/// The three principal sections of the ellipsoid `e` as line loops of colour `edge`, in
/// its own pose, written over the three `lines` (their points reused: nothing allocated
/// after the first scene).
fn outline(e: &ShapePrimitive, edge: Color, lines: &mut [LinePrimitive]) {
    let r = [0.5 * e.size.x, 0.5 * e.size.y, 0.5 * e.size.z];
    for (plane, l) in lines.iter_mut().enumerate() {
        let (a, b) = [(0, 1), (1, 2), (2, 0)][plane];
        l.kind = 1; // LINE_LOOP
        l.pose = e.pose;
        l.thickness = 2.0;
        l.scale_invariant = true;
        l.color = edge;
        fit(&mut l.points, OUTLINE_POINTS);
        for (n, p) in l.points.iter_mut().enumerate() {
            let t = std::f64::consts::TAU * n as f64 / OUTLINE_POINTS as f64;
            let mut q = [0.0; 3];
            (q[a], q[b]) = (r[a] * t.cos(), r[b] * t.sin());
            *p = supple_msgs::Point { x: q[0], y: q[1], z: q[2] };
        }
    }
}

/// An arrow from `from` along `v`, `scale` m per unit of `v` (none below 1 mm).
fn arrow(from: Vector3<f64>, v: Vector3<f64>, scale: f64, color: Color, out: &mut ArrowPrimitive) -> bool {
    let len = v.norm() * scale;
    if !(len > 1e-3) {
        return false;
    }
    let rot = UnitQuaternion::rotation_between(&Vector3::x(), &v)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI));
    let head = (0.25 * len).min(0.05);
    *out = ArrowPrimitive {
        pose: pose_of(&Isometry3::from_parts(from.into(), rot)),
        shaft_length: len - head,
        shaft_diameter: 0.012,
        head_length: head,
        head_diameter: 0.03,
        color,
    };
    true
}

/// A cylinder whose axis joins `a` and `b`.
fn cylinder_between(a: Vector3<f64>, b: Vector3<f64>, diameter: f64, color: Color) -> CylinderPrimitive {
    let d = b - a;
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &d)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
    CylinderPrimitive {
        pose: pose_of(&Isometry3::from_parts(((a + b) * 0.5).into(), rot)),
        size: supple_msgs::Vector3 { x: diameter, y: diameter, z: d.norm() },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

/// Resizes `v` to `n` (growing with defaults): after the first scene, no allocation.
fn fit<T: Default + Clone>(v: &mut Vec<T>, n: usize) {
    v.resize(n, T::default());
}

fn set_str(s: &mut String, v: &str) {
    if s != v {
        s.clear();
        s.push_str(v);
    }
}

impl SceneView {
    /// Draws one scene and its transforms from these inputs (the step, outside a
    /// pipeline), into `scene` and `tf` in place.
    pub fn draw(
        &mut self,
        now: Time,
        inputs: &SceneInputs<'_>,
        scene: &mut SceneUpdate,
        tf: &mut FrameTransforms,
    ) -> Result<(), NodeError> {
        let SceneInputs { joints, cmd, person, leg, frames } = *inputs;
        let n = self.robot.dof();
        if joints.position.len() != n {
            return Err(NodeError::new(format!(
                "joints has {} positions; the URDF's chain `{}` has {n} joints",
                joints.position.len(),
                self.robot.name()
            )));
        }
        self.q.copy_from_slice(&joints.position);
        self.robot.update_kinematics(&self.q).map_err(|e| NodeError::new(e.to_string()))?;
        let base = self.robot.frames()[0].name.as_str();
        scene.header.stamp = now;
        scene.deletions.clear();
        fit(&mut scene.entities, ENTITIES.len());
        for (e, id) in scene.entities.iter_mut().zip(ENTITIES) {
            e.timestamp = now;
            set_str(&mut e.frame_id, base);
            set_str(&mut e.id, id);
        }

        // the arm, and base → link transforms
        let nf = self.robot.frames().len();
        tf.header.stamp = now;
        fit(&mut tf.transforms, nf - 1);
        for k in 1..nf {
            let pose = self.robot.frame_pose(k);
            let t = &mut tf.transforms[k - 1];
            t.timestamp = now;
            set_str(&mut t.parent_frame_id, base);
            set_str(&mut t.child_frame_id, &self.robot.frames()[k].name);
            let p = pose_of(&pose);
            t.translation = supple_msgs::Vector3 { x: p.position.x, y: p.position.y, z: p.position.z };
            t.rotation = p.orientation;
        }
        let grey = Color::rgba(0.85, 0.55, 0.1, 1.0);
        let arm = &mut scene.entities[E_ARM];
        // a cylinder between consecutive frames along the chain, where they are apart
        fit(&mut arm.cylinders, nf - 1);
        let mut used = 0;
        for k in 1..nf {
            let (pa, pb) = (self.robot.frame_pose(k - 1).translation.vector, self.robot.frame_pose(k).translation.vector);
            if (pb - pa).norm() > 1e-4 {
                arm.cylinders[used] = cylinder_between(pa, pb, self.p.link_diameter, grey);
                used += 1;
            }
        }
        arm.cylinders.truncate(used);
        fit(&mut arm.spheres, nf);
        for (k, s) in arm.spheres.iter_mut().enumerate() {
            let d = self.p.link_diameter * 1.1;
            *s = ShapePrimitive {
                pose: pose_of(&self.robot.frame_pose(k)),
                size: supple_msgs::Vector3 { x: d, y: d, z: d },
                color: Color::rgba(0.3, 0.3, 0.3, 1.0),
            };
        }

        // the commanded stiffness and the forces, at the tool
        let tool = self.robot.frame_pose(self.tool);
        let at = tool.translation.vector;
        let stiff = &mut scene.entities[E_STIFFNESS];
        match cmd {
            Some(c) => {
                fit(&mut stiff.spheres, 1);
                let k = Matrix3::from_row_slice(&c.stiffness);
                // its own colour, in no component's palette, and a black outline: never
                // taken for the dominant Gaussian it sits in (grey in safe mode)
                let (fill, edge) = if c.safe_mode { (SAFE_FILL, SAFE_EDGE) } else { (STIFFNESS_FILL, STIFFNESS_EDGE) };
                let scale = self.p.stiffness_scale;
                stiff.spheres[0] = ellipsoid(&k, at, |l| scale * l, fill);
                fit(&mut stiff.lines, 3);
                outline(&stiff.spheres[0], edge, &mut stiff.lines);
            }
            None => {
                stiff.spheres.clear();
                stiff.lines.clear();
            }
        }
        let forces = &mut scene.entities[E_FORCES];
        fit(&mut forces.arrows, 2);
        let mut used = 0;
        if let Some(c) = cmd {
            let f = Vector3::new(c.force.x, c.force.y, c.force.z);
            if arrow(at, f, self.p.force_scale, Color::rgba(0.1, 0.4, 0.9, 1.0), &mut forces.arrows[used]) {
                used += 1;
            }
        }
        if let Some(w) = person {
            let f = Vector3::new(w.wrench.force.x, w.wrench.force.y, w.wrench.force.z);
            if arrow(at, f, self.p.force_scale, Color::rgba(0.9, 0.2, 0.2, 1.0), &mut forces.arrows[used]) {
                used += 1;
            }
        }
        forces.arrows.truncate(used);

        // the model's Gaussians under the current frames (Eq. 1)
        let gs = &mut scene.entities[E_GAUSSIANS];
        match self.gaussians.as_mut() {
            Some(g) => {
                let d = g.dim;
                let mut port = 0;
                let mut whole = true;
                for j in 0..g.moving.len() {
                    if !g.moving[j] {
                        continue;
                    }
                    let f = frames.get(port).copied().flatten();
                    port += 1;
                    match f.and_then(|f| supple_tpgmm::node::rotation(&f.pose.orientation).map(|r| (r, f.pose.position))) {
                        Some((r, p)) => supple_tpgmm::data::pose_frame(
                            &r,
                            [p.x, p.y, p.z],
                            d,
                            &mut g.a[j * d * d..(j + 1) * d * d],
                            &mut g.b[j * d..(j + 1) * d],
                        ),
                        None => whole = false,
                    }
                }
                if whole && g.kernel.step(&g.xi, &g.a, &g.b, true).is_ok() {
                    let k = g.kernel.activations().len();
                    fit(&mut gs.spheres, k);
                    let sig = self.p.sigmas;
                    for i in 0..k {
                        let mu = &g.kernel.mu_hat()[i * d..(i + 1) * d];
                        let c = Matrix3::from_row_slice(&g.kernel.position_cov()[i * 9..(i + 1) * 9]);
                        let h = cmd.and_then(|c| c.activations.get(i).copied()).unwrap_or(0.0).clamp(0.0, 1.0);
                        let centre = Vector3::new(mu[g.position[0]], mu[g.position[1]], mu[g.position[2]]);
                        gs.spheres[i] = ellipsoid(&c, centre, |l| sig * l.sqrt(), component_color(i, gaussian_alpha(h)));
                    }
                } else {
                    gs.spheres.clear();
                }
            }
            None => gs.spheres.clear(),
        }

        // the table (in the tool frame), its threads, the leg
        let task = &mut scene.entities[E_TASK];
        let wood = Color::rgba(0.62, 0.45, 0.28, 0.9);
        match &self.p.table {
            Some(t) => {
                fit(&mut task.cubes, 1);
                let centre = tool * nalgebra::Point3::from(Vector3::from(t.offset));
                task.cubes[0] = ShapePrimitive {
                    pose: pose_of(&Isometry3::from_parts(centre.coords.into(), tool.rotation)),
                    size: supple_msgs::Vector3 { x: t.size[0], y: t.size[1], z: t.size[2] },
                    color: wood,
                };
            }
            None => task.cubes.clear(),
        }
        let threads = self.p.table.as_ref().map_or(0, |t| t.threads.len());
        let with_leg = leg.is_some_and(|l| supple_tpgmm::node::rotation(&l.pose.orientation).is_some());
        fit(&mut task.cylinders, threads + with_leg as usize);
        if let Some(t) = &self.p.table {
            let axis = tool.rotation * Vector3::z();
            for (c, p) in task.cylinders.iter_mut().zip(&t.threads) {
                let centre = (tool * nalgebra::Point3::from(Vector3::from(*p))).coords;
                *c = cylinder_between(centre - axis * 0.01, centre + axis * 0.01, 0.03, Color::rgba(0.2, 0.2, 0.2, 1.0));
            }
        }
        if let (true, Some(l)) = (with_leg, leg) {
            let r = supple_tpgmm::node::rotation(&l.pose.orientation).expect("checked");
            let axis = Vector3::new(r[0][2], r[1][2], r[2][2]);
            let p = l.pose.position;
            let mid = Vector3::new(p.x, p.y, p.z);
            let half = axis * (0.5 * self.p.leg_length);
            task.cylinders[threads] = cylinder_between(mid - half, mid + half, 0.04, wood);
        }
        Ok(())
    }
}

impl Node for SceneView {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        if io.read(input::joints).is_none() {
            return Ok(());
        }
        // the inputs are borrowed from the bus while the outputs are written: take the
        // slots out, draw, put them back (moves, no allocation)
        let mut scene = std::mem::take(io.write(output::scene)?);
        let mut tf = std::mem::take(io.write(output::tf)?);
        let r = {
            let joints = io.read(input::joints).expect("checked above");
            let cmd = io.read(input::cmd);
            let person = io.read(input::person);
            let leg = io.read(input::leg);
            let mut frames: [Option<&PoseStamped>; MAX_MOVING] = [None; MAX_MOVING];
            let moving = self.p.frames.iter().filter(|f| f.1 == FrameSource::Pose).count();
            for (k, f) in frames.iter_mut().enumerate().take(moving) {
                *f = io.input::<PoseStamped>(input::COUNT + k);
            }
            let inputs = SceneInputs { joints, cmd, person, leg, frames: &frames[..moving] };
            self.draw(io.now, &inputs, &mut scene, &mut tf)
        };
        *io.write(output::scene)? = scene;
        *io.write(output::tf)? = tf;
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_parameters_are_refused_with_what_was_expected() {
        let e = parse(&supple_plugin_api::Params::from_ron("(urdf: \"a.urdf\", stiffness_scale: -1.0)")).unwrap_err();
        assert!(e.to_string().contains("stiffness_scale is -1"), "{e}");
        let e = parse(&supple_plugin_api::Params::from_ron("(urdf: \"a.urdf\", frames: [(\"f\", Fixed)])")).unwrap_err();
        assert!(e.to_string().contains("no model"), "{e}");
        let e = parse(&supple_plugin_api::Params::from_ron("(urdf: \"a.urdf\", model: Some(\"m.ron\"))")).unwrap_err();
        assert!(e.to_string().contains("needs its frames"), "{e}");
        let e = parse(&supple_plugin_api::Params::from_ron("(urdf: \"a.urdf\", table: Some((size: (0.5, 0.0, 0.1))))")).unwrap_err();
        assert!(e.to_string().contains("table"), "{e}");
    }
}
