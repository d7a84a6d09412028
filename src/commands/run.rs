//! `supple run` and `supple validate`: a pipeline or a staged file, checked against the
//! built-in registry, then run with a progress bar and the statistics table.

use super::interrupt::Interrupts;
use super::network_flags::ZenohFlags;
use super::{load_and_plan, overrides, report_invalid, EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use crate::{Part, Parts};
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
        if !quiet {
            say_stage_event(e);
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

/// A staged file's progress as a line on standard error.
pub(super) fn say_stage_event(e: supple_runtime::stages::StageEvent<'_>) {
    match e {
        supple_runtime::stages::StageEvent::Run { stage, k, n } => eprintln!("stage {stage}: run {}/{n}", k + 1),
        supple_runtime::stages::StageEvent::Job { stage, message } => eprintln!("stage {stage}: {message}"),
    }
}

pub(super) fn cmd_validate(file: &Path, set: &[String], load: &[PathBuf]) -> i32 {
    let mut r = crate::registry();
    if let Err(code) = super::load_libraries(&mut r, load) {
        return code;
    }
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
            decl.namespace.as_deref().unwrap_or(supple_runtime::pipeline::Ros2Decl::DEFAULT_NAMESPACE)
        );
        for o in plan.ros2_outputs(h, topics.as_deref()) {
            println!("    publishes  {} ({}, {})", o.topic, o.ty.ros_name(), o.ty.type_hash());
        }
    }
    // a deployment: what each host runs, and what crosses between them (every message
    // type has its CDR encoding, so every link can cross)
    for h in plan.hosts() {
        let links = plan.host_links(h);
        let keys = |l: &[supple_runtime::plan::CrossingKey]| {
            l.iter().map(|c| format!("{} ({}, {})", c.key, c.ty, delivery_words(c.delivery))).collect::<Vec<_>>()
        };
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

/// How `validate` says a key crosses between hosts.
fn delivery_words(d: supple_runtime::pipeline::Delivery) -> &'static str {
    match d {
        supple_runtime::pipeline::Delivery::BestEffort => "best effort: a lost sample is not resent",
        supple_runtime::pipeline::Delivery::Reliable => "reliable: each sample, resent when lost",
    }
}

/// `supple run`'s flags beside the file and its overrides.
pub(super) struct RunFlags {
    pub(super) out: Option<PathBuf>,
    pub(super) quiet: bool,
    pub(super) host: Option<String>,
    pub(super) ros2_domain: Option<u32>,
    pub(super) realtime: Option<u8>,
    pub(super) summary_every: Option<f64>,
    /// `--live`, with its address if one was given.
    pub(super) live: Option<Option<String>>,
    pub(super) live_speed: Option<f64>,
    /// `--live-rate`: each channel's most messages a pipeline second.
    pub(super) live_rate: Option<f64>,
    /// `--load`: plugin libraries loaded before the file's own.
    pub(super) load: Vec<PathBuf>,
    pub(super) zenoh: ZenohFlags,
}

impl RunFlags {
    /// What these flags and `plan` ask of the optional parts, each with what asks.
    fn parts_asked(&self, plan: &supple_runtime::Plan) -> Vec<(Part, String)> {
        let mut asked = vec![];
        if let Some(h) = &self.host {
            asked.push((Part::Distributed, format!("--host {h} (a host's Zenoh session)")));
        }
        if self.ros2_domain.is_some() {
            asked.push((Part::Distributed, "--ros2-domain (ROS 2 over Zenoh)".to_string()));
        }
        let mut sections = std::iter::once(None).chain(plan.hosts().into_iter().map(Some));
        if sections.any(|h| plan.ros2(h).is_some()) {
            asked.push((Part::Distributed, format!("the pipeline `{}`'s `ros2:` section (ROS 2 over Zenoh)", plan.pipeline.name)));
        }
        if self.zenoh.is_set() {
            asked.push((Part::Distributed, "the Zenoh flags (--connect, --listen, --zenoh-config, --zenoh-mode, ...)".to_string()));
        }
        if self.live.is_some() {
            asked.push((Part::Live, "--live".to_string()));
        }
        asked
    }
}

pub(super) fn cmd_run(file: &Path, set: &[String], flags: RunFlags) -> i32 {
    if let Some(hz) = flags.live_rate {
        if !(hz.is_finite() && hz > 0.0) {
            eprintln!("error: --live-rate {hz}: expected a rate above 0, Hz, such as 60 (or the clock's, for every sample)");
            return EXIT_INVALID;
        }
    }
    if let Some(s) = flags.summary_every {
        if !(s.is_finite() && s > 0.0) {
            eprintln!("error: --summary-every {s}: expected a period above 0, s, such as 60");
            return EXIT_INVALID;
        }
    }
    if let Some(x) = flags.live_speed {
        if !(x.is_finite() && x > 0.0) {
            eprintln!("error: --live-speed {x}: expected a finite multiple of real time above 0, such as 1 or 0.25");
            return EXIT_INVALID;
        }
    }
    // the Zenoh source and sink nodes share the run's session: the host's, or one opened
    // from these flags
    #[cfg(feature = "distributed")]
    let (mut r, sessions) = super::network::registry(&flags.zenoh);
    #[cfg(not(feature = "distributed"))]
    let mut r = crate::registry();
    if let Err(code) = super::load_libraries(&mut r, &flags.load) {
        return code;
    }
    if flags.live.is_some() && matches!(supple_runtime::pipeline::load_any(file, &[]), Ok(PipelineFile::Stages(_))) {
        eprintln!(
            "error: --live: {} is a staged file (several runs and jobs); --live serves one pipeline: run one of its stages' pipelines with --live",
            file.display()
        );
        return EXIT_INVALID;
    }
    if let Some(code) = run_if_staged(file, set, &flags.out, flags.quiet, &mut r) {
        return code;
    }
    let plan = match load_and_plan(file, set, &mut r) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let asked = flags.parts_asked(&plan);
    if let Err(e) = Parts::BUILT.refuse(asked.iter().map(|(p, w)| (*p, w.as_str()))) {
        eprintln!("error: {e}");
        return EXIT_INVALID;
    }
    if !plan.hosts().is_empty() && flags.host.is_none() {
        eprintln!("note: the pipeline runs on hosts {}; without --host every node runs in this process", plan.hosts().join(", "));
    }
    #[cfg(feature = "distributed")]
    let mut network = match super::network::Network::open(file, &plan, flags.host.as_deref(), flags.ros2_domain, &flags.zenoh, &sessions) {
        Ok(n) => n,
        Err(code) => return code,
    };
    #[cfg(feature = "live")]
    let mut live = match flags
        .live
        .as_ref()
        .map(|addr| super::live::LiveRun::start(addr.as_deref(), &plan, flags.live_speed, flags.live_rate))
        .transpose()
    {
        Ok(l) => l,
        Err(code) => return code,
    };
    let out_dir = flags.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&plan.pipeline.name));
    let bar = progress_bar(flags.quiet, &plan.pipeline.name);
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
    opts.realtime_priority = flags.realtime;
    opts.summary_every_s = flags.summary_every;
    #[cfg(feature = "distributed")]
    network.attach(flags.host.as_deref(), &mut opts);
    #[cfg(feature = "live")]
    if let Some(l) = live.as_mut() {
        l.attach(&mut opts);
    }
    let result = supple_runtime::run(&plan, opts);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(report) => outcome(&report, &plan, &out_dir, flags.quiet, &interrupts),
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_FAILURE
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(extra: &str) -> supple_runtime::Plan {
        let text = format!(
            r#"Pipeline(name: "asks", clock: Wall(rate_hz: 100, duration_s: Some(1.0)), nodes: {{
                "gen": (plugin: "signal", params: (shape: Constant, amplitude: [1, 0, 0, 0, 0, 0])),
            }}, recordings: [(file: "r.mcap", ports: ["gen.out"])], {extra})"#
        );
        let p = supple_runtime::pipeline::parse_str("asks.ron", &text, ".".into(), &[]).unwrap();
        supple_runtime::plan(p, &mut crate::registry()).unwrap()
    }

    fn flags() -> RunFlags {
        RunFlags {
            out: None,
            quiet: true,
            host: None,
            ros2_domain: None,
            realtime: None,
            summary_every: None,
            live: None,
            live_speed: None,
            live_rate: None,
            load: vec![],
            zenoh: ZenohFlags::default(),
        }
    }

    /// What a build without Zenoh and the live view refuses, before it opens anything.
    #[test]
    fn a_run_asks_for_the_parts_its_flags_and_its_pipeline_need() {
        let none = Parts { distributed: false, live: false, lab: false };
        let refused = |f: &RunFlags, p: &supple_runtime::Plan| {
            none.refuse(f.parts_asked(p).iter().map(|(p, w)| (*p, w.as_str()))).err().unwrap_or_default()
        };
        assert_eq!(refused(&flags(), &plan("")), "", "a plain run asks for nothing");
        let live = RunFlags { live: Some(None), ..flags() };
        assert!(refused(&live, &plan("")).starts_with("--live needs supple's `live` part"), "{}", refused(&live, &plan("")));
        let host = RunFlags { host: Some("control".into()), ..flags() };
        assert!(refused(&host, &plan("")).starts_with("--host control (a host's Zenoh session) needs supple's `distributed` part"));
        let domain = RunFlags { ros2_domain: Some(3), ..flags() };
        assert!(refused(&domain, &plan("")).starts_with("--ros2-domain"));
        let e = refused(&flags(), &plan("ros2: (domain: 3)"));
        assert!(e.starts_with("the pipeline `asks`'s `ros2:` section (ROS 2 over Zenoh) needs"), "{e}");
        let mut zenoh = flags();
        zenoh.zenoh.connect = vec!["tcp/127.0.0.1:7447".into()];
        assert!(refused(&zenoh, &plan("")).starts_with("the Zenoh flags"));
        // the full build refuses none of it
        let full = Parts { distributed: true, live: true, lab: true };
        let all = RunFlags { live: Some(None), host: Some("h".into()), ros2_domain: Some(1), ..flags() };
        assert!(full.refuse(all.parts_asked(&plan("ros2: (domain: 3)")).iter().map(|(p, w)| (*p, w.as_str()))).is_ok());
    }
}
