//! An experiment outside the pipelines: 16 demonstrations (4 legs × 4), a 5-component
//! TP-GMM, both estimators, and each component's stiffness trace against the truth.
//!
//! cargo run --release -p supple-assembly --example learn

use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;
use supple_assembly::node::spring_wrench;
use supple_assembly::scene::{Episode, Mocap, SceneConfig, Situation};
use supple_lwr_sim::sim_api::*;
use supple_tpgmm::data::pose_frame;
use supple_tpgmm::{fit, FitOptions, Init, TaskData};

fn kt_for_print(truths: &[(usize, Matrix3<f64>, f64)], w: &[f64]) -> Matrix3<f64> {
    let mut k = Matrix3::zeros();
    let mut ws = 0.0;
    for (nn, (_, kt, _)) in truths.iter().enumerate() {
        k += kt * w[nn];
        ws += w[nn];
    }
    k / ws
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf");
    // SUPPLE_SCENE overrides the scene (RON), for experiments
    let cfg: SceneConfig = match std::env::var("SUPPLE_SCENE") {
        Ok(t) => ron::from_str(&t).expect("SUPPLE_SCENE is a SceneConfig in RON"),
        Err(_) => SceneConfig::default(),
    };
    let mut data = TaskData::new(9, 2);
    let mut truths: Vec<(usize, Matrix3<f64>, f64)> = vec![]; // (point, K_T, blend)
    let mut anchors: Vec<Vector3<f64>> = vec![];
    let mut legs = vec![];
    let mut phases = vec![];
    let mut lates = vec![];
    for leg in 0..4 {
        for rep in 0..4 {
            let seed = std::env::var("SUPPLE_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(1000u64) + (leg * 4 + rep) as u64;
            let mut sim = Sim::new(
                &root.join("kuka_lwr4plus.urdf"),
                Some(&root.join("table_payload.urdf")),
                SimConfig { seed, ..Default::default() },
            )
            .unwrap();
            let home = sim.state().tool;
            let mut ep = Episode::new(&cfg, Situation::Leg(leg), home, seed);
            let mut mocap = Mocap::new(&cfg, seed);
            let (mass, com) = sim.payload();
            let mut last = home.translation.vector;
            let mut leg_seen: Option<nalgebra::Isometry3<f64>> = None;
            let (mut t_, mut xi, mut a, mut b) = (vec![], vec![], vec![], vec![]);
            let steps = (ep.duration() * 1000.0) as usize;
            for n in 0..steps {
                let t = n as f64 * 1e-3;
                let tool = sim.state().tool;
                let x = tool.translation.vector;
                let v = (x - last) / 1e-3;
                last = x;
                let st = sim
                    .step_guided(1e-3, &CartesianCommand::FLOAT, &ep.partner_wrench(t, &tool), &ep.teacher_wrench(t, &tool, &v))
                    .unwrap();
                if let Some((_, p)) = mocap.sample(t, &ep.leg_pose(t, &tool)) {
                    leg_seen = Some(p);
                }
                // demonstrations at 100 Hz
                if n % 10 != 0 {
                    continue;
                }
                let Some(lp) = leg_seen else { continue };
                let tool = st.tool;
                let s = spring_wrench(&st.sensor, &tool, mass, com, Vector3::new(0.0, 0.0, 0.05), 9.81);
                let p = tool.translation.vector;
                t_.push(t);
                xi.extend_from_slice(&[p.x, p.y, p.z, s[0], s[1], s[2], s[3], s[4], s[5]]);
                let mut fa = vec![0.0; 81];
                let mut fb = vec![0.0; 9];
                pose_frame(&[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3], 9, &mut fa, &mut fb);
                a.extend_from_slice(&fa);
                b.extend_from_slice(&fb);
                let r = lp.rotation.to_rotation_matrix();
                let m = r.matrix();
                let rr = [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]];
                let lpv = lp.translation.vector;
                pose_frame(&rr, [lpv.x, lpv.y, lpv.z], 9, &mut fa, &mut fb);
                a.extend_from_slice(&fa);
                b.extend_from_slice(&fb);
                truths.push((data.len() + t_.len() - 1, ep.teacher_stiffness(t), ep.blend(t)));
                anchors.push(if ep.blend(t) > 0.5 { ep.anchor() } else { ep.home().translation.vector });
                legs.push(if ep.blend(t) > 0.5 { leg as i64 } else { -1 });
                // 0 moving (first 10 %), 1 moving, 2 hand-over, 3 settling in the thread, 4 screwing
                lates.push(t > ep.t2 + 1.5);
                phases.push(if t < 0.1 * ep.t1 {
                    0
                } else if t < ep.t1 {
                    1
                } else if t < ep.t2 {
                    2
                } else if t < ep.t2 + 0.5 {
                    3
                } else {
                    4
                });
            }
            data.push_demo(&format!("leg{leg}-{rep}"), &t_, &xi, &a, &b, None).unwrap();
        }
    }
    eprintln!("{} points in {} demonstrations", data.len(), data.demos.len());
    // as the tpgmm-fit job runs it: k-means, 8 restarts (SUPPLE_RESTARTS), seed 1
    let restarts = std::env::var("SUPPLE_RESTARTS").ok().and_then(|v| v.parse().ok()).unwrap_or(8);
    for init in [Init::KMeans] {
        let f = fit(&data, &FitOptions { components: 5, init, seed: 1, restarts, ..Default::default() }, |_, _| {}).unwrap();
        eprintln!("init {}: {} iterations, mean log-likelihood {:.3}", init.name(), f.iterations, f.avg_log_likelihood);
        let series = supple_tpgmm::stiffness::component_series(&f.model, &data, [3, 4, 5]).unwrap();
        let n = data.len();
        for (i, s) in series.iter().enumerate() {
            let data_i = supple_plugin_api::ComponentData {
                offsets: &s.offsets,
                forces: &s.forces,
                weights: &s.weights,
                covariances: &s.covariances,
            };
            let wls = supple_stiffness::wls_higham(&data_i).map(|k| Matrix3::from_row_slice(&k));
            let inv = supple_stiffness::inverse_covariance(&data_i, 0.01).map(|k| Matrix3::from_row_slice(&k));
            let mut kt = Matrix3::zeros();
            let mut w = 0.0;
            let mut per_leg = [0.0; 5];
            let mut per_phase = [0.0; 5];
            for (nn, (_, k, _)) in truths.iter().enumerate() {
                let h = s.weights[nn];
                kt += k * h;
                w += h;
                let l = legs[nn];
                per_leg[if l < 0 { 4 } else { l as usize }] += h;
                per_phase[phases[nn]] += h;
            }
            kt /= w;
            let wls_tr = wls.as_ref().map(|k| k.trace()).unwrap_or(f64::NAN);
            // the same weights with the true anchor instead of µ̂x: isolates the attractor's part
            let true_off: Vec<[f64; 3]> = (0..anchors.len())
                .map(|nn| {
                    let x = &data.xi[nn * 9..nn * 9 + 3];
                    [anchors[nn].x - x[0], anchors[nn].y - x[1], anchors[nn].z - x[2]]
                })
                .collect();
            let d2 = supple_plugin_api::ComponentData {
                offsets: &true_off,
                forces: &s.forces,
                weights: &s.weights,
                covariances: &s.covariances,
            };
            let wls_anchor = supple_stiffness::wls_higham(&d2).map(|k| Matrix3::from_row_slice(&k));
            // and only the screwing itself (from a second into the stiff phase)
            let late: Vec<f64> = (0..anchors.len()).map(|nn| if phases[nn] == 4 && lates[nn] { s.weights[nn] } else { 0.0 }).collect();
            let d3 =
                supple_plugin_api::ComponentData { offsets: &true_off, forces: &s.forces, weights: &late, covariances: &s.covariances };
            let d4 =
                supple_plugin_api::ComponentData { offsets: &s.offsets, forces: &s.forces, weights: &late, covariances: &s.covariances };
            let kt_late = kt_for_print(&truths, &late);
            for (what, d) in [("true anchor, late", d3), ("µ̂x, late", d4)] {
                if let Ok(k) = supple_stiffness::wls_higham(&d).map(|k| Matrix3::from_row_slice(&k)) {
                    if late.iter().sum::<f64>() > 10.0 {
                        eprintln!(
                            "    {what}: trace {:.0} against {:.0} (error {:.2})",
                            k.trace(),
                            kt_late.trace(),
                            (k - kt_late).norm() / kt_late.norm()
                        );
                    }
                }
            }
            let mu_err: f64 = (0..anchors.len())
                .map(|nn| {
                    s.weights[nn]
                        * ((s.offsets[nn][0] - true_off[nn][0]).powi(2)
                            + (s.offsets[nn][1] - true_off[nn][1]).powi(2)
                            + (s.offsets[nn][2] - true_off[nn][2]).powi(2))
                })
                .sum::<f64>()
                / s.weights.iter().sum::<f64>();
            eprintln!(
                "    with the true anchor: trace {:.0} (error {:.2}); rms |µ̂x − anchor| {:.2} mm",
                wls_anchor.as_ref().map(|k| k.trace()).unwrap_or(f64::NAN),
                wls_anchor
                    .as_ref()
                    .map(|k| (k - kt_for_print(&truths, &s.weights)).norm() / kt_for_print(&truths, &s.weights).norm())
                    .unwrap_or(f64::NAN),
                mu_err.sqrt() * 1000.0
            );
            let err = wls.as_ref().map(|k| (k - kt).norm() / kt.norm()).unwrap_or(f64::NAN);
            eprintln!(
                "  component {i}: weight {:.0} pts, by leg {:?} (last: compliant), by phase {:?} (start, moving, hand-over, settling, screwing), truth trace {:.0}, wls trace {:.0} (error {:.2}), inv-cov trace {:.0}",
                w,
                per_leg.map(|v| v.round()),
                per_phase.map(|v| v.round()),
                kt.trace(),
                wls_tr,
                err,
                inv.map(|k| k.trace()).unwrap_or(f64::NAN)
            );
            let _ = n;
        }
    }
}
