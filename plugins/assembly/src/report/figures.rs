//! The report's figures after the paper's: Fig. 4 (the Gaussians near the tool while
//! screwing) and Fig. 7 (the tool path in its stiffness envelope, force and torque).

use super::reproduction::{blend_at, nearest, trace, Reproduction};
use super::svg;

/// Paper Fig. 4: the model's Gaussians at the middle of the screwing, projected on the
/// tool's x-y plane (1σ ellipses), each labelled with its stiffness trace.
pub(super) fn gaussians_figure(r: &Reproduction, model: &supple_tpgmm::TpGmm) -> Option<String> {
    use nalgebra::{Matrix2, Matrix3, UnitQuaternion, Vector3};
    let st = model.stiffness.as_ref()?;
    let stiff: Vec<usize> = (0..r.t.len()).filter(|&k| blend_at(r, r.t[k]) > 0.99).collect();
    let k = *stiff.get(stiff.len() / 2)?;
    let t = r.t[k];
    let near = |v: &[(f64, [f64; 6])]| nearest(v, t).map(|i| v[i].1);
    let ti = nearest(&r.tool, t)?;
    let x = Vector3::from(r.tool[ti].1);
    let q = r.tool_rot[ti];
    let rt = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)).to_rotation_matrix();
    let w = near(&r.spring)?;
    let leg = r.leg.iter().rfind(|l| l.0 <= t + 1e-9)?.1;
    let rl = supple_tpgmm::node::rotation(&leg.orientation)?;
    let d = model.dim;
    if d != 9 || model.frames != 2 {
        return None;
    }
    let mut a = vec![0.0; 2 * 81];
    let mut b = vec![0.0; 18];
    for i in 0..9 {
        a[i * 9 + i] = 1.0;
    }
    let (a1, b1) = a.split_at_mut(81);
    let _ = a1;
    let (_, bb1) = b.split_at_mut(9);
    supple_tpgmm::data::pose_frame(&rl, leg.position.to_array(), 9, b1, bb1);
    let xi = [x.x, x.y, x.z, w[0], w[1], w[2], w[3], w[4], w[5]];
    let mut kernel = supple_tpgmm::gauss::kernel_for(model).ok()?;
    kernel.step(&xi, &a, &b, true).ok()?;
    let mut items = vec![];
    for i in 0..model.components {
        let mu = Vector3::new(kernel.mu_hat()[i * 9], kernel.mu_hat()[i * 9 + 1], kernel.mu_hat()[i * 9 + 2]);
        let c = Matrix3::from_row_slice(&kernel.position_cov()[i * 9..i * 9 + 9]);
        let local = rt.transpose() * (mu - x);
        let cl = rt.transpose() * c * rt.into_inner();
        let c2 = Matrix2::new(cl[(0, 0)], cl[(0, 1)], cl[(1, 0)], cl[(1, 1)]);
        let Some(ch) = c2.cholesky() else { continue };
        let l = ch.l();
        if l.norm() > 0.2 || (local.x.powi(2) + local.y.powi(2)).sqrt() > 0.05 {
            continue; // far from the tool or spread over the workspace: nothing to see here
        }
        let path: Vec<(f64, f64)> = (0..48)
            .map(|s| {
                let th = std::f64::consts::TAU * s as f64 / 48.0;
                let p = l * nalgebra::Vector2::new(th.cos(), th.sin());
                (local.x + p.x, local.y + p.y)
            })
            .collect();
        items.push((format!("{i}: {:.0} N/m", trace(&st.matrices[i])), path, (local.x, local.y)));
    }
    Some(svg::ellipses(&format!("{}: Gaussians near the tool, its x-y plane, t = {t:.1} s (1σ)", r.situation), &items))
}

/// Paper Fig. 7: the tool's path along x, y, z with the commanded stiffness as a band
/// (half-width proportional to the stiffness along that axis), then force and torque.
pub(super) fn envelope_figure(r: &Reproduction) -> String {
    let step = (r.t.len() / 400).max(1);
    let kmax = r.stiffness.iter().flat_map(|k| [k[0], k[4], k[8]]).fold(1e-9f64, f64::max);
    let x0 = r.tool.first().map(|p| p.1).unwrap_or([0.0; 3]);
    let pos_at = |t: f64| nearest(&r.tool, t).map(|i| r.tool[i].1).unwrap_or(x0);
    let axes = ["x", "y", "z"];
    let series: Vec<svg::Band> = (0..3)
        .map(|a| {
            let pts =
                r.t.iter()
                    .zip(&r.stiffness)
                    .step_by(step)
                    .map(|(t, k)| (*t, (pos_at(*t)[a] - x0[a]) * 1000.0, 5.0 * k[a * 4] / kmax))
                    .collect();
            (format!("{} (band: K{}{})", axes[a], axes[a], axes[a]), pts)
        })
        .collect();
    let mut s =
        svg::bands(&format!("{}: tool path, mm, with the stiffness envelope", r.situation), "time, s", "mm from the start", &series);
    let fs: Vec<svg::Line> =
        (0..3).map(|a| (format!("F{}", axes[a]), r.spring.iter().step_by(step).map(|p| (p.0, p.1[a].abs())).collect())).collect();
    s.push_str(&svg::lines(&format!("{}: spring force (magnitude per axis)", r.situation), "time, s", "N", &fs, &[]));
    let ts: Vec<svg::Line> =
        (0..3).map(|a| (format!("T{}", axes[a]), r.spring.iter().step_by(step).map(|p| (p.0, p.1[a + 3].abs())).collect())).collect();
    s.push_str(&svg::lines(&format!("{}: spring torque (magnitude per axis)", r.situation), "time, s", "N·m", &ts, &[]));
    s
}
