//! The scheduler: makes and starts the nodes of a [`Plan`], steps the due ones every tick
//! in topological order, and stops them. Two clocks: a deterministic sim clock stepped as
//! fast as the machine allows (same pipeline and seed, same bits), and a wall clock paced
//! by a timer or by a node that owns the cycle.
//!
//! Its rooms: the in-process bus and the nodes as run (`bus.rs`), the links that leave
//! the process (`links.rs`: other hosts, the ROS 2 mirror, the tap), the clock's pacing
//! (`pacing.rs`), and the report (`report.rs`); this file holds what a run is given and
//! gives back, and the run itself: set-up, start, the ticks, stop. Nothing is allocated
//! per tick: slots are reused, timing goes into fixed histograms.

mod bus;
mod links;
mod pacing;
mod report;
mod step_clock;

use crate::pipeline::ClockSpec;
use crate::plan::Plan;
use crate::stats::{Histogram, NodeStats, Summary};
use crate::transport::Transport;
use bus::{copy_delays, Bus, Delay, RtNode, Slot};
use links::Links;
use pacing::{Paced, Pacer};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use step_clock::StepClock;
use supple_msgs::Time;
use supple_plugin_api::{ClockKind, NodeContext, StepIo};

/// How to run.
pub struct RunOptions<'a> {
    /// Where recordings and `stats.json` go.
    pub out_dir: PathBuf,
    /// Called now and then with (ticks done, ticks in all; 0 when unbounded).
    pub progress: Option<&'a mut dyn FnMut(u64, u64)>,
    /// Write `stats.json` into `out_dir` at the end.
    pub write_stats: bool,
    /// Set (by a signal handler, say) to end the run at the end of the current tick: the
    /// nodes then step with [`StepIo::stopping`] until every one is
    /// [`Node::ready_to_stop`](supple_plugin_api::Node::ready_to_stop) (an arm ramped to its safe stiffness), at most
    /// `stop_timeout_s` of pipeline time, then stop as at the end of the duration.
    pub stop: Option<&'a AtomicBool>,
    /// The bound on the stopping phase, s of pipeline time.
    pub stop_timeout_s: f64,
    /// Run only one host's nodes of a pipeline spread over hosts, its links to the other
    /// hosts through a transport. `None` runs every node here.
    pub host: Option<HostRun<'a>>,
    /// Outputs also published elsewhere (as ROS 2 topics): after each step that writes
    /// one, its CDR payload goes to the mirror's transport under its name.
    pub mirror: Option<MirrorRun<'a>>,
    /// Run the ticks under SCHED_FIFO at this priority (1 to 99), set on the calling
    /// thread once every node has started (the threads nodes start keep their own); a
    /// priority that cannot be had fails the run before its first tick.
    pub realtime_priority: Option<u8>,
    /// A watcher handed every output written (a live view, [`crate::tap`]).
    pub tap: Option<&'a mut dyn crate::tap::Tap>,
    /// On the sim clock, pace the ticks to this multiple of real time (1: real time), so
    /// that a viewer has something to watch; `None` runs as fast as it can. The wall
    /// clock ignores it.
    pub pace: Option<f64>,
    /// Every this many seconds of pipeline time, log (info) the run's late ticks and
    /// overruns so far and since the last such line: a long run's health as it goes.
    pub summary_every_s: Option<f64>,
}

/// Outputs published, besides the pipeline's own links, to a transport of their own
/// (ROS 2's, [`crate::plan::Plan::ros2_outputs`]).
pub struct MirrorRun<'a> {
    /// `(node index, output port index, name)` of each output.
    pub outputs: Vec<(usize, usize, String)>,
    /// Where they go.
    pub transport: &'a mut dyn Transport,
}

/// This process's share of a pipeline spread over hosts ([`crate::plan::Plan::hosts`]).
/// A link between two of its nodes stays a slot read; an output that a node of another
/// host reads is published under [`crate::transport::key_for`] after each step that
/// writes it, and an input from another host reads the latest payload received, decoded
/// into a slot that mirrors the remote output.
pub struct HostRun<'a> {
    /// The host this process is.
    pub name: String,
    /// How its links to the other hosts travel.
    pub transport: &'a mut dyn Transport,
}

impl RunOptions<'_> {
    /// Options writing into `out_dir`, with statistics and without progress.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            out_dir: out_dir.into(),
            progress: None,
            write_stats: true,
            stop: None,
            stop_timeout_s: 5.0,
            host: None,
            mirror: None,
            realtime_priority: None,
            tap: None,
            pace: None,
            summary_every_s: None,
        }
    }
}

/// What a run did.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    /// Pipeline name.
    pub pipeline: String,
    /// `sim` or `wall`.
    pub clock: &'static str,
    /// Clock rate, Hz.
    pub rate_hz: u32,
    /// Ticks run.
    pub ticks: u64,
    /// Pipeline-clock seconds covered.
    pub clock_seconds: f64,
    /// Wall-clock seconds the loop took.
    pub wall_seconds: f64,
    /// clock_seconds / wall_seconds.
    pub real_time_factor: f64,
    /// Wall-clock ticks that started later than one period after their deadline.
    pub late_ticks: u64,
    /// Per-node timing.
    pub nodes: Vec<NodeStats>,
    /// The run was asked to stop ([`RunOptions::stop`]) before its end.
    pub interrupted: bool,
    /// Ticks it took to stop once asked (the nodes' ramps).
    pub stopping_ticks: u64,
    /// Nodes that were not ready to stop when the bound passed (then stopped anyway).
    pub not_ready_to_stop: Vec<String>,
    /// The links from other hosts this host read (a spread pipeline's), per key.
    pub remote_inputs: Vec<RemoteInput>,
    /// What the tap (a live view) counted, when there was one.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub tap: std::collections::BTreeMap<String, u64>,
    /// With a tap: the time per tick spent handing the outputs on (to other hosts, to
    /// ROS 2, to the tap), on the ticks' thread and not charged to any node.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub handing: Option<Summary>,
    /// On a host that reads links from other hosts: the time per tick spent taking in
    /// what arrived (decoding, checking, refusing), on the ticks' thread before the first
    /// step and not charged to any node.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub receiving: Option<Summary>,
}

/// What arrived on one link from another host.
#[derive(Clone, Debug, Serialize)]
pub struct RemoteInput {
    /// Its key.
    pub key: String,
    /// Samples delivered into the slot (every one, where a recorder here reads it).
    pub delivered: u64,
    /// Samples refused: undecodable, not finite, or a receive error.
    pub refused: u64,
    /// Samples the transport's queue passed over (full between two ticks).
    pub overflowed: u64,
    /// Samples the other host sent that never arrived (lost on the way: a best-effort
    /// link's, superseded by the next; or dropped at the sender, its link congested).
    pub missed: u64,
    /// Payloads refused for their size before they were queued.
    pub oversized: u64,
}

/// A failure while running, naming the node and the tick.
#[derive(Clone, Debug, PartialEq)]
pub enum RunError {
    /// A node could not be made from its parameters (before anything ran).
    Create {
        /// Node name.
        node: String,
        /// Why.
        message: String,
    },
    /// A node failed in `start`, `step` or `stop`.
    Node {
        /// Node name.
        node: String,
        /// `start`, `step` or `stop`.
        phase: &'static str,
        /// Tick of the failure.
        tick: u64,
        /// Why.
        message: String,
    },
    /// A node wrote a NaN or an infinity; it was not passed on.
    NonFinite {
        /// Node name.
        node: String,
        /// Port name.
        port: String,
        /// Tick.
        tick: u64,
    },
    /// Writing the run's outputs failed.
    Output(String),
    /// The real-time priority asked for could not be had (before the first tick).
    Realtime(String),
    /// A job stage of a staged file failed.
    Job {
        /// The stage's name.
        stage: String,
        /// The job's name.
        job: String,
        /// Why (a fit's estimator errors name the estimator, its library and the component).
        message: String,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Create { node, message } => write!(f, "node `{node}` cannot be made: {message}"),
            RunError::Node { node, phase, tick, message } => write!(f, "node `{node}` failed in {phase} at tick {tick}: {message}"),
            RunError::NonFinite { node, port, tick } => write!(
                f,
                "node `{node}` wrote a NaN or infinite value on `{port}` at tick {tick}; it was not passed on and the run stopped"
            ),
            RunError::Output(m) => write!(f, "writing the run's outputs: {m}"),
            RunError::Realtime(m) => write!(f, "the ticks cannot run in real time: {m}"),
            RunError::Job { stage, job, message } => write!(f, "stage `{stage}` (job `{job}`) failed: {message}"),
        }
    }
}

impl std::error::Error for RunError {}

/// A stable 64-bit mix (SplitMix64 finaliser) for per-node seeds.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

/// The seed of a node: the pipeline seed mixed with an FNV-1a hash of the node's name.
pub fn node_seed(pipeline_seed: u64, name: &str) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in name.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x100000001b3);
    }
    mix(pipeline_seed ^ mix(h))
}

/// The sim clock's time of each tick, ns.
#[derive(Clone, Copy)]
struct SimTime {
    rate: u64,
    /// The ticks' spacing where the rate divides the second (1 kHz, 500 Hz): then a tick's
    /// time is one product, no division.
    ns_per_tick: Option<u64>,
}

impl SimTime {
    fn new(rate: u32) -> Self {
        SimTime { rate: rate as u64, ns_per_tick: (1_000_000_000 % rate == 0).then_some((1_000_000_000 / rate) as u64) }
    }
    fn at(self, tick: u64) -> i64 {
        if let Some(ns) = self.ns_per_tick {
            return (tick * ns) as i64;
        }
        // whole seconds apart, so that the product fits 64 bits (a 128-bit division costs
        // a call a tick)
        let (s, part) = (tick / self.rate, tick % self.rate);
        (s * 1_000_000_000 + part * 1_000_000_000 / self.rate) as i64
    }
}

/// Makes every node of the plan (in declaration order), then runs it.
pub fn run(plan: &Plan, mut opts: RunOptions<'_>) -> Result<RunReport, RunError> {
    let p = &plan.pipeline;
    let clock = match p.clock {
        ClockSpec::Sim { .. } => ClockKind::Sim,
        ClockSpec::Wall { .. } => ClockKind::Wall,
    };
    // The wall clock reads Unix time (so the stamps of hosts on one network compare: the
    // policy's input ages across machines), advanced by the monotonic clock from here.
    let (epoch, epoch_at) = match clock {
        ClockKind::Sim => (0i64, Instant::now()),
        ClockKind::Wall => {
            let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
            (unix, Instant::now())
        }
    };
    let ctxs = contexts(plan, clock, epoch, &opts.out_dir);
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| RunError::Output(format!("cannot create {}: {e}", opts.out_dir.display())))?;
    let local = local_nodes(plan, opts.host.as_ref(), clock)?;
    let steps: Vec<usize> = plan.order.iter().copied().filter(|&i| local[i]).collect();
    // A node of another host is a mirror: never made, started or stepped here; its output
    // slots hold what arrives from it.
    let step_clock = StepClock::start();
    let bus::Made { mut nodes, slots, delays } = bus::make_nodes(plan, &local, &ctxs, &step_clock)?;
    let links = Links::open(plan, &local, opts.host.take(), opts.mirror.take(), opts.tap.take())?;
    start(plan, &steps, &mut nodes, &ctxs, opts.realtime_priority)?;

    let rate = p.clock.rate_hz();
    let base = Instant::now();
    let period = Duration::from_nanos(1_000_000_000 / rate as u64);
    let driver = match &p.clock {
        ClockSpec::Wall { driven_by: Some((name, _)), .. } => plan.node_index(name),
        _ => None,
    };
    let pacer = Pacer {
        clock,
        pace: opts.pace,
        rate,
        base,
        period,
        deadline: base,
        driver,
        duration_s: p.clock.duration_s(),
        stop: opts.stop,
        late_ticks: 0,
    };
    let mut r = Run {
        plan,
        local,
        steps,
        nodes,
        slots,
        delays,
        links,
        pacer,
        clock: step_clock,
        handing: Histogram::default(),
        receiving: Histogram::default(),
    };
    let mut ticks = r.ticks(&mut opts, epoch, epoch_at);
    let wall = base.elapsed().as_secs_f64();
    let tap_counts = r.links.tap.as_mut().map(|t| t.stop().into_iter().collect()).unwrap_or_default();
    let mut failure = ticks.failure.take();
    for &i in &r.steps {
        if let Err(e) = r.nodes[i].node.stop() {
            if failure.is_none() {
                failure = Some(RunError::Node { node: plan.nodes[i].name.clone(), phase: "stop", tick: ticks.tick, message: e.message });
            }
        }
    }
    if let Some(cb) = opts.progress.as_mut() {
        cb(ticks.tick, ticks.total.unwrap_or(ticks.tick));
    }
    let report = report::report(&mut r, &ticks, wall, tap_counts);
    if opts.write_stats {
        write_json_atomic(&opts.out_dir.join("stats.json"), &report).map_err(RunError::Output)?;
    }
    match failure {
        Some(f) => Err(f),
        None => Ok(report),
    }
}

/// Each node's context: its name, seed, rate and the run's clock and folders.
fn contexts(plan: &Plan, clock: ClockKind, epoch: i64, out_dir: &std::path::Path) -> Vec<NodeContext> {
    let seed = plan.pipeline.clock.seed();
    plan.nodes
        .iter()
        .map(|n| NodeContext {
            name: n.name.clone(),
            seed: node_seed(seed, &n.name),
            rate_hz: n.rate_hz,
            clock,
            epoch: Time::from_nanos(epoch),
            out_dir: out_dir.to_path_buf(),
            base_dir: plan.pipeline.base_dir.clone(),
        })
        .collect()
}

/// The nodes this process runs: all of them, or one host's.
fn local_nodes(plan: &Plan, host: Option<&HostRun<'_>>, clock: ClockKind) -> Result<Vec<bool>, RunError> {
    let Some(h) = host else { return Ok(vec![true; plan.nodes.len()]) };
    if clock == ClockKind::Sim {
        return Err(RunError::Output(format!(
            "host `{}`: a pipeline spread over hosts runs on the wall clock (each host's own); its clock is Sim",
            h.name
        )));
    }
    let local: Vec<bool> = plan.nodes.iter().map(|n| n.host.as_deref() == Some(h.name.as_str())).collect();
    if !local.iter().any(|l| *l) {
        return Err(RunError::Output(format!("no node runs on host `{}`; the pipeline's hosts are {}", h.name, plan.hosts().join(", "))));
    }
    Ok(local)
}

/// Starts this process's nodes, `steps` (in step order; on a failure, stops those already
/// started), then takes SCHED_FIFO if asked.
fn start(plan: &Plan, steps: &[usize], nodes: &mut [RtNode], ctxs: &[NodeContext], realtime: Option<u8>) -> Result<(), RunError> {
    let mut started: Vec<usize> = vec![];
    let undo = |nodes: &mut [RtNode], started: &[usize]| {
        for &j in started.iter().rev() {
            let _ = nodes[j].node.stop();
        }
    };
    for &i in steps {
        if let Err(e) = nodes[i].node.start(&ctxs[i]) {
            undo(nodes, &started);
            return Err(RunError::Node { node: plan.nodes[i].name.clone(), phase: "start", tick: 0, message: e.message });
        }
        started.push(i);
    }
    if let Some(priority) = realtime {
        if let Err(e) = supple_plugin_api::realtime::fifo(priority) {
            undo(nodes, &started);
            return Err(RunError::Realtime(e));
        }
        tracing::info!("the ticks run under SCHED_FIFO at priority {priority}");
    }
    Ok(())
}

/// A run once its nodes have started.
struct Run<'p, 'o, 's> {
    plan: &'p Plan,
    local: Vec<bool>,
    /// This process's nodes, in step order.
    steps: Vec<usize>,
    nodes: Vec<RtNode>,
    /// The bus's slots ([`bus`]).
    slots: Vec<Slot>,
    delays: Vec<Delay>,
    links: Links<'o>,
    pacer: Pacer<'s>,
    /// What the steps are timed by.
    clock: StepClock,
    /// Per tick, the time spent handing outputs to other hosts, ROS 2 and the tap (in
    /// the step clock's units).
    handing: Histogram,
    /// Per tick, the time spent taking in the links from other hosts (the same units).
    receiving: Histogram,
}

/// How the ticks ended.
struct Ticks {
    /// Ticks run.
    tick: u64,
    /// Ticks the duration asks for (none: unbounded).
    total: Option<u64>,
    failure: Option<RunError>,
    /// The tick at which the run was asked to stop.
    stopping_since: Option<u64>,
    /// The nodes not ready to stop when the stopping phase's bound ran out.
    not_ready: Vec<String>,
}

/// The last periodic summary's counts ([`RunOptions::summary_every_s`]).
#[derive(Default)]
struct PeriodSummary {
    at: u64,
    late: u64,
    overruns: u64,
}

impl PeriodSummary {
    /// Logs the counts at `tick`, in all and since the last line (no allocation but the
    /// log line's, once a period).
    fn log(&mut self, tick: u64, rate: u32, late: u64, overruns: u64) {
        let t = tick as f64 / rate as f64;
        let span = (tick - self.at) as f64 / rate as f64;
        tracing::info!(
            tick,
            late_ticks = late,
            overruns,
            "run at {t:.1} s: {} late ticks and {} overruns in the last {span:.1} s ({late} and {overruns} in all)",
            late - self.late,
            overruns - self.overruns
        );
        *self = PeriodSummary { at: tick, late, overruns };
    }
}

impl<'s> Run<'_, '_, 's> {
    /// The ticks, until the duration ends, the sources finish, a stop has wound the nodes
    /// down, or a node fails.
    fn ticks(&mut self, opts: &mut RunOptions<'s>, epoch: i64, epoch_at: Instant) -> Ticks {
        let (plan, rate) = (self.plan, self.pacer.rate);
        let total = plan.pipeline.clock.duration_s().map(|d| (d * rate as f64).round() as u64);
        let mut t = Ticks { tick: 0, total, failure: None, stopping_since: None, not_ready: vec![] };
        // the sources that can end (a live device cannot, and does not hold the run open)
        let ending: Vec<bool> = self.nodes.iter().map(|n| n.is_source && !n.node.live()).collect();
        let any_source = ending.iter().any(|&e| e);
        let progress_every = total.map(|t| (t / 200).max(1)).unwrap_or(rate as u64);
        let mut next_progress = progress_every;
        let summary_every = opts.summary_every_s.filter(|s| s.is_finite() && *s > 0.0).map(|s| ((s * rate as f64).round() as u64).max(1));
        let mut summary = PeriodSummary::default();
        let stop_bound = (opts.stop_timeout_s.max(0.0) * rate as f64).ceil() as u64;
        let sim_time = SimTime::new(rate);
        loop {
            if t.stopping_since.is_none() && opts.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                t.stopping_since = Some(t.tick);
                tracing::info!(tick = t.tick, "stopping: the nodes wind down, then stop");
            }
            if let Some(since) = t.stopping_since {
                // a stopping run goes on past its duration until every node is ready
                if self.nodes.iter().all(|n| n.node.ready_to_stop()) {
                    break;
                }
                if t.tick - since >= stop_bound {
                    t.not_ready =
                        plan.nodes.iter().zip(&self.nodes).filter(|(_, n)| !n.node.ready_to_stop()).map(|(p, _)| p.name.clone()).collect();
                    tracing::warn!("stopping: {} not ready after {} s; stopping them anyway", t.not_ready.join(", "), opts.stop_timeout_s);
                    break;
                }
            } else if total.is_some_and(|total| t.tick >= total) {
                break;
            }
            match self.pacer.wait(t.tick, &mut self.nodes, plan) {
                Ok(Paced::Go) => {}
                Ok(Paced::End) => break,
                Err(e) => {
                    t.failure = Some(e);
                    break;
                }
            }
            let now = Time::from_nanos(match self.pacer.clock {
                ClockKind::Sim => sim_time.at(t.tick),
                ClockKind::Wall => epoch + epoch_at.elapsed().as_nanos() as i64,
            });
            if let Err(e) = self.tick(now, t.tick, t.stopping_since.is_some()) {
                t.failure = Some(e);
                break;
            }
            t.tick += 1;
            if summary_every.is_some_and(|every| t.tick.is_multiple_of(every)) {
                summary.log(t.tick, rate, self.pacer.late_ticks, self.nodes.iter().map(|n| n.timer.overruns).sum());
            }
            if t.tick == next_progress {
                next_progress += progress_every;
                if let Some(cb) = opts.progress.as_mut() {
                    cb(t.tick, total.unwrap_or(0));
                }
            }
            if t.stopping_since.is_none() && any_source && self.nodes.iter().zip(&ending).all(|(n, &e)| !e || n.node.finished()) {
                break;
            }
        }
        t
    }

    /// One tick: what arrived from other hosts, then every due node stepped in order and
    /// its outputs handed on, then the delayed links' copies.
    fn tick(&mut self, now: Time, tick: u64, stopping: bool) -> Result<(), RunError> {
        let plan = self.plan;
        // One clock read per step: a step's start is the previous step's end, so the
        // scheduler's few nanoseconds of bookkeeping between steps count to the node. The
        // reads are the clock's own units, made nanoseconds once, in the report.
        let mut t_last = self.clock.raw();
        if !self.links.feeds.is_empty() {
            // timed apart: under a flood it is the tick's cost, not the first node's
            self.links.receive(plan, &mut self.nodes, &mut self.slots, now, tick)?;
            let received = self.clock.raw();
            self.receiving.record(received.saturating_sub(t_last));
            t_last = received;
        }
        let mut handing = 0u64;
        for &i in &self.steps {
            let RtNode { node, first, written, inputs, seen, divisor, due, timer, .. } = &mut self.nodes[i];
            // the tick it is due next, not `tick % divisor`: a division per node a tick
            // cost more than the rest of the bookkeeping
            if *due != tick {
                continue;
            }
            *due += *divisor;
            let (before, rest) = self.slots.split_at_mut(*first);
            let outputs = &mut rest[..written.len()];
            let mut bus = Bus { before, inputs, seen: *seen, outputs, written, stamp: tick + 1 };
            let mut io = StepIo::new(now, tick, &mut bus);
            io.stopping = stopping;
            let r = node.step(&mut io);
            let t1 = self.clock.raw();
            timer.record(t_last, t1.saturating_sub(t_last));
            t_last = t1;
            // what the node has now seen: every slot written so far
            *seen = self.links.seq;
            if let Err(e) = r {
                return Err(RunError::Node { node: plan.nodes[i].name.clone(), phase: "step", tick, message: e.message });
            }
            // the outputs' publication and tap, timed apart from the next node's step
            let handed_from = t_last;
            if self.links.hand(plan, i, outputs, written, now, tick)? {
                // the next node's time starts after the publication, not charged to it
                t_last = self.clock.raw();
                handing += t_last.saturating_sub(handed_from);
            }
        }
        if let Some(t) = self.links.tap.as_mut() {
            t.end_tick(now);
            self.handing.record(handing + self.clock.raw().saturating_sub(t_last));
        }
        copy_delays(&mut self.slots, &mut self.delays, &mut self.links.seq);
        Ok(())
    }
}

/// Writes JSON to `path` through a temporary file, so the file is whole or absent.
pub fn write_json_atomic<T: Serialize>(path: &std::path::Path, value: &T) -> Result<(), String> {
    let text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    write_atomic(path, text.as_bytes())
}

pub use supple_plugin_api::fs::write_atomic;

#[cfg(test)]
mod tests {
    use super::SimTime;

    #[test]
    fn a_tick_s_sim_time_is_its_count_over_the_rate_with_or_without_a_division() {
        for rate in [1000u32, 1024, 7, 3, 1] {
            let t = SimTime::new(rate);
            assert_eq!(t.ns_per_tick.is_some(), 1_000_000_000 % rate == 0, "{rate} Hz");
            for tick in [0u64, 1, 2, rate as u64 - 1, rate as u64, 12_345_678, 3_600 * 24 * 365 * rate as u64 + 5] {
                let exact = (tick as u128 * 1_000_000_000 / rate as u128) as i64;
                assert_eq!(t.at(tick), exact, "tick {tick} at {rate} Hz");
            }
        }
    }
}
