//! The simulated arm: energy of a free arm, the impedance controller's steady deflection,
//! gravity compensation, the wrist sensor, saturation, limits, bad commands.
// The loops index several arrays at once by the equations' subscripts, as the code under
// test does.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;
use supple_lwr_sim::sim_api::*;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/kuka_lwr4plus.urdf")
}
fn table() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/table_payload.urdf")
}

#[test]
fn a_free_arm_conserves_energy() {
    let cfg = SimConfig {
        gravity: false,
        joint_damping: 0.0,
        rotational_stiffness: 0.0,
        rotational_damping: 0.0,
        nullspace_stiffness: 0.0,
        q0: [0.0; 7],
        qd0: [0.1, -0.05, 0.1, 0.05, -0.1, 0.05, 0.1],
        ..Default::default()
    };
    let mut sim = Sim::new(&urdf(), Some(&table()), cfg).unwrap();
    let (e0, _) = sim.energy();
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step(0.001, &CartesianCommand::FLOAT, &[0.0; 6]).unwrap();
        let (e, _) = sim.energy();
        worst = worst.max(((e - e0) / e0).abs());
    }
    eprintln!("free arm, 10 s at 1 kHz: largest relative energy change {worst:.2e} (E0 = {e0:.4} J)");
    assert_eq!(sim.state().limit_steps, 0, "the motion stays inside the joint limits");
    assert!(worst < 1e-3, "energy drifted by {worst}");
}

fn spd(k: [f64; 3], rot: (f64, f64, f64)) -> Matrix3<f64> {
    let r = nalgebra::Rotation3::from_euler_angles(rot.0, rot.1, rot.2);
    r * Matrix3::from_diagonal(&Vector3::from(k)) * r.transpose()
}

/// 2ζ√(λ m) along each of K's eigenvectors.
fn damping(k: &Matrix3<f64>, ratio: f64, mass: f64) -> Matrix3<f64> {
    let e = nalgebra::SymmetricEigen::new(*k);
    let d = e.eigenvalues.map(|l| 2.0 * ratio * (l.max(0.0) * mass).sqrt());
    e.eigenvectors * Matrix3::from_diagonal(&d) * e.eigenvectors.transpose()
}

fn arr(m: &Matrix3<f64>) -> [f64; 9] {
    let mut a = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            a[r * 3 + c] = m[(r, c)];
        }
    }
    a
}

#[test]
fn a_constant_force_deflects_the_tool_by_k_inverse_f() {
    let cfg = SimConfig { setpoint: Setpoint::Initial, force_noise: 0.0, torque_noise: 0.0, ..Default::default() };
    let mut sim = Sim::new(&urdf(), Some(&table()), cfg).unwrap();
    let k = spd([1500.0, 800.0, 400.0], (0.3, -0.2, 0.7));
    let d = damping(&k, 0.9, 8.0);
    let cmd = CartesianCommand { stiffness: arr(&k), damping: arr(&d), force: [0.0; 3] };
    let f = Vector3::new(6.0, -4.0, 10.0);
    let x0 = sim.setpoint();
    for _ in 0..6000 {
        sim.step(0.001, &cmd, &[f.x, f.y, f.z, 0.0, 0.0, 0.0]).unwrap();
    }
    let x = sim.state().tool.translation.vector;
    let want = k.try_inverse().unwrap() * f;
    let got = x - x0;
    let rel = (got - want).norm() / want.norm();
    eprintln!("steady deflection {got:?} vs K⁻¹F {want:?}: relative error {rel:.2e}");
    assert!(rel < 0.01, "relative error {rel}");
    assert!(sim.state().qd.iter().all(|v| v.abs() < 1e-3), "at rest: {:?}", sim.state().qd);
}

#[test]
fn gravity_compensation_floats_and_the_sensor_reads_the_payload() {
    let cfg = SimConfig { force_noise: 0.0, torque_noise: 0.0, force_resolution: 0.0, torque_resolution: 0.0, ..Default::default() };
    let mut sim = Sim::new(&urdf(), Some(&table()), cfg).unwrap();
    let q0 = sim.state().q;
    for _ in 0..2000 {
        sim.step(0.001, &CartesianCommand::FLOAT, &[0.0; 6]).unwrap();
    }
    let drift: f64 = sim.state().q.iter().zip(q0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(drift < 1e-6, "zero stiffness, no push: the arm stays (drift {drift})");
    let (m, _) = sim.payload();
    assert!((m - 3.5).abs() < 1e-12);
    let s = sim.state().sensor_true;
    let fnorm = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
    assert!((fnorm - 3.5 * 9.81).abs() < 1e-9, "the sensor carries the table's weight: {fnorm}");
    // pushed, it moves: kinesthetic teaching
    for _ in 0..500 {
        sim.step(0.001, &CartesianCommand::FLOAT, &[0.0, 5.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
    }
    let moved = sim.state().tool.translation.vector - sim.robot().link_pose(&q0, "tool").unwrap().translation.vector;
    assert!(moved.y > 0.01, "a 5 N push moves the floating arm: {moved:?}");
}

#[test]
fn noise_and_resolution_of_the_sensor() {
    let cfg = SimConfig { force_noise: 0.2, ..Default::default() };
    let mut sim = Sim::new(&urdf(), Some(&table()), cfg).unwrap();
    let mut errs = vec![];
    for _ in 0..2000 {
        let s = sim.step(0.001, &CartesianCommand::FLOAT, &[0.0; 6]).unwrap();
        for a in 0..3 {
            let steps = s.sensor[a] * 16.0;
            assert!((steps - steps.round()).abs() < 1e-9, "quantised to 1/16 N");
            errs.push(s.sensor[a] - s.sensor_true[a]);
        }
    }
    let sd = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    assert!((sd - 0.2).abs() < 0.02, "noise standard deviation {sd}");
}

#[test]
fn torque_limits_saturate_and_joint_limits_hold() {
    let cfg = SimConfig { setpoint: Setpoint::Initial, ..Default::default() };
    let mut sim = Sim::new(&urdf(), Some(&table()), cfg).unwrap();
    // a huge force command: saturated, reported, never beyond the limits
    let cmd = CartesianCommand { stiffness: [0.0; 9], damping: arr(&(Matrix3::identity() * 50.0)), force: [0.0, 0.0, 5000.0] };
    let effort = [176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0];
    for _ in 0..3000 {
        let s = sim.step(0.001, &cmd, &[0.0; 6]).unwrap();
        for i in 0..7 {
            assert!(s.tau[i].abs() <= effort[i] + 1e-6, "joint {i}: {}", s.tau[i]);
        }
    }
    assert!(sim.state().saturated_steps > 0);
    let q = sim.state().q;
    let qd = sim.state().qd;
    let joints = sim.robot().joints().to_vec();
    for (i, j) in joints.iter().enumerate() {
        assert!(q[i] >= j.lower && q[i] <= j.upper, "joint {i} at {}", q[i]);
        assert!(qd[i].abs() <= j.velocity + 1e-12, "joint {i} at {} rad/s", qd[i]);
    }
}

#[test]
fn bad_commands_and_models_are_refused() {
    let mut c = CartesianCommand::FLOAT;
    c.stiffness[0] = f64::NAN;
    assert!(c.check().unwrap_err().contains("NaN"));
    let mut c = CartesianCommand::FLOAT;
    c.stiffness[1] = 100.0;
    assert!(c.check().unwrap_err().contains("not symmetric"));
    let mut c = CartesianCommand::FLOAT;
    c.stiffness[0] = -100.0;
    assert!(c.check().unwrap_err().contains("negative eigenvalue"));
    let cfg = SimConfig { q0: [0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0], ..Default::default() };
    assert!(Sim::new(&urdf(), None, cfg).err().unwrap().to_string().contains("outside the joint limits"));
    let cfg = SimConfig { tool_link: "gripper".into(), ..Default::default() };
    assert!(Sim::new(&urdf(), None, cfg).is_err());
}

/// The joint impedance drive (what a KRC runs under FRI): a spring about q_cmd holds the
/// arm where it is told; and zero joint stiffness with the added torque Jᵀ F (the paper's
/// law, as the FRI sink commands it) moves the arm as the Cartesian controller does with
/// the same force and no spring.
#[test]
fn the_joint_impedance_drive_holds_and_carries_the_papers_law() {
    let cfg = || SimConfig {
        nullspace_stiffness: 0.0,
        rotational_stiffness: 0.0,
        rotational_damping: 0.0,
        force_noise: 0.0,
        torque_noise: 0.0,
        ..Default::default()
    };
    // held: 800 N·m/rad about where it starts, against the table's weight
    let mut sim = Sim::new(&urdf(), Some(&table()), cfg()).unwrap();
    let q0: [f64; 7] = sim.state().q;
    let hold = JointCommand { position: q0, stiffness: [800.0; 7], damping: [20.0; 7], torque: [0.0; 7] };
    for _ in 0..2000 {
        sim.step_joint(0.001, &hold, &[0.0; 6]).unwrap();
    }
    let moved = sim.state().q.iter().zip(&q0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(moved < 1e-6, "held arm moved {moved} rad (gravity is the KRC's, compensated)");
    // the paper's law against the Cartesian controller with the same 15 N push
    let (mut a, mut b) = (Sim::new(&urdf(), Some(&table()), cfg()).unwrap(), Sim::new(&urdf(), Some(&table()), cfg()).unwrap());
    let f = [0.0, 15.0, -5.0];
    let cart = CartesianCommand { stiffness: [0.0; 9], damping: [0.0; 9], force: f };
    let (mut jac, mut mass, mut grav) = ([0.0; 42], [0.0; 49], [0.0; 7]);
    for _ in 0..500 {
        a.step(0.001, &cart, &[0.0; 6]).unwrap();
        b.dynamics(&mut jac, &mut mass, &mut grav).unwrap();
        let mut tau = [0.0; 7];
        for (j, t) in tau.iter_mut().enumerate() {
            *t = (0..3).map(|r| jac[r * 7 + j] * f[r]).sum();
        }
        let law = JointCommand { position: b.state().q, stiffness: [0.0; 7], damping: [0.0; 7], torque: tau };
        b.step_joint(0.001, &law, &[0.0; 6]).unwrap();
    }
    let gap = a.state().q.iter().zip(&b.state().q).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let travel = (a.state().tool.translation.vector - b.state().tool.translation.vector).norm();
    assert!(gap < 1e-6 && travel < 1e-6, "the two drives parted by {gap} rad, {travel} m");
    assert!(a.state().q.iter().zip(&q0).any(|(x, y)| (x - y).abs() > 1e-3), "the push moved the arm");
    // and a command that is no command is refused
    let bad = JointCommand { stiffness: [-1.0; 7], ..hold };
    assert!(bad.check().unwrap_err().contains("≥ 0"));
    let nan = JointCommand { torque: [f64::NAN; 7], ..hold };
    assert!(nan.check().unwrap_err().contains("NaN"));
}
