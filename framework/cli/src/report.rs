//! The `assembly-report` job: the figures and the table of the assembly, paper beside
//! supple, from what the fit and reproduce stages wrote. `report.json` holds every number
//! under stable keys (see the README); `report.html` draws them as SVG (no network, no
//! fonts to load). No wall-clock time goes into either, so the same seed gives the same
//! bytes.

use crate::svg;
use serde_json::{json, Value};
use std::path::Path;
use supple_msgs::Msg;
use supple_plugin_api::{Job, JobContext, JobInfo, ParamError, ParamSpec, Params};
use supple_runtime::mcap_io::read_recording;

/// The job.
pub struct ReportJob;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ReportParams {
    #[serde(default = "d_fit")]
    fit: String,
    #[serde(default = "d_rep")]
    reproduce: String,
    #[serde(default = "d_file")]
    file: String,
}
fn d_fit() -> String {
    "fit".into()
}
fn d_rep() -> String {
    "reproduce".into()
}
fn d_file() -> String {
    "reproduction.mcap".into()
}

/// The paper's ratios of stiff to compliant stiffness traces (Rozo et al. 2013).
const PAPER_RATIO: [(&str, f64); 2] = [("wls-higham", 10.12), ("inverse-covariance", 5.19)];

fn trace(m: &[f64]) -> f64 {
    m[0] + m[4] + m[8]
}

fn round(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (v * f).round() / f
}

struct Reproduction {
    situation: String,
    t: Vec<f64>,
    trace: Vec<f64>,
    activations: Vec<Vec<f64>>,
    safe: Vec<bool>,
    blend: Vec<(f64, f64)>,
    tool: Vec<(f64, [f64; 3])>,
    partner: Vec<(f64, [f64; 3])>,
}

fn read_reproduction(path: &Path, situation: String) -> Result<Reproduction, String> {
    let rec = read_recording(path).map_err(|e| e.to_string())?;
    let topic = |name: &str| rec.topic(name).ok_or_else(|| format!("{}: no topic `{name}`", path.display()));
    let (cmd, truth, tool, partner) = (topic("/policy/cmd")?, topic("/scene/truth")?, topic("/lwr/tool")?, topic("/scene/partner")?);
    let mut r = Reproduction { situation, t: vec![], trace: vec![], activations: vec![], safe: vec![], blend: vec![], tool: vec![], partner: vec![] };
    for (ti, _, m) in &rec.messages {
        match m {
            Msg::Impedance(i) if *ti == cmd => {
                r.t.push(i.header.stamp.as_secs_f64());
                r.trace.push(trace(&i.stiffness));
                r.activations.push(i.activations.clone());
                r.safe.push(i.safe_mode);
            }
            Msg::Impedance(i) if *ti == truth => r.blend.push((i.header.stamp.as_secs_f64(), i.activations.get(1).copied().unwrap_or(0.0))),
            Msg::PoseStamped(p) if *ti == tool => r.tool.push((p.header.stamp.as_secs_f64(), p.pose.position.to_array())),
            Msg::WrenchStamped(w) if *ti == partner => r.partner.push((w.header.stamp.as_secs_f64(), w.wrench.force.to_array())),
            _ => {}
        }
    }
    Ok(r)
}

fn blend_at(r: &Reproduction, t: f64) -> f64 {
    match r.blend.binary_search_by(|p| p.0.total_cmp(&t)) {
        Ok(k) => r.blend[k].1,
        Err(0) => 0.0,
        Err(k) => r.blend[k - 1].1,
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

fn task_figures(r: &Reproduction) -> Value {
    let compliant: Vec<usize> = (0..r.t.len()).filter(|&k| blend_at(r, r.t[k]) < 0.01).collect();
    let stiff: Vec<usize> = (0..r.t.len()).filter(|&k| blend_at(r, r.t[k]) > 0.99).collect();
    let dt = if r.t.len() > 1 { r.t[1] - r.t[0] } else { 0.001 };
    let k_moving = mean(compliant.iter().map(|&k| r.trace[k]));
    let k_screwing = mean(stiff.iter().map(|&k| r.trace[k]));
    let ncomp = r.activations.first().map_or(0, |a| a.len());
    let mean_h: Vec<f64> = (0..ncomp).map(|i| mean(stiff.iter().map(|&k| r.activations[k][i]))).collect();
    let dominant = mean_h.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, h)| (i, *h));
    let pos_at = |t: f64| r.tool.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).map(|p| p.1);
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
    let push = r.partner.iter().filter(|p| blend_at(r, p.0) < 0.01).map(|p| (p.1[0].powi(2) + p.1[1].powi(2) + p.1[2].powi(2)).sqrt()).fold(0.0, f64::max);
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

impl Job for ReportJob {
    fn info(&self) -> JobInfo {
        JobInfo {
            name: "assembly-report".into(),
            doc: "report.json and report.html of the assembly: estimators beside the paper and the truth, task figures".into(),
            params: vec![
                ParamSpec::optional("fit", "String", "\"fit\"", "the fit stage"),
                ParamSpec::optional("reproduce", "String", "\"reproduce\"", "the reproduce stage"),
                ParamSpec::optional("file", "String", "\"reproduction.mcap\"", "each reproduction's recording"),
            ],
        }
    }
    fn check(&self, params: &Params) -> Result<(), ParamError> {
        let _: ReportParams = params.parse()?;
        Ok(())
    }
    fn run(&self, params: &Params, ctx: &JobContext, progress: &mut dyn FnMut(&str)) -> Result<String, String> {
        let p: ReportParams = params.parse().map_err(|e| e.to_string())?;
        let fit: Value = serde_json::from_slice(&std::fs::read(ctx.run_dir.join(&p.fit).join("fit.json")).map_err(|e| format!("fit.json: {e}"))?)
            .map_err(|e| format!("fit.json: {e}"))?;
        // each run's overrides (written by the runtime) name its situation
        let rep_dir = ctx.run_dir.join(&p.reproduce);
        let mut runs: Vec<_> = std::fs::read_dir(&rep_dir).map_err(|e| format!("{}: {e}", rep_dir.display()))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
        runs.sort();
        let mut reproductions = vec![];
        for run in &runs {
            let situation = std::fs::read_to_string(run.join("overrides.txt")).unwrap_or_default();
            let situation = situation.lines().find_map(|l| l.strip_prefix("scene.situation=")).unwrap_or("?").to_string();
            reproductions.push(read_reproduction(&run.join(&p.file), situation)?);
        }
        progress(&format!("{} reproductions", reproductions.len()));
        // estimators: traces, truth, errors, stiff-to-compliant ratios beside the paper
        let mut estimators = serde_json::Map::new();
        let mut bars_series = vec![];
        let mut ncomp = 0;
        for (name, paper) in PAPER_RATIO {
            let Some(e) = fit["estimators"].get(name) else { continue };
            let traces: Vec<f64> = e["stiffness_trace"].as_array().map(|a| a.iter().filter_map(|v| v.as_f64()).collect()).unwrap_or_default();
            let truth: Vec<f64> = e["truth_stiffness"].as_array().map(|a| a.iter().map(|m| trace(&m.as_array().map(|x| x.iter().filter_map(|v| v.as_f64()).collect::<Vec<_>>()).unwrap_or_default())).collect()).unwrap_or_default();
            ncomp = traces.len();
            // the compliant component is the one the truth makes least stiff
            let compliant = truth.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map(|x| x.0).unwrap_or(0);
            let stiff_mean = mean(traces.iter().enumerate().filter(|(i, _)| *i != compliant).map(|(_, t)| *t));
            estimators.insert(
                name.into(),
                json!({
                    "stiffness_trace": traces.iter().map(|t| round(*t, 1)).collect::<Vec<_>>(),
                    "truth_trace": truth.iter().map(|t| round(*t, 1)).collect::<Vec<_>>(),
                    "relative_error": e["relative_error"],
                    "compliant_component": compliant,
                    "stiff_to_compliant_ratio": round(stiff_mean / traces.get(compliant).copied().unwrap_or(f64::NAN), 3),
                    "paper_stiff_to_compliant_ratio": paper,
                }),
            );
            bars_series.push((name.to_string(), traces));
            if name == "wls-higham" {
                bars_series.push(("ground truth".to_string(), truth));
            }
        }
        let tasks: Vec<Value> = reproductions.iter().map(task_figures).collect();
        let report = json!({
            "format_version": 1,
            "fit": { "demos": fit["demos"], "points": fit["points"], "components": fit["components"], "iterations": fit["iterations"], "avg_log_likelihood": fit["avg_log_likelihood"], "bic": fit["bic"] },
            "estimators": estimators,
            "reproductions": tasks,
        });
        let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        supple_plugin_api::fs::write_atomic(&ctx.run_dir.join("report.json"), text.as_bytes())?;
        // the HTML
        let labels: Vec<String> = (0..ncomp).map(|i| format!("component {i}")).collect();
        let mut html = String::from("<!doctype html><html><head><meta charset=\"utf-8\"><title>supple: collaborative table assembly</title><style>body{font-family:sans-serif;max-width:900px;margin:2em auto}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}</style></head><body>");
        html.push_str("<h1>Collaborative table assembly</h1><p>Rozo, Calinon, Caldwell, Jiménez, Torras, AAAI 2013, reproduced in simulation by supple.</p>");
        html.push_str("<h2>Stiffness of each component (paper Fig. 5)</h2>");
        html.push_str(&svg::bars("Stiffness trace per component", "trace, N/m", &labels, &bars_series));
        html.push_str("<h2>Paper beside supple</h2><table><tr><th>estimator</th><th>stiff / compliant, paper</th><th>stiff / compliant, supple</th><th>relative error per component</th></tr>");
        for (name, e) in &estimators {
            html.push_str(&format!(
                "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                e["paper_stiff_to_compliant_ratio"], e["stiff_to_compliant_ratio"], e["relative_error"]
            ));
        }
        html.push_str("</table><h2>Reproductions (paper Figs. 6 and 8)</h2><table><tr><th>situation</th><th>trace moving</th><th>trace screwing</th><th>ratio</th><th>component</th><th>deflection, mm</th><th>push, N</th><th>table moved, mm</th><th>safe mode</th></tr>");
        for t in &tasks {
            html.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                t["situation"].as_str().unwrap_or("?"), t["stiffness_trace_moving"], t["stiffness_trace_screwing"], t["screwing_to_moving_ratio"],
                t["screwing_component"], t["deflection_screwing_mm"], t["peak_push_moving_n"], t["table_moved_mm"], t["safe_mode_fraction"]
            ));
        }
        html.push_str("</table>");
        for r in &reproductions {
            let step = (r.t.len() / 600).max(1);
            let trace_pts: Vec<(f64, f64)> = r.t.iter().zip(&r.trace).step_by(step).map(|(t, k)| (*t, *k)).collect();
            let t_stiff = r.blend.iter().find(|b| b.1 > 0.99).map(|b| b.0);
            let t_hand = r.blend.iter().find(|b| b.1 >= 0.01).map(|b| b.0);
            let end = r.t.last().copied().unwrap_or(0.0);
            let mut spans = vec![];
            if let (Some(a), Some(b)) = (t_hand, t_stiff) {
                spans.push(("moving".to_string(), 0.0, a));
                spans.push(("screwing".to_string(), b, end));
            }
            html.push_str(&svg::lines(&format!("{}: commanded stiffness", r.situation), "time, s", "trace, N/m", &[("trace of K".into(), trace_pts)], &spans));
            let ncomp = r.activations.first().map_or(0, |a| a.len());
            let acts: Vec<(String, Vec<(f64, f64)>)> = (0..ncomp)
                .map(|i| (format!("h{i}"), r.t.iter().zip(&r.activations).step_by(step).map(|(t, a)| (*t, a[i])).collect()))
                .collect();
            html.push_str(&svg::lines(&format!("{}: activations", r.situation), "time, s", "h", &acts, &spans));
        }
        html.push_str("</body></html>\n");
        supple_plugin_api::fs::write_atomic(&ctx.run_dir.join("report.html"), html.as_bytes())?;
        Ok(format!("report.json and report.html in {}", ctx.run_dir.display()))
    }
}
