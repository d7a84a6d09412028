//! The `assembly-report` job: the figures and the table of the assembly, paper beside
//! supple, from what the fit and reproduce stages wrote. `report.json` holds every number
//! under stable keys (see the README); `report.html` draws them as SVG (no network, no
//! fonts to load). No wall-clock time goes into either, so the same seed gives the same
//! bytes.

mod comparison;
mod figures;
mod reproduction;
mod svg;

use comparison::paper_comparison;
use figures::{envelope_figure, gaussians_figure};
use reproduction::{mean, read_reproduction, round, task_figures, trace};
use serde_json::{json, Value};
use supple_plugin_api::{DeclaredParams, Job, JobContext, JobInfo, ParamError, Params};
use supple_stiffness::relative_frobenius;

/// The job.
pub struct ReportJob;

/// The task figures of one reproduction recording (those `report.json` gives under
/// `reproductions`): time per phase, stiffness trace moving and screwing and their ratio,
/// the component carrying the screwing, the table's deflection and travel, the share of
/// commands in safe mode. `situation` labels it.
pub fn reproduction_figures(recording: &std::path::Path, situation: &str) -> Result<Value, String> {
    read_reproduction(recording, situation.to_string()).map(|r| task_figures(&r))
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ReportParams {
    /// the fit stage
    #[param(default = "fit")]
    fit: String,
    /// the reproduce stage
    #[param(default = "reproduce")]
    reproduce: String,
    /// each reproduction's recording
    #[param(default = "reproduction.mcap")]
    file: String,
}

/// "Choosing K", where the fit stage swept it: the BIC over K and, by cross-validation,
/// the mean held-out log-likelihood per point, the chosen K marked.
fn components_chart(fit: &Value) -> Option<String> {
    let curve = |key: &str, field: &str| -> Vec<(f64, f64)> {
        fit[key]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|e| Some((e["components"].as_f64()?, e[field].as_f64().unwrap_or(f64::NAN))))
            .collect()
    };
    let bic = curve("bic_by_components", "bic");
    if bic.len() < 2 {
        return None;
    }
    let chosen = fit["components"].as_f64();
    let by = fit["selected_by"].as_str().unwrap_or("bic");
    let mut s =
        format!("<h2>Choosing K</h2><p>K = {} chosen by {by}, from {} candidates (the dashed line).</p>", fit["components"], bic.len());
    s.push_str(&svg::curves("BIC over K (lower is better)", "K", "BIC", &[("BIC".to_string(), bic)], chosen));
    let cv = curve("cv_by_components", "mean_heldout_log_likelihood");
    if cv.len() >= 2 {
        s.push_str(&svg::curves(
            "Held-out log-likelihood per point, leave one demonstration out (higher is better)",
            "K",
            "mean log-likelihood",
            &[("cross-validation".to_string(), cv)],
            chosen,
        ));
    }
    Some(s)
}

/// The estimators the report shows, in its order, with the paper's ratio of stiff to
/// compliant stiffness traces (Rozo et al. 2013) where it gave one: the convex estimate
/// (`sdp`, Rozo et al. 2016) came after it, the joint `impedance` estimate is supple's.
const PAPER_RATIO: [(&str, Option<f64>); 4] =
    [("wls-higham", Some(10.12)), ("inverse-covariance", Some(5.19)), ("sdp", None), ("impedance", None)];

impl Job for ReportJob {
    fn info(&self) -> JobInfo {
        JobInfo {
            name: "assembly-report".into(),
            doc: "report.json and report.html of the assembly: estimators beside the paper and the truth, task figures".into(),
            params: ReportParams::specs(),
        }
    }
    fn check(&self, params: &Params, _: &JobContext) -> Result<(), ParamError> {
        let _: ReportParams = params.parse()?;
        Ok(())
    }
    fn run(&self, params: &Params, ctx: &JobContext, progress: &mut dyn FnMut(&str)) -> Result<String, String> {
        let p: ReportParams = params.parse().map_err(|e| e.to_string())?;
        let fit: Value =
            serde_json::from_slice(&std::fs::read(ctx.run_dir.join(&p.fit).join("fit.json")).map_err(|e| format!("fit.json: {e}"))?)
                .map_err(|e| format!("fit.json: {e}"))?;
        // each run's overrides (written by the runtime) name its situation
        // (a lab's session learns before it reproduces on the arm: no stage, no reproductions)
        let rep_dir = ctx.run_dir.join(&p.reproduce);
        let mut runs: Vec<_> = match rep_dir.exists() {
            true => std::fs::read_dir(&rep_dir)
                .map_err(|e| format!("{}: {e}", rep_dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect(),
            false => vec![],
        };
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
        // per estimator: its mean stiff trace, its matrices and the truth's
        type Matrices = Vec<Vec<f64>>;
        let mut stiff_means: Vec<(&str, f64, Matrices, Matrices)> = vec![];
        let matrices = |v: &Value| -> Vec<Vec<f64>> {
            v.as_array().into_iter().flatten().map(|m| m.as_array().into_iter().flatten().filter_map(|x| x.as_f64()).collect()).collect()
        };
        for (name, paper) in PAPER_RATIO {
            let Some(e) = fit["estimators"].get(name) else { continue };
            let traces: Vec<f64> =
                e["stiffness_trace"].as_array().map(|a| a.iter().filter_map(|v| v.as_f64()).collect()).unwrap_or_default();
            let traces_of = |m: &Matrices| -> Vec<f64> { m.iter().map(|m| if m.len() == 9 { trace(m) } else { f64::NAN }).collect() };
            let truth_m = matrices(&e["truth_stiffness"]);
            let truth = traces_of(&truth_m);
            let steady = traces_of(&matrices(&e["truth_stiffness_steady"]));
            ncomp = traces.len();
            // the compliant component is the one the truth makes least stiff
            let compliant = truth.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map(|x| x.0).unwrap_or(0);
            let stiff_mean = mean(traces.iter().enumerate().filter(|(i, _)| *i != compliant).map(|(_, t)| *t));
            stiff_means.push((name, stiff_mean, matrices(&e["stiffness"]), truth_m));
            estimators.insert(
                name.into(),
                json!({
                    "stiffness_trace": traces.iter().map(|t| round(*t, 1)).collect::<Vec<_>>(),
                    "truth_trace": truth.iter().map(|t| round(*t, 1)).collect::<Vec<_>>(),
                    "relative_error": e["relative_error"],
                    "truth_trace_steady": steady.iter().map(|t| round(*t, 1)).collect::<Vec<_>>(),
                    "relative_error_steady": e["relative_error_steady"],
                    "truth_blending_share": e["truth_blending_share"],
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
        // the inverse covariance scaled to WLS + Higham's range (its mean stiff trace made
        // equal), as the paper compares them, and its errors against the truth so scaled
        let of = |n: &str| stiff_means.iter().find(|x| x.0 == n);
        if let (Some((_, w, _, _)), Some((_, ic, mats, truths))) = (of("wls-higham"), of("inverse-covariance")) {
            let scale = w / ic;
            if scale.is_finite() && mats.len() == truths.len() && mats.iter().chain(truths).all(|m| m.len() == 9) {
                let errs: Vec<f64> = mats.iter().zip(truths).map(|(k, t)| relative_frobenius(k, t, scale)).collect();
                if let Some(Value::Object(o)) = estimators.get_mut("inverse-covariance") {
                    o.insert("scale_to_wls".into(), json!(round(scale, 4)));
                    o.insert("scaled_relative_error".into(), json!(errs));
                }
            }
        }
        let tasks: Vec<Value> = reproductions.iter().map(task_figures).collect();
        let comparison = paper_comparison(&estimators, &fit["demonstrations"], &tasks);
        let mut fit_block = json!({ "demos": fit["demos"], "points": fit["points"], "components": fit["components"], "iterations": fit["iterations"], "avg_log_likelihood": fit["avg_log_likelihood"], "bic": fit["bic"] });
        // where the fit stage swept K: each criterion's curve
        for key in ["selected_by", "bic_by_components", "cv_by_components"] {
            if !fit[key].is_null() {
                fit_block[key] = fit[key].clone();
            }
        }
        let report = json!({
            "paper_comparison": comparison,
            "format_version": 1,
            "fit": fit_block,
            "demonstrations": fit["demonstrations"],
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
        if let Some(chart) = components_chart(&fit) {
            html.push_str(&chart);
        }
        html.push_str("<h2>Paper beside supple</h2><table><tr><th>estimator</th><th>stiff / compliant, paper</th><th>stiff / compliant, supple</th><th>relative error per component</th><th>against the steady truth</th><th>scaled to WLS + Higham's range</th></tr>");
        let pct = |v: &Value| {
            v.as_array()
                .map(|a| a.iter().map(|x| format!("{:.1} %", x.as_f64().unwrap_or(f64::NAN) * 100.0)).collect::<Vec<_>>().join(", "))
                .unwrap_or_default()
        };
        for (name, e) in &estimators {
            html.push_str(&format!(
                "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                if e["paper_stiff_to_compliant_ratio"].is_null() {
                    "—".to_string()
                } else {
                    e["paper_stiff_to_compliant_ratio"].to_string()
                },
                e["stiff_to_compliant_ratio"],
                pct(&e["relative_error"]),
                pct(&e["relative_error_steady"]),
                pct(&e["scaled_relative_error"])
            ));
        }
        html.push_str("</table><h2>The paper's claims, and where supple differs</h2><table><tr><th>claim</th><th>paper</th><th>supple</th><th>agrees</th><th>why it differs</th></tr>");
        for c in &comparison {
            let show = |v: &Value| match v {
                Value::String(s) => s.clone(),
                Value::Null => String::new(),
                v => v.to_string(),
            };
            html.push_str(&format!(
                "<tr><td style=\"text-align:left\">{}</td><td>{}</td><td>{}</td><td>{}</td><td style=\"text-align:left\">{}</td></tr>",
                show(&c["claim"]),
                show(&c["paper"]),
                show(&c["supple"]),
                if c["agrees"] == true { "yes" } else { "no" },
                show(&c["why"])
            ));
        }
        html.push_str("</table><h2>Which component is stiff for which leg (demonstrations)</h2><table><tr><th>demonstration</th><th>component</th><th>mean activation while screwing</th></tr>");
        for d in fit["demonstrations"].as_array().into_iter().flatten() {
            html.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{:.3}</td></tr>",
                d["situation"].as_str().unwrap_or("?"),
                d["stiff_component"],
                d["activation"].as_f64().unwrap_or(f64::NAN)
            ));
        }
        html.push_str("</table><h2>Reproductions (paper Figs. 6 and 8)</h2><table><tr><th>situation</th><th>trace moving</th><th>trace screwing</th><th>ratio</th><th>component</th><th>deflection, mm</th><th>push, N</th><th>table moved, mm</th><th>safe mode</th></tr>");
        for t in &tasks {
            html.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                t["situation"].as_str().unwrap_or("?"),
                t["stiffness_trace_moving"],
                t["stiffness_trace_screwing"],
                t["screwing_to_moving_ratio"],
                t["screwing_component"],
                t["deflection_screwing_mm"],
                t["peak_push_moving_n"],
                t["table_moved_mm"],
                t["safe_mode_fraction"]
            ));
        }
        html.push_str("</table>");
        let model = supple_tpgmm::TpGmm::load(&ctx.run_dir.join(&p.fit).join("model-wls-higham.ron")).ok();
        if let Some(m) = &model {
            html.push_str("<h2>The model during each screwing (paper Fig. 4)</h2>");
            for r in &reproductions {
                if let Some(f) = gaussians_figure(r, m) {
                    html.push_str(&f);
                }
            }
        }
        html.push_str("<h2>Stiffness envelope, force and torque (paper Fig. 7)</h2>");
        for r in reproductions.iter().take(1) {
            html.push_str(&envelope_figure(r));
        }
        html.push_str("<h2>Stiffness and activations over time (paper Figs. 6 and 8)</h2>");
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
            html.push_str(&svg::lines(
                &format!("{}: commanded stiffness", r.situation),
                "time, s",
                "trace, N/m",
                &[("trace of K".into(), trace_pts)],
                &spans,
            ));
            let ncomp = r.activations.first().map_or(0, |a| a.len());
            let acts: Vec<svg::Line> = (0..ncomp)
                .map(|i| (format!("h{i}"), r.t.iter().zip(&r.activations).step_by(step).map(|(t, a)| (*t, a[i])).collect()))
                .collect();
            html.push_str(&svg::lines(&format!("{}: activations", r.situation), "time, s", "h", &acts, &spans));
        }
        html.push_str("</body></html>\n");
        supple_plugin_api::fs::write_atomic(&ctx.run_dir.join("report.html"), html.as_bytes())?;
        Ok(format!("report.json and report.html in {}", ctx.run_dir.display()))
    }
}
