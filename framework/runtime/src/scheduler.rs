//! The scheduler: makes and starts the nodes of a [`Plan`], steps the due ones every tick
//! in topological order, and stops them. Two clocks: a deterministic sim clock stepped as
//! fast as the machine allows (same pipeline and seed, same bits), and a wall clock paced
//! by a timer or by a node that owns the cycle.
//!
//! The in-process bus: every output port is a slot holding the latest message and a
//! sequence number; an input reads its producer's slot directly (no copy, no
//! serialisation). A delayed link (`~>`) reads a copy taken at the end of the previous
//! tick. Nothing is allocated per tick: slots are reused (`clone_from`), timing goes into
//! fixed histograms.

use crate::pipeline::ClockSpec;
use crate::plan::{InputSource, Plan};
use crate::stats::{NodeStats, NodeTimer, Summary};
use crate::transport::{key_for, Subscription, Transport};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use supple_msgs::{Msg, Time};
use supple_plugin_api::{ClockKind, Node, NodeContext, NodeError, Role, StepIo, StepIoBackend};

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
    /// [`Node::ready_to_stop`] (an arm ramped to its safe stiffness), at most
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
        }
    }
}

impl std::error::Error for RunError {}

struct Slot {
    msg: Msg,
    seq: u64,
}

/// A node of another host, in this host's run: its output slots are filled from the
/// transport; it is never started or stepped here.
struct Mirror;

impl Node for Mirror {
    fn step(&mut self, _: &mut StepIo<'_>) -> Result<(), NodeError> {
        Ok(())
    }
}

/// An output of another host that a node here reads.
struct Feed {
    node: usize,
    port: usize,
    key: String,
    sub: Box<dyn Subscription>,
    buf: Vec<u8>,
    /// What a payload is decoded into before it is checked and reaches the slot.
    scratch: Msg,
    /// The recorders here that read it: they record every sample that arrived, not only
    /// the latest of each tick.
    recorders: Vec<usize>,
    /// Payloads refused (undecodable, non-finite) or receive errors.
    refused: u64,
    /// Payloads delivered into the slot.
    delivered: u64,
}

/// Decodes an untrusted payload into `scratch` and, if whole and finite, into the slot.
fn deliver(ty: supple_msgs::MsgType, payload: &[u8], scratch: &mut Msg, slot: &mut Slot, seq: &mut u64) -> Result<(), String> {
    ty.decode_into(payload, scratch).map_err(|e| e.to_string())?;
    if !scratch.all_finite() {
        return Err("it holds a NaN or an infinity".into());
    }
    slot.msg.assign(scratch);
    *seq += 1;
    slot.seq = *seq;
    Ok(())
}

/// Updates what node `i` has seen of its inputs (after a step).
fn mark_seen(i: usize, before: &[RtNode], after: &[RtNode], delays: &[Delay], wires: &[Wire], seen: &mut [u64]) {
    for k in 0..seen.len() {
        seen[k] = match wires[k] {
            Wire::None => 0,
            Wire::Direct { node, port } => {
                let n = if node < i { &before[node] } else { &after[node - i - 1] };
                n.outputs[port].seq
            }
            Wire::Delayed { buf } => delays[buf].slot.seq,
        };
    }
}

/// Steps a node that has no outputs (a recorder) between two samples of one tick.
fn step_recorder(nodes: &mut [RtNode], delays: &[Delay], i: usize, now: Time, tick: u64) -> Result<(), NodeError> {
    let (before, rest) = nodes.split_at_mut(i);
    let (me, after) = rest.split_first_mut().expect("index in range");
    let RtNode { node, outputs, written, seen, wires, .. } = me;
    let mut bus = Bus { me: i, before, after, delays, wires, seen, outputs, written };
    let r = node.step(&mut StepIo::new(now, tick, &mut bus));
    mark_seen(i, before, after, delays, wires, seen);
    r
}

#[derive(Clone, Copy)]
enum Wire {
    None,
    Direct { node: usize, port: usize },
    Delayed { buf: usize },
}

struct RtNode {
    node: Box<dyn Node>,
    outputs: Vec<Slot>,
    written: Vec<bool>,
    seen: Vec<u64>,
    wires: Vec<Wire>,
    divisor: u64,
    timer: NodeTimer,
    is_source: bool,
}

struct Delay {
    node: usize,
    port: usize,
    slot: Slot,
}

struct Bus<'a> {
    me: usize,
    before: &'a [RtNode],
    after: &'a [RtNode],
    delays: &'a [Delay],
    wires: &'a [Wire],
    seen: &'a [u64],
    outputs: &'a mut [Slot],
    written: &'a mut [bool],
}

impl Bus<'_> {
    #[inline]
    fn slot(&self, port: usize) -> Option<&Slot> {
        match *self.wires.get(port)? {
            Wire::None => None,
            Wire::Direct { node, port } => {
                let n = if node < self.me { &self.before[node] } else { &self.after[node - self.me - 1] };
                Some(&n.outputs[port])
            }
            Wire::Delayed { buf } => Some(&self.delays[buf].slot),
        }
    }
}

impl StepIoBackend for Bus<'_> {
    #[inline]
    fn input(&self, port: usize) -> Option<&Msg> {
        self.slot(port).filter(|s| s.seq != 0).map(|s| &s.msg)
    }
    #[inline]
    fn input_fresh(&self, port: usize) -> bool {
        self.slot(port).is_some_and(|s| s.seq != 0 && s.seq != self.seen[port])
    }
    #[inline]
    fn output(&mut self, port: usize) -> Option<&mut Msg> {
        let w = self.written.get_mut(port)?;
        *w = true;
        self.outputs.get_mut(port).map(|s| &mut s.msg)
    }
}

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

/// The pipeline-clock time of a tick, ns.
fn tick_time_ns(tick: u64, rate: u32) -> i64 {
    ((tick as u128 * 1_000_000_000u128) / rate as u128) as i64
}

/// Makes every node of the plan (in declaration order), then runs it.
pub fn run(plan: &Plan, mut opts: RunOptions<'_>) -> Result<RunReport, RunError> {
    let p = &plan.pipeline;
    let mut host = opts.host.take();
    let rate = p.clock.rate_hz();
    let clock_kind = match p.clock {
        ClockSpec::Sim { .. } => ClockKind::Sim,
        ClockSpec::Wall { .. } => ClockKind::Wall,
    };
    let seed = p.clock.seed();
    // The wall clock reads Unix time (so the stamps of hosts on one network compare: the
    // policy's input ages across machines), advanced by the monotonic clock from here.
    let (epoch, epoch_at) = match clock_kind {
        ClockKind::Sim => (0i64, Instant::now()),
        ClockKind::Wall => {
            let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
            (unix, Instant::now())
        }
    };
    let ctxs: Vec<NodeContext> = plan
        .nodes
        .iter()
        .map(|n| NodeContext {
            name: n.name.clone(),
            seed: node_seed(seed, &n.name),
            rate_hz: n.rate_hz,
            clock: clock_kind,
            epoch: Time::from_nanos(epoch),
            out_dir: opts.out_dir.clone(),
            base_dir: p.base_dir.clone(),
        })
        .collect();
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| RunError::Output(format!("cannot create {}: {e}", opts.out_dir.display())))?;

    // The nodes this process runs: all of them, or one host's.
    let local: Vec<bool> = match &host {
        None => vec![true; plan.nodes.len()],
        Some(h) => {
            if clock_kind == ClockKind::Sim {
                return Err(RunError::Output(format!(
                    "host `{}`: a pipeline spread over hosts runs on the wall clock (each host's own); its clock is Sim",
                    h.name
                )));
            }
            let local: Vec<bool> = plan.nodes.iter().map(|n| n.host.as_deref() == Some(h.name.as_str())).collect();
            if !local.iter().any(|l| *l) {
                return Err(RunError::Output(format!(
                    "no node runs on host `{}`; the pipeline's hosts are {}",
                    h.name,
                    plan.hosts().join(", ")
                )));
            }
            local
        }
    };

    // Make every node before starting any, so a bad file or parameter stops the run here.
    // A node of another host is a mirror: never made, started or stepped here; its output
    // slots hold what arrives from it.
    let mut delays: Vec<Delay> = vec![];
    let mut nodes: Vec<RtNode> = Vec::with_capacity(plan.nodes.len());
    for (i, n) in plan.nodes.iter().enumerate() {
        let node: Box<dyn Node> = if local[i] {
            n.plugin.create_node(&n.params, &ctxs[i]).map_err(|e| RunError::Create { node: n.name.clone(), message: e.message })?
        } else {
            Box::new(Mirror)
        };
        let wires = n
            .inputs
            .iter()
            .map(|s| match *s {
                InputSource::Unconnected => Wire::None,
                InputSource::Direct { node, port } => Wire::Direct { node, port },
                InputSource::Delayed { node, port } => {
                    let buf = match delays.iter().position(|d| d.node == node && d.port == port) {
                        Some(b) => b,
                        None => {
                            let ty = plan.nodes[node].ports.outputs[port].ty;
                            delays.push(Delay { node, port, slot: Slot { msg: ty.default_msg(), seq: 0 } });
                            delays.len() - 1
                        }
                    };
                    Wire::Delayed { buf }
                }
            })
            .collect();
        nodes.push(RtNode {
            node,
            outputs: n.ports.outputs.iter().map(|p| Slot { msg: p.ty.default_msg(), seq: 0 }).collect(),
            written: vec![false; n.ports.outputs.len()],
            seen: vec![0; n.ports.inputs.len()],
            wires,
            divisor: n.divisor,
            timer: NodeTimer::new(Duration::from_nanos((1e9 / n.rate_hz) as u64)),
            is_source: local[i] && n.info.role == Role::Source,
        });
    }

    // The links that cross to or from this host.
    let mut feeds: Vec<Feed> = vec![];
    let mut publish: Vec<Vec<Option<String>>> = plan.nodes.iter().map(|n| vec![None; n.ports.outputs.len()]).collect();
    if let Some(h) = host.as_mut() {
        for (i, n) in plan.nodes.iter().enumerate() {
            for s in &n.inputs {
                let (from, port) = match *s {
                    InputSource::Direct { node, port } | InputSource::Delayed { node, port } => (node, port),
                    InputSource::Unconnected => continue,
                };
                let key = key_for(&p.name, &plan.nodes[from].name, &plan.nodes[from].ports.outputs[port].name);
                if local[i] && !local[from] && !feeds.iter().any(|f| f.node == from && f.port == port) {
                    let sub = h
                        .transport
                        .subscribe(&key)
                        .map_err(|e| RunError::Output(format!("host `{}`: cannot subscribe to {key}: {e}", h.name)))?;
                    let ty = plan.nodes[from].ports.outputs[port].ty;
                    let recorders = (0..plan.nodes.len())
                        .filter(|&r| local[r] && plan.nodes[r].info.name == "record" && plan.nodes[r].ports.outputs.is_empty())
                        .filter(|&r| {
                            plan.nodes[r].inputs.iter().any(|s| {
                                matches!(*s, InputSource::Direct { node, port: q } | InputSource::Delayed { node, port: q } if node == from && q == port)
                            })
                        })
                        .collect();
                    feeds.push(Feed {
                        node: from,
                        port,
                        key,
                        sub,
                        buf: Vec::with_capacity(1024),
                        scratch: ty.default_msg(),
                        recorders,
                        refused: 0,
                        delivered: 0,
                    });
                } else if !local[i] && local[from] && publish[from][port].is_none() {
                    let ty = plan.nodes[from].ports.outputs[port].ty;
                    h.transport
                        .advertise(&key, ty)
                        .map_err(|e| RunError::Output(format!("host `{}`: cannot publish {key}: {e}", h.name)))?;
                    publish[from][port] = Some(key);
                }
            }
        }
    }
    let mut encoded: Vec<u8> = Vec::with_capacity(1024);
    let mut publish_failures = 0u64;
    let mut mirror = opts.mirror.take();
    let mut mirrored: Vec<Vec<Option<String>>> = plan.nodes.iter().map(|n| vec![None; n.ports.outputs.len()]).collect();
    if let Some(m) = mirror.as_mut() {
        for (node, port, name) in &m.outputs {
            if *node < plan.nodes.len() && *port < plan.nodes[*node].ports.outputs.len() && local[*node] {
                m.transport
                    .advertise(name, plan.nodes[*node].ports.outputs[*port].ty)
                    .map_err(|e| RunError::Output(format!("cannot publish {name}: {e}")))?;
                mirrored[*node][*port] = Some(name.clone());
            }
        }
    }
    let mut mirror_failures = 0u64;
    // what a tap sees: every output of this process's nodes, and each link received from
    // another host, by the index of its place in `watched`
    let mut tap = opts.tap.take();
    let mut tapped: Vec<Vec<Option<usize>>> = plan.nodes.iter().map(|n| vec![None; n.ports.outputs.len()]).collect();
    if let Some(t) = tap.as_mut() {
        let mut watched = vec![];
        for (i, n) in plan.nodes.iter().enumerate() {
            for (k, o) in n.ports.outputs.iter().enumerate() {
                let received = feeds.iter().any(|f| f.node == i && f.port == k);
                if local[i] || received {
                    tapped[i][k] = Some(watched.len());
                    watched.push(crate::tap::TapOutput { topic: format!("/{}/{}", n.name, o.name), ty: o.ty, host: n.host.clone() });
                }
            }
        }
        t.start(&watched).map_err(|e| RunError::Output(format!("the live view cannot start: {e}")))?;
    }

    // Start in step order; on failure stop those already started.
    let mut started: Vec<usize> = vec![];
    for &i in plan.order.iter().filter(|&&i| local[i]) {
        if let Err(e) = nodes[i].node.start(&ctxs[i]) {
            for &j in started.iter().rev() {
                let _ = nodes[j].node.stop();
            }
            return Err(RunError::Node { node: plan.nodes[i].name.clone(), phase: "start", tick: 0, message: e.message });
        }
        started.push(i);
    }
    if let Some(priority) = opts.realtime_priority {
        if let Err(e) = supple_plugin_api::realtime::fifo(priority) {
            for &j in started.iter().rev() {
                let _ = nodes[j].node.stop();
            }
            return Err(RunError::Realtime(e));
        }
        tracing::info!("the ticks run under SCHED_FIFO at priority {priority}");
    }

    let total_ticks = p.clock.duration_s().map(|d| (d * rate as f64).round() as u64);
    let driver = match &p.clock {
        ClockSpec::Wall { driven_by: Some((name, _)), .. } => plan.node_index(name),
        _ => None,
    };
    // the sources that can end (a live device cannot, and does not hold the run open)
    let ending: Vec<bool> = nodes.iter().map(|n| n.is_source && !n.node.live()).collect();
    let any_source = ending.iter().any(|&e| e);
    let mut progress = opts.progress;
    let progress_every = total_ticks.map(|t| (t / 200).max(1)).unwrap_or(rate as u64);
    let base = Instant::now();
    let period = Duration::from_nanos(1_000_000_000 / rate as u64);
    let mut deadline = base;
    let mut late_ticks = 0u64;
    let mut seq: u64 = 0;
    let mut tick: u64 = 0;
    let mut failure: Option<RunError> = None;
    // the tick at which the run was asked to stop
    let mut stopping_since: Option<u64> = None;
    let stop_bound = (opts.stop_timeout_s.max(0.0) * rate as f64).ceil() as u64;
    let mut not_ready: Vec<String> = vec![];

    // per tick, the time spent handing outputs to other hosts, ROS 2 and the tap
    let mut handing = crate::stats::Histogram::default();
    let mut tick_handing_ns = 0u64;

    'run: loop {
        if stopping_since.is_none() && opts.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            stopping_since = Some(tick);
            tracing::info!(tick, "stopping: the nodes wind down, then stop");
        }
        if let Some(since) = stopping_since {
            // a stopping run goes on past its duration until every node is ready
            if nodes.iter().all(|n| n.node.ready_to_stop()) {
                break;
            }
            if tick - since >= stop_bound {
                not_ready = plan.nodes.iter().zip(&nodes).filter(|(_, n)| !n.node.ready_to_stop()).map(|(p, _)| p.name.clone()).collect();
                tracing::warn!("stopping: {} not ready after {} s; stopping them anyway", not_ready.join(", "), opts.stop_timeout_s);
                break;
            }
        } else if let Some(t) = total_ticks {
            if tick >= t {
                break;
            }
        }
        // pace the sim clock for a viewer: tick n starts no earlier than n / (rate × pace)
        // seconds after the start (late ticks are not caught up in a burst: the sim
        // clock's time does not depend on it)
        if let (ClockKind::Sim, Some(pace)) = (clock_kind, opts.pace) {
            let due = base + Duration::from_secs_f64(tick as f64 / (rate as f64 * pace));
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        // pace the wall clock
        if clock_kind == ClockKind::Wall {
            match driver {
                Some(d) => loop {
                    match nodes[d].node.wait_cycle(period * 10) {
                        Ok(true) => break,
                        Ok(false) => {
                            late_ticks += 1;
                            if let Some(t) = p.clock.duration_s() {
                                if base.elapsed().as_secs_f64() > t {
                                    break 'run;
                                }
                            }
                            // a silent device does not hold off a stop: the tick goes on
                            // without its cycle, and the nodes wind down
                            if opts.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                                break;
                            }
                        }
                        Err(e) => {
                            failure =
                                Some(RunError::Node { node: plan.nodes[d].name.clone(), phase: "wait_cycle", tick, message: e.message });
                            break 'run;
                        }
                    }
                },
                None => {
                    let now = Instant::now();
                    if now < deadline {
                        let left = deadline - now;
                        if left > Duration::from_micros(200) {
                            std::thread::sleep(left - Duration::from_micros(100));
                        }
                        while Instant::now() < deadline {
                            std::hint::spin_loop();
                        }
                    } else if now - deadline > period {
                        late_ticks += 1;
                        deadline = now; // do not burst to catch up
                    }
                    deadline += period;
                }
            }
        }
        let now = Time::from_nanos(match clock_kind {
            ClockKind::Sim => tick_time_ns(tick, rate),
            ClockKind::Wall => epoch + epoch_at.elapsed().as_nanos() as i64,
        });
        // One clock read per step: a step's start is the previous step's end, so the
        // scheduler's few nanoseconds of bookkeeping between steps count to the node.
        let mut t_last = base.elapsed().as_nanos() as u64;
        // what arrived from the other hosts since the last tick: the latest of each link
        // into its slot; where a recorder here reads the link, every sample, the
        // recorders stepped between them. Untrusted bytes: a payload that does not
        // decode, or holds a NaN, is refused (counted, logged once), never reaches a node.
        for f in feeds.iter_mut() {
            let ty = plan.nodes[f.node].ports.outputs[f.port].ty;
            let Feed { node: from, port, key, sub, buf, scratch, recorders, refused, delivered } = f;
            let mut why: Option<String> = None;
            let got = if recorders.is_empty() {
                match sub.take_latest(buf) {
                    Ok(true) => {
                        match deliver(ty, buf, scratch, &mut nodes[*from].outputs[*port], &mut seq) {
                            Ok(()) => {
                                *delivered += 1;
                                if let (Some(t), Some(ix)) = (tap.as_mut(), tapped[*from][*port]) {
                                    t.message(ix, now, &nodes[*from].outputs[*port].msg);
                                }
                            }
                            Err(e) => {
                                *refused += 1;
                                why.get_or_insert(e);
                            }
                        }
                        Ok(())
                    }
                    Ok(false) => Ok(()),
                    Err(e) => Err(e),
                }
            } else {
                let mut pending = false;
                let mut record_failure: Option<RunError> = None;
                let r = sub.take_each(&mut |payload| {
                    // the sample before this one was delivered: record it before it goes
                    if pending && record_failure.is_none() {
                        for &r in recorders.iter() {
                            if let Err(e) = step_recorder(&mut nodes, &delays, r, now, tick) {
                                record_failure =
                                    Some(RunError::Node { node: plan.nodes[r].name.clone(), phase: "step", tick, message: e.message });
                            }
                        }
                    }
                    match deliver(ty, payload, scratch, &mut nodes[*from].outputs[*port], &mut seq) {
                        Ok(()) => {
                            pending = true;
                            *delivered += 1;
                            if let (Some(t), Some(ix)) = (tap.as_mut(), tapped[*from][*port]) {
                                t.message(ix, now, &nodes[*from].outputs[*port].msg);
                            }
                        }
                        Err(e) => {
                            *refused += 1;
                            why.get_or_insert(e);
                        }
                    }
                });
                if let Some(e) = record_failure {
                    failure = Some(e);
                    break 'run;
                }
                r.map(|_| ())
            };
            if let Err(e) = got {
                *refused += 1;
                why.get_or_insert(format!("cannot receive: {e}"));
            }
            if let Some(why) = why {
                if *refused == 1 {
                    tracing::warn!("{key}: a payload was refused ({why}); refusing the next ones silently, counted");
                }
            }
        }
        for &i in &plan.order {
            if !local[i] || !tick.is_multiple_of(nodes[i].divisor) {
                continue;
            }
            let (before, rest) = nodes.split_at_mut(i);
            let (me, after) = rest.split_first_mut().expect("index in range");
            let RtNode { node, outputs, written, seen, wires, timer, .. } = me;
            written.iter_mut().for_each(|w| *w = false);
            let mut bus = Bus { me: i, before, after, delays: &delays, wires, seen, outputs, written };
            let mut io = StepIo::new(now, tick, &mut bus);
            io.stopping = stopping_since.is_some();
            let r = node.step(&mut io);
            let t1 = base.elapsed().as_nanos() as u64;
            timer.record(t_last, t1 - t_last);
            t_last = t1;
            // what the node has now seen
            mark_seen(i, before, after, &delays, wires, seen);
            if let Err(e) = r {
                failure = Some(RunError::Node { node: plan.nodes[i].name.clone(), phase: "step", tick, message: e.message });
                break 'run;
            }
            // the outputs' publication and tap, timed apart from the next node's step
            let mut sent = false;
            let handed_from = t_last;
            for k in 0..outputs.len() {
                if written[k] {
                    if !outputs[k].msg.all_finite() {
                        failure = Some(RunError::NonFinite {
                            node: plan.nodes[i].name.clone(),
                            port: plan.nodes[i].ports.outputs[k].name.clone(),
                            tick,
                        });
                        break 'run;
                    }
                    seq += 1;
                    outputs[k].seq = seq;
                    if let (Some(t), Some(ix)) = (tap.as_mut(), tapped[i][k]) {
                        t.message(ix, now, &outputs[k].msg);
                        sent = true;
                    }
                    let to_host = publish[i][k].as_ref().zip(host.as_mut());
                    let to_mirror = mirrored[i][k].as_ref().zip(mirror.as_mut());
                    if to_host.is_some() || to_mirror.is_some() {
                        outputs[k].msg.encode_into(&mut encoded);
                        sent = true;
                    }
                    if let Some((name, m)) = to_mirror {
                        if let Err(e) = m.transport.publish(name, &encoded) {
                            mirror_failures += 1;
                            if mirror_failures == 1 {
                                tracing::warn!("{name}: cannot publish: {e}");
                            }
                        }
                    }
                    if let Some((key, h)) = to_host {
                        // a link that cannot be published is counted, not a stop: the hosts
                        // that read it see its age grow and go to their safe behaviour
                        if let Err(e) = h.transport.publish(key, &encoded) {
                            publish_failures += 1;
                            if publish_failures == 1 {
                                tracing::warn!("{key}: cannot publish: {e}");
                            }
                        }
                    }
                }
            }
            if sent {
                // the next node's time starts after the publication, not charged to it
                t_last = base.elapsed().as_nanos() as u64;
                tick_handing_ns += t_last - handed_from;
            }
        }
        if let Some(t) = tap.as_mut() {
            t.end_tick(now);
            handing.record(tick_handing_ns + (base.elapsed().as_nanos() as u64 - t_last));
        }
        tick_handing_ns = 0;
        for d in delays.iter_mut() {
            let s = &nodes[d.node].outputs[d.port];
            if s.seq != d.slot.seq {
                d.slot.msg.assign(&s.msg);
                d.slot.seq = s.seq;
            }
        }
        tick += 1;
        if tick.is_multiple_of(progress_every) {
            if let Some(cb) = progress.as_mut() {
                cb(tick, total_ticks.unwrap_or(0));
            }
        }
        if stopping_since.is_none() && any_source && nodes.iter().zip(&ending).all(|(n, &e)| !e || n.node.finished()) {
            break;
        }
    }
    let wall = base.elapsed().as_secs_f64();
    let tap_counts: std::collections::BTreeMap<String, u64> = tap.as_mut().map(|t| t.stop().into_iter().collect()).unwrap_or_default();

    for &i in plan.order.iter().filter(|&&i| local[i]) {
        if let Err(e) = nodes[i].node.stop() {
            if failure.is_none() {
                failure = Some(RunError::Node { node: plan.nodes[i].name.clone(), phase: "stop", tick, message: e.message });
            }
        }
    }
    if let Some(cb) = progress.as_mut() {
        cb(tick, total_ticks.unwrap_or(tick));
    }
    let clock_seconds = tick as f64 / rate as f64;
    let report = RunReport {
        pipeline: p.name.clone(),
        clock: if clock_kind == ClockKind::Sim { "sim" } else { "wall" },
        rate_hz: rate,
        ticks: tick,
        clock_seconds,
        wall_seconds: wall,
        real_time_factor: if wall > 0.0 { clock_seconds / wall } else { f64::INFINITY },
        late_ticks,
        nodes: plan
            .nodes
            .iter()
            .zip(&nodes)
            .zip(&local)
            .filter(|(_, l)| **l)
            .map(|((pn, rn), _)| NodeStats {
                node: pn.name.clone(),
                plugin: pn.info.name.clone(),
                rate_hz: pn.rate_hz,
                exec: Summary::from(&rn.timer.exec),
                period: Summary::from(&rn.timer.period),
                overruns: rn.timer.overruns,
                counters: rn.node.counters().into_iter().collect(),
            })
            .collect(),
        interrupted: stopping_since.is_some(),
        stopping_ticks: stopping_since.map_or(0, |s| tick - s),
        not_ready_to_stop: not_ready,
        remote_inputs: feeds
            .iter()
            .map(|f| RemoteInput { key: f.key.clone(), delivered: f.delivered, refused: f.refused, overflowed: f.sub.overflowed() })
            .collect(),
        tap: tap_counts,
        handing: if handing.count() > 0 { Some(Summary::from(&handing)) } else { None },
    };
    if opts.write_stats {
        write_json_atomic(&opts.out_dir.join("stats.json"), &report).map_err(RunError::Output)?;
    }
    match failure {
        Some(f) => Err(f),
        None => Ok(report),
    }
}

/// Writes JSON to `path` through a temporary file, so the file is whole or absent.
pub fn write_json_atomic<T: Serialize>(path: &std::path::Path, value: &T) -> Result<(), String> {
    let text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    write_atomic(path, text.as_bytes())
}

pub use supple_plugin_api::fs::write_atomic;
