//! The scene's physics with the simulated arm: the teacher's spring is what the
//! load-compensated wrist sensor shows, with the sign Eq. (5) needs; the wrong sign
//! projects to zero; scene parameters out of range are refused.

use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;
use supple_assembly::node::spring_wrench;
use supple_assembly::scene::{Episode, Mocap, SceneConfig, Situation};
use supple_lwr_sim::sim_api::*;
use supple_plugin_api::ComponentData;

fn urdf(f: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf").join(f)
}

struct Run {
    offsets: Vec<[f64; 3]>,
    forces: Vec<[f64; 3]>,
    weights: Vec<f64>,
    k_true: Matrix3<f64>,
    moved: f64,
}

fn demonstrate(situation: Situation, seed: u64) -> Run {
    let cfg = SceneConfig::default();
    let mut sim =
        Sim::new(&urdf("kuka_lwr4plus.urdf"), Some(&urdf("table_payload.urdf")), SimConfig { seed, ..Default::default() }).unwrap();
    let home = sim.state().tool;
    let mut ep = Episode::new(&cfg, situation, home, seed);
    let (mass, com) = sim.payload();
    let mut last = home.translation.vector;
    let mut run = Run { offsets: vec![], forces: vec![], weights: vec![], k_true: Matrix3::zeros(), moved: 0.0 };
    let steps = (ep.duration() * 1000.0) as usize;
    for n in 0..steps {
        let t = n as f64 * 1e-3;
        let tool = sim.state().tool;
        let x = tool.translation.vector;
        let v = (x - last) / 1e-3;
        last = x;
        let partner = ep.partner_wrench(t, &tool);
        let teacher = ep.teacher_wrench(t, &tool, &v);
        let st = sim.step_guided(1e-3, &CartesianCommand::FLOAT, &partner, &teacher).unwrap();
        let tool = st.tool;
        let spring = spring_wrench(&st.sensor, &tool, mass, com, Vector3::new(0.0, 0.0, 0.05), 9.81);
        if t < ep.t1 {
            run.moved = run.moved.max((tool.translation.vector - home.translation.vector).norm());
        }
        // the quasi-static relation F = K (a − x) holds once the arm has settled at the
        // screwing pose (the hand-over moves it several centimetres in half a second)
        if ep.blend(t) > 0.999 && t > ep.t2 + 1.0 {
            let off = ep.anchor() - tool.translation.vector;
            run.offsets.push([off.x, off.y, off.z]);
            run.forces.push([spring[0], spring[1], spring[2]]);
            run.weights.push(1.0);
            run.k_true = ep.teacher_stiffness(t);
        }
    }
    run
}

#[test]
fn the_spring_wrench_has_the_sign_of_eq5() {
    let run = demonstrate(Situation::Leg(1), 11);
    // pushes of 3-6 N against about 150 N/m move the table by centimetres (the stiff
    // phase deflects it by millimetres)
    assert!(run.moved > 0.01, "the compliant teacher lets the person move the table: {} m", run.moved);
    let cov = vec![[0.0; 9]; run.offsets.len()];
    let data = ComponentData { offsets: &run.offsets, forces: &run.forces, weights: &run.weights, covariances: &cov };
    let k = Matrix3::from_row_slice(&supple_stiffness::wls_higham(&data).unwrap());
    let rel = (k - run.k_true).norm() / run.k_true.norm();
    eprintln!(
        "stiff phase, anchor known: WLS + Higham {:.0} N/m trace against the truth {:.0}: relative error {rel:.3}",
        k.trace(),
        run.k_true.trace()
    );
    assert!(rel < 0.1, "relative Frobenius error {rel}");
    // the person's force instead of the spring's: the estimate vanishes
    let neg: Vec<[f64; 3]> = run.forces.iter().map(|f| [-f[0], -f[1], -f[2]]).collect();
    let data = ComponentData { offsets: &run.offsets, forces: &neg, weights: &run.weights, covariances: &cov };
    let k = Matrix3::from_row_slice(&supple_stiffness::wls_higham(&data).unwrap());
    assert!(k.norm() < 0.05 * run.k_true.norm(), "wrong sign: {k}");
}

#[test]
fn episodes_are_reproducible_and_the_leg_is_tracked() {
    let cfg = SceneConfig::default();
    let home = nalgebra::Isometry3::translation(0.5, 0.0, 0.6);
    let a = Episode::new(&cfg, Situation::Leg(2), home, 5);
    let b = Episode::new(&cfg, Situation::Leg(2), home, 5);
    let c = Episode::new(&cfg, Situation::Leg(2), home, 6);
    assert_eq!(a.duration(), b.duration());
    assert_ne!(a.duration(), c.duration());
    assert_eq!(a.partner_wrench(1.0, &home), b.partner_wrench(1.0, &home));
    // the stiffness blends smoothly from compliant to stiff, and is symmetric positive definite
    let mut prev = a.teacher_stiffness(0.0).trace();
    let dt = a.duration() / 2000.0;
    // a smoothstep's slope is at most 1.5 / (its window): no step may change more than that
    let span = a.teacher_stiffness(a.duration()).trace() - prev;
    let (w0, w1) = a.blend_window();
    let max_step = 1.5 * span * dt / (w1 - w0) * 1.01;
    for k in 1..2000 {
        let t = dt * k as f64;
        let kt = a.teacher_stiffness(t);
        assert!((kt - kt.transpose()).norm() < 1e-9);
        assert!(kt.trace() >= prev - 1e-9, "monotone blend");
        assert!((kt.trace() - prev).abs() <= max_step, "smooth at {t}");
        prev = kt.trace();
    }
    // 30 Hz capture with dropouts
    let mut m = Mocap::new(&SceneConfig { dropout_probability: 0.05, ..cfg.clone() }, 1);
    let mut seen = 0;
    for n in 0..10_000 {
        if m.sample(n as f64 * 1e-3, &home).is_some() {
            seen += 1;
        }
    }
    assert!(seen > 200 && seen < 300, "{seen} captures in 10 s at 30 Hz");
    // scene parameters out of range are named
    let bad = SceneConfig { push_n: (20.0, 10.0), ..Default::default() };
    assert!(bad.check().unwrap_err().contains("push_n"));
    let bad = SceneConfig { teacher_stiff: [1000.0, 9000.0, 100.0], ..Default::default() };
    assert!(bad.check().unwrap_err().contains("teacher_stiff"));
    let bad = SceneConfig { push_depth: (0.2, 1.5), ..Default::default() };
    assert_eq!(bad.check().unwrap_err(), "push_depth is (0.2, 1.5); expected 0 ≤ min ≤ max ≤ 0.9");
    let bad = SceneConfig { push_offset_m: f64::NAN, ..Default::default() };
    assert_eq!(bad.check().unwrap_err(), "push_offset_m is NaN; expected a value in [0, 0.1]");
    let bad = SceneConfig { stand_m: [0.0, 3.0, 0.0], ..Default::default() };
    assert!(bad.check().unwrap_err().contains("stand_m"));
    let bad = SceneConfig { place_corner: Some(4), ..Default::default() };
    assert_eq!(bad.check().unwrap_err(), "place_corner is Some(4); expected None or Some(0) to Some(3), a corner of the tetrahedron");
    let bad = SceneConfig { place_spread_m: -0.1, ..Default::default() };
    assert!(bad.check().unwrap_err().contains("place_spread_m is -0.1"));
}

/// The designed table places and the person's hold of the leg: a corner's places lie in
/// its octant; the leg reaches its thread where the table is, follows the table while
/// the arm is soft and stays put while the arm holds it.
#[test]
fn places_by_corner_and_the_leg_held_while_the_arm_holds() {
    let home = nalgebra::Isometry3::translation(0.5, 0.0, 0.6);
    let signs = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]];
    for (c, s) in signs.iter().enumerate() {
        let cfg = SceneConfig { place_corner: Some(c), ..Default::default() };
        for seed in 0..50 {
            let d = Episode::new(&cfg, Situation::Leg(0), home, seed).place() - home.translation.vector;
            for a in 0..3 {
                assert!(d[a] * s[a] >= 0.0 && d[a].abs() <= cfg.place_spread_m, "corner {c}, seed {seed}: {d}");
            }
        }
    }
    let cfg = SceneConfig::default();
    let mut ep = Episode::new(&cfg, Situation::Leg(1), home, 3);
    let after = ep.t2 + 0.5;
    let soft = nalgebra::Matrix3::identity() * 150.0;
    let stiff = nalgebra::Matrix3::identity() * 2000.0;
    // soft arm: the leg goes with the table, its screw end at the thread
    ep.feel(&soft);
    let moved = nalgebra::Isometry3::translation(0.52, 0.01, 0.6);
    let l0 = ep.leg_pose(after, &home);
    let l1 = ep.leg_pose(after, &moved);
    assert!(((l1.translation.vector - l0.translation.vector) - (moved.translation.vector - home.translation.vector)).norm() < 1e-12);
    let thread = nalgebra::Vector3::from(supple_assembly::scene::THREADS[1]);
    let end = l1.translation.vector + l1.rotation * nalgebra::Vector3::new(0.0, 0.0, supple_assembly::scene::LEG_LENGTH / 2.0);
    assert!((end - (moved.translation.vector + thread)).norm() < 1e-12, "the screw end at the thread");
    // stiff arm: held still where it was, whatever the table does
    ep.feel(&stiff);
    let held = ep.leg_pose(after, &moved);
    let again = ep.leg_pose(after + 0.1, &home);
    assert_eq!(held, again);
    // the arm gives way: the leg goes with the table again
    ep.feel(&soft);
    assert_eq!(ep.leg_pose(after + 0.2, &home), l0);
    // the hand on the table's edge turns it about more than its normal while it is moved
    let w = ep.partner_wrench(0.6 * ep.t1, &home);
    assert!(w[3].abs() + w[4].abs() > 1e-3, "{w:?}");
}

#[test]
fn load_compensation_takes_its_vectors_written_as_lists_or_tuples() {
    use supple_plugin_api::{Params, Plugin};
    let p = supple_assembly::node::LoadCompensationPlugin;
    for text in ["(payload_com: [0, 0, 0.01], tool_in_sensor: [0.0, 0.0, 0.05])", "(payload_com: (0.0, 0.0, 0.01))"] {
        p.ports(&Params::from_ron(text.to_string())).unwrap_or_else(|e| panic!("{text}: {e}"));
    }
    let e = p.ports(&Params::from_ron("(payload_com: [0.0, 0.01])".to_string())).unwrap_err().to_string();
    assert!(e.contains("3 numbers"), "{e}");
}
