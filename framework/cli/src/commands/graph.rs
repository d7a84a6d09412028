//! `supple graph`: a pipeline's nodes and links as Graphviz DOT or Mermaid.

use super::args::GraphFormat;
use super::{load_and_plan, EXIT_OK};
use std::path::Path;

pub(super) fn cmd_graph(file: &Path, format: GraphFormat) -> i32 {
    let mut r = crate::builtin_registry();
    let plan = match load_and_plan(file, &[], &mut r) {
        Ok(p) => p,
        Err(code) => return code,
    };
    print!("{}", graph_text(&plan, format));
    EXIT_OK
}

fn graph_text(plan: &supple_runtime::Plan, format: GraphFormat) -> String {
    use supple_runtime::plan::InputSource;
    let id = |s: &str| s.replace(|c: char| !c.is_ascii_alphanumeric(), "_");
    let mut s = String::new();
    let mut edges = vec![];
    for n in &plan.nodes {
        for (k, src) in n.inputs.iter().enumerate() {
            let (from, port, delayed) = match *src {
                InputSource::Direct { node, port } => (node, port, false),
                InputSource::Delayed { node, port } => (node, port, true),
                InputSource::Unconnected => continue,
            };
            let p = &plan.nodes[from];
            edges.push((
                p.name.clone(),
                n.name.clone(),
                format!("{} → {} ({})", p.ports.outputs[port].name, n.ports.inputs[k].name, p.ports.outputs[port].ty),
                delayed,
            ));
        }
    }
    match format {
        GraphFormat::Dot => {
            s.push_str(&format!("digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box, fontname=\"monospace\"];\n", plan.pipeline.name));
            for n in &plan.nodes {
                s.push_str(&format!("  {} [label=\"{}\\n{} · {} Hz\"];\n", id(&n.name), n.name, n.info.name, n.rate_hz));
            }
            for (a, b, l, d) in edges {
                s.push_str(&format!("  {} -> {} [label=\"{}\"{}];\n", id(&a), id(&b), l, if d { ", style=dashed" } else { "" }));
            }
            s.push_str("}\n");
        }
        GraphFormat::Mermaid => {
            s.push_str("flowchart LR\n");
            for n in &plan.nodes {
                s.push_str(&format!("  {}[\"{}<br/>{} · {} Hz\"]\n", id(&n.name), n.name, n.info.name, n.rate_hz));
            }
            for (a, b, l, d) in edges {
                let arrow = if d { "-.->" } else { "-->" };
                s.push_str(&format!("  {} {arrow}|\"{}\"| {}\n", id(&a), l, id(&b)));
            }
        }
    }
    s
}
