//! Staged files declared: `Stages(name, seed, stages: [Runs(...), Job(...)])`, read with
//! every error at its place. Running them is [`crate::stages`].

use super::reader::Reader;
use crate::diag::{Diagnostics, SourceFile};
use crate::sron::{SKind, SValue, Span};
use std::path::PathBuf;
use supple_plugin_api::Params;

/// A stage of a staged file.
#[derive(Clone, Debug)]
pub enum StageKind {
    /// Runs a pipeline once per combination of the sweep's values.
    Runs {
        /// The pipeline file.
        pipeline: PathBuf,
        /// Where its name stands.
        pipeline_span: Span,
        /// `(node.param, [values])`: the runs are every combination.
        sweep: Vec<(String, Vec<String>, Span)>,
        /// Each combination runs this many times (default 1). Every run has a clock seed
        /// of its own, derived from the file's seed, the stage and the run's index, unless
        /// the sweep sets `clock.seed`: repeated runs are different, reproducible draws.
        repeat: usize,
    },
    /// Runs an offline job.
    Job {
        /// The job's name.
        job: String,
        /// Where it stands.
        job_span: Span,
        /// Its parameters.
        params: Params,
        /// Where they stand.
        params_span: Option<Span>,
    },
}

/// One stage.
#[derive(Clone, Debug)]
pub struct StageDecl {
    /// Its name (also its output folder).
    pub name: String,
    /// Where the name stands.
    pub name_span: Span,
    /// What it does.
    pub kind: StageKind,
}

/// A staged file: stages run in order, each reading what the earlier ones wrote.
#[derive(Clone, Debug)]
pub struct StagesDecl {
    /// Its name.
    pub name: String,
    /// The source, for diagnostics.
    pub source: SourceFile,
    /// The file's folder.
    pub base_dir: PathBuf,
    /// Seed from which the jobs' seeds derive.
    pub seed: u64,
    /// `plugins: [...]`: libraries loaded before any stage is checked (their estimators
    /// serve the jobs, their nodes every stage's pipelines), resolved against the file's
    /// folder, with where each stands.
    pub plugins: Vec<(PathBuf, Span)>,
    /// The stages.
    pub stages: Vec<StageDecl>,
}

pub(super) fn read_stages(src: &SourceFile, root: &SValue, base_dir: PathBuf) -> Result<StagesDecl, Diagnostics> {
    let mut r = Reader { src, errs: vec![] };
    let Some(_) = r.fields(root, "the stages file", &["name", "seed", "plugins", "stages"]) else {
        return Err(Diagnostics(r.errs));
    };
    let head = root.span.start..(root.span.start + 6).min(root.span.end);
    let name = match root.field("name") {
        Some((_, _, v)) => r.string(v, "`name`").unwrap_or_default(),
        None => {
            r.err(head.clone(), "the stages file has no `name`", "`name: \"...\"`");
            String::new()
        }
    };
    let seed = match root.field("seed").map(|f| &f.2) {
        Some(v) => match v.as_u64() {
            Some(x) => x,
            None => {
                r.err(v.span.clone(), "`seed` is not a whole number ≥ 0", "a seed like `7`");
                0
            }
        },
        None => 0,
    };
    let plugins = super::reader::read_plugins(&mut r, root, &base_dir);
    let mut stages: Vec<StageDecl> = vec![];
    match root.field("stages").map(|f| &f.2) {
        Some(SValue { kind: SKind::List(items), .. }) => {
            for it in items {
                if let Some(stage) = read_stage(&mut r, it, &base_dir, &stages) {
                    stages.push(stage);
                }
            }
        }
        Some(other) => r.err(other.span.clone(), format!("`stages` is {}", other.describe()), "a list of stages"),
        None => r.err(head, "the stages file has no `stages`", "`stages: [Runs(...), Job(...), ...]`"),
    }
    if !r.errs.is_empty() {
        return Err(Diagnostics(r.errs));
    }
    Ok(StagesDecl { name, source: src.clone(), base_dir, seed, plugins, stages })
}

/// One stage, `Runs(...)` or `Job(...)`, its name new among `earlier`; `None` after an error.
fn read_stage(r: &mut Reader<'_>, it: &SValue, base_dir: &std::path::Path, earlier: &[StageDecl]) -> Option<StageDecl> {
    let kind_name = r.variant(
        it,
        "stage",
        &[("Runs", &["name", "pipeline", "sweep", "repeat"]), ("Job", &["name", "job", "params"])],
        "`Runs(name: ..., pipeline: ..., sweep: [...])` or `Job(name: ..., job: ..., params: (...))`",
    )?;
    let (name, name_span) = match it.field("name") {
        Some((_, _, v)) => (r.string(v, "the stage `name`").unwrap_or_default(), v.span.clone()),
        None => {
            r.err(it.span.clone(), "the stage has no `name`", "`name: \"...\"` (also its output folder)");
            return None;
        }
    };
    if name.is_empty() || name.contains(['/', '\\', '.']) {
        r.err(name_span.clone(), format!("stage name `{name}`"), "a name without `/`, `\\` or `.` (it names a folder)");
        return None;
    }
    if earlier.iter().any(|s| s.name == name) {
        r.err(name_span.clone(), format!("stage `{name}` named twice"), "unique stage names");
        return None;
    }
    let kind = if kind_name == "Runs" { read_runs(r, it, base_dir)? } else { read_job(r, it)? };
    Some(StageDecl { name, name_span, kind })
}

/// A `Runs` stage's pipeline, sweep and repeat.
fn read_runs(r: &mut Reader<'_>, it: &SValue, base_dir: &std::path::Path) -> Option<StageKind> {
    let (pipeline, pipeline_span) = match it.field("pipeline") {
        Some((_, _, v)) => (base_dir.join(r.string(v, "`pipeline`")?), v.span.clone()),
        None => {
            r.err(it.span.clone(), "the stage has no `pipeline`", "`pipeline: \"file.ron\"`");
            return None;
        }
    };
    let sweep = match it.field("sweep") {
        Some((_, _, v)) => read_sweep(r, v),
        None => vec![],
    };
    let repeat = match it.field("repeat").map(|f| &f.2) {
        Some(v) => match v.as_u64() {
            Some(x) if (1..=10_000).contains(&x) => x as usize,
            _ => {
                r.err(v.span.clone(), "`repeat` is not a whole number from 1 to 10000", "how many times each combination runs, like `4`");
                1
            }
        },
        None => 1,
    };
    Some(StageKind::Runs { pipeline, pipeline_span, sweep, repeat })
}

/// A sweep: `[("node.param", ["value", ...]), ...]`, each entry that is none said where.
fn read_sweep(r: &mut Reader<'_>, v: &SValue) -> Vec<(String, Vec<String>, Span)> {
    let SKind::List(entries) = &v.kind else {
        r.err(v.span.clone(), format!("`sweep` is {}", v.describe()), "a list of `(\"node.param\", [\"value\", ...])`");
        return vec![];
    };
    let mut sweep = vec![];
    for e in entries {
        let entry = match &e.kind {
            SKind::Tuple { name: None, items } if items.len() == 2 => {
                let target = r.string(&items[0], "a sweep target");
                let values: Option<Vec<String>> = match &items[1].kind {
                    SKind::List(vs) => vs.iter().map(|x| r.string(x, "a sweep value (RON text in quotes)")).collect(),
                    _ => None,
                };
                target.zip(values).filter(|(_, vs)| !vs.is_empty())
            }
            _ => None,
        };
        match entry {
            Some((t, vs)) => sweep.push((t, vs, e.span.clone())),
            None => r.err(e.span.clone(), "not a sweep entry", "`(\"node.param\", [\"value\", ...])`"),
        }
    }
    sweep
}

/// A `Job` stage's job and parameters.
fn read_job(r: &mut Reader<'_>, it: &SValue) -> Option<StageKind> {
    let (job, job_span) = match it.field("job") {
        Some((_, _, v)) => (r.string(v, "`job`").unwrap_or_default(), v.span.clone()),
        None => {
            r.err(it.span.clone(), "the stage has no `job`", "`job: \"name\"`");
            return None;
        }
    };
    let (params, params_span) = match it.field("params") {
        Some((_, _, p)) => (Params::from_ron(&r.src.text[p.span.clone()]), Some(p.span.clone())),
        None => (Params::from_ron("()"), None),
    };
    Some(StageKind::Job { job, job_span, params, params_span })
}
