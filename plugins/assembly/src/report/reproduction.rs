//! One reproduction, read from its recording, and the task figures of it that
//! `report.json` gives (time per phase, stiffness while moving and screwing, the component
//! that carries the screwing, the table's deflection and travel).

use serde_json::{json, Value};
use std::path::Path;
use supple_msgs::Msg;
use supple_recording::read_recording;

pub(super) fn trace(m: &[f64]) -> f64 {
    m[0] + m[4] + m[8]
}

pub(super) fn round(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (v * f).round() / f
}

pub(super) struct Reproduction {
    pub(super) situation: String,
    pub(super) t: Vec<f64>,
    pub(super) trace: Vec<f64>,
    pub(super) activations: Vec<Vec<f64>>,
    pub(super) safe: Vec<bool>,
    pub(super) blend: Vec<(f64, f64)>,
    pub(super) tool: Vec<(f64, [f64; 3])>,
    pub(super) tool_rot: Vec<supple_msgs::Quaternion>,
    pub(super) partner: Vec<(f64, [f64; 3])>,
    pub(super) spring: Vec<(f64, [f64; 6])>,
    pub(super) leg: Vec<(f64, supple_msgs::Pose)>,
    pub(super) stiffness: Vec<[f64; 9]>,
}

pub(super) fn read_reproduction(path: &Path, situation: String) -> Result<Reproduction, String> {
    let rec = read_recording(path).map_err(|e| e.to_string())?;
    let topic = |name: &str| rec.topic(name).ok_or_else(|| format!("{}: no topic `{name}`", path.display()));
    let (cmd, truth, tool, partner) = (topic("/policy/cmd")?, topic("/scene/truth")?, topic("/lwr/tool")?, topic("/scene/partner")?);
    let (spring, leg) = (topic("/load/spring")?, topic("/scene/leg")?);
    let mut r = Reproduction {
        situation,
        t: vec![],
        trace: vec![],
        activations: vec![],
        safe: vec![],
        blend: vec![],
        tool: vec![],
        tool_rot: vec![],
        partner: vec![],
        spring: vec![],
        leg: vec![],
        stiffness: vec![],
    };
    for (ti, _, m) in &rec.messages {
        match m {
            Msg::Impedance(i) if *ti == cmd => {
                r.t.push(i.header.stamp.as_secs_f64());
                r.trace.push(trace(&i.stiffness));
                r.activations.push(i.activations.clone());
                r.safe.push(i.safe_mode);
                r.stiffness.push(i.stiffness);
            }
            Msg::Impedance(i) if *ti == truth => r.blend.push((i.header.stamp.as_secs_f64(), i.activations.get(1).copied().unwrap_or(0.0))),
            Msg::PoseStamped(p) if *ti == tool => {
                r.tool.push((p.header.stamp.as_secs_f64(), p.pose.position.to_array()));
                r.tool_rot.push(p.pose.orientation);
            }
            Msg::PoseStamped(p) if *ti == leg => r.leg.push((p.header.stamp.as_secs_f64(), p.pose)),
            Msg::WrenchStamped(w) if *ti == partner => r.partner.push((w.header.stamp.as_secs_f64(), w.wrench.force.to_array())),
            Msg::WrenchStamped(w) if *ti == spring => {
                let (f, q) = (w.wrench.force, w.wrench.torque);
                r.spring.push((w.header.stamp.as_secs_f64(), [f.x, f.y, f.z, q.x, q.y, q.z]));
            }
            _ => {}
        }
    }
    // the episode is the span of the scene's messages: commands before it (the policy
    // waiting for the scene's host to join) and after it (hosts of a spread pipeline that
    // ran on after the scene's host ended) are not the task's
    if let (Some(&(start, _)), Some(&(end, _))) = (r.blend.first(), r.blend.last()) {
        let (from, to) = (r.t.partition_point(|t| *t < start), r.t.partition_point(|t| *t <= end));
        r.t = r.t[from..to].to_vec();
        r.trace = r.trace[from..to].to_vec();
        r.activations = r.activations[from..to].to_vec();
        r.safe = r.safe[from..to].to_vec();
        r.stiffness = r.stiffness[from..to].to_vec();
    }
    Ok(r)
}

/// The index of the sample nearest to t in a series sorted by time (the earlier on a tie).
pub(super) fn nearest<T>(series: &[(f64, T)], t: f64) -> Option<usize> {
    if series.is_empty() {
        return None;
    }
    let i = series.partition_point(|p| p.0 < t);
    if i == 0 {
        return Some(0);
    }
    if i == series.len() {
        return Some(i - 1);
    }
    Some(if (series[i - 1].0 - t).abs() <= (series[i].0 - t).abs() { i - 1 } else { i })
}

pub(super) fn blend_at(r: &Reproduction, t: f64) -> f64 {
    match r.blend.binary_search_by(|p| p.0.total_cmp(&t)) {
        Ok(k) => r.blend[k].1,
        Err(0) => 0.0,
        Err(k) => r.blend[k - 1].1,
    }
}

pub(super) fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

pub(super) fn task_figures(r: &Reproduction) -> Value {
    let compliant: Vec<usize> = (0..r.t.len()).filter(|&k| blend_at(r, r.t[k]) < 0.01).collect();
    let stiff: Vec<usize> = (0..r.t.len()).filter(|&k| blend_at(r, r.t[k]) > 0.99).collect();
    // the mean step: on the wall clock the first interval is not the rest's
    let dt = if r.t.len() > 1 { (r.t[r.t.len() - 1] - r.t[0]) / (r.t.len() - 1) as f64 } else { 0.001 };
    let k_moving = mean(compliant.iter().map(|&k| r.trace[k]));
    let k_screwing = mean(stiff.iter().map(|&k| r.trace[k]));
    let ncomp = r.activations.first().map_or(0, |a| a.len());
    let mean_h: Vec<f64> = (0..ncomp).map(|i| mean(stiff.iter().map(|&k| r.activations[k][i]))).collect();
    let dominant = mean_h.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, h)| (i, *h));
    let pos_at = |t: f64| nearest(&r.tool, t).map(|i| r.tool[i].1);
    let dist = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    // deflection while screwing: how far the table gives about where it settles, once the
    // policy has brought it to the leg (the first second of the screwing phase excluded)
    let settled: Vec<[f64; 3]> = stiff.iter().filter(|&&k| r.t[k] - r.t[stiff[0]] >= 1.0).filter_map(|&k| pos_at(r.t[k])).collect();
    let deflection = if settled.is_empty() {
        f64::NAN
    } else {
        let n = settled.len() as f64;
        let c = settled.iter().fold([0.0; 3], |a, x| [a[0] + x[0] / n, a[1] + x[1] / n, a[2] + x[2] / n]);
        settled.iter().map(|x| dist(*x, c)).fold(0.0, f64::max)
    };
    let moved = match r.tool.first() {
        Some((_, x0)) => r.tool.iter().filter(|p| blend_at(r, p.0) < 0.01).map(|p| dist(p.1, *x0)).fold(0.0, f64::max),
        None => f64::NAN,
    };
    let push = r
        .partner
        .iter()
        .filter(|p| blend_at(r, p.0) < 0.01)
        .map(|p| (p.1[0].powi(2) + p.1[1].powi(2) + p.1[2].powi(2)).sqrt())
        .fold(0.0, f64::max);
    json!({
        "situation": r.situation,
        "seconds_moving": round(compliant.len() as f64 * dt, 3),
        "seconds_handover": round((r.t.len() - compliant.len() - stiff.len()) as f64 * dt, 3),
        "seconds_screwing": round(stiff.len() as f64 * dt, 3),
        "stiffness_trace_moving": round(k_moving, 1),
        "stiffness_trace_screwing": round(k_screwing, 1),
        "screwing_to_moving_ratio": round(k_screwing / k_moving, 3),
        "screwing_component": dominant.map(|d| d.0),
        "screwing_component_activation": dominant.map(|d| round(d.1, 4)),
        "deflection_screwing_mm": round(deflection * 1000.0, 3),
        "peak_push_moving_n": round(push, 3),
        "table_moved_mm": round(moved * 1000.0, 3),
        "safe_mode_fraction": round(r.safe.iter().filter(|s| **s).count() as f64 / r.safe.len().max(1) as f64, 4),
    })
}
