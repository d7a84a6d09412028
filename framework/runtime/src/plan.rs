//! Validation of a pipeline against the registry, before anything runs: plugins, their
//! parameters, ports, link types, unconnected inputs, rates, cycles. Every error found is
//! reported at once, each at its line and column. The result is a [`Plan`]: the nodes in
//! the order the scheduler steps them, with each input wired to its source.

use crate::builtin::record::RecordPlugin;
use crate::diag::{Diagnostic, Diagnostics};
use crate::pipeline::{ClockSpec, Endpoint, Pipeline};
use crate::registry::Registry;
use crate::ros_names::ros_token;
use crate::sron::Span;
use std::sync::Arc;
use supple_plugin_api::{Params, Plugin, PluginInfo, Ports};

/// Where an input gets its messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputSource {
    /// Nowhere (an optional input left open).
    Unconnected,
    /// An output of a node, this tick.
    Direct {
        /// Producer node index.
        node: usize,
        /// Producer output port.
        port: usize,
    },
    /// An output of a node, as it was at the end of the previous tick.
    Delayed {
        /// Producer node index.
        node: usize,
        /// Producer output port.
        port: usize,
    },
}

/// A node ready to be made.
#[derive(Clone)]
pub struct PlannedNode {
    /// Its name.
    pub name: String,
    /// Its plugin.
    pub plugin: Arc<dyn Plugin>,
    /// The plugin's description.
    pub info: PluginInfo,
    /// Its parameters.
    pub params: Params,
    /// Its ports.
    pub ports: Ports,
    /// Its rate, Hz.
    pub rate_hz: f64,
    /// It steps on ticks that are multiples of this.
    pub divisor: u64,
    /// The source of each input.
    pub inputs: Vec<InputSource>,
    /// The host it runs on.
    pub host: Option<String>,
}

/// A validated pipeline.
#[derive(Clone)]
pub struct Plan {
    /// The pipeline.
    pub pipeline: Pipeline,
    /// Its nodes (declared ones first, then one recorder per recording).
    pub nodes: Vec<PlannedNode>,
    /// Node indices in step order (producers before consumers).
    pub order: Vec<usize>,
}

impl Plan {
    /// The hosts the pipeline is spread over (none for a pipeline on one machine).
    pub fn hosts(&self) -> Vec<&str> {
        let set: std::collections::BTreeSet<&str> = self.nodes.iter().filter_map(|n| n.host.as_deref()).collect();
        set.into_iter().collect()
    }
    /// The names of the nodes that run on `host`, in declaration order.
    pub fn nodes_on(&self, host: &str) -> Vec<&str> {
        self.nodes.iter().filter(|n| n.host.as_deref() == Some(host)).map(|n| n.name.as_str()).collect()
    }
    /// The links of one host to the others: the keys it publishes (its outputs that a
    /// node of another host reads) and those it subscribes to, each with its type, in
    /// node and port order.
    pub fn host_links(&self, host: &str) -> HostLinks {
        let on = |i: usize| self.nodes[i].host.as_deref() == Some(host);
        let mut links = HostLinks::default();
        for (i, n) in self.nodes.iter().enumerate() {
            for s in &n.inputs {
                let (from, port) = match *s {
                    InputSource::Direct { node, port } | InputSource::Delayed { node, port } => (node, port),
                    InputSource::Unconnected => continue,
                };
                let out = &self.nodes[from].ports.outputs[port];
                let entry = (crate::transport::key_for(&self.pipeline.name, &self.nodes[from].name, &out.name), out.ty);
                let list = match (on(i), on(from)) {
                    (true, false) => &mut links.subscribes,
                    (false, true) => &mut links.publishes,
                    _ => continue,
                };
                if !list.contains(&entry) {
                    list.push(entry);
                }
            }
        }
        links
    }
    /// The `ros2:` settings that apply on `host` (its own over the pipeline's; `None` for
    /// the whole pipeline in one process): `None` when neither has a section.
    pub fn ros2(&self, host: Option<&str>) -> Option<crate::pipeline::Ros2Decl> {
        let own = host.and_then(|h| self.pipeline.hosts.iter().find(|d| d.name == h)).and_then(|d| d.ros2.as_ref());
        match (&self.pipeline.ros2, own) {
            (Some(p), Some(h)) => Some(p.over(h)),
            (p, h) => p.clone().or_else(|| h.cloned()),
        }
    }
    /// The outputs published as ROS 2 topics on `host` (every node's for `None`), in node
    /// and port order: those `topics` names (`/node/port`), or by default those recorded
    /// or read by a node of another host. Each is named as in the recordings.
    pub fn ros2_outputs(&self, host: Option<&str>, topics: Option<&[String]>) -> Vec<Ros2Output> {
        let here = |i: usize| host.is_none() || self.nodes[i].host.as_deref() == host;
        let mut out = vec![];
        for (i, n) in self.nodes.iter().enumerate() {
            if !here(i) {
                continue;
            }
            for (k, p) in n.ports.outputs.iter().enumerate() {
                let topic = format!("/{}/{}", n.name, p.name);
                let wanted = match topics {
                    Some(list) => list.contains(&topic),
                    None => self.nodes.iter().any(|m| {
                        let reads = m.inputs.iter().any(|s| {
                            matches!(*s, InputSource::Direct { node, port } | InputSource::Delayed { node, port } if node == i && port == k)
                        });
                        let recorder = m.info.name == "record" && m.name.starts_with("record:");
                        reads && (recorder || (host.is_some() && m.host != n.host))
                    }),
                };
                if wanted {
                    let ros_topic = format!("/{}/{}", ros_token(&n.name), ros_token(&p.name));
                    out.push(Ros2Output { node: i, port: k, topic, ros_topic, ty: p.ty });
                }
            }
        }
        out
    }
    /// The index of a node by name.
    pub fn node_index(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name == name)
    }
}

/// An output also published as a ROS 2 topic ([`Plan::ros2_outputs`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Ros2Output {
    /// The node's index.
    pub node: usize,
    /// The output port's index.
    pub port: usize,
    /// `/node/port`, as in the recordings.
    pub topic: String,
    /// The ROS 2 topic: the same, with characters ROS does not take written `_`
    /// ([`ros_token`](crate::ros_names::ros_token)).
    pub ros_topic: String,
    /// Its message type.
    pub ty: supple_msgs::MsgType,
}

/// What crosses between one host and the others ([`Plan::host_links`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HostLinks {
    /// The keys this host publishes, with their types.
    pub publishes: Vec<(String, supple_msgs::MsgType)>,
    /// The keys this host subscribes to, with their types.
    pub subscribes: Vec<(String, supple_msgs::MsgType)>,
}

fn names_list(names: &[&str]) -> String {
    if names.is_empty() {
        return "(none)".into();
    }
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}

/// Moves a position inside a parameter text to the file (`params_span` is where the text
/// starts) and widens it over the token there, so the underline covers the bad value.
fn param_pos_to_span(src: &str, params_span: &Span, line: usize, col: usize) -> Span {
    let text = &src[params_span.clone()];
    let mut at = params_span.start + crate::sron::offset_of(text, line, col);
    let bytes = src.as_bytes();
    while at < params_span.end && bytes[at].is_ascii_whitespace() {
        at += 1;
    }
    let mut end = at;
    while end < params_span.end && !matches!(bytes[end], b',' | b')' | b']' | b'}' | b'\n') {
        end += 1;
    }
    while end > at && bytes[end - 1].is_ascii_whitespace() {
        end -= 1;
    }
    if end == at {
        end = (at + 1).min(src.len());
    }
    at..end
}

/// Loads the pipeline's plugin libraries into `registry` and checks the whole graph.
pub fn plan(pipeline: Pipeline, registry: &mut Registry) -> Result<Plan, Diagnostics> {
    let src = pipeline.source.clone();
    let mut errs: Vec<Diagnostic> = vec![];
    for (path, span) in &pipeline.plugins {
        if let Err(e) = registry.load(path) {
            errs.push(Diagnostic::new(&src, span.clone(), e.message).expected("a supple plugin library"));
        }
    }
    let clock_rate = pipeline.clock.rate_hz();

    // Nodes: plugin, parameters, ports, rate.
    let mut nodes: Vec<Option<PlannedNode>> = vec![];
    for d in &pipeline.nodes {
        let Some(entry) = registry.get(&d.plugin) else {
            let names = registry.names();
            let mut diag = Diagnostic::new(&src, d.plugin_span.clone(), format!("unknown plugin `{}`", d.plugin))
                .expected(format!("one of {}", names_list(&names)));
            if d.plugin.ends_with(".so") || d.plugin.contains('/') {
                diag = diag.related(d.plugin_span.clone(), "libraries go in the pipeline's `plugins: [...]` list");
            }
            errs.push(diag);
            nodes.push(None);
            continue;
        };
        if !entry.info.role.makes_nodes() {
            errs.push(
                Diagnostic::new(&src, d.plugin_span.clone(), format!("plugin `{}` is an {}, not a node", d.plugin, entry.info.role))
                    .expected("a source, processor or sink plugin"),
            );
            nodes.push(None);
            continue;
        }
        let specs = &entry.info.params;
        let mut params_ok = true;
        for (f, span) in &d.param_fields {
            if !specs.iter().any(|s| &s.name == f) {
                let known: Vec<String> = specs.iter().map(|s| format!("`{}` ({})", s.name, s.ty)).collect();
                errs.push(
                    Diagnostic::new(&src, span.clone(), format!("unknown parameter `{f}` for plugin `{}`", d.plugin))
                        .expected(if known.is_empty() { "no parameters".to_string() } else { format!("one of {}", known.join(", ")) }),
                );
                params_ok = false;
            }
        }
        for s in specs.iter().filter(|s| s.default.is_none()) {
            if !d.param_fields.iter().any(|(f, _)| f == &s.name) {
                let span = d.params_span.clone().unwrap_or(d.name_span.clone());
                errs.push(
                    Diagnostic::new(&src, span, format!("node `{}` is missing parameter `{}`", d.name, s.name))
                        .expected(format!("`{}: <{}>` ({})", s.name, s.ty, s.doc)),
                );
                params_ok = false;
            }
        }
        let ports = if params_ok {
            match entry.plugin.ports(&d.params) {
                Ok(p) => Some(p),
                Err(e) => {
                    let span = match (e.position, &d.params_span) {
                        (Some((l, c)), Some(ps)) => param_pos_to_span(&src.text, ps, l, c),
                        _ => d.params_span.clone().unwrap_or(d.name_span.clone()),
                    };
                    errs.push(Diagnostic::new(&src, span, format!("invalid parameters for node `{}`: {}", d.name, e.message)).expected(
                        format!(
                            "parameters of `{}`: {}",
                            d.plugin,
                            specs.iter().map(|s| format!("{}: {}", s.name, s.ty)).collect::<Vec<_>>().join(", ")
                        ),
                    ));
                    None
                }
            }
        } else {
            None
        };
        let (rate_hz, divisor) = match &d.rate_hz {
            None => (clock_rate as f64, 1),
            Some((r, span)) => {
                let div = clock_rate as f64 / r;
                if r.fract() != 0.0 || div.fract() != 0.0 || div < 1.0 {
                    errs.push(
                        Diagnostic::new(&src, span.clone(), format!("rate {r} Hz does not divide the clock rate {clock_rate} Hz"))
                            .expected(format!("a whole divisor of {clock_rate} (e.g. {})", divisors_hint(clock_rate))),
                    );
                    (*r, 1)
                } else {
                    (*r, div as u64)
                }
            }
        };
        nodes.push(ports.map(|ports| PlannedNode {
            name: d.name.clone(),
            plugin: entry.plugin.clone(),
            info: entry.info.clone(),
            params: d.params.clone(),
            inputs: vec![InputSource::Unconnected; ports.inputs.len()],
            ports,
            rate_hz,
            divisor,
            host: d.host.clone(),
        }));
    }
    // A pipeline spread over hosts names the host of every node: a node without one
    // would run nowhere, or twice.
    let hosts: std::collections::BTreeSet<&str> = pipeline.nodes.iter().filter_map(|d| d.host.as_deref()).collect();
    if !hosts.is_empty() {
        for d in pipeline.nodes.iter().filter(|d| d.host.is_none()) {
            errs.push(
                Diagnostic::new(
                    &src,
                    d.name_span.clone(),
                    format!(
                        "node `{}` names no host, while the pipeline runs on hosts {}",
                        d.name,
                        names_list(&hosts.iter().copied().collect::<Vec<_>>())
                    ),
                )
                .expected("`host: \"name\"` on every node of a pipeline spread over hosts"),
            );
        }
        if let crate::pipeline::ClockSpec::Sim { .. } = pipeline.clock {
            // each host's process keeps its own time; sim steps are not kept in lock step
            // across processes, so a spread pipeline's bytes would not be reproducible
            errs.push(
                Diagnostic::new(
                    &src,
                    pipeline.clock_span.clone(),
                    format!(
                        "the pipeline is spread over hosts {} and has a Sim clock; a spread pipeline runs on the wall clock (its hosts are not stepped in lock step)",
                        names_list(&hosts.iter().copied().collect::<Vec<_>>())
                    ),
                )
                .expected("`clock: Wall(rate_hz: ..., duration_s: ...)`, or no `host` on any node to run the Sim clock in one process"),
            );
        }
    }
    if pipeline.clock.duration_s().is_none()
        && nodes.iter().flatten().all(|n| n.info.role != supple_plugin_api::Role::Source)
        && errs.is_empty()
    {
        // nothing could end the run: it would never stop
        errs.push(
            Diagnostic::new(&src, pipeline.clock_span.clone(), "the clock has no duration and the pipeline has no source to end the run")
                .expected("`duration_s: <seconds>`, or a source that finishes (a replay, a scene)"),
        );
    }
    if let ClockSpec::Wall { driven_by: Some((n, span)), .. } = &pipeline.clock {
        if !pipeline.nodes.iter().any(|d| &d.name == n) {
            let names: Vec<&str> = pipeline.nodes.iter().map(|d| d.name.as_str()).collect();
            errs.push(
                Diagnostic::new(&src, span.clone(), format!("`driven_by` names no node `{n}`"))
                    .expected(format!("one of {}", names_list(&names))),
            );
        }
    }

    let node_names: Vec<&str> = pipeline.nodes.iter().map(|d| d.name.as_str()).collect();
    // Resolves an endpoint to (node index, port index) on the output or input side.
    let resolve = |e: &Endpoint, output: bool, nodes: &[Option<PlannedNode>], errs: &mut Vec<Diagnostic>| -> Option<(usize, usize)> {
        let Some(ni) = pipeline.nodes.iter().position(|d| d.name == e.node) else {
            errs.push(
                Diagnostic::new(&src, e.node_span.clone(), format!("unknown node `{}`", e.node))
                    .expected(format!("one of {}", names_list(&node_names))),
            );
            return None;
        };
        let n = nodes[ni].as_ref()?; // its own error was reported already
        let ports = if output { &n.ports.outputs } else { &n.ports.inputs };
        match ports.iter().position(|p| p.name == e.port) {
            Some(pi) => Some((ni, pi)),
            None => {
                let list: Vec<String> = ports.iter().map(|p| format!("`{}` ({})", p.name, p.ty)).collect();
                let side = if output { "output" } else { "input" };
                errs.push(
                    Diagnostic::new(
                        &src,
                        e.port_span.clone(),
                        format!("node `{}` (plugin `{}`) has no {side} port `{}`", e.node, n.info.name, e.port),
                    )
                    .expected(if list.is_empty() {
                        format!("no {side} ports on this node")
                    } else {
                        format!("one of {}", list.join(", "))
                    }),
                );
                None
            }
        }
    };

    // Links.
    let mut link_of_input: Vec<((usize, usize), Span)> = vec![];
    let mut edges: Vec<(usize, usize, Span)> = vec![]; // direct links, for cycles
    for l in &pipeline.links {
        let from = resolve(&l.from, true, &nodes, &mut errs);
        let to = resolve(&l.to, false, &nodes, &mut errs);
        let (Some((fi, fp)), Some((ti, tp))) = (from, to) else { continue };
        let fty = nodes[fi].as_ref().map(|n| n.ports.outputs[fp].ty).expect("resolved");
        let tty = nodes[ti].as_ref().map(|n| n.ports.inputs[tp].ty).expect("resolved");
        if fty != tty {
            errs.push(
                Diagnostic::new(
                    &src,
                    l.span.clone(),
                    format!("type mismatch: `{}.{}` carries {fty}, `{}.{}` takes {tty}", l.from.node, l.from.port, l.to.node, l.to.port),
                )
                .expected(format!("an output of type {tty}")),
            );
            continue;
        }
        if let Some((_, first)) = link_of_input.iter().find(|(k, _)| *k == (ti, tp)) {
            errs.push(
                Diagnostic::new(&src, l.span.clone(), format!("input `{}.{}` is linked twice", l.to.node, l.to.port))
                    .expected("one link into each input")
                    .related(first.clone(), "first link here"),
            );
            continue;
        }
        link_of_input.push(((ti, tp), l.span.clone()));
        if let Some(n) = nodes[ti].as_mut() {
            n.inputs[tp] = if l.delayed { InputSource::Delayed { node: fi, port: fp } } else { InputSource::Direct { node: fi, port: fp } };
        }
        if !l.delayed {
            edges.push((fi, ti, l.span.clone()));
        }
    }

    // Recordings become recorder nodes fed by direct links.
    let mut recorders: Vec<PlannedNode> = vec![];
    for rec in &pipeline.recordings {
        let mut inputs = vec![];
        let mut topics = vec![];
        for e in &rec.ports {
            if let Some((ni, pi)) = resolve(e, true, &nodes, &mut errs) {
                let ty = nodes[ni].as_ref().expect("resolved").ports.outputs[pi].ty;
                inputs.push(InputSource::Direct { node: ni, port: pi });
                topics.push((format!("/{}/{}", e.node, e.port), ty));
            }
        }
        if !(rec.file.ends_with(".mcap") || rec.file.ends_with(".csv")) || rec.file.len() < 5 {
            errs.push(
                Diagnostic::new(&src, rec.span.clone(), format!("recording file `{}` is neither an .mcap nor a .csv file", rec.file))
                    .expected("a file name ending in `.mcap` (MCAP, ros2msg) or `.csv` (a table)"),
            );
            continue;
        }
        let plugin = RecordPlugin;
        let params = RecordPlugin::params_for(&rec.file, &topics, rec.compression);
        let ports = match plugin.ports(&params) {
            Ok(p) => p,
            Err(e) => {
                errs.push(Diagnostic::new(&src, rec.span.clone(), format!("recording `{}`: {e}", rec.file)));
                continue;
            }
        };
        // a recording runs on the host it names, else on the host of its first port (the
        // others reach it over the transport, every sample of them)
        let host = match &rec.host {
            Some((h, span)) => {
                let known: std::collections::BTreeSet<&str> = pipeline.nodes.iter().filter_map(|d| d.host.as_deref()).collect();
                if !known.contains(h.as_str()) {
                    errs.push(
                        Diagnostic::new(&src, span.clone(), format!("recording `{}` names host `{h}`, which runs no node", rec.file))
                            .expected(if known.is_empty() {
                                "no `host` (the pipeline runs on one machine)".to_string()
                            } else {
                                format!("one of {}", names_list(&known.iter().copied().collect::<Vec<_>>()))
                            }),
                    );
                }
                Some(h.clone())
            }
            None => inputs.first().and_then(|s| match s {
                InputSource::Direct { node, .. } => nodes[*node].as_ref().and_then(|n| n.host.clone()),
                _ => None,
            }),
        };
        recorders.push(PlannedNode {
            name: format!("record:{}", rec.file),
            info: plugin.info(),
            plugin: Arc::new(plugin),
            params,
            ports,
            rate_hz: clock_rate as f64,
            divisor: 1,
            inputs,
            host,
        });
    }

    // Unconnected inputs.
    for (i, n) in nodes.iter().enumerate() {
        let Some(n) = n else { continue };
        for (k, p) in n.ports.inputs.iter().enumerate() {
            // an input some (failed) link points at has its error reported already
            let named = pipeline.links.iter().any(|l| l.to.node == n.name && l.to.port == p.name);
            if n.inputs[k] == InputSource::Unconnected && !p.optional && !named {
                errs.push(
                    Diagnostic::new(
                        &src,
                        pipeline.nodes[i].name_span.clone(),
                        format!("input `{}.{}` ({}) is not connected", n.name, p.name, p.ty),
                    )
                    .expected(format!("a link `\"<node>.<port> -> {}.{}\"` from an output of type {}", n.name, p.name, p.ty)),
                );
            }
        }
    }

    // ROS 2 runs in real time with Unix stamps: a Sim clock (as fast as it can, from 0)
    // would show ROS tools a burst of messages from 1970
    if let (crate::pipeline::ClockSpec::Sim { .. }, Some(d)) = (&pipeline.clock, pipeline.ros2_sections().next()) {
        errs.push(
            Diagnostic::new(&src, d.span.clone(), "the pipeline publishes to ROS 2 and has a Sim clock")
                .expected("`clock: Wall(rate_hz: ..., duration_s: ...)`: ROS 2 nodes run in real time and read Unix stamps")
                .related(pipeline.clock_span.clone(), "the Sim clock"),
        );
    }

    // The ROS 2 topics a `ros2:` section lists are outputs, named as in the recordings.
    for (topic, span) in pipeline.ros2_sections().filter_map(|d| d.topics.as_ref()).flatten() {
        let found = topic
            .strip_prefix('/')
            .and_then(|t| t.split_once('/'))
            .is_some_and(|(node, port)| nodes.iter().flatten().any(|n| n.name == node && n.ports.outputs.iter().any(|p| p.name == port)));
        if !found {
            let outputs: Vec<String> =
                nodes.iter().flatten().flat_map(|n| n.ports.outputs.iter().map(move |p| format!("/{}/{}", n.name, p.name))).collect();
            let shown: Vec<&str> = outputs.iter().take(12).map(String::as_str).collect();
            errs.push(
                Diagnostic::new(&src, span.clone(), format!("ROS 2 topic `{topic}` is not an output of this pipeline")).expected(format!(
                    "an output as `/node/port`: {}{}",
                    names_list(&shown),
                    if outputs.len() > 12 { ", …" } else { "" }
                )),
            );
        }
    }

    // Cycles through direct links.
    let count = nodes.len();
    if let Some(cycle) = find_cycle(count, &edges) {
        let first = &edges[cycle[0]];
        let mut d = Diagnostic::new(&src, first.2.clone(), "these links form a cycle without a delay")
            .expected("a delayed link `~>` somewhere in the cycle, so that one node reads the previous tick's value");
        for &e in &cycle[1..] {
            d = d.related(edges[e].2.clone(), "part of the cycle");
        }
        errs.push(d);
    }

    if !errs.is_empty() {
        errs.sort_by_key(|d| (d.line, d.column));
        return Err(Diagnostics(errs));
    }
    let mut all: Vec<PlannedNode> = nodes.into_iter().map(|n| n.expect("no errors")).collect();
    let declared = all.len();
    all.extend(recorders);
    let mut all_edges: Vec<(usize, usize)> = edges.iter().map(|e| (e.0, e.1)).collect();
    for (ri, r) in all.iter().enumerate().skip(declared) {
        for s in &r.inputs {
            if let InputSource::Direct { node, .. } = s {
                all_edges.push((*node, ri));
            }
        }
    }
    let order = topo_order(all.len(), &all_edges);
    let plan = Plan { pipeline, nodes: all, order };
    // two outputs that ROS 2 would name alike (`a-b.out` and `a_b.out`)
    for d in plan.pipeline.ros2_sections() {
        let topics: Option<Vec<String>> = d.topics.as_ref().map(|t| t.iter().map(|(n, _)| n.clone()).collect());
        let outputs = plan.ros2_outputs(None, topics.as_deref());
        for (k, o) in outputs.iter().enumerate() {
            if let Some(first) = outputs[..k].iter().find(|f| f.ros_topic == o.ros_topic) {
                errs.push(
                    Diagnostic::new(&src, d.span.clone(), format!("outputs {} and {} would both be ROS 2 topic {}", first.topic, o.topic, o.ros_topic))
                        .expected("node and port names that stay apart once ROS 2's letters, digits and `_` replace the others (rename a node), or a `topics` list without one of them"),
                );
            }
        }
    }
    if !errs.is_empty() {
        return Err(Diagnostics(errs));
    }
    Ok(plan)
}

fn divisors_hint(rate: u32) -> String {
    let ds: Vec<String> = (1..=rate).filter(|d| rate.is_multiple_of(*d)).map(|d| d.to_string()).collect();
    if ds.len() > 8 {
        format!("{}, …, {}", ds[..6].join(", "), ds[ds.len() - 1])
    } else {
        ds.join(", ")
    }
}

/// A cycle as a list of edge indices, if the direct links have one.
fn find_cycle(n: usize, edges: &[(usize, usize, Span)]) -> Option<Vec<usize>> {
    // Iterative DFS with colours; on a back edge, walk the parent edges back.
    let mut adj: Vec<Vec<usize>> = vec![vec![]; n];
    for (k, e) in edges.iter().enumerate() {
        adj[e.0].push(k);
    }
    let mut colour = vec![0u8; n];
    let mut parent_edge: Vec<Option<usize>> = vec![None; n];
    for s in 0..n {
        if colour[s] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(s, 0)];
        colour[s] = 1;
        while let Some(&mut (v, ref mut next)) = stack.last_mut() {
            if *next < adj[v].len() {
                let e = adj[v][*next];
                *next += 1;
                let w = edges[e].1;
                if colour[w] == 0 {
                    colour[w] = 1;
                    parent_edge[w] = Some(e);
                    stack.push((w, 0));
                } else if colour[w] == 1 {
                    let mut cyc = vec![e];
                    let mut x = v;
                    while x != w {
                        let pe = parent_edge[x].expect("on the DFS path");
                        cyc.push(pe);
                        x = edges[pe].0;
                    }
                    cyc.reverse();
                    return Some(cyc);
                }
            } else {
                colour[v] = 2;
                stack.pop();
            }
        }
    }
    None
}

/// Kahn's algorithm; among ready nodes the one declared first goes first, so the order
/// (and every run) is deterministic.
fn topo_order(n: usize, edges: &[(usize, usize)]) -> Vec<usize> {
    let mut indeg = vec![0usize; n];
    for &(_, t) in edges {
        indeg[t] += 1;
    }
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let next = (0..n).find(|&i| !done[i] && indeg[i] == 0).expect("acyclic after validation");
        done[next] = true;
        order.push(next);
        for &(f, t) in edges {
            if f == next {
                indeg[t] -= 1;
            }
        }
    }
    order
}
