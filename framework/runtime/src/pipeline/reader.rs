//! Reading a pipeline from its RON syntax tree ([`crate::sron`], which keeps every
//! value's span): the schema of the file, checked field by field, every error collected
//! with its place and what was expected. The graph (plugins, ports, types) is checked
//! later, by [`crate::plan`].

use super::{ClockSpec, Delivery, Endpoint, HostDecl, LinkDecl, NodeDecl, Pipeline, RecordingDecl, Ros2Decl};
use crate::diag::{Diagnostic, Diagnostics, SourceFile};
use crate::sron::{SKind, SValue, Span};
use std::path::PathBuf;
use supple_plugin_api::Params;

const TOP_FIELDS: [&str; 8] = ["name", "clock", "plugins", "nodes", "links", "recordings", "hosts", "ros2"];
const HOST_FIELDS: [&str; 6] = ["mode", "listen", "connect", "config", "multicast_scouting", "ros2"];
const ROS2_FIELDS: [&str; 4] = ["domain", "namespace", "topics", "router"];
const NODE_FIELDS: [&str; 4] = ["plugin", "rate_hz", "params", "host"];

/// A schema reader over a RON syntax tree: each method checks one value and, when it is
/// wrong, collects a diagnostic at its place saying what was expected (pipelines, staged
/// files, and any other file of supple's written in RON, such as a lab file).
pub struct Reader<'a> {
    /// The file read.
    pub src: &'a SourceFile,
    /// The errors found so far.
    pub errs: Vec<Diagnostic>,
}

impl<'a> Reader<'a> {
    /// A reader of `src`, with no error yet.
    pub fn new(src: &'a SourceFile) -> Self {
        Reader { src, errs: vec![] }
    }
    /// An error at `span`: what is wrong, and what was expected.
    pub fn err(&mut self, span: Span, msg: impl Into<String>, expected: impl Into<String>) {
        self.errs.push(Diagnostic::new(self.src, span, msg).expected(expected));
    }
    /// An enum value written as one of `variants` (name, its fields), its fields checked as
    /// [`Reader::fields`] does: the variant's name, or `None` once the error is said
    /// ("unknown {what}", `expected`).
    pub fn variant<'v>(&mut self, v: &'v SValue, what: &str, variants: &[(&str, &[&str])], expected: &str) -> Option<&'v str> {
        let name = v.name().unwrap_or("");
        let Some((_, allowed)) = variants.iter().find(|(n, _)| *n == name) else {
            self.err(v.span.clone(), format!("unknown {what}"), expected);
            return None;
        };
        self.fields(v, &format!("the `{name}` {what}"), allowed)?;
        Some(name)
    }

    /// The fields of a struct value, each name among `allowed` and given once.
    pub fn fields<'v>(&mut self, v: &'v SValue, what: &str, allowed: &[&str]) -> Option<&'v [(String, Span, SValue)]> {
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
                self.err(
                    v.span.clone(),
                    format!("{what} is {}", v.describe()),
                    format!("a struct `( ... )` with fields {}", list(allowed)),
                );
                None
            }
        }
    }
    /// A string.
    pub fn string(&mut self, v: &SValue, what: &str) -> Option<String> {
        match v.as_str() {
            Some(s) => Some(s.to_string()),
            None => {
                self.err(v.span.clone(), format!("{what} is {}", v.describe()), "a string in double quotes");
                None
            }
        }
    }
    /// A finite number above `min_exclusive`.
    pub fn number(&mut self, v: &SValue, what: &str, min_exclusive: f64) -> Option<f64> {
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
    /// A whole number of ticks a second.
    pub fn rate(&mut self, v: &SValue, what: &str) -> Option<u32> {
        let x = self.number(v, what, 0.0)?;
        if x.fract() != 0.0 || x > 1e6 {
            self.err(v.span.clone(), format!("{what} is {x}"), "a whole number of ticks per second, at most 1000000");
            return None;
        }
        Some(x as u32)
    }
    /// The value inside `Some(..)` (or the bare value); `None` for `None`.
    pub fn option<'v>(&mut self, v: &'v SValue) -> Option<&'v SValue> {
        match &v.kind {
            SKind::Ident(n) if n == "None" => None,
            SKind::Tuple { name: Some((n, _)), items } if n == "Some" && items.len() == 1 => Some(&items[0]),
            _ => Some(v),
        }
    }
    /// A `node.port` text at byte `at`.
    pub fn endpoint(&mut self, text: &str, at: usize) -> Option<Endpoint> {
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

pub(super) fn read(src: &SourceFile, root: &SValue, base_dir: PathBuf) -> Result<Pipeline, Diagnostics> {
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
            r.err(
                head.clone(),
                "the pipeline has no `clock`",
                "`clock: Sim(rate_hz: ..., duration_s: ..., seed: ...)` or `clock: Wall(rate_hz: ...)`",
            );
            (None, head.clone())
        }
    };
    let plugins = read_plugins(&mut r, root, &base_dir);
    let nodes = read_nodes(&mut r, root, &head);
    let links = read_links(&mut r, root);
    let recordings = read_recordings(&mut r, root);
    let hosts = read_hosts(&mut r, root, &nodes, &base_dir);
    let ros2 = match root.field("ros2").and_then(|f| r.option(&f.2)) {
        Some(v) => read_ros2(&mut r, v, "the `ros2` section"),
        None => None,
    };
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
        hosts,
        ros2,
    })
}

/// `plugins: [...]`: the libraries to load, resolved against the file's folder (a
/// pipeline's or a stages file's).
pub(super) fn read_plugins(r: &mut Reader<'_>, root: &SValue, base_dir: &std::path::Path) -> Vec<(PathBuf, Span)> {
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
    plugins
}

/// `nodes: { "name": (plugin: ..., params: ...), ... }`: names unique and well formed.
fn read_nodes(r: &mut Reader<'_>, root: &SValue, head: &Span) -> Vec<NodeDecl> {
    let src = r.src;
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
                    if let Some(n) = read_node(r, nname, k.span.clone(), nv) {
                        nodes.push(n);
                    }
                }
            }
            _ => r.err(v.span.clone(), format!("`nodes` is {}", v.describe()), "a map `{ \"name\": (plugin: \"...\", ...), ... }`"),
        },
        None => r.err(head.clone(), "the pipeline has no `nodes`", "`nodes: { \"name\": (plugin: \"...\"), ... }`"),
    }
    nodes
}

/// `links: ["a.out -> b.in", "c.out ~> d.in", (link: "e.out -> f.in", delivery: Reliable)]`.
fn read_links(r: &mut Reader<'_>, root: &SValue) -> Vec<LinkDecl> {
    let mut links = vec![];
    if let Some((_, _, v)) = root.field("links") {
        match &v.kind {
            SKind::List(items) => {
                for it in items {
                    if let Some(l) = read_link(r, it) {
                        links.push(l);
                    }
                }
            }
            _ => r.err(v.span.clone(), format!("`links` is {}", v.describe()), "a list of `\"node.port -> node.port\"`"),
        }
    }
    links
}

/// One link: its string, or `(link: "...", delivery: BestEffort | Reliable)`.
fn read_link(r: &mut Reader<'_>, it: &SValue) -> Option<LinkDecl> {
    let (text, delivery) = if matches!(it.kind, SKind::Struct { .. }) {
        r.fields(it, "a link", &["link", "delivery"])?;
        let Some((_, _, text)) = it.field("link") else {
            r.err(it.span.clone(), "the link has no `link`", "`link: \"node.port -> node.port\"`");
            return None;
        };
        let delivery = match it.field("delivery").map(|f| &f.2) {
            None => None,
            Some(d) => match d.name().and_then(Delivery::from_name) {
                Some(x) if matches!(d.kind, SKind::Ident(_)) => Some((x, d.span.clone())),
                _ => {
                    r.err(
                        d.span.clone(),
                        "unknown delivery",
                        "`BestEffort` (a lost sample is superseded by the next) or `Reliable` (each sample, resent when lost)",
                    );
                    return None;
                }
            },
        };
        (text, delivery)
    } else {
        (it, None)
    };
    let s = r.string(text, "a link")?;
    // inside the quotes; escapes are not expected in links
    let at = text.span.start + 1;
    let (sep, delayed) = if let Some(k) = s.find("->") {
        (k, false)
    } else if let Some(k) = s.find("~>") {
        (k, true)
    } else {
        r.err(text.span.clone(), format!("link `{s}` has no arrow"), "`\"node.port -> node.port\"` (or `~>` for a one-tick delay)");
        return None;
    };
    let from = r.endpoint(&s[..sep], at);
    let to = r.endpoint(&s[sep + 2..], at + sep + 2);
    Some(LinkDecl { from: from?, to: to?, delayed, delivery, span: it.span.clone() })
}

/// `recordings: [(file: ..., ports: [...], host: ..., compression: ...)]`.
fn read_recordings(r: &mut Reader<'_>, root: &SValue) -> Vec<RecordingDecl> {
    let mut recordings = vec![];
    if let Some((_, _, v)) = root.field("recordings") {
        match &v.kind {
            SKind::List(items) => {
                for it in items {
                    if r.fields(it, "a recording", &["file", "ports", "host", "compression"]).is_none() {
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
                    let host = match it.field("host").and_then(|f| r.option(&f.2)) {
                        Some(h) => r.string(h, "`host`").map(|s| (s, h.span.clone())),
                        None => None,
                    };
                    let compression = match it.field("compression").map(|f| &f.2) {
                        Some(v @ SValue { kind: SKind::Ident(n), .. }) => match supple_recording::Compression::from_name(n) {
                            Some(c) if c != supple_recording::Compression::None && file.as_deref().is_some_and(|f| f.ends_with(".csv")) => {
                                r.err(
                                    v.span.clone(),
                                    "a CSV table is not compressed",
                                    "no `compression`, or `None` (compression is for .mcap files)",
                                );
                                None
                            }
                            Some(c) => Some(c),
                            None => {
                                r.err(v.span.clone(), format!("compression `{n}`"), "`None`, `Lz4` or `Zstd`");
                                None
                            }
                        },
                        Some(other) => {
                            r.err(other.span.clone(), format!("`compression` is {}", other.describe()), "`None`, `Lz4` or `Zstd`");
                            None
                        }
                        None => None,
                    };
                    if let Some(file) = file {
                        recordings.push(RecordingDecl { file, ports, host, compression, span: it.span.clone() });
                    }
                }
            }
            _ => r.err(v.span.clone(), format!("`recordings` is {}", v.describe()), "a list of `(file: \"...\", ports: [...])`"),
        }
    }
    recordings
}

/// `hosts: { "name": (listen: ..., connect: ...) }`: each runs a node.
fn read_hosts(r: &mut Reader<'_>, root: &SValue, nodes: &[NodeDecl], base_dir: &std::path::Path) -> Vec<HostDecl> {
    let mut hosts: Vec<HostDecl> = vec![];
    if let Some((_, _, v)) = root.field("hosts") {
        match &v.kind {
            SKind::Map(entries) => {
                for (k, hv) in entries {
                    let Some(name) = r.string(k, "a host name") else { continue };
                    if hosts.iter().any(|h| h.name == name) {
                        r.err(k.span.clone(), format!("host `{name}` given twice in `hosts`"), "each host once");
                        continue;
                    }
                    if let Some(h) = read_host(r, name, k.span.clone(), hv, base_dir) {
                        hosts.push(h);
                    }
                }
            }
            _ => {
                r.err(v.span.clone(), format!("`hosts` is {}", v.describe()), "a map `{ \"host\": (listen: [...], connect: [...]), ... }`")
            }
        }
        for h in &hosts {
            if !nodes.iter().any(|n| n.host.as_deref() == Some(h.name.as_str())) {
                let named: std::collections::BTreeSet<&str> = nodes.iter().filter_map(|n| n.host.as_deref()).collect();
                let named: Vec<&str> = named.into_iter().collect();
                r.err(
                    h.span.clone(),
                    format!("host `{}` in `hosts` runs no node", h.name),
                    if named.is_empty() { "a host named by a node's `host`".to_string() } else { format!("one of {}", list(&named)) },
                );
            }
        }
    }
    hosts
}

/// A `ros2:` section: `(domain: 0, namespace: "/supple", topics: ["/lwr/tool"])`, every
/// field optional.
fn read_ros2(r: &mut Reader<'_>, v: &SValue, what: &str) -> Option<Ros2Decl> {
    r.fields(v, what, &ROS2_FIELDS)?;
    let mut d = Ros2Decl { span: v.span.clone(), ..Default::default() };
    let mut ok = true;
    if let Some(x) = v.field("domain").and_then(|f| r.option(&f.2)) {
        // ROS 2 domains are 0..=232 (REP 2000's port arithmetic); rmw_zenoh takes any u32
        match x.as_f64() {
            Some(n) if n.fract() == 0.0 && (0.0..=232.0).contains(&n) => d.domain = Some(n as u32),
            _ => {
                r.err(x.span.clone(), format!("`domain` is {}", x.describe()), "a ROS domain id, a whole number 0 ..= 232");
                ok = false;
            }
        }
    }
    if let Some(x) = v.field("namespace").and_then(|f| r.option(&f.2)) {
        match r.string(x, "`namespace`") {
            Some(s) if s == "/" || s.strip_prefix('/').is_some_and(|rest| rest.split('/').all(crate::ros_names::is_ros_token)) => {
                d.namespace = Some(s)
            }
            Some(s) => {
                r.err(x.span.clone(), format!("namespace `{s}`"), "a ROS namespace such as `\"/supple\"` (or `\"/\"`)");
                ok = false;
            }
            None => ok = false,
        }
    }
    if let Some((_, _, x)) = v.field("router") {
        match r.option(x) {
            None => d.router = Some(None),
            Some(e) => match r.string(e, "`router`") {
                Some(s) if s.split_once('/').is_some_and(|(p, a)| !p.is_empty() && !a.is_empty()) => d.router = Some(Some(s)),
                Some(s) => {
                    r.err(
                        e.span.clone(),
                        format!("router `{s}`"),
                        "an endpoint `protocol/address`, such as `\"tcp/192.168.1.10:7447\"`, or `None`",
                    );
                    ok = false;
                }
                None => ok = false,
            },
        }
    }
    if let Some(x) = v.field("topics").and_then(|f| r.option(&f.2)) {
        match &x.kind {
            SKind::List(items) => {
                let mut topics = vec![];
                for it in items {
                    match r.string(it, "a ROS 2 topic") {
                        Some(t) if t.starts_with('/') => topics.push((t, it.span.clone())),
                        Some(t) => {
                            r.err(it.span.clone(), format!("topic `{t}`"), "an output's recording name, `/node/port`");
                            ok = false;
                        }
                        None => ok = false,
                    }
                }
                d.topics = Some(topics);
            }
            _ => {
                r.err(x.span.clone(), format!("`topics` is {}", x.describe()), "a list of outputs' names `[\"/lwr/tool\", ...]`");
                ok = false;
            }
        }
    }
    ok.then_some(d)
}

fn read_host(r: &mut Reader<'_>, name: String, span: Span, v: &SValue, base_dir: &std::path::Path) -> Option<HostDecl> {
    r.fields(v, &format!("host `{name}`"), &HOST_FIELDS)?;
    let mut h = HostDecl { name, span, ..Default::default() };
    let mut ok = true;
    if let Some(m) = v.field("mode").and_then(|f| r.option(&f.2)) {
        match r.string(m, "`mode`") {
            Some(s) if s == "peer" || s == "client" => h.mode = Some(s),
            Some(s) => {
                r.err(m.span.clone(), format!("mode `{s}`"), "`\"peer\"` or `\"client\"`");
                ok = false;
            }
            None => ok = false,
        }
    }
    for (field, into) in [("listen", &mut h.listen), ("connect", &mut h.connect)] {
        if let Some((_, _, l)) = v.field(field) {
            match &l.kind {
                SKind::List(items) => {
                    for it in items {
                        match r.string(it, &format!("a `{field}` endpoint")) {
                            // an endpoint is `protocol/address`: catch `127.0.0.1:7447` here, not in Zenoh
                            Some(e) if e.split_once('/').is_some_and(|(p, a)| !p.is_empty() && !a.is_empty()) => into.push(e),
                            Some(e) => {
                                r.err(it.span.clone(), format!("endpoint `{e}`"), "`protocol/address`, such as `tcp/192.168.1.10:7447`");
                                ok = false;
                            }
                            None => ok = false,
                        }
                    }
                }
                _ => {
                    r.err(l.span.clone(), format!("`{field}` is {}", l.describe()), "a list of endpoints `[\"tcp/...:7447\"]`");
                    ok = false;
                }
            }
        }
    }
    if let Some(c) = v.field("config").and_then(|f| r.option(&f.2)) {
        match r.string(c, "`config`") {
            Some(s) => {
                let p = PathBuf::from(s);
                h.config = Some(if p.is_absolute() { p } else { base_dir.join(p) });
            }
            None => ok = false,
        }
    }
    if let Some((_, _, b)) = v.field("multicast_scouting") {
        match &b.kind {
            SKind::Bool(x) => h.multicast_scouting = Some(*x),
            _ => {
                r.err(b.span.clone(), format!("`multicast_scouting` is {}", b.describe()), "`true` or `false`");
                ok = false;
            }
        }
    }
    if let Some(x) = v.field("ros2").and_then(|f| r.option(&f.2)) {
        match read_ros2(r, x, &format!("host `{}`'s `ros2` section", h.name)) {
            Some(d) => h.ros2 = Some(d),
            None => ok = false,
        }
    }
    ok.then_some(h)
}

fn read_clock(r: &mut Reader<'_>, v: &SValue) -> Option<ClockSpec> {
    let kind = r.variant(
        v,
        "clock",
        &[("Sim", &["rate_hz", "duration_s", "seed"]), ("Wall", &["rate_hz", "duration_s", "driven_by"])],
        "`Sim(rate_hz: ..., duration_s: ..., seed: ...)` or `Wall(rate_hz: ..., duration_s: ..., driven_by: ...)`",
    )?;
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
