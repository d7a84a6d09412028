//! One scene of the reproduction: the LWR 4+ posed (forward kinematics of its 10 frames),
//! the stiffness ellipsoid, two arrows, the model's 5 Gaussians under 2 frames (D = 9),
//! the table with its 4 threads and the leg, into SceneUpdate and FrameTransforms in
//! place. Beside it, in the same run, the policy's step on the same model, the
//! reproduction's heaviest control step. Goal: the scene's cost per control step under
//! 5 % of the 1 ms step budget at 1 kHz (50 µs); drawn at 50 Hz, it costs a twentieth
//! of one scene per control step.
//!
//! cargo bench -p supple-scene-view --bench scene

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{DMatrix, Rotation3, Vector3};
use std::hint::black_box;
use std::path::PathBuf;
use supple_msgs::{FrameTransforms, Impedance, JointState, Point, Pose, PoseStamped, Quaternion, SceneUpdate, Time, Wrench, WrenchStamped};
use supple_plugin_api::Params;
use supple_robot::Robot;
use supple_scene_view::{SceneInputs, SceneView};
use supple_tpgmm::{Policy, PolicyConfig, StiffnessSet, TpGmm};

/// A model of the reproduction's shape: K = 5, P = 2, D = 9 (x, F, T), SPD covariances.
fn model() -> TpGmm {
    let (k, p, d) = (5, 2, 9);
    let mut mu = vec![];
    let mut sigma = vec![];
    for i in 0..k {
        for j in 0..p {
            for c in 0..d {
                mu.push(0.1 * (i as f64) - 0.05 * j as f64 + 0.01 * c as f64);
            }
            let a = DMatrix::from_fn(d, d, |r, c| ((r * 7 + c * 3 + i + j) % 11) as f64 * 0.01);
            let s = &a * a.transpose() + DMatrix::identity(d, d) * 0.01;
            sigma.extend(s.iter().copied());
        }
    }
    let kp = |i: usize| {
        let r = Rotation3::from_euler_angles(0.3 * i as f64, 0.2, -0.1);
        let m =
            r.matrix() * nalgebra::Matrix3::from_diagonal(&Vector3::new(300.0 + 500.0 * i as f64, 800.0, 1500.0)) * r.matrix().transpose();
        let mut out = [0.0; 9];
        for rr in 0..3 {
            for cc in 0..3 {
                out[rr * 3 + cc] = m[(rr, cc)];
            }
        }
        out
    };
    TpGmm {
        dim: d,
        frames: p,
        components: k,
        priors: vec![0.2; k],
        mu,
        sigma,
        variables: (0..d).map(|c| format!("v{c}")).collect(),
        frame_names: vec!["frame_0".into(), "frame_1".into()],
        position: vec![0, 1, 2],
        stiffness: Some(StiffnessSet { estimator: "wls-higham".into(), matrices: (0..k).map(kp).collect(), made_by: None }),
        training: None,
    }
}

fn bench(c: &mut Criterion) {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/kuka_lwr4plus.urdf");
    let m = model();
    let params = Params::from_ron(format!(
        "(urdf: {:?}, model: Some(\"m.ron\"), frames: [(\"frame_0\", Fixed), (\"frame_1\", Pose)], table: Some((size: (0.55, 0.55, 0.02), threads: [(0.2, 0.2, 0.0), (-0.2, 0.2, 0.0), (-0.2, -0.2, 0.0), (0.2, -0.2, 0.0)])))",
        urdf.display().to_string()
    ));
    let mut view = SceneView::from_parts(Robot::from_urdf(&urdf).unwrap(), Some(m.clone()), &params).unwrap();
    let joints = JointState { position: vec![0.3, 0.5, -0.2, -1.4, 0.1, 0.9, 0.4], ..Default::default() };
    let k = [1200.0, 100.0, -50.0, 100.0, 600.0, 30.0, -50.0, 30.0, 2500.0];
    let cmd = Impedance {
        stiffness: k,
        force: supple_msgs::Vector3 { x: 3.0, y: -8.0, z: 12.0 },
        activations: vec![0.05, 0.6, 0.2, 0.1, 0.05],
        ..Default::default()
    };
    let person = WrenchStamped {
        wrench: Wrench { force: supple_msgs::Vector3 { x: 0.0, y: 5.0, z: -20.0 }, ..Default::default() },
        ..Default::default()
    };
    let leg = PoseStamped {
        pose: Pose { position: Point { x: 0.5, y: 0.1, z: 0.3 }, orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } },
        ..Default::default()
    };
    let frames = [Some(&leg)];
    let inputs = SceneInputs { joints: &joints, cmd: Some(&cmd), person: Some(&person), leg: Some(&leg), frames: &frames };
    let (mut scene, mut tf) = (SceneUpdate::default(), FrameTransforms::default());
    let mut g = c.benchmark_group("scene-view");
    g.bench_function("one scene (reproduction: LWR, 5 Gaussians, table, leg)", |b| {
        b.iter(|| {
            view.draw(Time::default(), black_box(&inputs), &mut scene, &mut tf).unwrap();
            scene.entities.len()
        })
    });
    // the reproduction's policy step on the same model, side by side
    let mut policy = Policy::new(&m, PolicyConfig::default()).unwrap();
    let xi = [0.4, 0.1, 0.3, 1.0, -2.0, 3.0, 0.1, 0.0, -0.1];
    let mut a = vec![0.0; 2 * 81];
    for j in 0..2 {
        for r in 0..9 {
            a[j * 81 + r * 9 + r] = 1.0;
        }
    }
    let b = vec![0.05; 18];
    g.bench_function("the policy's step (same model)", |bn| bn.iter(|| policy.step(black_box(&xi), &a, &b).unwrap().stiffness[0]));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
