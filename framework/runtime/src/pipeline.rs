//! The RON pipeline file: its schema, and reading it into [`Pipeline`] with every
//! schema error reported at its line and column.
//!
//! ```ron
//! Pipeline(
//!     name: "chain",
//!     clock: Sim(rate_hz: 1000, duration_s: 2.0, seed: 7),
//!     plugins: ["../target/debug/libsupple_example_gain.so"],
//!     nodes: {
//!         "gen":   (plugin: "signal", params: (shape: Sine, amplitude: [1.0, 0, 0, 0, 0, 0])),
//!         "print": (plugin: "printer", rate_hz: 10),
//!     },
//!     links: ["gen.wrench -> print.in"],
//!     recordings: [(file: "gen.mcap", ports: ["gen.wrench"])],
//! )
//! ```
//! A link `a.out ~> b.in` is delayed by one tick (it may close a cycle).

use crate::diag::{Diagnostic, Diagnostics, SourceFile};
use crate::sron::{self, SKind, SValue, Span};
use std::path::{Path, PathBuf};
use supple_plugin_api::Params;

/// The clock of a pipeline.
#[derive(Clone, Debug, PartialEq)]
pub enum ClockSpec {
    /// Deterministic simulated time, as fast as possible.
    Sim {
        /// Ticks per simulated second.
        rate_hz: u32,
        /// Simulated seconds to run; `None` runs until every source is finished.
        duration_s: Option<f64>,
        /// Seed from which every node's seed is derived.
        seed: u64,
    },
    /// Wall time.
    Wall {
        /// Ticks per second (for a driven clock: the rate the driver is expected to keep).
        rate_hz: u32,
        /// Seconds to run; `None` runs until every source is finished (or forever).
        duration_s: Option<f64>,
        /// A node that owns the cycle (`Node::wait_cycle`), instead of a timer.
        driven_by: Option<(String, Span)>,
    },
}

impl ClockSpec {
    /// Ticks per second.
    pub fn rate_hz(&self) -> u32 {
        match self {
            ClockSpec::Sim { rate_hz, .. } | ClockSpec::Wall { rate_hz, .. } => *rate_hz,
        }
    }
    /// Run length in seconds, if bounded.
    pub fn duration_s(&self) -> Option<f64> {
        match self {
            ClockSpec::Sim { duration_s, .. } | ClockSpec::Wall { duration_s, .. } => *duration_s,
        }
    }
    /// The seed (wall clocks use 0).
    pub fn seed(&self) -> u64 {
        match self {
            ClockSpec::Sim { seed, .. } => *seed,
            ClockSpec::Wall { .. } => 0,
        }
    }
}

/// One node of the pipeline.
#[derive(Clone, Debug)]
pub struct NodeDecl {
    /// Its name (the map key).
    pub name: String,
    /// Where the name stands.
    pub name_span: Span,
    /// The plugin that makes it.
    pub plugin: String,
    /// Where the plugin name stands.
    pub plugin_span: Span,
    /// Its rate, Hz; `None` runs it at the clock rate.
    pub rate_hz: Option<(f64, Span)>,
    /// Its parameters (RON text).
    pub params: Params,
    /// Where the parameters stand (the `( ... )` value), if given.
    pub params_span: Option<Span>,
    /// The parameter fields given, with the span of each name.
    pub param_fields: Vec<(String, Span)>,
    /// The host it runs on (for pipelines spread over machines); `None` is local.
    pub host: Option<String>,
}

/// One end of a link: `node.port`.
#[derive(Clone, Debug, PartialEq)]
pub struct Endpoint {
    /// Node name.
    pub node: String,
    /// Port name.
    pub port: String,
    /// Where `node` stands.
    pub node_span: Span,
    /// Where `port` stands.
    pub port_span: Span,
}

/// A link from an output to an input.
#[derive(Clone, Debug)]
pub struct LinkDecl {
    /// The output.
    pub from: Endpoint,
    /// The input.
    pub to: Endpoint,
    /// `~>`: the input sees the output as it was at the end of the previous tick.
    pub delayed: bool,
    /// The whole link string.
    pub span: Span,
}

/// A recording of some output ports into one MCAP file.
#[derive(Clone, Debug)]
pub struct RecordingDecl {
    /// The file, relative to the run's output folder.
    pub file: String,
    /// The ports recorded.
    pub ports: Vec<Endpoint>,
    /// Where the recording stands.
    pub span: Span,
}

/// A pipeline read from its file (schema checked; the graph is checked by `plan`).
#[derive(Clone, Debug)]
pub struct Pipeline {
    /// Its name.
    pub name: String,
    /// The source, for diagnostics.
    pub source: SourceFile,
    /// The folder the file is in: relative paths in it resolve against this.
    pub base_dir: PathBuf,
    /// The clock.
    pub clock: ClockSpec,
    /// Where the clock stands.
    pub clock_span: Span,
    /// Plugin libraries to load, with where each stands.
    pub plugins: Vec<(PathBuf, Span)>,
    /// The nodes, in file order.
    pub nodes: Vec<NodeDecl>,
    /// The links, in file order.
    pub links: Vec<LinkDecl>,
    /// The recordings.
    pub recordings: Vec<RecordingDecl>,
}

/// A `--set target=value` override: `node.param` or `clock.field`.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// Node name (or `clock`).
    pub target: String,
    /// Parameter (or clock field) name.
    pub field: String,
    /// The new value, RON text.
    pub value: String,
}

impl Override {
    /// Parses `node.param=value`.
    pub fn parse(s: &str) -> Result<Override, String> {
        let (lhs, value) = s
            .split_once('=')
            .ok_or_else(|| format!("--set {s}: expected node.param=value"))?;
        let (target, field) = lhs
            .trim()
            .rsplit_once('.')
            .ok_or_else(|| format!("--set {s}: expected node.param=value, found no `.` in `{lhs}`"))?;
        if target.is_empty() || field.is_empty() {
            return Err(format!("--set {s}: expected node.param=value"));
        }
        ron::from_str::<ron::Value>(value.trim())
            .map_err(|e| format!("--set {s}: the value `{value}` is not RON ({})", e.code))?;
        Ok(Override { target: target.trim().into(), field: field.trim().into(), value: value.trim().into() })
    }
}

const TOP_FIELDS: [&str; 6] = ["name", "clock", "plugins", "nodes", "links", "recordings"];
const NODE_FIELDS: [&str; 4] = ["plugin", "rate_hz", "params", "host"];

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
    /// The stages.
    pub stages: Vec<StageDecl>,
}

/// What a pipeline file holds.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum PipelineFile {
    /// One pipeline.
    Single(Pipeline),
    /// Stages.
    Stages(StagesDecl),
}

/// Reads a pipeline or a staged file (overrides apply to single pipelines only).
pub fn load_any(path: &Path, overrides: &[Override]) -> Result<PipelineFile, Diagnostics> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Diagnostics(vec![Diagnostic::plain(path.display().to_string(), format!("cannot read the pipeline file: {e}"))])
    })?;
    let trimmed = strip_comments_start(&text);
    if !trimmed.starts_with("Stages") {
        return load(path, overrides).map(PipelineFile::Single);
    }
    let name = path.display().to_string();
    if !overrides.is_empty() {
        return Err(Diagnostics(vec![Diagnostic::plain(name, "--set applies to a single pipeline, not to a staged file").expected("the overrides in the stages' `sweep` lists")]));
    }
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let base_dir = if base_dir.as_os_str().is_empty() { PathBuf::from(".") } else { base_dir };
    let src = SourceFile { name, text: text.into() };
    let root = syntax(&src)?;
    read_stages(&src, &root, base_dir).map(PipelineFile::Stages)
}

fn strip_comments_start(text: &str) -> &str {
    let mut t = text.trim_start();
    loop {
        if let Some(rest) = t.strip_prefix("//") {
            t = rest.split_once('\n').map(|x| x.1).unwrap_or("").trim_start();
        } else if t.starts_with("#![") {
            t = t.split_once(']').map(|x| x.1).unwrap_or("").trim_start();
        } else {
            return t;
        }
    }
}

fn read_stages(src: &SourceFile, root: &SValue, base_dir: PathBuf) -> Result<StagesDecl, Diagnostics> {
    let mut r = Reader { src, errs: vec![] };
    let Some(_) = r.fields(root, "the stages file", &["name", "seed", "stages"]) else {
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
    let mut stages: Vec<StageDecl> = vec![];
    match root.field("stages").map(|f| &f.2) {
        Some(SValue { kind: SKind::List(items), .. }) => {
            for it in items {
                let kind_name = it.name().unwrap_or("").to_string();
                let allowed: &[&str] = match kind_name.as_str() {
                    "Runs" => &["name", "pipeline", "sweep", "repeat"],
                    "Job" => &["name", "job", "params"],
                    _ => {
                        r.err(it.span.clone(), "unknown stage", "`Runs(name: ..., pipeline: ..., sweep: [...])` or `Job(name: ..., job: ..., params: (...))`");
                        continue;
                    }
                };
                if r.fields(it, &format!("the `{kind_name}` stage"), allowed).is_none() {
                    continue;
                }
                let (sname, name_span) = match it.field("name") {
                    Some((_, _, v)) => (r.string(v, "the stage `name`").unwrap_or_default(), v.span.clone()),
                    None => {
                        r.err(it.span.clone(), "the stage has no `name`", "`name: \"...\"` (also its output folder)");
                        continue;
                    }
                };
                if sname.is_empty() || sname.contains(['/', '\\', '.']) {
                    r.err(name_span.clone(), format!("stage name `{sname}`"), "a name without `/`, `\\` or `.` (it names a folder)");
                    continue;
                }
                if stages.iter().any(|s| s.name == sname) {
                    r.err(name_span.clone(), format!("stage `{sname}` named twice"), "unique stage names");
                    continue;
                }
                let kind = if kind_name == "Runs" {
                    let (pipeline, pipeline_span) = match it.field("pipeline") {
                        Some((_, _, v)) => match r.string(v, "`pipeline`") {
                            Some(p) => (base_dir.join(p), v.span.clone()),
                            None => continue,
                        },
                        None => {
                            r.err(it.span.clone(), "the stage has no `pipeline`", "`pipeline: \"file.ron\"`");
                            continue;
                        }
                    };
                    let mut sweep = vec![];
                    if let Some((_, _, v)) = it.field("sweep") {
                        match &v.kind {
                            SKind::List(entries) => {
                                for e in entries {
                                    let ok = match &e.kind {
                                        SKind::Tuple { name: None, items } if items.len() == 2 => {
                                            let target = r.string(&items[0], "a sweep target");
                                            let values: Option<Vec<String>> = match &items[1].kind {
                                                SKind::List(vs) => vs.iter().map(|x| r.string(x, "a sweep value (RON text in quotes)")).collect(),
                                                _ => None,
                                            };
                                            match (target, values) {
                                                (Some(t), Some(vs)) if !vs.is_empty() => {
                                                    sweep.push((t, vs, e.span.clone()));
                                                    true
                                                }
                                                _ => false,
                                            }
                                        }
                                        _ => false,
                                    };
                                    if !ok {
                                        r.err(e.span.clone(), "not a sweep entry", "`(\"node.param\", [\"value\", ...])`");
                                    }
                                }
                            }
                            _ => r.err(v.span.clone(), format!("`sweep` is {}", v.describe()), "a list of `(\"node.param\", [\"value\", ...])`"),
                        }
                    }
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
                    StageKind::Runs { pipeline, pipeline_span, sweep, repeat }
                } else {
                    let (job, job_span) = match it.field("job") {
                        Some((_, _, v)) => (r.string(v, "`job`").unwrap_or_default(), v.span.clone()),
                        None => {
                            r.err(it.span.clone(), "the stage has no `job`", "`job: \"name\"`");
                            continue;
                        }
                    };
                    let (params, params_span) = match it.field("params") {
                        Some((_, _, p)) => (Params::from_ron(&src.text[p.span.clone()]), Some(p.span.clone())),
                        None => (Params::from_ron("()"), None),
                    };
                    StageKind::Job { job, job_span, params, params_span }
                };
                stages.push(StageDecl { name: sname, name_span, kind });
            }
        }
        Some(other) => r.err(other.span.clone(), format!("`stages` is {}", other.describe()), "a list of stages"),
        None => r.err(head, "the stages file has no `stages`", "`stages: [Runs(...), Job(...), ...]`"),
    }
    if !r.errs.is_empty() {
        return Err(Diagnostics(r.errs));
    }
    Ok(StagesDecl { name, source: src.clone(), base_dir, seed, stages })
}

/// Reads a pipeline file, applying `--set` overrides.
pub fn load(path: &Path, overrides: &[Override]) -> Result<Pipeline, Diagnostics> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Diagnostics(vec![Diagnostic::plain(path.display().to_string(), format!("cannot read the pipeline file: {e}"))])
    })?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let base_dir = if base_dir.as_os_str().is_empty() { PathBuf::from(".") } else { base_dir };
    parse_str(&path.display().to_string(), &text, base_dir, overrides)
}

/// Reads a pipeline from text (`name` is what diagnostics call the file).
pub fn parse_str(name: &str, text: &str, base_dir: PathBuf, overrides: &[Override]) -> Result<Pipeline, Diagnostics> {
    let mut text = text.to_string();
    let mut name = name.to_string();
    if !overrides.is_empty() {
        let src = SourceFile { name: name.clone(), text: text.clone().into() };
        let root = syntax(&src)?;
        text = apply_overrides(&src, &root, overrides)?;
        name = format!("{name} (with --set)");
    }
    let src = SourceFile { name, text: text.into() };
    let root = syntax(&src)?;
    read(&src, &root, base_dir)
}

fn syntax(src: &SourceFile) -> Result<SValue, Diagnostics> {
    if let Err(e) = ron::from_str::<ron::Value>(&src.text) {
        let at = sron::offset_of(&src.text, e.span.start.line, e.span.start.col);
        let end = sron::offset_of(&src.text, e.span.end.line, e.span.end.col).max(at);
        let end = if end == at { (at + 1).min(src.text.len()) } else { end };
        return Err(Diagnostics(vec![Diagnostic::new(src, at..end, format!("RON syntax: {}", e.code))]));
    }
    sron::parse(&src.text).map_err(|e| {
        Diagnostics(vec![Diagnostic::new(src, e.at..(e.at + 1).min(src.text.len()), format!("RON syntax: {}", e.message))])
    })
}

fn apply_overrides(src: &SourceFile, root: &SValue, overrides: &[Override]) -> Result<String, Diagnostics> {
    // Splices from the end of the file backwards so earlier spans stay valid.
    let mut edits: Vec<(Span, String)> = Vec::new();
    let mut errs = Vec::new();
    for o in overrides {
        let container: Option<(&SValue, bool)> = if o.target == "clock" {
            root.field("clock").map(|f| (&f.2, false))
        } else {
            node_entries(root).into_iter().find(|(n, _, _)| *n == o.target).map(|(_, _, v)| (v, true))
        };
        let Some((value, is_node)) = container else {
            let names: Vec<String> = node_entries(root).iter().map(|(n, _, _)| format!("`{n}`")).collect();
            errs.push(Diagnostic::plain(
                format!("--set {}.{}", o.target, o.field),
                format!("no node `{}` in {}", o.target, src.name),
            ).expected(format!("`clock` or one of the nodes {}", names.join(", "))));
            continue;
        };
        let target = if is_node {
            match value.field("params") {
                Some((_, _, p)) => p,
                None => {
                    // no params yet: add them after the node's opening parenthesis
                    let open = src.text[value.span.clone()].find('(').map(|k| value.span.start + k + 1);
                    if let Some(at) = open {
                        edits.push((at..at, format!("params: ({}: {}), ", o.field, o.value)));
                    }
                    continue;
                }
            }
        } else {
            value
        };
        match target.field(&o.field) {
            Some((_, _, v)) => edits.push((v.span.clone(), o.value.clone())),
            None => {
                let open = src.text[target.span.clone()].find('(').map(|k| target.span.start + k + 1);
                match open {
                    Some(at) => edits.push((at..at, format!("{}: {}, ", o.field, o.value))),
                    None => errs.push(Diagnostic::new(src, target.span.clone(), format!(
                        "--set {}.{}: cannot add a field here", o.target, o.field
                    )).expected("a struct `( ... )`")),
                }
            }
        }
    }
    if !errs.is_empty() {
        return Err(Diagnostics(errs));
    }
    edits.sort_by(|a, b| b.0.start.cmp(&a.0.start));
    let mut text = src.text.to_string();
    for (span, new) in edits {
        text.replace_range(span, &new);
    }
    Ok(text)
}

fn node_entries(root: &SValue) -> Vec<(&str, Span, &SValue)> {
    match root.field("nodes").map(|f| &f.2.kind) {
        Some(SKind::Map(entries)) => entries
            .iter()
            .filter_map(|(k, v)| k.as_str().map(|n| (n, k.span.clone(), v)))
            .collect(),
        _ => vec![],
    }
}

struct Reader<'a> {
    src: &'a SourceFile,
    errs: Vec<Diagnostic>,
}

impl Reader<'_> {
    fn err(&mut self, span: Span, msg: impl Into<String>, expected: impl Into<String>) {
        self.errs.push(Diagnostic::new(self.src, span, msg).expected(expected));
    }
    fn fields<'v>(&mut self, v: &'v SValue, what: &str, allowed: &[&str]) -> Option<&'v [(String, Span, SValue)]> {
        match &v.kind {
            SKind::Struct { fields, .. } => {
                for (f, sp, _) in fields {
                    if !allowed.contains(&f.as_str()) {
                        self.err(sp.clone(), format!("unknown field `{f}` in {what}"), format!("one of {}", list(allowed)));
                    }
                }
                let mut seen: Vec<&str> = vec![];
                for (f, sp, _) in fields {
                    if seen.contains(&f.as_str()) {
                        self.err(sp.clone(), format!("field `{f}` given twice in {what}"), "each field once");
                    }
                    seen.push(f);
                }
                Some(fields)
            }
            _ => {
                self.err(v.span.clone(), format!("{what} is {}", v.describe()), format!("a struct `( ... )` with fields {}", list(allowed)));
                None
            }
        }
    }
    fn string(&mut self, v: &SValue, what: &str) -> Option<String> {
        match v.as_str() {
            Some(s) => Some(s.to_string()),
            None => {
                self.err(v.span.clone(), format!("{what} is {}", v.describe()), "a string in double quotes");
                None
            }
        }
    }
    fn number(&mut self, v: &SValue, what: &str, min_exclusive: f64) -> Option<f64> {
        match v.as_f64() {
            Some(x) if x.is_finite() && x > min_exclusive => Some(x),
            Some(x) => {
                self.err(v.span.clone(), format!("{what} is {x}"), format!("a finite number greater than {min_exclusive}"));
                None
            }
            None => {
                self.err(v.span.clone(), format!("{what} is {}", v.describe()), "a number");
                None
            }
        }
    }
    fn rate(&mut self, v: &SValue, what: &str) -> Option<u32> {
        let x = self.number(v, what, 0.0)?;
        if x.fract() != 0.0 || x > 1e6 {
            self.err(v.span.clone(), format!("{what} is {x}"), "a whole number of ticks per second, at most 1000000");
            return None;
        }
        Some(x as u32)
    }
    fn option<'v>(&mut self, v: &'v SValue) -> Option<&'v SValue> {
        match &v.kind {
            SKind::Ident(n) if n == "None" => None,
            SKind::Tuple { name: Some((n, _)), items } if n == "Some" && items.len() == 1 => Some(&items[0]),
            _ => Some(v),
        }
    }
    fn endpoint(&mut self, text: &str, at: usize) -> Option<Endpoint> {
        let t = text.trim();
        let lead = text.len() - text.trim_start().len();
        let at = at + lead;
        match t.split_once('.') {
            Some((n, p)) if !n.is_empty() && !p.is_empty() && !p.contains('.') => Some(Endpoint {
                node: n.to_string(),
                port: p.to_string(),
                node_span: at..at + n.len(),
                port_span: at + n.len() + 1..at + t.len(),
            }),
            _ => {
                self.err(at..at + t.len().max(1), format!("`{t}` is not a port"), "`node.port`");
                None
            }
        }
    }
}

fn list(items: &[&str]) -> String {
    items.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
}

fn read(src: &SourceFile, root: &SValue, base_dir: PathBuf) -> Result<Pipeline, Diagnostics> {
    let mut r = Reader { src, errs: vec![] };
    if let Some(n) = root.name() {
        if n != "Pipeline" {
            r.err(root.span.start..root.span.start + n.len(), format!("the file holds `{n}`"), "`Pipeline( ... )`");
        }
    }
    let Some(_) = r.fields(root, "the pipeline", &TOP_FIELDS) else {
        return Err(Diagnostics(r.errs));
    };
    let head = root.span.start..(root.span.start + 8).min(root.span.end);
    let name = match root.field("name") {
        Some((_, _, v)) => r.string(v, "`name`").unwrap_or_default(),
        None => {
            r.err(head.clone(), "the pipeline has no `name`", "`name: \"...\"`");
            String::new()
        }
    };
    let (clock, clock_span) = match root.field("clock") {
        Some((_, _, v)) => (read_clock(&mut r, v), v.span.clone()),
        None => {
            r.err(head.clone(), "the pipeline has no `clock`", "`clock: Sim(rate_hz: ..., duration_s: ..., seed: ...)` or `clock: Wall(rate_hz: ...)`");
            (None, head.clone())
        }
    };
    let mut plugins = vec![];
    if let Some((_, _, v)) = root.field("plugins") {
        match &v.kind {
            SKind::List(items) => {
                for it in items {
                    if let Some(s) = r.string(it, "a plugin library") {
                        let p = PathBuf::from(&s);
                        plugins.push((if p.is_absolute() { p } else { base_dir.join(p) }, it.span.clone()));
                    }
                }
            }
            _ => r.err(v.span.clone(), format!("`plugins` is {}", v.describe()), "a list of library paths `[\"...\"]`"),
        }
    }
    let mut nodes: Vec<NodeDecl> = vec![];
    match root.field("nodes") {
        Some((_, _, v)) => match &v.kind {
            SKind::Map(entries) => {
                for (k, nv) in entries {
                    let Some(nname) = r.string(k, "a node name") else { continue };
                    if nname.is_empty() || nname.contains(['.', ' ', '>', '~', '/']) {
                        r.err(k.span.clone(), format!("node name `{nname}`"), "a name without `.`, `/`, `~`, `>` or spaces");
                        continue;
                    }
                    if let Some(prev) = nodes.iter().find(|n| n.name == nname) {
                        let d = Diagnostic::new(src, k.span.clone(), format!("node `{nname}` declared twice"))
                            .expected("unique node names")
                            .related(prev.name_span.clone(), "first declared here");
                        r.errs.push(d);
                        continue;
                    }
                    if let Some(n) = read_node(&mut r, nname, k.span.clone(), nv) {
                        nodes.push(n);
                    }
                }
            }
            _ => r.err(v.span.clone(), format!("`nodes` is {}", v.describe()), "a map `{ \"name\": (plugin: \"...\", ...), ... }`"),
        },
        None => r.err(head.clone(), "the pipeline has no `nodes`", "`nodes: { \"name\": (plugin: \"...\"), ... }`"),
    }
    let mut links = vec![];
    if let Some((_, _, v)) = root.field("links") {
        match &v.kind {
            SKind::List(items) => {
                for it in items {
                    let Some(s) = r.string(it, "a link") else { continue };
                    // inside the quotes; escapes are not expected in links
                    let at = it.span.start + 1;
                    let (sep, delayed) = if let Some(k) = s.find("->") {
                        (k, false)
                    } else if let Some(k) = s.find("~>") {
                        (k, true)
                    } else {
                        r.err(it.span.clone(), format!("link `{s}` has no arrow"), "`\"node.port -> node.port\"` (or `~>` for a one-tick delay)");
                        continue;
                    };
                    let from = r.endpoint(&s[..sep], at);
                    let to = r.endpoint(&s[sep + 2..], at + sep + 2);
                    if let (Some(from), Some(to)) = (from, to) {
                        links.push(LinkDecl { from, to, delayed, span: it.span.clone() });
                    }
                }
            }
            _ => r.err(v.span.clone(), format!("`links` is {}", v.describe()), "a list of `\"node.port -> node.port\"`"),
        }
    }
    let mut recordings = vec![];
    if let Some((_, _, v)) = root.field("recordings") {
        match &v.kind {
            SKind::List(items) => {
                for it in items {
                    if r.fields(it, "a recording", &["file", "ports"]).is_none() {
                        continue;
                    }
                    let file = match it.field("file") {
                        Some((_, _, f)) => r.string(f, "`file`"),
                        None => {
                            r.err(it.span.clone(), "the recording has no `file`", "`file: \"name.mcap\"`");
                            None
                        }
                    };
                    let mut ports = vec![];
                    match it.field("ports").map(|f| &f.2) {
                        Some(SValue { kind: SKind::List(ps), .. }) => {
                            for p in ps {
                                if let Some(s) = r.string(p, "a recorded port") {
                                    if let Some(e) = r.endpoint(&s, p.span.start + 1) {
                                        ports.push(e);
                                    }
                                }
                            }
                        }
                        Some(other) => r.err(other.span.clone(), format!("`ports` is {}", other.describe()), "a list of `\"node.port\"`"),
                        None => r.err(it.span.clone(), "the recording has no `ports`", "`ports: [\"node.port\", ...]`"),
                    }
                    if let Some(file) = file {
                        recordings.push(RecordingDecl { file, ports, span: it.span.clone() });
                    }
                }
            }
            _ => r.err(v.span.clone(), format!("`recordings` is {}", v.describe()), "a list of `(file: \"...\", ports: [...])`"),
        }
    }
    if !r.errs.is_empty() {
        return Err(Diagnostics(r.errs));
    }
    Ok(Pipeline {
        name,
        source: src.clone(),
        base_dir,
        clock: clock.expect("clock read without errors"),
        clock_span,
        plugins,
        nodes,
        links,
        recordings,
    })
}

fn read_clock(r: &mut Reader<'_>, v: &SValue) -> Option<ClockSpec> {
    let kind = v.name().unwrap_or("").to_string();
    let allowed: &[&str] = match kind.as_str() {
        "Sim" => &["rate_hz", "duration_s", "seed"],
        "Wall" => &["rate_hz", "duration_s", "driven_by"],
        _ => {
            r.err(v.span.clone(), "unknown clock", "`Sim(rate_hz: ..., duration_s: ..., seed: ...)` or `Wall(rate_hz: ..., duration_s: ..., driven_by: ...)`");
            return None;
        }
    };
    r.fields(v, &format!("the `{kind}` clock"), allowed)?;
    let rate_hz = match v.field("rate_hz") {
        Some((_, _, x)) => r.rate(x, "`rate_hz`"),
        None => {
            r.err(v.span.clone(), format!("the `{kind}` clock has no `rate_hz`"), "`rate_hz: 1000` (ticks per second)");
            None
        }
    }?;
    let duration_s = match v.field("duration_s").and_then(|f| r.option(&f.2)) {
        Some(x) => Some(r.number(x, "`duration_s`", 0.0)?),
        None => None,
    };
    if kind == "Sim" {
        let seed = match v.field("seed") {
            Some((_, _, x)) => match x.as_u64() {
                Some(s) => s,
                None => {
                    r.err(x.span.clone(), "`seed` is not a whole number ≥ 0", "a seed like `7`");
                    return None;
                }
            },
            None => 0,
        };
        Some(ClockSpec::Sim { rate_hz, duration_s, seed })
    } else {
        let driven_by = match v.field("driven_by").and_then(|f| r.option(&f.2)) {
            Some(x) => Some((r.string(x, "`driven_by`")?, x.span.clone())),
            None => None,
        };
        Some(ClockSpec::Wall { rate_hz, duration_s, driven_by })
    }
}

fn read_node(r: &mut Reader<'_>, name: String, name_span: Span, v: &SValue) -> Option<NodeDecl> {
    r.fields(v, &format!("node `{name}`"), &NODE_FIELDS)?;
    let (plugin, plugin_span) = match v.field("plugin") {
        Some((_, _, p)) => (r.string(p, "`plugin`")?, p.span.clone()),
        None => {
            r.err(name_span.clone(), format!("node `{name}` has no `plugin`"), "`plugin: \"name\"` (see `supple plugins`)");
            return None;
        }
    };
    let rate_hz = match v.field("rate_hz") {
        Some((_, _, x)) => Some((r.number(x, "`rate_hz`", 0.0)?, x.span.clone())),
        None => None,
    };
    let host = match v.field("host").and_then(|f| r.option(&f.2)) {
        Some(h) => Some(r.string(h, "`host`")?),
        None => None,
    };
    let (params, params_span, param_fields) = match v.field("params") {
        Some((_, _, p)) => {
            let fields = match &p.kind {
                SKind::Struct { fields, .. } => fields.iter().map(|(n, s, _)| (n.clone(), s.clone())).collect(),
                _ => {
                    r.err(p.span.clone(), format!("the parameters of `{name}` are {}", p.describe()), "a struct `(name: value, ...)`");
                    return None;
                }
            };
            (Params::from_ron(&r.src.text[p.span.clone()]), Some(p.span.clone()), fields)
        }
        None => (Params::from_ron("()"), None, vec![]),
    };
    Some(NodeDecl { name, name_span, plugin, plugin_span, rate_hz, params, params_span, param_fields, host })
}
