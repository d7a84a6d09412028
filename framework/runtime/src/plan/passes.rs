//! The checks of [`plan`](super::plan), one pass each over the pipeline: every error is
//! collected, so that a user sees them all at once, each at its line and column.

use super::graph::{find_cycle, topo_order};
use super::{InputSource, Plan, PlannedNode};
use crate::builtin::record::RecordPlugin;
use crate::diag::{Diagnostic, Diagnostics, SourceFile};
use crate::pipeline::{ClockSpec, Delivery, Endpoint, NodeDecl, Pipeline};
use crate::registry::Registry;
use crate::sron::Span;
use std::sync::Arc;
use supple_plugin_api::Plugin;

/// The passes' state: the pipeline, the nodes planned so far (none where a node's own
/// error was reported), and the errors.
struct Planner<'p> {
    pipeline: &'p Pipeline,
    src: SourceFile,
    nodes: Vec<Option<PlannedNode>>,
    errs: Vec<Diagnostic>,
}

pub(super) fn plan(pipeline: Pipeline, registry: &mut Registry) -> Result<Plan, Diagnostics> {
    let mut p = Planner { pipeline: &pipeline, src: pipeline.source.clone(), nodes: vec![], errs: vec![] };
    p.load_libraries(registry);
    for d in &pipeline.nodes {
        let n = p.plan_node(d, registry);
        p.nodes.push(n);
    }
    p.check_hosts();
    p.check_clock();
    let edges = p.link();
    p.check_deliveries();
    let recorders = p.recorders();
    p.check_unconnected();
    p.check_ros2_topics();
    p.check_cycles(&edges);
    let Planner { nodes, mut errs, src, .. } = p;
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
    let errs = ros2_name_clashes(&plan, &src);
    if !errs.is_empty() {
        return Err(Diagnostics(errs));
    }
    Ok(plan)
}

impl Planner<'_> {
    fn load_libraries(&mut self, registry: &mut Registry) {
        for (path, span) in &self.pipeline.plugins {
            if let Err(e) = registry.load(path) {
                self.errs.push(Diagnostic::new(&self.src, span.clone(), e.message).expected("a supple plugin library"));
            }
        }
    }

    /// A node: its plugin, its parameters' names (unknown, missing), its ports (the
    /// plugin parses the parameters), its rate. None where any of these failed.
    fn plan_node(&mut self, d: &NodeDecl, registry: &Registry) -> Option<PlannedNode> {
        let src = &self.src;
        let Some(entry) = registry.get(&d.plugin) else {
            if let Some(how) = registry.left_out(&d.plugin) {
                self.errs
                    .push(Diagnostic::new(src, d.plugin_span.clone(), format!("plugin `{}` is not in this build", d.plugin)).expected(how));
                return None;
            }
            let names = registry.names();
            let mut diag = Diagnostic::new(src, d.plugin_span.clone(), format!("unknown plugin `{}`", d.plugin))
                .expected(format!("one of {}", names_list(&names)));
            if d.plugin.ends_with(".so") || d.plugin.contains('/') {
                diag = diag.related(d.plugin_span.clone(), "libraries go in the pipeline's `plugins: [...]` list");
            }
            self.errs.push(diag);
            return None;
        };
        if !entry.info.role.makes_nodes() {
            self.errs.push(
                Diagnostic::new(src, d.plugin_span.clone(), format!("plugin `{}` is an {}, not a node", d.plugin, entry.info.role))
                    .expected("a source, processor or sink plugin"),
            );
            return None;
        }
        let specs = &entry.info.params;
        let mut params_ok = true;
        for (f, span) in &d.param_fields {
            if !specs.iter().any(|s| &s.name == f) {
                let known: Vec<String> = specs.iter().map(|s| format!("`{}` ({})", s.name, s.ty)).collect();
                self.errs.push(
                    Diagnostic::new(src, span.clone(), format!("unknown parameter `{f}` for plugin `{}`", d.plugin))
                        .expected(if known.is_empty() { "no parameters".to_string() } else { format!("one of {}", known.join(", ")) }),
                );
                params_ok = false;
            }
        }
        for s in specs.iter().filter(|s| s.default.is_none()) {
            if !d.param_fields.iter().any(|(f, _)| f == &s.name) {
                let span = d.params_span.clone().unwrap_or(d.name_span.clone());
                self.errs.push(
                    Diagnostic::new(src, span, format!("node `{}` is missing parameter `{}`", d.name, s.name))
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
                    self.errs.push(
                        Diagnostic::new(src, span, format!("invalid parameters for node `{}`: {}", d.name, e.message)).expected(format!(
                            "parameters of `{}`: {}",
                            d.plugin,
                            specs.iter().map(|s| format!("{}: {}", s.name, s.ty)).collect::<Vec<_>>().join(", ")
                        )),
                    );
                    None
                }
            }
        } else {
            None
        };
        let clock_rate = self.pipeline.clock.rate_hz();
        let (rate_hz, divisor) = match &d.rate_hz {
            None => (clock_rate as f64, 1),
            Some((r, span)) => {
                let div = clock_rate as f64 / r;
                if r.fract() != 0.0 || div.fract() != 0.0 || div < 1.0 {
                    self.errs.push(
                        Diagnostic::new(src, span.clone(), format!("rate {r} Hz does not divide the clock rate {clock_rate} Hz"))
                            .expected(format!("a whole divisor of {clock_rate} (e.g. {})", divisors_hint(clock_rate))),
                    );
                    (*r, 1)
                } else {
                    (*r, div as u64)
                }
            }
        };
        ports.map(|ports| PlannedNode {
            name: d.name.clone(),
            plugin: entry.plugin.clone(),
            info: entry.info.clone(),
            params: d.params.clone(),
            inputs: vec![InputSource::Unconnected; ports.inputs.len()],
            ports,
            rate_hz,
            divisor,
            host: d.host.clone(),
        })
    }

    /// A pipeline spread over hosts names the host of every node (a node without one
    /// would run nowhere, or twice), and runs on the wall clock.
    fn check_hosts(&mut self) {
        let (pipeline, src) = (self.pipeline, &self.src);
        let hosts: std::collections::BTreeSet<&str> = pipeline.nodes.iter().filter_map(|d| d.host.as_deref()).collect();
        if hosts.is_empty() {
            return;
        }
        let listed = names_list(&hosts.iter().copied().collect::<Vec<_>>());
        for d in pipeline.nodes.iter().filter(|d| d.host.is_none()) {
            self.errs.push(
                Diagnostic::new(
                    src,
                    d.name_span.clone(),
                    format!("node `{}` names no host, while the pipeline runs on hosts {listed}", d.name),
                )
                .expected("`host: \"name\"` on every node of a pipeline spread over hosts"),
            );
        }
        if let ClockSpec::Sim { .. } = pipeline.clock {
            // each host's process keeps its own time; sim steps are not kept in lock step
            // across processes, so a spread pipeline's bytes would not be reproducible
            self.errs.push(
                Diagnostic::new(
                    src,
                    pipeline.clock_span.clone(),
                    format!(
                        "the pipeline is spread over hosts {listed} and has a Sim clock; a spread pipeline runs on the wall clock (its hosts are not stepped in lock step)"
                    ),
                )
                .expected("`clock: Wall(rate_hz: ..., duration_s: ...)`, or no `host` on any node to run the Sim clock in one process"),
            );
        }
    }

    /// Something ends the run, and the node that drives a wall clock exists.
    fn check_clock(&mut self) {
        let (pipeline, src) = (self.pipeline, &self.src);
        if pipeline.clock.duration_s().is_none()
            && self.nodes.iter().flatten().all(|n| n.info.role != supple_plugin_api::Role::Source)
            && self.errs.is_empty()
        {
            // nothing could end the run: it would never stop
            self.errs.push(
                Diagnostic::new(
                    src,
                    pipeline.clock_span.clone(),
                    "the clock has no duration and the pipeline has no source to end the run",
                )
                .expected("`duration_s: <seconds>`, or a source that finishes (a replay, a scene)"),
            );
        }
        if let ClockSpec::Wall { driven_by: Some((n, span)), .. } = &pipeline.clock {
            if !pipeline.nodes.iter().any(|d| &d.name == n) {
                let names: Vec<&str> = pipeline.nodes.iter().map(|d| d.name.as_str()).collect();
                self.errs.push(
                    Diagnostic::new(src, span.clone(), format!("`driven_by` names no node `{n}`"))
                        .expected(format!("one of {}", names_list(&names))),
                );
            }
        }
    }

    /// Resolves an endpoint to (node index, port index) on the output or input side.
    fn resolve(&mut self, e: &Endpoint, output: bool) -> Option<(usize, usize)> {
        let (pipeline, src) = (self.pipeline, &self.src);
        let Some(ni) = pipeline.nodes.iter().position(|d| d.name == e.node) else {
            let node_names: Vec<&str> = pipeline.nodes.iter().map(|d| d.name.as_str()).collect();
            self.errs.push(
                Diagnostic::new(src, e.node_span.clone(), format!("unknown node `{}`", e.node))
                    .expected(format!("one of {}", names_list(&node_names))),
            );
            return None;
        };
        let n = self.nodes[ni].as_ref()?; // its own error was reported already
        let ports = if output { &n.ports.outputs } else { &n.ports.inputs };
        match ports.iter().position(|p| p.name == e.port) {
            Some(pi) => Some((ni, pi)),
            None => {
                let list: Vec<String> = ports.iter().map(|p| format!("`{}` ({})", p.name, p.ty)).collect();
                let side = if output { "output" } else { "input" };
                let d = Diagnostic::new(
                    src,
                    e.port_span.clone(),
                    format!("node `{}` (plugin `{}`) has no {side} port `{}`", e.node, n.info.name, e.port),
                )
                .expected(if list.is_empty() {
                    format!("no {side} ports on this node")
                } else {
                    format!("one of {}", list.join(", "))
                });
                self.errs.push(d);
                None
            }
        }
    }

    /// Wires each link into its input (types checked, one link an input); returns the
    /// direct links, for the cycles and the order.
    fn link(&mut self) -> Vec<(usize, usize, Span)> {
        let pipeline = self.pipeline;
        let mut link_of_input: Vec<((usize, usize), Span)> = vec![];
        let mut edges: Vec<(usize, usize, Span)> = vec![];
        for l in &pipeline.links {
            let from = self.resolve(&l.from, true);
            let to = self.resolve(&l.to, false);
            let (Some((fi, fp)), Some((ti, tp))) = (from, to) else { continue };
            let fty = self.nodes[fi].as_ref().map(|n| n.ports.outputs[fp].ty).expect("resolved");
            let tty = self.nodes[ti].as_ref().map(|n| n.ports.inputs[tp].ty).expect("resolved");
            if fty != tty {
                self.errs.push(
                    Diagnostic::new(
                        &self.src,
                        l.span.clone(),
                        format!(
                            "type mismatch: `{}.{}` carries {fty}, `{}.{}` takes {tty}",
                            l.from.node, l.from.port, l.to.node, l.to.port
                        ),
                    )
                    .expected(format!("an output of type {tty}")),
                );
                continue;
            }
            if let Some((_, first)) = link_of_input.iter().find(|(k, _)| *k == (ti, tp)) {
                self.errs.push(
                    Diagnostic::new(&self.src, l.span.clone(), format!("input `{}.{}` is linked twice", l.to.node, l.to.port))
                        .expected("one link into each input")
                        .related(first.clone(), "first link here"),
                );
                continue;
            }
            link_of_input.push(((ti, tp), l.span.clone()));
            if let Some(n) = self.nodes[ti].as_mut() {
                n.inputs[tp] =
                    if l.delayed { InputSource::Delayed { node: fi, port: fp } } else { InputSource::Direct { node: fi, port: fp } };
            }
            if !l.delayed {
                edges.push((fi, ti, l.span.clone()));
            }
        }
        edges
    }

    /// A link's `delivery` is how an output crosses to another host: it needs the link's
    /// ends on two hosts, and the links from one output to say the same (one publisher
    /// carries the output to every host).
    fn check_deliveries(&mut self) {
        let pipeline = self.pipeline;
        let host_of = |name: &str| pipeline.nodes.iter().find(|n| n.name == name).and_then(|n| n.host.clone());
        let mut said: Vec<(&Endpoint, Delivery, Span)> = vec![];
        for l in &pipeline.links {
            let Some((d, at)) = &l.delivery else { continue };
            let (a, b) = (host_of(&l.from.node), host_of(&l.to.node));
            if a == b {
                let on = a.map(|h| format!("host `{h}`")).unwrap_or_else(|| "this machine".into());
                self.errs.push(
                    Diagnostic::new(
                        &self.src,
                        at.clone(),
                        format!("`delivery` is how a link crosses between hosts; both ends of this one run on {on}"),
                    )
                    .expected("no `delivery` on a link within one host (or the nodes' `host` set apart)"),
                );
                continue;
            }
            if let Some((_, first, first_at)) = said.iter().find(|(e, ..)| e.node == l.from.node && e.port == l.from.port) {
                if first != d {
                    self.errs.push(
                        Diagnostic::new(
                            &self.src,
                            at.clone(),
                            format!("`{}.{}` crosses to other hosts as {} on another link", l.from.node, l.from.port, first.name()),
                        )
                        .expected(format!(
                            "the same delivery on every link from `{}.{}` (one publisher carries it to every host)",
                            l.from.node, l.from.port
                        ))
                        .related(first_at.clone(), "said here"),
                    );
                }
                continue;
            }
            said.push((&l.from, *d, at.clone()));
        }
    }

    /// The recordings, as recorder nodes fed by direct links.
    fn recorders(&mut self) -> Vec<PlannedNode> {
        let (pipeline, clock_rate) = (self.pipeline, self.pipeline.clock.rate_hz());
        let mut recorders: Vec<PlannedNode> = vec![];
        for rec in &pipeline.recordings {
            let mut inputs = vec![];
            let mut topics = vec![];
            for e in &rec.ports {
                if let Some((ni, pi)) = self.resolve(e, true) {
                    let ty = self.nodes[ni].as_ref().expect("resolved").ports.outputs[pi].ty;
                    inputs.push(InputSource::Direct { node: ni, port: pi });
                    topics.push((format!("/{}/{}", e.node, e.port), ty));
                }
            }
            if !(rec.file.ends_with(".mcap") || rec.file.ends_with(".csv")) || rec.file.len() < 5 {
                self.errs.push(
                    Diagnostic::new(
                        &self.src,
                        rec.span.clone(),
                        format!("recording file `{}` is neither an .mcap nor a .csv file", rec.file),
                    )
                    .expected("a file name ending in `.mcap` (MCAP, ros2msg) or `.csv` (a table)"),
                );
                continue;
            }
            let plugin = RecordPlugin;
            let params = RecordPlugin::params_for(&rec.file, &topics, rec.compression);
            let ports = match plugin.ports(&params) {
                Ok(p) => p,
                Err(e) => {
                    self.errs.push(Diagnostic::new(&self.src, rec.span.clone(), format!("recording `{}`: {e}", rec.file)));
                    continue;
                }
            };
            // a recording runs on the host it names, else on the host of its first port
            // (the others reach it over the transport, every sample of them)
            let host = match &rec.host {
                Some((h, span)) => {
                    let known: std::collections::BTreeSet<&str> = pipeline.nodes.iter().filter_map(|d| d.host.as_deref()).collect();
                    if !known.contains(h.as_str()) {
                        self.errs.push(
                            Diagnostic::new(
                                &self.src,
                                span.clone(),
                                format!("recording `{}` names host `{h}`, which runs no node", rec.file),
                            )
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
                    InputSource::Direct { node, .. } => self.nodes[*node].as_ref().and_then(|n| n.host.clone()),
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
        recorders
    }

    /// Every input that is not optional has a link.
    fn check_unconnected(&mut self) {
        let pipeline = self.pipeline;
        for (i, n) in self.nodes.iter().enumerate() {
            let Some(n) = n else { continue };
            for (k, p) in n.ports.inputs.iter().enumerate() {
                // an input some (failed) link points at has its error reported already
                let named = pipeline.links.iter().any(|l| l.to.node == n.name && l.to.port == p.name);
                if n.inputs[k] == InputSource::Unconnected && !p.optional && !named {
                    self.errs.push(
                        Diagnostic::new(
                            &self.src,
                            pipeline.nodes[i].name_span.clone(),
                            format!("input `{}.{}` ({}) is not connected", n.name, p.name, p.ty),
                        )
                        .expected(format!("a link `\"<node>.<port> -> {}.{}\"` from an output of type {}", n.name, p.name, p.ty)),
                    );
                }
            }
        }
    }

    /// ROS 2 runs in real time (a Sim clock, as fast as it can from 0, would show ROS
    /// tools a burst of messages from 1970), and the topics a `ros2:` section lists are
    /// outputs, named as in the recordings.
    fn check_ros2_topics(&mut self) {
        let (pipeline, src) = (self.pipeline, &self.src);
        if let (ClockSpec::Sim { .. }, Some(d)) = (&pipeline.clock, pipeline.ros2_sections().next()) {
            self.errs.push(
                Diagnostic::new(src, d.span.clone(), "the pipeline publishes to ROS 2 and has a Sim clock")
                    .expected("`clock: Wall(rate_hz: ..., duration_s: ...)`: ROS 2 nodes run in real time and read Unix stamps")
                    .related(pipeline.clock_span.clone(), "the Sim clock"),
            );
        }
        for (topic, span) in pipeline.ros2_sections().filter_map(|d| d.topics.as_ref()).flatten() {
            let nodes = &self.nodes;
            let found = topic.strip_prefix('/').and_then(|t| t.split_once('/')).is_some_and(|(node, port)| {
                nodes.iter().flatten().any(|n| n.name == node && n.ports.outputs.iter().any(|p| p.name == port))
            });
            if !found {
                let outputs: Vec<String> =
                    nodes.iter().flatten().flat_map(|n| n.ports.outputs.iter().map(move |p| format!("/{}/{}", n.name, p.name))).collect();
                let shown: Vec<&str> = outputs.iter().take(12).map(String::as_str).collect();
                self.errs.push(
                    Diagnostic::new(src, span.clone(), format!("ROS 2 topic `{topic}` is not an output of this pipeline")).expected(
                        format!("an output as `/node/port`: {}{}", names_list(&shown), if outputs.len() > 12 { ", …" } else { "" }),
                    ),
                );
            }
        }
    }

    /// No cycle through direct links (no tick could order it).
    fn check_cycles(&mut self, edges: &[(usize, usize, Span)]) {
        if let Some(cycle) = find_cycle(self.nodes.len(), edges) {
            let first = &edges[cycle[0]];
            let mut d = Diagnostic::new(&self.src, first.2.clone(), "these links form a cycle without a delay")
                .expected("a delayed link `~>` somewhere in the cycle, so that one node reads the previous tick's value");
            for &e in &cycle[1..] {
                d = d.related(edges[e].2.clone(), "part of the cycle");
            }
            self.errs.push(d);
        }
    }
}

/// Two outputs that ROS 2 would name alike (`a-b.out` and `a_b.out`).
fn ros2_name_clashes(plan: &Plan, src: &SourceFile) -> Vec<Diagnostic> {
    let mut errs = vec![];
    for d in plan.pipeline.ros2_sections() {
        let topics: Option<Vec<String>> = d.topics.as_ref().map(|t| t.iter().map(|(n, _)| n.clone()).collect());
        let outputs = plan.ros2_outputs(None, topics.as_deref());
        for (k, o) in outputs.iter().enumerate() {
            if let Some(first) = outputs[..k].iter().find(|f| f.ros_topic == o.ros_topic) {
                errs.push(
                    Diagnostic::new(src, d.span.clone(), format!("outputs {} and {} would both be ROS 2 topic {}", first.topic, o.topic, o.ros_topic))
                        .expected("node and port names that stay apart once ROS 2's letters, digits and `_` replace the others (rename a node), or a `topics` list without one of them"),
                );
            }
        }
    }
    errs
}

fn names_list(names: &[&str]) -> String {
    if names.is_empty() {
        return "(none)".into();
    }
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}

/// Moves a position inside a parameter text to the file (`params_span` is where the text
/// starts) and widens it over the token there, so the underline covers the bad value.
pub(crate) fn param_pos_to_span(src: &str, params_span: &Span, line: usize, col: usize) -> Span {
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

fn divisors_hint(rate: u32) -> String {
    let ds: Vec<String> = (1..=rate).filter(|d| rate.is_multiple_of(*d)).map(|d| d.to_string()).collect();
    if ds.len() > 8 {
        format!("{}, …, {}", ds[..6].join(", "), ds[ds.len() - 1])
    } else {
        ds.join(", ")
    }
}
