//! The scene's geometry against independent computations: the links' transforms against
//! `supple-robot`'s forward kinematics, the stiffness ellipsoid against the eigen
//! decomposition of a known K on the stated scale, the Gaussians against Eq. (1) written
//! out here, the arrows against the forces; and a second scene allocates nothing.

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector3};
use std::path::PathBuf;
use supple_msgs::scene::ShapePrimitive;
use supple_msgs::{FrameTransforms, Header, Impedance, JointState, PoseStamped, SceneUpdate, Time, WrenchStamped};
use supple_plugin_api::Params;
use supple_robot::Robot;
use supple_scene_view::{SceneInputs, SceneView, DEFAULT_STIFFNESS_SCALE};
use supple_tpgmm::TpGmm;

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/kuka_lwr4plus.urdf")
}

fn q() -> Vec<f64> {
    vec![0.3, 0.5, -0.2, -1.4, 0.1, 0.9, 0.4]
}

fn joints() -> JointState {
    JointState { position: q(), velocity: vec![0.0; 7], effort: vec![0.0; 7], ..Default::default() }
}

fn rot_of(p: &supple_msgs::Pose) -> Rotation3<f64> {
    let o = p.orientation;
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z)).to_rotation_matrix()
}

fn at(p: &supple_msgs::Pose) -> Vector3<f64> {
    Vector3::new(p.position.x, p.position.y, p.position.z)
}

/// A stiffness with eigenvalues 2500, 300 and 1000 N/m along turned axes.
fn known_k() -> (Matrix3<f64>, Rotation3<f64>, [f64; 3]) {
    let r = Rotation3::from_euler_angles(0.4, -0.7, 1.1);
    let l = [2500.0, 300.0, 1000.0];
    let k = r.matrix() * Matrix3::from_diagonal(&Vector3::from(l)) * r.matrix().transpose();
    (k, r, l)
}

fn impedance(k: &Matrix3<f64>, f: [f64; 3], activations: Vec<f64>) -> Impedance {
    let mut s = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            s[r * 3 + c] = k[(r, c)];
        }
    }
    Impedance { stiffness: s, force: supple_msgs::Vector3 { x: f[0], y: f[1], z: f[2] }, activations, ..Default::default() }
}

/// Each axis of the ellipsoid is an eigenvector of `m`, and its radius is `radius` of
/// that eigenvalue; returns the eigenvalues found, sorted.
fn check_ellipsoid(s: &ShapePrimitive, m: &Matrix3<f64>, radius_to_eigenvalue: impl Fn(f64) -> f64) -> Vec<f64> {
    let r = rot_of(&s.pose);
    assert!((r.matrix().determinant() - 1.0).abs() < 1e-9, "the axes are a proper rotation");
    let sizes = [s.size.x, s.size.y, s.size.z];
    let mut found = vec![];
    for (i, size) in sizes.iter().enumerate() {
        let axis = r.matrix().column(i).into_owned();
        let lambda = radius_to_eigenvalue(size / 2.0);
        let mv = m * axis;
        assert!(
            (mv - axis * lambda).norm() < 1e-6 * m.norm(),
            "axis {i} is no eigenvector of eigenvalue {lambda}: M v = {mv:?}, v = {axis:?}"
        );
        found.push(lambda);
    }
    found.sort_by(|a, b| a.partial_cmp(b).unwrap());
    found
}

#[test]
fn the_links_are_posed_by_the_forward_kinematics() {
    let robot = Robot::from_urdf(&urdf()).unwrap();
    let mut fk = Robot::from_urdf(&urdf()).unwrap();
    let mut view = SceneView::from_parts(robot, None, &Params::from_ron(format!("(urdf: {:?})", urdf().display().to_string()))).unwrap();
    let (mut scene, mut tf) = (SceneUpdate::default(), FrameTransforms::default());
    let js = joints();
    view.draw(Time::from_nanos(5), &SceneInputs { joints: &js, cmd: None, person: None, leg: None, frames: &[] }, &mut scene, &mut tf)
        .unwrap();
    let names: Vec<String> = fk.frames().iter().map(|f| f.name.clone()).collect();
    assert_eq!(tf.transforms.len(), names.len() - 1, "a transform per link but the base");
    for t in &tf.transforms {
        assert_eq!(t.parent_frame_id, names[0]);
        let want: Isometry3<f64> = fk.link_pose(&q(), &t.child_frame_id).unwrap();
        let got_t = Vector3::new(t.translation.x, t.translation.y, t.translation.z);
        assert!((got_t - want.translation.vector).norm() < 1e-12, "{}: {got_t:?} against {:?}", t.child_frame_id, want.translation.vector);
        let r = t.rotation;
        let got_q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z));
        assert!(got_q.angle_to(&want.rotation) < 1e-9, "{}: rotation off by {} rad", t.child_frame_id, got_q.angle_to(&want.rotation));
        assert_eq!(t.timestamp, Time::from_nanos(5));
    }
    // the arm's joints are drawn where the frames are
    let arm = scene.entities.iter().find(|e| e.id == "arm").unwrap();
    assert_eq!(arm.frame_id, names[0]);
    for (k, s) in arm.spheres.iter().enumerate().skip(1) {
        let want = fk.link_pose(&q(), &names[k]).unwrap().translation.vector;
        assert!((at(&s.pose) - want).norm() < 1e-12);
    }
    // every cylinder joins two frame origins, its length their distance
    for c in &arm.cylinders {
        let axis = rot_of(&c.pose).matrix().column(2).into_owned();
        let (a, b) = (at(&c.pose) - axis * c.size.z / 2.0, at(&c.pose) + axis * c.size.z / 2.0);
        let mut near = |p: Vector3<f64>| names.iter().any(|n| (fk.link_pose(&q(), n).unwrap().translation.vector - p).norm() < 1e-9);
        assert!(near(a) && near(b), "a link's cylinder does not join two frames");
    }
    assert!(arm.cylinders.len() >= 4, "the LWR's links are drawn: {} cylinders", arm.cylinders.len());
    // a wrong number of joints is refused, saying both
    let short = JointState { position: vec![0.0; 6], ..Default::default() };
    let e = view
        .draw(Time::default(), &SceneInputs { joints: &short, cmd: None, person: None, leg: None, frames: &[] }, &mut scene, &mut tf)
        .unwrap_err();
    assert!(e.message.contains("6 positions") && e.message.contains("7 joints"), "{}", e.message);
}

#[test]
fn the_stiffness_ellipsoid_has_k_s_eigenvectors_and_radii_on_the_stated_scale() {
    let robot = Robot::from_urdf(&urdf()).unwrap();
    let mut fk = Robot::from_urdf(&urdf()).unwrap();
    let tool_name = fk.frames().last().unwrap().name.clone();
    let tool = fk.link_pose(&q(), &tool_name).unwrap();
    for scale in [DEFAULT_STIFFNESS_SCALE, 1e-4] {
        let params = Params::from_ron(format!("(urdf: {:?}, stiffness_scale: {scale:e})", urdf().display().to_string()));
        let mut view = SceneView::from_parts(robot.clone(), None, &params).unwrap();
        let (k, _, l) = known_k();
        let cmd = impedance(&k, [10.0, -20.0, 5.0], vec![0.1, 0.7, 0.2]);
        let person = WrenchStamped {
            wrench: supple_msgs::Wrench { force: supple_msgs::Vector3 { x: 0.0, y: 0.0, z: -30.0 }, ..Default::default() },
            ..Default::default()
        };
        let (mut scene, mut tf) = (SceneUpdate::default(), FrameTransforms::default());
        let js = joints();
        let inputs = SceneInputs { joints: &js, cmd: Some(&cmd), person: Some(&person), leg: None, frames: &[] };
        view.draw(Time::default(), &inputs, &mut scene, &mut tf).unwrap();
        let s = scene.entities.iter().find(|e| e.id == "stiffness").unwrap();
        assert_eq!(s.spheres.len(), 1);
        let e = &s.spheres[0];
        assert!((at(&e.pose) - tool.translation.vector).norm() < 1e-12, "the ellipsoid is at the tool");
        let found = check_ellipsoid(e, &k, |r| r / scale);
        let mut want = l.to_vec();
        want.sort_by(|a, b| a.partial_cmp(b).unwrap());
        for (f, w) in found.iter().zip(&want) {
            assert!((f - w).abs() < 1e-6 * w, "radius gives {f} N/m, K has {w}");
        }
        // its own colour, which no component has, and a black outline: its three principal
        // sections, on the ellipsoid's surface in its own pose
        assert_eq!(e.color, supple_scene_view::STIFFNESS_FILL);
        assert!(supple_scene_view::PALETTE.iter().all(|c| (c[0], c[1], c[2]) != (e.color.r, e.color.g, e.color.b)));
        assert_eq!(s.lines.len(), 3);
        let radii = [0.5 * e.size.x, 0.5 * e.size.y, 0.5 * e.size.z];
        for l in &s.lines {
            assert_eq!((l.kind, l.color, l.pose), (1, supple_scene_view::STIFFNESS_EDGE, e.pose));
            for p in &l.points {
                let q = (p.x / radii[0]).powi(2) + (p.y / radii[1]).powi(2) + (p.z / radii[2]).powi(2);
                assert!((q - 1.0).abs() < 1e-9, "an outline point off the ellipsoid: {q}");
            }
        }
        // the arrows: the command's force and the person's, from the tool, 5 mm per N
        let f = scene.entities.iter().find(|e| e.id == "forces").unwrap();
        assert_eq!(f.arrows.len(), 2);
        for (a, want) in f.arrows.iter().zip([Vector3::new(10.0, -20.0, 5.0), Vector3::new(0.0, 0.0, -30.0)]) {
            let dir = rot_of(&a.pose).matrix().column(0).into_owned();
            assert!((dir - want.normalize()).norm() < 1e-9, "arrow along {dir:?}, force along {want:?}");
            assert!((a.shaft_length + a.head_length - 0.005 * want.norm()).abs() < 1e-12);
            assert!((at(&a.pose) - tool.translation.vector).norm() < 1e-12);
        }
    }
}

fn spd(seed: f64) -> Matrix3<f64> {
    let r = Rotation3::from_euler_angles(seed, 0.3 * seed, -0.5);
    r.matrix() * Matrix3::from_diagonal(&Vector3::new(0.004, 0.0009, 0.0025)) * r.matrix().transpose()
}

#[test]
fn the_gaussians_are_the_product_of_eq_1_for_the_current_frames() {
    // two components, two frames (the base, and a moving one), D = 3
    let mut mu = vec![];
    let mut sigma = vec![];
    let mus = [[0.5, 0.1, 0.4], [0.1, 0.0, 0.05], [0.45, -0.1, 0.3], [-0.05, 0.1, 0.0]];
    for (n, m) in mus.iter().enumerate() {
        mu.extend_from_slice(m);
        sigma.extend(spd(n as f64 + 0.5).iter().copied());
    }
    // nalgebra iterates column-major: the matrices are symmetric, so the same
    let model = TpGmm {
        dim: 3,
        frames: 2,
        components: 2,
        priors: vec![0.5, 0.5],
        mu,
        sigma,
        variables: vec!["x".into(), "y".into(), "z".into()],
        frame_names: vec!["frame_0".into(), "frame_1".into()],
        position: vec![0, 1, 2],
        stiffness: None,
        training: None,
    };
    let robot = Robot::from_urdf(&urdf()).unwrap();
    let params = Params::from_ron(format!(
        "(urdf: {:?}, model: Some(\"unused.ron\"), frames: [(\"frame_0\", Fixed), (\"frame_1\", Pose)], sigmas: 2.0)",
        urdf().display().to_string()
    ));
    let mut view = SceneView::from_parts(robot, Some(model.clone()), &params).unwrap();
    let frame = Isometry3::from_parts(Vector3::new(0.6, -0.2, 0.3).into(), UnitQuaternion::from_euler_angles(0.2, -0.1, 0.8));
    let fp = PoseStamped {
        header: Header::default(),
        pose: supple_msgs::Pose {
            position: supple_msgs::Point { x: 0.6, y: -0.2, z: 0.3 },
            orientation: supple_msgs::Quaternion { x: frame.rotation.i, y: frame.rotation.j, z: frame.rotation.k, w: frame.rotation.w },
        },
    };
    let (k, _, _) = known_k();
    let cmd = impedance(&k, [0.0; 3], vec![0.9, 0.1]);
    let (mut scene, mut tf) = (SceneUpdate::default(), FrameTransforms::default());
    let js = joints();
    let frames = [Some(&fp)];
    let inputs = SceneInputs { joints: &js, cmd: Some(&cmd), person: None, leg: None, frames: &frames };
    view.draw(Time::default(), &inputs, &mut scene, &mut tf).unwrap();
    let g = scene.entities.iter().find(|e| e.id == "gaussians").unwrap();
    assert_eq!(g.spheres.len(), 2);
    let a = frame.rotation.to_rotation_matrix().into_inner();
    let b = frame.translation.vector;
    for i in 0..2 {
        // Eq. (1), written out: precisions add, the mean is the precision-weighted one
        let s0 = Matrix3::from_row_slice(model.sigma(i, 0));
        let s1 = a * Matrix3::from_row_slice(model.sigma(i, 1)) * a.transpose();
        let m0 = Vector3::from_row_slice(model.mu(i, 0));
        let m1 = a * Vector3::from_row_slice(model.mu(i, 1)) + b;
        let (p0, p1) = (s0.try_inverse().unwrap(), s1.try_inverse().unwrap());
        let cov = (p0 + p1).try_inverse().unwrap();
        let mean = cov * (p0 * m0 + p1 * m1);
        let s = &g.spheres[i];
        assert!((at(&s.pose) - mean).norm() < 1e-9, "component {i}: centre {:?}, Eq. (1) gives {mean:?}", at(&s.pose));
        check_ellipsoid(s, &cov, |r| (r / 2.0).powi(2));
        // more opaque as the component takes over, from a floor an inactive one is seen at
        assert!((s.color.a - (0.2 + 0.5 * [0.9, 0.1][i])).abs() < 1e-12);
        assert_eq!(supple_scene_view::gaussian_alpha(0.0), 0.2);
    }
    // the frame moved by d moves the component it dominates by about d
    let moved =
        PoseStamped { pose: supple_msgs::Pose { position: supple_msgs::Point { x: 0.7, y: -0.2, z: 0.3 }, ..fp.pose }, ..fp.clone() };
    let frames2 = [Some(&moved)];
    let mut scene2 = SceneUpdate::default();
    view.draw(Time::default(), &SceneInputs { frames: &frames2, ..inputs }, &mut scene2, &mut tf).unwrap();
    let g2 = scene2.entities.iter().find(|e| e.id == "gaussians").unwrap();
    let shift = at(&g2.spheres[0].pose) - at(&g.spheres[0].pose);
    assert!(shift.x > 0.0 && shift.x < 0.1 + 1e-9, "the product moves toward the moved frame: {shift:?}");
}

#[test]
fn a_scene_after_the_first_allocates_nothing() {
    let robot = Robot::from_urdf(&urdf()).unwrap();
    let params = Params::from_ron(format!(
        "(urdf: {:?}, table: Some((size: (0.55, 0.55, 0.02), threads: [(0.2, 0.2, 0.0), (-0.2, 0.2, 0.0)])))",
        urdf().display().to_string()
    ));
    let mut view = SceneView::from_parts(robot, None, &params).unwrap();
    let (k, _, _) = known_k();
    let cmd = impedance(&k, [3.0, 2.0, 1.0], vec![0.2, 0.8]);
    let leg = PoseStamped {
        pose: supple_msgs::Pose { position: supple_msgs::Point { x: 0.5, y: 0.0, z: 0.2 }, ..Default::default() },
        ..Default::default()
    };
    let (mut scene, mut tf) = (SceneUpdate::default(), FrameTransforms::default());
    let mut js = joints();
    view.draw(
        Time::default(),
        &SceneInputs { joints: &js, cmd: Some(&cmd), person: None, leg: Some(&leg), frames: &[] },
        &mut scene,
        &mut tf,
    )
    .unwrap();
    let before = supple_testing::allocations_on_this_thread();
    for n in 0..100 {
        js.position[0] = 0.01 * n as f64;
        view.draw(
            Time::from_nanos(n),
            &SceneInputs { joints: &js, cmd: Some(&cmd), person: None, leg: Some(&leg), frames: &[] },
            &mut scene,
            &mut tf,
        )
        .unwrap();
    }
    assert_eq!(supple_testing::allocations_on_this_thread() - before, 0, "100 scenes allocated");
    let task = scene.entities.iter().find(|e| e.id == "task").unwrap();
    assert_eq!((task.cubes.len(), task.cylinders.len()), (1, 3), "the table, two threads and the leg");
}
