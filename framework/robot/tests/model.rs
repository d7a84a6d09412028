//! The LWR 4+ model against its DH chain, finite differences and the dynamics identities;
//! bad descriptions and arguments.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use std::path::PathBuf;
use supple_robot::{Robot, RobotError};

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/kuka_lwr4plus.urdf")
}

fn lwr() -> Robot {
    Robot::from_urdf(&urdf()).unwrap()
}

fn random_q(r: &mut rand_pcg::Pcg64Mcg, robot: &Robot) -> Vec<f64> {
    robot.joints().iter().map(|j| r.random_range(j.lower..j.upper)).collect()
}

/// Standard DH, a = 0 (PROTOCOLS.md): T = Π Rz(q) Tz(d) Rx(α).
fn dh(q: &[f64]) -> Isometry3<f64> {
    let alpha = [1.0, -1.0, -1.0, 1.0, 1.0, -1.0, 0.0].map(|a: f64| a * std::f64::consts::FRAC_PI_2);
    let d = [0.3105, 0.0, 0.40, 0.0, 0.39, 0.0, 0.078];
    let mut t = Isometry3::identity();
    for i in 0..7 {
        t = t
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q[i])
            * Translation3::new(0.0, 0.0, d[i])
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha[i]);
    }
    t
}

#[test]
fn forward_kinematics_is_the_dh_chain() {
    let mut robot = lwr();
    assert_eq!(robot.dof(), 7);
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    for _ in 0..200 {
        let q = random_q(&mut r, &robot);
        let t = robot.link_pose(&q, "flange").unwrap();
        let want = dh(&q);
        assert!((t.translation.vector - want.translation.vector).norm() < 1e-12);
        assert!(t.rotation.angle_to(&want.rotation) < 1e-12);
        // the tool frame sits 0.0857 m along the flange's z
        let tool = robot.link_pose(&q, "tool").unwrap();
        let off = want.inverse() * tool;
        assert!((off.translation.vector - Vector3::new(0.0, 0.0, 0.0857)).norm() < 1e-12);
    }
    let limits: Vec<f64> = robot.joints().iter().map(|j| j.upper.to_degrees()).collect();
    for (a, b) in limits.iter().zip([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0]) {
        assert!((a - b).abs() < 1e-4);
    }
    let effort: Vec<f64> = robot.joints().iter().map(|j| j.effort).collect();
    assert_eq!(effort, vec![176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0]);
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut robot = lwr();
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(2);
    let mut j = vec![0.0; 42];
    for link in ["tool", "link_4", "flange"] {
        for _ in 0..50 {
            let q = random_q(&mut r, &robot);
            robot.jacobian(&q, link, &mut j).unwrap();
            let t0 = robot.link_pose(&q, link).unwrap();
            let h = 1e-6;
            for k in 0..7 {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[k] += h;
                qm[k] -= h;
                let tp = robot.link_pose(&qp, link).unwrap();
                let tm = robot.link_pose(&qm, link).unwrap();
                let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                let dr = tp.rotation * tm.rotation.inverse();
                let w = dr.scaled_axis() / (2.0 * h);
                for a in 0..3 {
                    assert!((j[a * 7 + k] - v[a]).abs() < 1e-7, "{link} linear {a},{k}");
                    assert!((j[(a + 3) * 7 + k] - w[a]).abs() < 1e-7, "{link} angular {a},{k}");
                }
                let _ = t0;
            }
        }
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_matches_rnea() {
    let mut robot = lwr();
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let mut m = vec![0.0; 49];
    let mut t0 = vec![0.0; 7];
    let mut t1 = vec![0.0; 7];
    for _ in 0..100 {
        let q = random_q(&mut r, &robot);
        robot.mass_matrix(&q, &mut m).unwrap();
        let mm = nalgebra::DMatrix::from_row_slice(7, 7, &m);
        assert!((&mm - mm.transpose()).norm() < 1e-12);
        let e = mm.clone().symmetric_eigen();
        assert!(e.eigenvalues.min() > 0.0, "{}", e.eigenvalues);
        // column k of M is RNEA with q̈ = e_k, without velocity, minus gravity
        robot.gravity_torque(&q, &mut t0).unwrap();
        for k in 0..7 {
            let mut qdd = vec![0.0; 7];
            qdd[k] = 1.0;
            robot.rnea(&q, &[0.0; 7], &qdd, &mut t1).unwrap();
            for rr in 0..7 {
                assert!((t1[rr] - t0[rr] - m[rr * 7 + k]).abs() < 1e-10);
            }
        }
    }
}

#[test]
fn gravity_torque_is_the_gradient_of_the_potential() {
    let mut robot = lwr();
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(4);
    let mut g = vec![0.0; 7];
    let mut tau = vec![0.0; 7];
    for _ in 0..50 {
        let q = random_q(&mut r, &robot);
        robot.gravity_torque(&q, &mut g).unwrap();
        robot.rnea(&q, &[0.0; 7], &[0.0; 7], &mut tau).unwrap();
        assert_eq!(g, tau, "RNEA at rest is the gravity torque");
        for k in 0..7 {
            let h = 1e-6;
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[k] += h;
            qm[k] -= h;
            let vp = robot.energy(&qp, &[0.0; 7]).unwrap().1;
            let vm = robot.energy(&qm, &[0.0; 7]).unwrap().1;
            assert!((g[k] - (vp - vm) / (2.0 * h)).abs() < 1e-6, "joint {k}: {} vs {}", g[k], (vp - vm) / (2.0 * h));
        }
    }
    // straight up, the arm's weight loads no joint
    robot.gravity_torque(&[0.0; 7], &mut g).unwrap();
    assert!(g.iter().all(|v| v.abs() < 1e-12), "{g:?}");
}

#[test]
fn forward_dynamics_inverts_rnea() {
    let mut robot = lwr();
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let mut tau = vec![0.0; 7];
    let mut back = vec![0.0; 7];
    for _ in 0..100 {
        let q = random_q(&mut r, &robot);
        let qd: Vec<f64> = (0..7).map(|_| r.random_range(-2.0..2.0)).collect();
        let qdd: Vec<f64> = (0..7).map(|_| r.random_range(-5.0..5.0)).collect();
        robot.rnea(&q, &qd, &qdd, &mut tau).unwrap();
        robot.forward_dynamics(&q, &qd, &tau, &mut back).unwrap();
        for k in 0..7 {
            assert!((back[k] - qdd[k]).abs() < 1e-8, "{k}: {} vs {}", back[k], qdd[k]);
        }
    }
}

#[test]
fn a_payload_adds_its_weight() {
    let mut robot = lwr();
    let q = [0.3, 0.8, -0.2, -1.1, 0.4, 0.6, 0.0];
    let mut g0 = vec![0.0; 7];
    let mut g1 = vec![0.0; 7];
    robot.gravity_torque(&q, &mut g0).unwrap();
    robot.attach_payload("tool", 2.0, Vector3::zeros(), Matrix3::identity() * 0.01).unwrap();
    robot.gravity_torque(&q, &mut g1).unwrap();
    // the payload's weight at the tool through the Jacobian: Δτ = −Jᵀ m g
    let mut j = vec![0.0; 42];
    robot.jacobian(&q, "tool", &mut j).unwrap();
    for k in 0..7 {
        let want = -(j[2 * 7 + k] * 2.0 * -9.81);
        assert!((g1[k] - g0[k] - want).abs() < 1e-9, "{k}");
    }
    let table = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/table_payload.urdf");
    robot.attach_payload_urdf("tool", &table).unwrap();
}

#[test]
fn bad_descriptions_and_arguments_are_errors() {
    let text = std::fs::read_to_string(urdf()).unwrap();
    let e = Robot::from_urdf_str("<robot name=\"x\"><link name=", "broken.urdf").unwrap_err();
    assert!(matches!(e, RobotError::Parse { .. }), "{e}");
    assert!(e.to_string().starts_with("broken.urdf: the URDF does not parse"));
    let pris = text.replacen("<joint name=\"joint_3\" type=\"revolute\">", "<joint name=\"joint_3\" type=\"prismatic\">", 1);
    let e = Robot::from_urdf_str(&pris, "pris.urdf").unwrap_err();
    assert_eq!(e.to_string().split(':').take(2).collect::<Vec<_>>(), ["pris.urdf", " `joint_3`"]);
    assert!(e.to_string().contains("Prismatic is not supported"), "{e}");
    // a loop: link_1 also a child of link_3
    let looped =
        text.replace("</robot>", "<joint name=\"back\" type=\"fixed\"><parent link=\"link_3\"/><child link=\"link_1\"/></joint></robot>");
    let e = Robot::from_urdf_str(&looped, "loop.urdf").unwrap_err();
    assert!(e.to_string().contains("loops are not supported"), "{e}");
    // two moving branches
    let branch = text.replace(
        "</robot>",
        "<link name=\"extra\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link><joint name=\"side\" type=\"revolute\"><parent link=\"link_2\"/><child link=\"extra\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint></robot>",
    );
    let e = Robot::from_urdf_str(&branch, "branch.urdf").unwrap_err();
    assert!(e.to_string().contains("only serial chains are supported"), "{e}");
    let mut robot = lwr();
    let mut tau = vec![0.0; 7];
    let e = robot.gravity_torque(&[0.0; 6], &mut tau).unwrap_err();
    assert!(e.to_string().contains("q has 6 values; the model `kuka_lwr4plus` has 7 joints"), "{e}");
    let e = robot.rnea(&[0.0; 7], &[f64::NAN; 7], &[0.0; 7], &mut tau).unwrap_err();
    assert!(e.to_string().contains("NaN"), "{e}");
    assert!(matches!(robot.link_pose(&[0.0; 7], "gripper"), Err(RobotError::UnknownLink(_))));
    assert!(Robot::from_urdf(std::path::Path::new("/nonexistent.urdf")).is_err());
}
