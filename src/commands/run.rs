//! `supple run` and `supple validate`: a pipeline or a staged file, checked against the
//! built-in registry, then run with a progress bar and the statistics table.

use super::interrupt::Interrupts;
use super::network_flags::ZenohFlags;
use super::{load_and_plan, overrides, report_invalid, EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use supple_runtime::pipeline::PipelineFile;
use supple_runtime::{Registry, RunOptions};

/// Runs a staged file (returns None for a single pipeline).
fn run_if_staged(file: &Path, set: &[String], out: &Option<PathBuf>, quiet: bool, r: &mut Registry) -> Option<i32> {
    let ov = match overrides(set) {
        Ok(o) => o,
        Err(code) => return Some(code),
    };
    let decl = match supple_runtime::pipeline::load_any(file, &ov) {
        Ok(supple_runtime::pipeline::PipelineFile::Stages(d)) => d,
        Ok(_) => return None,
        Err(d) => return Some(report_invalid(&d)),
    };
    let run_dir = out.clone().unwrap_or_else(|| PathBuf::from("out").join(&decl.name));
    if let Err(d) = supple_runtime::stages::check(&decl, r, &run_dir) {
        return Some(report_invalid(&d));
    }
    let mut progress = |e: supple_runtime::stages::StageEvent<'_>| {
        if quiet {
            return;
        }
        match e {
            supple_runtime::stages::StageEvent::Run { stage, k, n } => eprintln!("stage {stage}: run {}/{n}", k + 1),
            supple_runtime::stages::StageEvent::Job { stage, message } => eprintln!("stage {stage}: {message}"),
        }
    };
    let interrupts = Interrupts::install(&run_dir);
    match supple_runtime::stages::run_stages(&decl, r, &run_dir, Some(interrupts.flag()), &mut progress) {
        Ok(outcome) => {
            if !quiet {
                for rep in &outcome.reports {
                    eprintln!(
                        "stage {}: {:.1} s{}",
                        rep.stage,
                        rep.seconds,
                        rep.summary.as_ref().map(|s| format!(" — {s}")).unwrap_or_default()
                    );
                }
            }
            if let (true, Some((signal, code))) = (outcome.interrupted, interrupts.received()) {
                // the stage in progress is the last one that reported; its run was stopped
                let during = outcome.reports.last().map_or("none", |r| r.stage.as_str());
                let not_run: Vec<&str> = outcome.not_run.iter().map(String::as_str).filter(|s| *s != during).collect();
                println!(
                    "interrupted by {signal} during stage {during}; kept in {}: what ran (stages.json lists it); did not run: {}",
                    run_dir.display(),
                    if not_run.is_empty() { "nothing".into() } else { not_run.join(", ") }
                );
                return Some(code);
            }
            println!("outputs in {}", run_dir.display());
            Some(EXIT_OK)
        }
        Err(e) => {
            eprintln!("error: {e}");
            Some(EXIT_FAILURE)
        }
    }
}

pub(super) fn cmd_validate(file: &Path, set: &[String]) -> i32 {
    let mut r = crate::registry();
    let ov = match overrides(set) {
        Ok(o) => o,
        Err(code) => return code,
    };
    // a staged file's own errors are reported as such (not as a pipeline's), as `run` does
    let plan = match supple_runtime::pipeline::load_any(file, &ov) {
        Ok(PipelineFile::Stages(decl)) => {
            return match supple_runtime::stages::check(&decl, &mut r, &PathBuf::from("out").join(&decl.name)) {
                Ok(()) => {
                    println!("{}: stages `{}` are valid: {} stages", file.display(), decl.name, decl.stages.len());
                    EXIT_OK
                }
                Err(d) => report_invalid(&d),
            };
        }
        Ok(PipelineFile::Single(p)) => match supple_runtime::plan(p, &mut r) {
            Ok(plan) => plan,
            Err(d) => return report_invalid(&d),
        },
        Err(d) => return report_invalid(&d),
    };
    println!(
        "{}: pipeline `{}` is valid: {} nodes, {} links, clock {} Hz",
        file.display(),
        plan.pipeline.name,
        plan.pipeline.nodes.len(),
        plan.pipeline.links.len(),
        plan.pipeline.clock.rate_hz()
    );
    // what goes to ROS 2, per host (or for the whole pipeline), with each type's hash
    let scopes: Vec<Option<&str>> = if plan.hosts().is_empty() { vec![None] } else { plan.hosts().into_iter().map(Some).collect() };
    for h in scopes {
        let Some(decl) = plan.ros2(h) else { continue };
        let topics = decl.topics.map(|t| t.into_iter().map(|(n, _)| n).collect::<Vec<_>>());
        let at = h.map(|h| format!(" from host {h}")).unwrap_or_default();
        let domain = decl.domain.map_or_else(|| "ROS_DOMAIN_ID or 0".to_string(), |d| d.to_string());
        println!(
            "  ROS 2{at} (domain {domain}, namespace {}):",
            decl.namespace.as_deref().unwrap_or(supple_zenoh::ros2::DEFAULT_NAMESPACE)
        );
        for o in plan.ros2_outputs(h, topics.as_deref()) {
            println!("    publishes  {} ({}, {})", o.topic, o.ty.ros_name(), o.ty.type_hash());
        }
    }
    // a deployment: what each host runs, and what crosses between them (every message
    // type has its CDR encoding, so every link can cross)
    for h in plan.hosts() {
        let links = plan.host_links(h);
        let keys = |l: &[(String, supple_msgs::MsgType)]| l.iter().map(|(k, t)| format!("{k} ({t})")).collect::<Vec<_>>();
        println!("  host {h}: {}", plan.nodes_on(h).join(", "));
        for k in keys(&links.publishes) {
            println!("    publishes  {k}");
        }
        for k in keys(&links.subscribes) {
            println!("    subscribes {k}");
        }
    }
    EXIT_OK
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

/// `supple run`'s flags beside the file and its overrides.
pub(super) struct RunFlags {
    pub(super) out: Option<PathBuf>,
    pub(super) quiet: bool,
    pub(super) host: Option<String>,
    pub(super) ros2_domain: Option<u32>,
    pub(super) realtime: Option<u8>,
    pub(super) live: Option<String>,
    pub(super) live_speed: Option<f64>,
    pub(super) zenoh: ZenohFlags,
}

pub(super) fn cmd_run(file: &Path, set: &[String], flags: RunFlags) -> i32 {
    let RunFlags { out, quiet, host, ros2_domain, realtime, live, live_speed, zenoh } = flags;
    if let Some(x) = live_speed {
        if !(x.is_finite() && x > 0.0) {
            eprintln!("error: --live-speed {x}: expected a finite multiple of real time above 0, such as 1 or 0.25");
            return EXIT_INVALID;
        }
    }
    // the Zenoh source and sink nodes share the run's session: the host's, or one opened
    // from these flags
    let sessions = std::sync::Arc::new(supple_zenoh::nodes::Sessions::default());
    sessions.set_options(zenoh.options_for(None, 30.0, false));
    let mut r = crate::registry_with(sessions.clone());
    if live.is_some() && matches!(supple_runtime::pipeline::load_any(file, &[]), Ok(PipelineFile::Stages(_))) {
        eprintln!(
            "error: --live: {} is a staged file (several runs and jobs); --live serves one pipeline: run one of its stages' pipelines with --live",
            file.display()
        );
        return EXIT_INVALID;
    }
    if let Some(code) = run_if_staged(file, set, &out, quiet, &mut r) {
        return code;
    }
    let plan = match load_and_plan(file, set, &mut r) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let ros2 = match set_up_ros2(file, &plan, host.as_deref(), ros2_domain, &zenoh, &sessions) {
        Ok(r) => r,
        Err(code) => return code,
    };
    let mut transport = match open_host(file, &plan, host.as_deref(), &zenoh, ros2.as_ref(), &sessions) {
        Ok(t) => t,
        Err(code) => return code,
    };
    let mut mirror = match &ros2 {
        None => None,
        Some(r) => match ros2_mirror(&plan, host.as_deref(), r, &sessions) {
            Ok(m) => Some(m),
            Err(e) => {
                eprintln!("error: ROS 2: {e}");
                return EXIT_FAILURE;
            }
        },
    };
    let sim = matches!(plan.pipeline.clock, supple_runtime::pipeline::ClockSpec::Sim { .. });
    let mut live_tap = match live.as_deref().map(|addr| start_live(addr, &plan, sim, live_speed)).transpose() {
        Ok(t) => t,
        Err(code) => return code,
    };
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&plan.pipeline.name));
    let bar = progress_bar(quiet, &plan.pipeline.name);
    let mut progress = |done: u64, total: u64| {
        if let Some(b) = &bar {
            if total > 0 {
                b.set_length(total);
                b.set_position(done);
            } else {
                b.set_position(done % 1000);
            }
        }
    };
    let interrupts = Interrupts::install(&out_dir);
    let mut opts = RunOptions::new(&out_dir);
    opts.progress = Some(&mut progress);
    opts.stop = Some(interrupts.flag());
    opts.realtime_priority = realtime;
    if let (Some(name), Some(t)) = (&host, transport.as_mut()) {
        opts.host = Some(supple_runtime::scheduler::HostRun { name: name.clone(), transport: t });
    }
    if let Some((m, outputs)) = mirror.as_mut() {
        opts.mirror = Some(supple_runtime::scheduler::MirrorRun { outputs: std::mem::take(outputs), transport: m });
    }
    if let Some(t) = live_tap.as_mut() {
        opts.tap = Some(t);
        if sim {
            opts.pace = Some(live_speed.unwrap_or(1.0));
        }
    }
    let result = supple_runtime::run(&plan, opts);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(report) => outcome(&report, &plan, &out_dir, quiet, &interrupts),
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_FAILURE
        }
    }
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
/// none, and a note where the pipeline names hosts.
fn open_host(
    file: &Path,
    plan: &supple_runtime::Plan,
    host: Option<&str>,
    zenoh: &ZenohFlags,
    ros2: Option<&Ros2Run>,
    sessions: &supple_zenoh::nodes::Sessions,
) -> Result<Option<supple_zenoh::ZenohTransport>, i32> {
    let hosts = plan.hosts();
    let Some(h) = host else {
        if !hosts.is_empty() {
            eprintln!("note: the pipeline runs on hosts {}; without --host every node runs in this process", hosts.join(", "));
        }
        return Ok(None);
    };
    if !hosts.contains(&h) {
        eprintln!(
            "error: --host {h}: no node of {} runs there; expected one of {}",
            file.display(),
            if hosts.is_empty() { "(none: the pipeline names no host)".to_string() } else { hosts.join(", ") }
        );
        return Err(EXIT_INVALID);
    }
    let mut options = zenoh.options_for(plan.pipeline.hosts.iter().find(|d| d.name == h), 30.0, false);
    if ros2.is_some() || has_ros2_nodes(plan) {
        options = super::topic::with_router(options, ros2.and_then(|r| r.router.as_ref()), !zenoh.connect.is_empty());
    }
    let opened = supple_zenoh::ZenohTransport::open(&options).and_then(|mut t| {
        let links = plan.host_links(h);
        let info = |l: &[(String, supple_msgs::MsgType)]| {
            l.iter().map(|(k, ty)| supple_zenoh::KeyInfo { key: k.clone(), ty: ty.ros_name().into() }).collect()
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

/// `--live`: the live view's server on `addr`, and its tap.
fn start_live(addr: &str, plan: &supple_runtime::Plan, sim: bool, live_speed: Option<f64>) -> Result<supple_live::LiveTap, i32> {
    let server = supple_live::LiveServer::start(addr, &format!("supple: {}", plan.pipeline.name), 1024).map_err(|e| {
        eprintln!("error: --live: {e}");
        EXIT_FAILURE
    })?;
    let tap = supple_live::LiveTap::new(server, supple_live::LiveOptions::default());
    eprintln!("live view on {} (Foxglove: Open connection → Foxglove WebSocket → this address)", tap.url());
    if sim {
        eprintln!(
            "the Sim clock is paced to {} for the live view (--live-speed X to change it)",
            live_speed.map_or("real time".to_string(), |x| format!("{x}× real time"))
        );
    }
    Ok(tap)
}

/// A progress bar on a terminal, unless `--quiet`.
fn progress_bar(quiet: bool, name: &str) -> Option<indicatif::ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let b = super::styled_bar(1000, "{spinner} {msg} [{bar:40}] {percent}% ({elapsed} elapsed, {eta} left)");
    b.set_message(name.to_string());
    Some(b)
}

/// What a finished run prints, and its exit code: the statistics, and for a run stopped
/// by a signal, what was kept (exit 130 or 143).
fn outcome(report: &supple_runtime::RunReport, plan: &supple_runtime::Plan, out_dir: &Path, quiet: bool, interrupts: &Interrupts) -> i32 {
    if !quiet {
        eprint!("{}", supple_runtime::stats::table(&report.nodes));
        if !report.tap.is_empty() {
            let n = |k: &str| report.tap.get(k).copied().unwrap_or(0);
            eprintln!("live view: {} messages served, {} dropped (the live thread was behind)", n("live.logged"), n("live.dropped"));
        }
        eprintln!(
            "{} ticks, {:.3} s of {} time in {:.3} s ({:.0}× real time)",
            report.ticks, report.clock_seconds, report.clock, report.wall_seconds, report.real_time_factor
        );
    }
    if let (true, Some((signal, code))) = (report.interrupted, interrupts.received()) {
        if !report.not_ready_to_stop.is_empty() {
            eprintln!("warning: {} had not wound down when the stop's bound passed", report.not_ready_to_stop.join(", "));
        }
        let mut kept: Vec<String> =
            plan.pipeline.recordings.iter().filter(|r| out_dir.join(&r.file).exists()).map(|r| r.file.clone()).collect();
        if out_dir.join("stats.json").exists() {
            kept.push("stats.json".into());
        }
        println!(
            "interrupted by {signal} at {:.3} s of {} time ({} ticks to wind down); kept in {}: {}",
            report.clock_seconds,
            report.clock,
            report.stopping_ticks,
            out_dir.display(),
            if kept.is_empty() { "nothing".into() } else { kept.join(", ") }
        );
        return code;
    }
    println!("outputs in {}", out_dir.display());
    EXIT_OK
}
