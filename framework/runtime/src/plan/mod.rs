//! Validation of a pipeline against the registry, before anything runs: plugins, their
//! parameters, ports, link types, unconnected inputs, rates, cycles. Every error found is
//! reported at once, each at its line and column. The result is a [`Plan`]: the nodes in
//! the order the scheduler steps them, with each input wired to its source.
//!
//! The checks are passes over the pipeline (`passes.rs`: the nodes, the hosts and the
//! clock, the links, the recordings, the inputs left open, ROS 2), then the order
//! (`graph.rs`: cycles, the topological order).

mod graph;
pub(crate) mod passes;

use crate::diag::Diagnostics;
use crate::pipeline::{Delivery, Pipeline};
use crate::registry::Registry;
use crate::ros_names::ros_token;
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
    /// node or a recording of another host reads) and those it subscribes to, each with
    /// its type and delivery, in node and port order.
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
                let key = crate::transport::key_for(&self.pipeline.name, &self.nodes[from].name, &out.name);
                let entry = CrossingKey { key, ty: out.ty, delivery: self.delivery(from, port) };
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
    /// How output `port` of node `node` crosses to other hosts: as its links to nodes of
    /// other hosts say; by default best effort when a node of another host reads it
    /// (nodes read the latest sample), reliable when only recordings there do.
    pub fn delivery(&self, node: usize, port: usize) -> Delivery {
        let (name, out) = (&self.nodes[node].name, &self.nodes[node].ports.outputs[port].name);
        let host_of = |n: &str| self.nodes.iter().find(|m| m.name == n).and_then(|m| m.host.as_deref());
        let crossing = self
            .pipeline
            .links
            .iter()
            .filter(|l| &l.from.node == name && &l.from.port == out && host_of(&l.to.node) != self.nodes[node].host.as_deref());
        let mut any = false;
        for l in crossing {
            if let Some((d, _)) = l.delivery {
                return d;
            }
            any = true;
        }
        if any {
            Delivery::BestEffort
        } else {
            Delivery::Reliable
        }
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
    /// ([`ros_token`]).
    pub ros_topic: String,
    /// Its message type.
    pub ty: supple_msgs::MsgType,
}

/// A key that crosses between hosts ([`Plan::host_links`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CrossingKey {
    /// The key expression ([`crate::transport::key_for`]).
    pub key: String,
    /// Its message type.
    pub ty: supple_msgs::MsgType,
    /// How its samples cross ([`Plan::delivery`]).
    pub delivery: Delivery,
}

/// What crosses between one host and the others ([`Plan::host_links`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HostLinks {
    /// The keys this host publishes.
    pub publishes: Vec<CrossingKey>,
    /// The keys this host subscribes to.
    pub subscribes: Vec<CrossingKey>,
}

/// Loads the pipeline's plugin libraries into `registry` and checks the whole graph.
pub fn plan(pipeline: Pipeline, registry: &mut Registry) -> Result<Plan, Diagnostics> {
    passes::plan(pipeline, registry)
}
