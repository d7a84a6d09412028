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
//! A link `a.out ~> b.in` is delayed by one tick (it may close a cycle); a link written
//! `(link: "a.out -> b.in", delivery: Reliable)` says how it crosses hosts ([`Delivery`]). A pipeline
//! spread over machines names each node's `host`, and may give each host its
//! transport's settings in `hosts: { "name": (listen: [...], connect: [...], ...) }`
//! ([`HostDecl`]).

mod overrides;
mod reader;
mod staged;

pub use overrides::Override;
pub use reader::Reader;
pub use staged::{StageDecl, StageKind, StagesDecl};

use crate::diag::{Diagnostic, Diagnostics, SourceFile};
use crate::sron::{self, SValue, Span};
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
    /// How it crosses between hosts, if the file says (`(link: "...", delivery: ...)`),
    /// with where that stands.
    pub delivery: Option<(Delivery, Span)>,
    /// The whole link (its string, or the struct holding it).
    pub span: Span,
}

/// How the samples of an output cross to another host (for Zenoh: its publisher's
/// reliability; samples are dropped, never waited for, when the link is congested).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delivery {
    /// A lost sample is not resent: the next one supersedes it (the default for a link
    /// into a node, which reads the latest sample each tick). Carried on the hosts' UDP
    /// links where they have them, as FRI itself runs over UDP.
    BestEffort,
    /// Each sample, resent when lost (TCP): the default for an output another host only
    /// records. A lost segment holds the stream back for its retransmission (200 ms and
    /// more), so a control loop's links should not be reliable on a lossy network.
    Reliable,
}

impl Delivery {
    /// The name a pipeline file writes.
    pub fn name(self) -> &'static str {
        match self {
            Delivery::BestEffort => "BestEffort",
            Delivery::Reliable => "Reliable",
        }
    }
    /// The delivery a pipeline file names.
    pub fn from_name(name: &str) -> Option<Self> {
        [Delivery::BestEffort, Delivery::Reliable].into_iter().find(|d| d.name() == name)
    }
}

/// A host's transport settings (for Zenoh: its session's), given in the pipeline file so
/// one file describes the deployment; `supple run --host NAME` applies its flags over them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HostDecl {
    /// The host's name (the map key).
    pub name: String,
    /// Where the name stands.
    pub span: Span,
    /// `peer` or `client`.
    pub mode: Option<String>,
    /// Endpoints to listen on (`tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to (another host's, or a router's).
    pub connect: Vec<String>,
    /// A transport configuration file (Zenoh JSON5: TLS, user and password), resolved
    /// against the pipeline's folder.
    pub config: Option<PathBuf>,
    /// Find peers by multicast scouting (off unless asked for).
    pub multicast_scouting: Option<bool>,
    /// This host's `ros2:` section, over the pipeline's.
    pub ros2: Option<Ros2Decl>,
}

/// A `ros2:` section (the pipeline's, or a host's): the outputs also published as ROS 2
/// topics in rmw_zenoh's format, under their recordings' names (`/lwr/tool`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ros2Decl {
    /// The ROS domain (`ROS_DOMAIN_ID`; by default that variable's value, else 0).
    pub domain: Option<u32>,
    /// The namespace supple's nodes are announced under (default
    /// [`Ros2Decl::DEFAULT_NAMESPACE`]).
    pub namespace: Option<String>,
    /// The topics to publish (`/node/port`), each with where it stands; by default the
    /// outputs that are recorded or that cross to another host.
    pub topics: Option<Vec<(String, Span)>>,
    /// The Zenoh router where rmw_zenoh's nodes meet: `Some(Some(endpoint))` to connect
    /// to it, `Some(None)` (`router: None`) to connect to none; by default rmw_zenoh's
    /// `tcp/localhost:7447` unless the command line says where to connect.
    pub router: Option<Option<String>>,
    /// Where the section stands.
    pub span: Span,
}

impl Ros2Decl {
    /// The namespace supple's nodes are announced under unless the pipeline says otherwise.
    pub const DEFAULT_NAMESPACE: &'static str = "/supple";

    /// `other`'s settings over these (a host's over the pipeline's).
    pub fn over(&self, other: &Ros2Decl) -> Ros2Decl {
        Ros2Decl {
            domain: other.domain.or(self.domain),
            namespace: other.namespace.clone().or_else(|| self.namespace.clone()),
            topics: other.topics.clone().or_else(|| self.topics.clone()),
            router: other.router.clone().or_else(|| self.router.clone()),
            span: other.span.clone(),
        }
    }
}

/// A recording of some output ports into one MCAP file.
#[derive(Clone, Debug)]
pub struct RecordingDecl {
    /// The file, relative to the run's output folder.
    pub file: String,
    /// The ports recorded.
    pub ports: Vec<Endpoint>,
    /// The host that records (a spread pipeline's), with where it stands; by default the
    /// host of the first port's node.
    pub host: Option<(String, Span)>,
    /// An MCAP file's chunk compression (default zstd); a CSV table has none.
    pub compression: Option<supple_recording::Compression>,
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
    /// The hosts' transport settings (`hosts:`), in file order.
    pub hosts: Vec<HostDecl>,
    /// The `ros2:` section: off (`None`) unless the file has one.
    pub ros2: Option<Ros2Decl>,
}

impl Pipeline {
    /// Its `ros2:` sections: the pipeline's, then each host's.
    pub fn ros2_sections(&self) -> impl Iterator<Item = &Ros2Decl> {
        self.ros2.iter().chain(self.hosts.iter().filter_map(|h| h.ros2.as_ref()))
    }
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
    let text = std::fs::read_to_string(path)
        .map_err(|e| Diagnostics(vec![Diagnostic::plain(path.display().to_string(), format!("cannot read the pipeline file: {e}"))]))?;
    let trimmed = strip_comments_start(&text);
    if !trimmed.starts_with("Stages") {
        return load(path, overrides).map(PipelineFile::Single);
    }
    let name = path.display().to_string();
    if !overrides.is_empty() {
        return Err(Diagnostics(vec![Diagnostic::plain(name, "--set applies to a single pipeline, not to a staged file")
            .expected("the overrides in the stages' `sweep` lists")]));
    }
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let base_dir = if base_dir.as_os_str().is_empty() { PathBuf::from(".") } else { base_dir };
    let src = SourceFile { name, text: text.into() };
    let root = syntax(&src)?;
    staged::read_stages(&src, &root, base_dir).map(PipelineFile::Stages)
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

/// Reads a pipeline file, applying `--set` overrides.
pub fn load(path: &Path, overrides: &[Override]) -> Result<Pipeline, Diagnostics> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Diagnostics(vec![Diagnostic::plain(path.display().to_string(), format!("cannot read the pipeline file: {e}"))]))?;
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
        text = overrides::apply_overrides(&src, &root, overrides)?;
        name = format!("{name} (with --set)");
    }
    let src = SourceFile { name, text: text.into() };
    let root = syntax(&src)?;
    reader::read(&src, &root, base_dir)
}

/// The syntax tree of a RON file (the `ron` crate's syntax check first, its line and
/// column kept), each value with its span.
pub fn syntax(src: &SourceFile) -> Result<SValue, Diagnostics> {
    if let Err(e) = ron::from_str::<ron::Value>(&src.text) {
        let at = sron::offset_of(&src.text, e.span.start.line, e.span.start.col);
        let end = sron::offset_of(&src.text, e.span.end.line, e.span.end.col).max(at);
        let end = if end == at { (at + 1).min(src.text.len()) } else { end };
        return Err(Diagnostics(vec![Diagnostic::new(src, at..end, format!("RON syntax: {}", e.code))]));
    }
    sron::parse(&src.text)
        .map_err(|e| Diagnostics(vec![Diagnostic::new(src, e.at..(e.at + 1).min(src.text.len()), format!("RON syntax: {}", e.message))]))
}
