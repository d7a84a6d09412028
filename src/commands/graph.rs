//! `supple graph`: a pipeline's nodes and links as Graphviz DOT or Mermaid; a pipeline
//! spread over hosts draws each host as a cluster, and a link between two hosts (it goes
//! over Zenoh) bold, labelled with its key.

use super::args::GraphFormat;
use super::{load_and_plan, EXIT_OK};
use std::path::Path;

pub(super) fn cmd_graph(file: &Path, format: GraphFormat) -> i32 {
    let mut r = crate::registry();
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
            let crosses = p.host != n.host;
            let mut label = format!("{} → {} ({})", p.ports.outputs[port].name, n.ports.inputs[k].name, p.ports.outputs[port].ty);
            if crosses {
                label.push_str(&format!(
                    " over {}",
                    supple_runtime::transport::key_for(&plan.pipeline.name, &p.name, &p.ports.outputs[port].name)
                ));
            }
            edges.push((p.name.clone(), n.name.clone(), label, delayed, crosses));
        }
    }
    match format {
        GraphFormat::Dot => {
            s.push_str(&format!("digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box, fontname=\"monospace\"];\n", plan.pipeline.name));
            let node = |n: &supple_runtime::plan::PlannedNode| {
                format!("{} [label=\"{}\\n{} · {} Hz\"];\n", id(&n.name), n.name, n.info.name, n.rate_hz)
            };
            for h in plan.hosts() {
                s.push_str(&format!("  subgraph cluster_{} {{\n    label=\"host {h}\";\n", id(h)));
                for n in plan.nodes.iter().filter(|n| n.host.as_deref() == Some(h)) {
                    s.push_str(&format!("    {}", node(n)));
                }
                s.push_str("  }\n");
            }
            for n in plan.nodes.iter().filter(|n| n.host.is_none()) {
                s.push_str(&format!("  {}", node(n)));
            }
            for (a, b, l, d, x) in edges {
                let style = match (d, x) {
                    (true, true) => ", style=\"dashed,bold\"",
                    (true, false) => ", style=dashed",
                    (false, true) => ", style=bold",
                    (false, false) => "",
                };
                s.push_str(&format!("  {} -> {} [label=\"{}\"{style}];\n", id(&a), id(&b), l));
            }
            s.push_str("}\n");
        }
        GraphFormat::Mermaid => {
            s.push_str("flowchart LR\n");
            let node =
                |n: &supple_runtime::plan::PlannedNode| format!("{}[\"{}<br/>{} · {} Hz\"]\n", id(&n.name), n.name, n.info.name, n.rate_hz);
            for h in plan.hosts() {
                s.push_str(&format!("  subgraph host_{}[\"host {h}\"]\n", id(h)));
                for n in plan.nodes.iter().filter(|n| n.host.as_deref() == Some(h)) {
                    s.push_str(&format!("    {}", node(n)));
                }
                s.push_str("  end\n");
            }
            for n in plan.nodes.iter().filter(|n| n.host.is_none()) {
                s.push_str(&format!("  {}", node(n)));
            }
            for (a, b, l, d, x) in edges {
                let arrow = match (d, x) {
                    (true, _) => "-.->",
                    (false, true) => "==>",
                    (false, false) => "-->",
                };
                s.push_str(&format!("  {} {arrow}|\"{}\"| {}\n", id(&a), l, id(&b)));
            }
        }
    }
    s
}
