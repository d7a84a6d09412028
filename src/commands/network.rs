//! A run's network side (the `distributed` part): its host's Zenoh transport, announced,
//! and its ROS 2 mirror, with the session the Zenoh nodes of its pipeline share.

use super::network_flags::ZenohFlags;
use super::{EXIT_FAILURE, EXIT_INVALID};
use std::path::Path;
use std::sync::Arc;
use supple_runtime::{Registry, RunOptions};
use supple_zenoh::nodes::Sessions;

/// What a run opened on the network, to hand to the runtime.
pub(super) struct Network {
    transport: Option<supple_zenoh::ZenohTransport>,
    mirror: Option<(supple_zenoh::ros2::Ros2Mirror, Vec<MirroredOutput>)>,
}

/// The registry whose Zenoh nodes share the run's session (the host's, or one opened from
/// these flags), and that session.
pub(super) fn registry(zenoh: &ZenohFlags) -> (Registry, Arc<Sessions>) {
    let sessions = Arc::new(Sessions::default());
    sessions.set_options(zenoh.options_for(None, 30.0, false));
    (crate::registry_with(sessions.clone()), sessions)
}

impl Network {
    /// The run's ROS 2 side and its host's transport, as the plan and flags ask.
    pub(super) fn open(
        file: &Path,
        plan: &supple_runtime::Plan,
        host: Option<&str>,
        ros2_domain: Option<u32>,
        zenoh: &ZenohFlags,
        sessions: &Sessions,
    ) -> Result<Network, i32> {
        let ros2 = set_up_ros2(file, plan, host, ros2_domain, zenoh, sessions)?;
        let transport = open_host(file, plan, host, zenoh, ros2.as_ref(), sessions)?;
        let mirror = match &ros2 {
            None => None,
            Some(r) => Some(ros2_mirror(plan, host, r, sessions).map_err(|e| {
                eprintln!("error: ROS 2: {e}");
                EXIT_FAILURE
            })?),
        };
        Ok(Network { transport, mirror })
    }

    /// Hands the host's transport (as `host`) and the mirror to the run.
    pub(super) fn attach<'a>(&'a mut self, host: Option<&str>, opts: &mut RunOptions<'a>) {
        if let (Some(name), Some(t)) = (host, self.transport.as_mut()) {
            opts.host = Some(supple_runtime::scheduler::HostRun { name: name.to_string(), transport: t });
        }
        if let Some((m, outputs)) = self.mirror.as_mut() {
            opts.mirror = Some(supple_runtime::scheduler::MirrorRun { outputs: std::mem::take(outputs), transport: m });
        }
    }
}

/// The ROS 2 publication of a run: the `ros2:` section that applies here (or the one
/// `--ros2-domain` asks for), its domain resolved.
struct Ros2Run {
    options: supple_zenoh::ros2::Ros2Options,
    topics: Option<Vec<String>>,
    router: Option<Option<String>>,
}

fn ros2_run(plan: &supple_runtime::Plan, host: Option<&str>, flag: Option<u32>) -> Result<Option<Ros2Run>, i32> {
    let Some(decl) = plan.ros2(host).or_else(|| flag.map(|_| Default::default())) else { return Ok(None) };
    let domain = match (flag, decl.domain) {
        (None, Some(d)) => d,
        _ => super::topic::ros2_domain(flag)?,
    };
    Ok(Some(Ros2Run {
        options: supple_zenoh::ros2::Ros2Options {
            domain,
            namespace: decl.namespace.unwrap_or_else(|| supple_zenoh::ros2::DEFAULT_NAMESPACE.into()),
        },
        topics: decl.topics.map(|t| t.into_iter().map(|(name, _)| name).collect()),
        router: decl.router,
    }))
}

/// An output mirrored to ROS 2: (node index, port index, ROS topic name).
type MirroredOutput = (usize, usize, String);

/// Announces this process's nodes in the ROS 2 graph and makes the publishers of the
/// outputs it mirrors there; returns them with each output's (node, port, ROS name).
fn ros2_mirror(
    plan: &supple_runtime::Plan,
    host: Option<&str>,
    run: &Ros2Run,
    sessions: &supple_zenoh::nodes::Sessions,
) -> Result<(supple_zenoh::ros2::Ros2Mirror, Vec<MirroredOutput>), String> {
    let graph = sessions.ros2().map_err(|e| {
        format!(
            "{e}\n  (a run that publishes to ROS 2 connects to rmw_zenoh's router, at {} unless --connect or the host's entry says otherwise: start one with `supple router` or `ros2 run rmw_zenoh_cpp rmw_zenohd`)",
            supple_zenoh::ros2::DEFAULT_ROUTER
        )
    })?;
    for n in plan.nodes.iter().filter(|n| !n.name.starts_with("record:") && (host.is_none() || n.host.as_deref() == host)) {
        graph.node(&n.name)?;
    }
    let mut published = vec![];
    let mut topics = vec![];
    for o in plan.ros2_outputs(host, run.topics.as_deref()) {
        if o.ros_topic != o.topic {
            tracing::warn!("{} is published to ROS 2 as {} (a ROS 2 name has letters, digits and `_` only)", o.topic, o.ros_topic);
        }
        topics.push((plan.nodes[o.node].name.clone(), o.ros_topic.clone(), o.ty));
        published.push((o.node, o.port, o.ros_topic));
    }
    let mirror = supple_zenoh::ros2::Ros2Mirror::new(graph.clone(), &topics)?;
    tracing::info!(
        "ROS 2 domain {}, namespace {}: publishing {}",
        graph.options().domain,
        graph.options().namespace,
        if published.is_empty() { "no topic".to_string() } else { published.iter().map(|p| p.2.as_str()).collect::<Vec<_>>().join(", ") }
    );
    Ok((mirror, published))
}

/// The run's ROS 2 side: a `ros2:` section or `--ros2-domain` (refused on a Sim clock),
/// and the options of the session the `ros2-topic` nodes share.
fn set_up_ros2(
    file: &Path,
    plan: &supple_runtime::Plan,
    host: Option<&str>,
    ros2_domain: Option<u32>,
    zenoh: &ZenohFlags,
    sessions: &supple_zenoh::nodes::Sessions,
) -> Result<Option<Ros2Run>, i32> {
    let ros2 = ros2_run(plan, host, ros2_domain)?;
    if ros2.is_some() && matches!(plan.pipeline.clock, supple_runtime::pipeline::ClockSpec::Sim { .. }) {
        eprintln!(
            "error: --ros2-domain: {} runs on a Sim clock; ROS 2 nodes run in real time and read Unix stamps: run it on the wall clock, such as --set 'clock=Wall(rate_hz: {}, duration_s: None)'",
            file.display(),
            plan.pipeline.clock.rate_hz()
        );
        return Err(EXIT_INVALID);
    }
    if ros2.is_some() || has_ros2_nodes(plan) {
        let options = match &ros2 {
            Some(r) => r.options.clone(),
            // ros2-topic nodes without a section: the environment's domain
            None => supple_zenoh::ros2::Ros2Options { domain: super::topic::ros2_domain(None)?, ..Default::default() },
        };
        sessions.set_ros2_options(options);
        if host.is_none() {
            // as rmw_zenoh's sessions do, connect to the peers the router tells of (a
            // router does not forward between peers; ROS nodes connect here in turn)
            sessions.set_options(super::topic::with_router(
                zenoh.options_for(None, 30.0, true),
                ros2.as_ref().and_then(|r| r.router.as_ref()),
                !zenoh.connect.is_empty(),
            ));
        }
    }
    Ok(ros2)
}

fn has_ros2_nodes(plan: &supple_runtime::Plan) -> bool {
    plan.nodes.iter().any(|n| n.info.name == "ros2-topic" || n.info.name == "ros2-topic-sink")
}

/// With `--host`: this host's Zenoh transport, announced (its nodes and links); without,
/// none.
fn open_host(
    file: &Path,
    plan: &supple_runtime::Plan,
    host: Option<&str>,
    zenoh: &ZenohFlags,
    ros2: Option<&Ros2Run>,
    sessions: &supple_zenoh::nodes::Sessions,
) -> Result<Option<supple_zenoh::ZenohTransport>, i32> {
    let hosts = plan.hosts();
    let Some(h) = host else { return Ok(None) };
    if !hosts.contains(&h) {
        eprintln!(
            "error: --host {h}: no node of {} runs there; expected one of {}",
            file.display(),
            if hosts.is_empty() { "(none: the pipeline names no host)".to_string() } else { hosts.join(", ") }
        );
        return Err(EXIT_INVALID);
    }
    let mut options = zenoh.options_for(plan.pipeline.hosts.iter().find(|d| d.name == h), 30.0, false);
    // the links between hosts cross best effort on UDP beside TCP (the Zenoh nodes' and
    // the tools' sessions publish reliably, on TCP alone)
    options.udp_links = true;
    if ros2.is_some() || has_ros2_nodes(plan) {
        options = super::topic::with_router(options, ros2.and_then(|r| r.router.as_ref()), !zenoh.connect.is_empty());
    }
    let opened = supple_zenoh::ZenohTransport::open(&options).and_then(|mut t| {
        let links = plan.host_links(h);
        let info = |l: &[supple_runtime::plan::CrossingKey]| {
            l.iter().map(|c| supple_zenoh::KeyInfo { key: c.key.clone(), ty: c.ty.ros_name().into() }).collect()
        };
        t.announce(&supple_zenoh::HostInfo {
            pipeline: plan.pipeline.name.clone(),
            host: h.to_string(),
            pid: std::process::id(),
            nodes: plan.nodes_on(h).into_iter().map(String::from).collect(),
            publishes: info(&links.publishes),
            subscribes: info(&links.subscribes),
        })?;
        sessions.set_session(t.session().clone());
        Ok(t)
    });
    opened.map(Some).map_err(|e| {
        eprintln!("error: host {h}: {e}");
        EXIT_FAILURE
    })
}
