//! Staged files: stages run in order (record the demonstrations, fit, reproduce, report),
//! each a pipeline run once per combination of its sweep, or an offline job. Everything is
//! checked before the first stage starts; stage `s` writes under `<run dir>/s`, run `k` of
//! a `Runs` stage under `<run dir>/s/<kk>`.

use crate::diag::{Diagnostic, Diagnostics};
use crate::pipeline::{self, Override, StageKind, StagesDecl};
use crate::registry::Registry;
use crate::scheduler::{node_seed, run, write_json_atomic, RunError, RunOptions};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use supple_plugin_api::JobContext;

/// Every combination of a sweep, as override lists (one empty list for no sweep).
pub fn combinations(sweep: &[(String, Vec<String>, crate::sron::Span)]) -> Vec<Vec<(String, String)>> {
    let mut out: Vec<Vec<(String, String)>> = vec![vec![]];
    for (target, values, _) in sweep {
        let mut next = vec![];
        for prefix in &out {
            for v in values {
                let mut c = prefix.clone();
                c.push((target.clone(), v.clone()));
                next.push(c);
            }
        }
        out = next;
    }
    out
}

/// The runs of a `Runs` stage: every combination of the sweep, `repeat` times each, and
/// each run of a sim-clock pipeline (`seeded`) with a clock seed of its own (derived from
/// the file's seed, the stage's name and the run's index) unless the sweep sets
/// `clock.seed`. A wall clock has no seed.
pub fn stage_runs(
    file_seed: u64,
    stage: &str,
    sweep: &[(String, Vec<String>, crate::sron::Span)],
    repeat: usize,
    seeded: bool,
) -> Vec<Vec<(String, String)>> {
    let mut runs = vec![];
    for combo in combinations(sweep) {
        for _ in 0..repeat.max(1) {
            let mut c = combo.clone();
            if seeded && !c.iter().any(|(t, _)| t == "clock.seed") {
                // 53 bits: the seed lands in overrides.txt and stages.json, and readers that
                // hold numbers as doubles (JSON, Python) keep it exact
                c.push(("clock.seed".into(), (node_seed(file_seed, &format!("{stage}/{}", runs.len())) >> 11).to_string()));
            }
            runs.push(c);
        }
    }
    runs
}

/// Whether a stage's pipeline runs on the sim clock (and so takes a seed per run). A file
/// that does not read is taken as sim: the check then reports why it does not.
fn is_sim(pipeline: &Path) -> bool {
    pipeline::load(pipeline, &[]).map_or(true, |p| matches!(p.clock, crate::pipeline::ClockSpec::Sim { .. }))
}

/// The overrides of one combination; `{run}` in a value stands for the run's output
/// folder (so a stage can point a node at what an earlier stage wrote).
fn overrides(combo: &[(String, String)], run_dir: &Path) -> Result<Vec<Override>, String> {
    // absolute, since the nodes resolve relative paths against their pipeline's folder
    let run = std::path::absolute(run_dir).unwrap_or_else(|_| run_dir.to_path_buf()).display().to_string();
    combo.iter().map(|(t, v)| Override::parse(&format!("{t}={}", v.replace("{run}", &run)))).collect()
}

/// The output folder of run `k` of a stage.
pub fn run_folder(run_dir: &Path, stage: &str, k: usize) -> PathBuf {
    run_dir.join(stage).join(format!("{k:02}"))
}

/// The context job stage `stage` runs in (the same for its check and its run).
fn job_context(decl: &StagesDecl, stage: &str, registry: &Registry, run_dir: &Path) -> JobContext {
    JobContext {
        out_dir: run_dir.join(stage),
        run_dir: run_dir.to_path_buf(),
        base_dir: decl.base_dir.clone(),
        seed: node_seed(decl.seed, stage),
        estimators: registry.estimators(),
    }
}

/// Checks every stage, after loading the file's `plugins:`: each combination of each `Runs`
/// stage validates as a pipeline; each job exists and accepts its parameters (a fit's
/// estimators are made from theirs).
pub fn check(decl: &StagesDecl, registry: &mut Registry, run_dir: &Path) -> Result<(), Diagnostics> {
    let src = &decl.source;
    let mut errs = vec![];
    for (path, span) in &decl.plugins {
        if let Err(e) = registry.load(path) {
            errs.push(Diagnostic::new(src, span.clone(), e.message).expected("a supple plugin library, relative to this file"));
        }
    }
    for s in &decl.stages {
        match &s.kind {
            StageKind::Runs { pipeline, pipeline_span, sweep, repeat } => {
                if !pipeline.exists() {
                    errs.push(
                        Diagnostic::new(src, pipeline_span.clone(), format!("no pipeline file {}", pipeline.display()))
                            .expected("a pipeline file, relative to this file"),
                    );
                    continue;
                }
                for combo in stage_runs(decl.seed, &s.name, sweep, *repeat, is_sim(pipeline)) {
                    let ov = match overrides(&combo, run_dir) {
                        Ok(o) => o,
                        Err(e) => {
                            let span = sweep.first().map(|x| x.2.clone()).unwrap_or(s.name_span.clone());
                            errs.push(Diagnostic::new(src, span, e).expected("`node.param` targets and RON values"));
                            break;
                        }
                    };
                    let result = pipeline::load(pipeline, &ov).and_then(|p| crate::plan::plan(p, registry));
                    if let Err(d) = result {
                        let what: Vec<String> = combo.iter().map(|(t, v)| format!("{t}={v}")).collect();
                        let first = d.0.first().map(|x| x.to_string()).unwrap_or_default();
                        errs.push(
                            Diagnostic::new(
                                src,
                                pipeline_span.clone(),
                                format!(
                                    "stage `{}` with {}: the pipeline is invalid: {first}",
                                    s.name,
                                    if what.is_empty() { "no overrides".into() } else { what.join(", ") }
                                ),
                            )
                            .expected(
                                "a valid pipeline for every combination of the sweep (`supple validate` the pipeline with these --set)",
                            ),
                        );
                        break;
                    }
                }
            }
            StageKind::Job { job, job_span, params, params_span } => match registry.job(job) {
                None => {
                    let names: Vec<String> = registry.job_names().iter().map(|n| format!("`{n}`")).collect();
                    errs.push(
                        Diagnostic::new(src, job_span.clone(), format!("unknown job `{job}`"))
                            .expected(format!("one of {}", names.join(", "))),
                    );
                }
                Some((j, info)) => {
                    if let Err(e) = j.check(params, &job_context(decl, &s.name, registry, run_dir)) {
                        // at the value the job names, else at the job's name (a span over
                        // the whole parameter block would show no line)
                        let span = match (e.position, params_span) {
                            (Some((l, c)), Some(ps)) => crate::plan::passes::param_pos_to_span(&src.text, ps, l, c),
                            _ => job_span.clone(),
                        };
                        let takes: Vec<String> = info.params.iter().map(|p| format!("{}: {}", p.name, p.ty)).collect();
                        errs.push(
                            Diagnostic::new(src, span, format!("invalid parameters for job `{job}`: {}", e.message))
                                .expected(format!("parameters of `{job}`: {}", takes.join(", "))),
                        );
                    }
                }
            },
        }
    }
    if errs.is_empty() {
        Ok(())
    } else {
        Err(Diagnostics(errs))
    }
}

/// One run of a `Runs` stage: its overrides, ticks and wall seconds (a JSON array in
/// `stages.json`).
pub type StageRun = (Vec<(String, String)>, u64, f64);

/// What one stage did.
#[derive(Clone, Debug, Serialize)]
pub struct StageReport {
    /// Its name.
    pub stage: String,
    /// For a `Runs` stage: each run's overrides, ticks and wall seconds.
    pub runs: Vec<StageRun>,
    /// For a job: its summary line.
    pub summary: Option<String>,
    /// Wall seconds.
    pub seconds: f64,
}

/// Progress of a staged run.
#[derive(Clone, Debug)]
pub enum StageEvent<'a> {
    /// A `Runs` stage starts run `k` of `n`.
    Run {
        /// Stage.
        stage: &'a str,
        /// Run index.
        k: usize,
        /// Runs in the stage.
        n: usize,
    },
    /// A job reports.
    Job {
        /// Stage.
        stage: &'a str,
        /// Message.
        message: &'a str,
    },
}

/// What a staged run did.
#[derive(Clone, Debug)]
pub struct StagesOutcome {
    /// The stages that ran (the last one cut short when interrupted).
    pub reports: Vec<StageReport>,
    /// Asked to stop ([`RunOptions::stop`]): the run in progress was stopped cleanly and
    /// no later run or stage started.
    pub interrupted: bool,
    /// The stages that did not run (or did not finish their runs), in order.
    pub not_run: Vec<String>,
}

/// Runs every stage in order into `run_dir`; writes `stages.json` there. With `stop` set
/// (a signal), the run in progress stops as a single pipeline does, and nothing after it
/// starts.
pub fn run_stages(
    decl: &StagesDecl,
    registry: &mut Registry,
    run_dir: &Path,
    stop: Option<&AtomicBool>,
    progress: &mut dyn FnMut(StageEvent<'_>),
) -> Result<StagesOutcome, RunError> {
    for (path, _) in &decl.plugins {
        registry.load(path).map_err(|e| RunError::Output(e.to_string()))?;
    }
    std::fs::create_dir_all(run_dir).map_err(|e| RunError::Output(format!("cannot create {}: {e}", run_dir.display())))?;
    let mut reports = vec![];
    let asked = || stop.is_some_and(|s| s.load(Ordering::Relaxed));
    let mut not_run = vec![];
    for s in &decl.stages {
        if asked() {
            not_run.push(s.name.clone());
            continue;
        }
        let t0 = std::time::Instant::now();
        // a stage starts from an empty folder, so nothing of an earlier run is read as its
        // output (stage names hold no `/`, `\` or `.`: this stays inside the run folder)
        let stage_dir = run_dir.join(&s.name);
        if stage_dir.exists() {
            std::fs::remove_dir_all(&stage_dir).map_err(|e| RunError::Output(format!("cannot clear {}: {e}", stage_dir.display())))?;
        }
        let mut rep = StageReport { stage: s.name.clone(), runs: vec![], summary: None, seconds: 0.0 };
        match &s.kind {
            StageKind::Runs { pipeline, sweep, repeat, .. } => {
                let combos = stage_runs(decl.seed, &s.name, sweep, *repeat, is_sim(pipeline));
                for (k, combo) in combos.iter().enumerate() {
                    if asked() {
                        // the stage's later runs are not made: it did not finish
                        not_run.push(s.name.clone());
                        break;
                    }
                    progress(StageEvent::Run { stage: &s.name, k, n: combos.len() });
                    let ov = overrides(combo, run_dir).map_err(RunError::Output)?;
                    let p = pipeline::load(pipeline, &ov).map_err(|d| RunError::Output(d.to_string()))?;
                    let plan = crate::plan::plan(p, registry).map_err(|d| RunError::Output(d.to_string()))?;
                    let out = run_folder(run_dir, &s.name, k);
                    let mut opts = RunOptions::new(&out);
                    opts.stop = stop;
                    let r = run(&plan, opts)?;
                    let listed: String = combo.iter().map(|(t, v)| format!("{t}={v}\n")).collect();
                    crate::scheduler::write_atomic(&out.join("overrides.txt"), listed.as_bytes()).map_err(RunError::Output)?;
                    rep.runs.push((combo.clone(), r.ticks, r.wall_seconds));
                }
            }
            StageKind::Job { job, params, .. } => {
                let (j, _) = registry.job(job).ok_or_else(|| RunError::Output(format!("unknown job `{job}`")))?;
                let j = j.clone();
                let ctx = job_context(decl, &s.name, registry, run_dir);
                std::fs::create_dir_all(&ctx.out_dir)
                    .map_err(|e| RunError::Output(format!("cannot create {}: {e}", ctx.out_dir.display())))?;
                let name = s.name.clone();
                let summary = j
                    .run(params, &ctx, &mut |m| progress(StageEvent::Job { stage: &name, message: m }))
                    .map_err(|message| RunError::Job { stage: s.name.clone(), job: job.clone(), message })?;
                rep.summary = Some(summary);
            }
        }
        rep.seconds = t0.elapsed().as_secs_f64();
        reports.push(rep);
    }
    write_json_atomic(&run_dir.join("stages.json"), &reports).map_err(RunError::Output)?;
    Ok(StagesOutcome { reports, interrupted: asked(), not_run })
}
