//! A KRC on the wire: every cycle it sends a measurement of the simulated LWR 4+ (the
//! `lwr-sim` physics: arm, payload, the KRC's joint impedance controller) to the remote
//! side and waits, until the cycle's end, for the answer. It goes through monitor →
//! command → monitor as a KRC does: command mode once the link quality is perfect and
//! `friStart` was asked for; back to monitor on `friStop`, or when the quality drops
//! below ok (late or missing answers). In monitor mode it holds the arm where it is.

use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use supple_fri::cartesian::{self, Jac, Mat7, MAX_ROTATIONAL_STIFFNESS, MAX_TRANSLATIONAL_STIFFNESS};
use supple_fri::packet::{
    Command, Measurement, Quality, State, Strategy, FRI_ORDER, JOINTS, MAX_JOINT_STIFFNESS, MEASUREMENT_LEN, TORQUE_LIMITS,
};
use supple_lwr_sim::{FrameCommand, JointCommand, Sim, SimConfig};

/// How the simulated KRC behaves.
#[derive(Clone, Debug)]
pub struct KrcConfig {
    /// The KRC's own socket.
    pub bind: SocketAddr,
    /// The remote side (the `fri` sink).
    pub remote: SocketAddr,
    /// The cycle, s (1 to 100 ms).
    pub cycle_s: f64,
    /// The arm's URDF.
    pub urdf: PathBuf,
    /// A payload's URDF at the tool.
    pub payload: Option<PathBuf>,
    /// The physics.
    pub sim: SimConfig,
    /// Ask for command mode (`friStart`) once the quality is perfect.
    pub start: bool,
    /// How stiff the arm is held in monitor mode, N·m/rad a joint.
    pub hold_stiffness: f64,
    /// The control strategy KRL set before `friStart`: the commands it takes.
    pub strategy: Strategy,
    /// Run the cycle (sending measurements, waiting for answers) under SCHED_FIFO at this
    /// priority, as a KRC's real-time controller runs; `start` fails if it cannot be had.
    pub realtime_priority: Option<u8>,
    /// Command mode is left when the quality drops below this: `Ok` (98 answers of the
    /// last 100), as a KRC does. `Bad` (90 of 100) rides out a stall of a few
    /// milliseconds, for a simulation on a shared machine whose scheduler, not the remote
    /// side, would otherwise end command mode.
    pub leave_below: Quality,
}

impl KrcConfig {
    /// A KRC at 1 ms for the remote side at `remote`, the LWR 4+ of `urdf`.
    pub fn new(bind: SocketAddr, remote: SocketAddr, urdf: PathBuf) -> KrcConfig {
        KrcConfig {
            bind,
            remote,
            cycle_s: 0.001,
            urdf,
            payload: None,
            sim: SimConfig::default(),
            start: true,
            hold_stiffness: 1000.0,
            strategy: Strategy::JointImpedance,
            realtime_priority: None,
            leave_below: Quality::Ok,
        }
    }
}

/// What the KRC counted, and its state now.
#[derive(Debug, Default)]
pub struct KrcStats {
    /// Cycles run (measurements sent).
    pub cycles: AtomicU64,
    /// Answers received within their cycle, reflecting the measurement's counter.
    pub answered: AtomicU64,
    /// Answers that came after their cycle, or reflected an older measurement.
    pub late: AtomicU64,
    /// Cycles without an answer.
    pub missed: AtomicU64,
    /// Datagrams that were no command (size, id): dropped.
    pub refused: AtomicU64,
    /// Commands outside the LWR's limits or not finite: not applied.
    pub rejected: AtomicU64,
    /// Cycles in command mode.
    pub command_cycles: AtomicU64,
    /// Times the KRC entered command mode.
    pub entered_command: AtomicU64,
    /// Times it fell back to monitor mode.
    pub left_command: AtomicU64,
    /// The state now (0 off, 1 monitor, 2 command).
    pub state: AtomicU8,
    /// The quality now (0 to 3).
    pub quality: AtomicU8,
}

impl supple_plugin_api::Counts for KrcStats {
    fn counts(&self) -> Vec<(&'static str, u64)> {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        vec![
            ("cycles", l(&self.cycles)),
            ("answered", l(&self.answered)),
            ("late", l(&self.late)),
            ("missed", l(&self.missed)),
            ("refused", l(&self.refused)),
            ("rejected", l(&self.rejected)),
            ("command_cycles", l(&self.command_cycles)),
            ("entered_command", l(&self.entered_command)),
            ("left_command", l(&self.left_command)),
        ]
    }
}

impl KrcStats {
    /// The state now.
    pub fn state(&self) -> State {
        match self.state.load(Ordering::Relaxed) {
            1 => State::Monitor,
            2 => State::Command,
            _ => State::Off,
        }
    }
}

/// What the simulation shares with whoever drives it.
#[derive(Debug, Default, Clone, Copy)]
pub struct KrcShared {
    /// The external wrench at the tool (the person), base frame.
    pub external: [f64; 6],
    /// A teacher's wrench on the arm (robot side of the wrist sensor: not sensed, not in
    /// the KRC's estimate of the external wrench), base frame, at the tool.
    pub guide: [f64; 6],
    /// friStart asked for.
    pub start: bool,
    /// The tool's position now, base frame (what the KRC measures).
    pub tool: [f64; 3],
    /// The joints now.
    pub q: [f64; JOINTS],
    /// The wrist F/T sensor now, sensor frame (what `lwr-sim`'s `wrench` port gives).
    pub sensor: [f64; 6],
}

/// The most cycles of physics one cycle catches up after its thread stalled (20 ms at 1 ms).
const MAX_CATCH_UP: u64 = 20;

/// The whole cycles a thread `behind` its schedule skipped, at most [`MAX_CATCH_UP`].
fn skipped_cycles(behind: Duration, cycle_s: f64) -> u64 {
    ((behind.as_secs_f64() / cycle_s).floor() as u64).min(MAX_CATCH_UP)
}

/// A running KRC; stopped when dropped.
pub struct Krc {
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<KrcShared>>,
    thread: Option<JoinHandle<()>>,
    addr: SocketAddr,
    /// Its counts.
    pub stats: Arc<KrcStats>,
}

impl Krc {
    /// Makes the arm and binds the socket (errors name what failed), then runs.
    pub fn start(cfg: KrcConfig) -> Result<Krc, String> {
        if !(cfg.cycle_s >= 0.001 && cfg.cycle_s <= 0.1) {
            return Err(format!("cycle {} s: the KRC's FRI cycle is 1 to 100 ms", cfg.cycle_s));
        }
        if !matches!(cfg.leave_below, Quality::Ok | Quality::Bad) {
            return Err(format!("leave command mode below {:?}: expected Ok (the KRC's) or Bad", cfg.leave_below));
        }
        let sim = Sim::new(&cfg.urdf, cfg.payload.as_deref(), cfg.sim.clone()).map_err(|e| format!("the simulated LWR: {e}"))?;
        let socket = UdpSocket::bind(cfg.bind).map_err(|e| format!("the simulated KRC on {}: {e}", cfg.bind))?;
        let addr = socket.local_addr().map_err(|e| e.to_string())?;
        let stop = Arc::new(AtomicBool::new(false));
        let shared = Arc::new(Mutex::new(KrcShared { start: cfg.start, ..Default::default() }));
        let stats = Arc::new(KrcStats::default());
        let (st, sh, ss) = (stop.clone(), shared.clone(), stats.clone());
        // the cycle's thread says whether it got its priority before it runs
        let (ready_tx, ready) = std::sync::mpsc::channel::<Result<(), String>>();
        let thread = std::thread::Builder::new()
            .name("krc".into())
            .spawn(move || {
                let got = cfg.realtime_priority.map_or(Ok(()), supple_plugin_api::realtime::fifo);
                let ok = got.is_ok();
                let _ = ready_tx.send(got);
                if ok {
                    Controller::new(cfg, sim, sh, ss).run(socket, st)
                }
            })
            .map_err(|e| e.to_string())?;
        match ready.recv() {
            Ok(Ok(())) => Ok(Krc { stop, shared, thread: Some(thread), addr, stats }),
            Ok(Err(e)) => Err(format!("the simulated KRC's cycle: {e}")),
            Err(_) => Err("the simulated KRC's cycle ended before it began".into()),
        }
    }
    /// The KRC's socket.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
    /// The external wrench at the tool from now on (base frame).
    pub fn set_external(&self, w: [f64; 6]) {
        if let Ok(mut s) = self.shared.lock() {
            s.external = w;
        }
    }
    /// The teacher's wrench on the arm from now on (base frame; not sensed).
    pub fn set_guide(&self, w: [f64; 6]) {
        if let Ok(mut s) = self.shared.lock() {
            s.guide = w;
        }
    }
    /// friStart (true) or friStop (false).
    pub fn set_start(&self, start: bool) {
        if let Ok(mut s) = self.shared.lock() {
            s.start = start;
        }
    }
    /// The arm now: tool position and joints.
    pub fn arm(&self) -> KrcShared {
        self.shared.lock().map(|s| *s).unwrap_or_default()
    }
    /// Stops the thread and waits for it.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Krc {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The command the KRC acts on: its joint impedance controller's, or its Cartesian one's.
#[derive(Clone, Copy, Debug)]
enum Applied {
    Joint(JointCommand),
    Frame(FrameCommand),
}

struct Controller {
    cfg: KrcConfig,
    sim: Sim,
    shared: Arc<Mutex<KrcShared>>,
    stats: Arc<KrcStats>,
    state: State,
    /// The last 100 cycles: answered in time or not (a bit each).
    window: u128,
    filled: u32,
    seq: u16,
    cmd: Applied,
    jac: [f64; 42],
    mass: [f64; 49],
    grav: [f64; JOINTS],
}

impl Controller {
    fn new(cfg: KrcConfig, sim: Sim, shared: Arc<Mutex<KrcShared>>, stats: Arc<KrcStats>) -> Controller {
        // held from the first cycle on (`run` sets the damping once the mass matrix is known)
        let cmd = Applied::Joint(JointCommand {
            position: sim.state().q,
            stiffness: [cfg.hold_stiffness; JOINTS],
            damping: [0.0; JOINTS],
            torque: [0.0; JOINTS],
        });
        Controller {
            cfg,
            sim,
            shared,
            stats,
            state: State::Monitor,
            window: 0,
            filled: 0,
            seq: 0,
            cmd,
            jac: [0.0; 42],
            mass: [0.0; 49],
            grav: [0.0; JOINTS],
        }
    }

    fn quality(&self) -> Quality {
        if self.filled < 100 {
            return if self.window.count_ones() == self.filled && self.filled > 0 { Quality::Ok } else { Quality::Unacceptable };
        }
        match (self.window & ((1u128 << 100) - 1)).count_ones() {
            100 => Quality::Perfect,
            98..=99 => Quality::Ok,
            90..=97 => Quality::Bad,
            _ => Quality::Unacceptable,
        }
    }

    fn measurement(&mut self, m: &mut Measurement, t: f64) {
        let s = self.sim.state().clone();
        let _ = self.sim.dynamics(&mut self.jac, &mut self.mass, &mut self.grav);
        m.header.send_seq = self.seq;
        m.interface.timestamp = t as f32;
        m.interface.state = self.state;
        m.interface.quality = self.quality();
        m.interface.desired_msr_sample_time = self.cfg.cycle_s as f32;
        m.interface.desired_cmd_sample_time = self.cfg.cycle_s as f32;
        m.interface.safety_limits = 1.0;
        let n = self.stats.cycles.load(Ordering::Relaxed).max(1) as f32;
        m.interface.answer_rate = self.stats.answered.load(Ordering::Relaxed) as f32 / n;
        m.interface.miss_rate = self.stats.missed.load(Ordering::Relaxed) as f32 / n;
        m.interface.miss_counter = self.stats.missed.load(Ordering::Relaxed) as u32;
        m.robot.power = 0x7f;
        m.robot.control = self.cfg.strategy.wire();
        m.robot.temperature = [30.0; JOINTS];
        for i in 0..JOINTS {
            m.msr_jnt_pos[i] = s.q[i] as f32;
            m.cmd_jnt_pos[i] = match &self.cmd {
                Applied::Joint(c) => c.position[i] as f32,
                Applied::Frame(_) => s.q[i] as f32,
            };
            m.msr_jnt_trq[i] = s.tau[i] as f32;
            m.gravity[i] = self.grav[i] as f32;
        }
        m.msr_cart_pos = supple_fri::packet::pose_to_fri(&s.tool);
        m.cmd_cart_pos = match &self.cmd {
            Applied::Frame(c) => supple_fri::packet::pose_to_fri(&c.frame),
            Applied::Joint(_) => m.msr_cart_pos,
        };
        // the external wrench as the KRC estimates it: [Fx Fy Fz Tz Ty Tx], and its joint torques
        let ext = self.shared.lock().map(|x| x.external).unwrap_or([0.0; 6]);
        m.est_ext_tcp_ft = FRI_ORDER.map(|i| ext[i] as f32);
        for j in 0..JOINTS {
            m.est_ext_jnt_trq[j] = (0..6).map(|r| self.jac[r * JOINTS + j] * ext[r]).sum::<f64>() as f32;
        }
        for (fri_row, model_row) in FRI_ORDER.iter().enumerate() {
            for j in 0..JOINTS {
                m.jacobian[fri_row * JOINTS + j] = self.jac[model_row * JOINTS + j] as f32;
            }
        }
        for (k, v) in self.mass.iter().enumerate() {
            m.mass_matrix[k] = *v as f32;
        }
    }

    /// The command as the KRC takes it in its strategy, or why not.
    fn take(&self, c: &Command) -> Result<Applied, &'static str> {
        if !c.all_finite() {
            return Err("not finite");
        }
        let needed = self.cfg.strategy.flags();
        if c.cmd_flags & needed != needed {
            return Err("flags without the fields of the KRC's control strategy");
        }
        match self.cfg.strategy {
            Strategy::JointImpedance => self.take_joint(c).map(Applied::Joint),
            Strategy::CartesianImpedance => self.take_frame(c).map(Applied::Frame),
        }
    }

    /// Joint impedance takes the joints, their stiffness and damping, and the torque.
    fn take_joint(&self, c: &Command) -> Result<JointCommand, &'static str> {
        let mut j = JointCommand { position: [0.0; JOINTS], stiffness: [0.0; JOINTS], damping: [0.0; JOINTS], torque: [0.0; JOINTS] };
        for (i, limit) in TORQUE_LIMITS.iter().enumerate() {
            let (k, d, t) = (c.jnt_stiffness[i] as f64, c.jnt_damping[i] as f64, c.add_jnt_trq[i] as f64);
            if !(0.0..=MAX_JOINT_STIFFNESS).contains(&k) || !(0.0..=1.0).contains(&d) || t.abs() > *limit {
                return Err("outside the LWR's limits");
            }
            j.position[i] = c.jnt_pos[i] as f64;
            j.stiffness[i] = k;
            j.damping[i] = self.damping(i, d, k);
            j.torque[i] = t;
        }
        Ok(j)
    }

    /// Cartesian impedance takes the commanded frame, a stiffness and a normalised damping
    /// diagonal in it, and a wrench at the tool (base frame); the wrench's joint torques
    /// within the LWR's limits.
    fn take_frame(&self, c: &Command) -> Result<FrameCommand, &'static str> {
        let frame = supple_fri::packet::pose_from_fri(&c.cart_pos).ok_or("a commanded frame whose rotation is no rotation")?;
        // FRI's order [x y z Rz Ry Rx] to the frame's axes x y z, then about x y z
        let k = FRI_ORDER.map(|i| c.cart_stiffness[i] as f64);
        let d = FRI_ORDER.map(|i| c.cart_damping[i] as f64);
        let w = FRI_ORDER.map(|i| c.add_tcp_ft[i] as f64);
        for (i, kv) in k.iter().enumerate() {
            let max = if i < 3 { MAX_TRANSLATIONAL_STIFFNESS } else { MAX_ROTATIONAL_STIFFNESS };
            if !(0.0..=max).contains(kv) || !(0.0..=1.0).contains(&d[i]) {
                return Err("outside the LWR's limits");
            }
        }
        let jac = Jac::from_row_slice(&self.jac);
        let tau = jac.transpose() * nalgebra::Vector6::from_row_slice(&w);
        if tau.iter().zip(TORQUE_LIMITS).any(|(t, l)| t.abs() > l) {
            return Err("a TCP wrench beyond the LWR's joint torques");
        }
        // the damping: translational by the tool's inertia along each axis; rotational by
        // the inertia about each axis
        let r = frame.rotation.to_rotation_matrix().into_inner();
        // the tool's operational-space inertia at this cycle's joints (only Cartesian
        // commands need it)
        let lambda = cartesian::operational_inertia(&jac, &Mat7::from_row_slice(&self.mass));
        let along = cartesian::inertia_along(lambda.as_ref(), &r);
        let about = cartesian::inertia_about(lambda.as_ref(), &r);
        let damping = std::array::from_fn(|i| {
            if i < 3 {
                cartesian::damping_of(d[i], k[i], along[i])
            } else {
                cartesian::damping_of(d[i], k[i], about[i - 3])
            }
        });
        Ok(FrameCommand { frame, stiffness: k, damping, wrench: w })
    }

    /// Joint i's damping, N·m·s/rad, for a normalised damping d at stiffness k: d × 2 √(k m_ii),
    /// KUKA's convention.
    fn damping(&self, i: usize, d: f64, k: f64) -> f64 {
        d * 2.0 * (k * self.mass[i * JOINTS + i].max(0.0)).sqrt()
    }

    /// Holds the arm where it is: the joint spring of monitor mode, damping 0.7.
    fn hold(&mut self) {
        let k = self.cfg.hold_stiffness;
        self.cmd = Applied::Joint(JointCommand {
            position: self.sim.state().q,
            stiffness: [k; JOINTS],
            damping: std::array::from_fn(|i| self.damping(i, 0.7, k)),
            torque: [0.0; JOINTS],
        });
    }

    fn run(mut self, socket: UdpSocket, stop: Arc<AtomicBool>) {
        let cycle = Duration::from_secs_f64(self.cfg.cycle_s);
        let mut out = [0u8; MEASUREMENT_LEN];
        let mut buf = [0u8; 2048];
        if socket.set_nonblocking(true).is_err() {
            return;
        }
        let mut m = Measurement::default();
        let _ = self.sim.dynamics(&mut self.jac, &mut self.mass, &mut self.grav);
        self.hold();
        let t0 = Instant::now();
        let mut next = t0;
        let mut k: u64 = 0;
        while !stop.load(Ordering::Relaxed) {
            // the cycle's start
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
            self.seq = self.seq.wrapping_add(1);
            self.measurement(&mut m, k as f64 * self.cfg.cycle_s);
            m.encode(&mut out);
            let _ = socket.send_to(&out, self.cfg.remote);
            // the remote has a cycle from the measurement's sending: a KRC sends on time,
            // and this one's own lateness (woken late by a shared machine's scheduler) is
            // not the remote's
            let answer_by = next.max(Instant::now()) + cycle;
            self.stats.cycles.fetch_add(1, Ordering::Relaxed);
            let answer = self.answer(&socket, &mut buf, answer_by);
            self.window = (self.window << 1) | u128::from(answer.is_some());
            self.filled = (self.filled + 1).min(100);
            if answer.is_some() {
                self.stats.answered.fetch_add(1, Ordering::Relaxed);
            } else {
                self.stats.missed.fetch_add(1, Ordering::Relaxed);
            }
            let quality = self.quality();
            let (start, external, guide) =
                self.shared.lock().map(|s| (s.start, s.external, s.guide)).unwrap_or((false, [0.0; 6], [0.0; 6]));
            // the state machine: command needs perfect quality and friStart; below ok (or
            // the threshold configured), or on friStop, back to monitor, the arm held
            match self.state {
                State::Command if quality < self.cfg.leave_below || !start => {
                    self.state = State::Monitor;
                    self.stats.left_command.fetch_add(1, Ordering::Relaxed);
                    self.hold();
                }
                State::Monitor | State::Off if quality == Quality::Perfect && start => {
                    self.state = State::Command;
                    self.stats.entered_command.fetch_add(1, Ordering::Relaxed);
                }
                _ => {}
            }
            if self.state == State::Command {
                self.stats.command_cycles.fetch_add(1, Ordering::Relaxed);
                match answer.as_ref().map(|c| self.take(c)) {
                    Some(Ok(j)) => self.cmd = j,
                    Some(Err(_)) => {
                        // a command the KRC refuses: the arm held, as in monitor mode
                        self.stats.rejected.fetch_add(1, Ordering::Relaxed);
                        self.hold();
                    }
                    // a cycle without an answer: the previous command again
                    None => {}
                }
            }
            self.stats.state.store(self.state as u8, Ordering::Relaxed);
            self.stats.quality.store(quality as u8, Ordering::Relaxed);
            // the cycles since this one was due: its own, and those a stall of this thread
            // skipped, which the arm's physics lives through all the same (a real arm does
            // not pause); a stall longer than MAX_CATCH_UP cycles is time lost
            next += cycle;
            let skipped = skipped_cycles(Instant::now().saturating_duration_since(next), self.cfg.cycle_s);
            self.advance(1 + skipped, &external, &guide);
            k += 1 + skipped;
            next += cycle * skipped as u32;
            if next + cycle < Instant::now() {
                next = Instant::now();
            }
        }
    }

    /// The arm's physics through `cycles` cycles under the command applied.
    fn advance(&mut self, cycles: u64, external: &[f64; 6], guide: &[f64; 6]) {
        for _ in 0..cycles {
            let diverged = match &self.cmd {
                Applied::Joint(c) => self.sim.step_joint_guided(self.cfg.cycle_s, c, external, guide).is_err(),
                Applied::Frame(c) => self.sim.step_frame_guided(self.cfg.cycle_s, c, external, guide).is_err(),
            };
            if diverged {
                // a diverged simulation holds where it was
                self.hold();
                break;
            }
        }
        if let Ok(mut s) = self.shared.lock() {
            s.tool = self.sim.state().tool.translation.vector.into();
            s.q = self.sim.state().q;
            s.sensor = self.sim.state().sensor;
        }
    }

    /// The answer to this cycle's measurement, waited for until `deadline` on the socket
    /// itself (ppoll: a socket's read timeout is counted in the kernel's ticks, and one of
    /// 0.3 ms was seen to wait 8 ms; a second thread handing answers over a channel was
    /// seen to miss one cycle in ten on a 2-core machine). Answers to earlier measurements
    /// are counted late; datagrams from elsewhere are dropped.
    fn answer(&self, socket: &UdpSocket, buf: &mut [u8], deadline: Instant) -> Option<Command> {
        use nix::poll::{ppoll, PollFd, PollFlags};
        use std::os::fd::AsFd;
        loop {
            match socket.recv_from(buf) {
                Ok((n, from)) if from == self.cfg.remote => match Command::decode(&buf[..n]) {
                    Ok(c) if c.header.reflected_seq == self.seq => return Some(c),
                    Ok(_) => {
                        self.stats.late.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(_) => {
                        self.stats.refused.fetch_add(1, Ordering::Relaxed);
                    }
                },
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return None;
                    }
                    let mut fds = [PollFd::new(socket.as_fd(), PollFlags::POLLIN)];
                    // an interrupted or failed wait is tried again until the deadline
                    let _ = ppoll(&mut fds, Some(nix::sys::time::TimeSpec::from_duration(left)), None);
                }
                // ICMP's "port unreachable" from a remote not (yet) listening
                Err(_) => {
                    if Instant::now() >= deadline {
                        return None;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller(leave_below: Quality) -> Controller {
        let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/kuka_lwr4plus.urdf");
        let mut cfg = KrcConfig::new("127.0.0.1:0".parse().unwrap(), "127.0.0.1:9".parse().unwrap(), urdf);
        cfg.leave_below = leave_below;
        let sim = Sim::new(&cfg.urdf, None, cfg.sim.clone()).unwrap();
        Controller::new(cfg, sim, Arc::new(Mutex::new(KrcShared::default())), Arc::new(KrcStats::default()))
    }

    /// The last 100 cycles with `missing` answers missing among them.
    fn window(c: &mut Controller, missing: u32) {
        c.window = (1u128 << 100) - 1;
        for k in 0..missing {
            c.window &= !(1u128 << (7 * k % 100));
        }
        c.filled = 100;
    }

    #[test]
    fn a_stall_is_lived_through_by_the_physics_cycle_by_cycle_up_to_twenty_cycles() {
        let ms = |m: f64| Duration::from_secs_f64(m / 1000.0);
        assert_eq!([0.0, 0.9, 1.0, 3.5, 20.0, 250.0].map(|m| skipped_cycles(ms(m), 0.001)), [0, 0, 1, 3, 20, 20]);
        assert_eq!(skipped_cycles(ms(9.0), 0.004), 2);
        // ten cycles at once are the ten one by one: the arm under a push goes as far
        let push = [0.0, 0.0, -40.0, 0.0, 0.0, 0.0];
        let (mut once, mut stepwise) = (controller(Quality::Ok), controller(Quality::Ok));
        for c in [&mut once, &mut stepwise] {
            c.hold();
        }
        once.advance(10, &push, &[0.0; 6]);
        for _ in 0..10 {
            stepwise.advance(1, &push, &[0.0; 6]);
        }
        let (a, b) = (once.sim.state().q, stepwise.sim.state().q);
        assert_eq!(a, b);
        assert!(once.sim.state().q != controller(Quality::Ok).sim.state().q, "the push moved the arm");
    }

    #[test]
    fn the_quality_is_the_share_of_the_last_hundred_answers_and_the_threshold_is_the_krcs_unless_set() {
        let mut c = controller(Quality::Ok);
        for (missing, q) in
            [(0, Quality::Perfect), (1, Quality::Ok), (2, Quality::Ok), (3, Quality::Bad), (10, Quality::Bad), (11, Quality::Unacceptable)]
        {
            window(&mut c, missing);
            assert_eq!(c.quality(), q, "{missing} missing");
        }
        // three answers missing of a hundred leave command mode at the KRC's threshold, and
        // not at Bad; eleven leave it at either
        window(&mut c, 3);
        assert!(c.quality() < Quality::Ok && c.quality() >= Quality::Bad);
        window(&mut c, 11);
        assert!(c.quality() < Quality::Bad);
    }
}
