//! `supple sim krc`: a simulated KRC on the wire, driven from the terminal.

use super::{fail, stop_flag, summary};
use crate::commands::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use supple_plugin_api::Counts;

/// `supple sim krc`'s flags.
#[derive(clap::Args, Debug)]
pub(crate) struct KrcFlags {
    /// The KRC's own socket.
    #[arg(long, default_value = "127.0.0.1:49937")]
    bind: String,
    /// The remote side (the `fri` sink's listen address).
    #[arg(long, default_value = "127.0.0.1:49938")]
    remote: String,
    /// The FRI cycle, ms (1 to 100).
    #[arg(long, default_value_t = 1.0)]
    cycle_ms: f64,
    /// The arm's URDF.
    #[arg(long, default_value = "urdf/kuka_lwr4plus.urdf")]
    urdf: PathBuf,
    /// A payload's URDF at the tool (the table).
    #[arg(long)]
    payload: Option<PathBuf>,
    /// Stay in monitor mode (no friStart).
    #[arg(long)]
    no_start: bool,
    /// The wrench on the arm from a recording's WrenchStamped topic (base frame) ...
    #[arg(long)]
    recording: Option<PathBuf>,
    /// ... this one, replayed in time and again from the start.
    #[arg(long, requires = "recording", default_value = "/scene/partner")]
    topic: String,
    /// The wrench on the arm from a Zenoh key instead, live: a WrenchStamped in supple's
    /// wire format (CDR), base frame, such as a scene's `supple/<pipeline>/scene/partner` on
    /// another host or a script's; none for 0.5 s is no wrench.
    #[arg(long, conflicts_with = "recording", value_name = "KEY")]
    zenoh_key: Option<String>,
    #[command(flatten)]
    zenoh: crate::commands::network_flags::ZenohFlags,
    /// The control strategy KRL set before friStart: the commands the KRC takes.
    #[arg(long, value_enum, default_value = "joint")]
    strategy: KrcStrategy,
    /// Leave command mode below this link quality: ok (98 answers of 100, the KRC's), or
    /// bad (90 of 100: a shared machine's stalls of a few milliseconds ridden out).
    #[arg(long, value_enum, default_value = "ok")]
    leave_below: KrcQuality,
    /// Run the cycle under SCHED_FIFO at this priority, 1 to 99, as a KRC's real-time
    /// controller runs (root, CAP_SYS_NICE or an rtprio limit).
    #[arg(long, value_name = "PRIORITY")]
    realtime: Option<u8>,
    /// Stop after this long, s (default: at Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
}

/// `supple sim krc --leave-below`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(crate) enum KrcQuality {
    /// Ok: 98 answers of the last 100.
    Ok,
    /// Bad: 90 of 100.
    Bad,
}

/// `supple sim krc --strategy`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(crate) enum KrcStrategy {
    /// Joint impedance (the paper's law goes through it).
    Joint,
    /// Cartesian impedance.
    Cartesian,
}

pub(crate) fn cmd_sim_krc(f: KrcFlags) -> i32 {
    use supple_fri::packet::State;
    use supple_fri_sim::krc::Krc;
    let addr = |s: &str| s.parse::<std::net::SocketAddr>().map_err(|_| format!("{s:?}: expected ip:port"));
    let (bind, remote) = match (addr(&f.bind), addr(&f.remote)) {
        (Ok(b), Ok(r)) => (b, r),
        (Err(e), _) | (_, Err(e)) => return fail(e, EXIT_INVALID),
    };
    let wrenches = match &f.recording {
        Some(p) => match supple_netft::simulator::samples_from_recording(p, &f.topic) {
            Ok(s) => Some(s),
            Err(e) => return fail(e, EXIT_INVALID),
        },
        None => None,
    };
    let zenoh_asked = f.zenoh_key.as_ref().map(|_| "--zenoh-key").into_iter().chain(f.zenoh.is_set().then_some("the Zenoh flags"));
    if let Err(e) = crate::Parts::BUILT.refuse(zenoh_asked.map(|w| (crate::Part::Distributed, w))) {
        return fail(e, EXIT_INVALID);
    }
    #[cfg(feature = "distributed")]
    let mut live = match &f.zenoh_key {
        Some(key) => match supple_zenoh::wrench::LatestWrench::open(key, &f.zenoh.options_for(None, 5.0, true)) {
            Ok(z) => Some(z),
            Err(e) => return fail(e, EXIT_FAILURE),
        },
        None => None,
    };
    let cfg = krc_config(&f, bind, remote);
    let mut krc = match Krc::start(cfg) {
        Ok(k) => k,
        Err(e) => return fail(e, EXIT_FAILURE),
    };
    println!(
        "a simulated KRC on {}, a {} ms cycle, measurements to {} (type start or stop and Enter for friStart and friStop; Ctrl-C ends it)",
        krc.local_addr(),
        f.cycle_ms,
        remote
    );
    let _ = std::io::stdout().flush();
    // friStart and friStop from the terminal, as the KRL program would call them
    let commands = fri_start_and_stop_from_stdin();
    let stop = stop_flag();
    let t0 = Instant::now();
    // the first mode the KRC reports is said too (its cycle may have set it already)
    let mut state = State::Off;
    let at = |krc: &Krc| {
        let x = krc.arm().tool;
        format!("tool at [{:.5}, {:.5}, {:.5}] m", x[0], x[1], x[2])
    };
    while !stop.load(Ordering::SeqCst) && f.duration.is_none_or(|d| t0.elapsed().as_secs_f64() < d) {
        if let Some(w) = &wrenches {
            krc.set_external(supple_recording::looped_at(w, t0.elapsed().as_secs_f64()).map_or([0.0; 6], |x| x.1));
        }
        #[cfg(feature = "distributed")]
        if let Some(z) = live.as_mut() {
            krc.set_external(z.now());
        }
        while let Ok(start) = commands.try_recv() {
            krc.set_start(start);
            println!("{:.3} s: {}", t0.elapsed().as_secs_f64(), if start { "friStart" } else { "friStop" });
            let _ = std::io::stdout().flush();
        }
        let now = krc.stats.state();
        if now != state {
            let q = krc.stats.quality.load(Ordering::Relaxed);
            match now {
                State::Command => println!("{:.3} s: command mode; {}", t0.elapsed().as_secs_f64(), at(&krc)),
                _ => println!("{:.3} s: monitor mode (quality {q} of 3), the arm held; {}", t0.elapsed().as_secs_f64(), at(&krc)),
            }
            let _ = std::io::stdout().flush();
            state = now;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    println!("{:.3} s: stopped; {}", t0.elapsed().as_secs_f64(), at(&krc));
    #[cfg(feature = "distributed")]
    if let Some(z) = &live {
        println!("wrenches from Zenoh: {} taken, {} refused", z.taken, z.refused);
    }
    krc.stop();
    println!("{}", summary(&krc.stats.counts()));
    EXIT_OK
}

/// The simulated KRC's configuration from the command's flags.
fn krc_config(f: &KrcFlags, bind: std::net::SocketAddr, remote: std::net::SocketAddr) -> supple_fri_sim::krc::KrcConfig {
    let mut cfg = supple_fri_sim::krc::KrcConfig::new(bind, remote, f.urdf.clone());
    cfg.payload = f.payload.clone();
    cfg.cycle_s = f.cycle_ms / 1000.0;
    cfg.start = !f.no_start;
    cfg.realtime_priority = f.realtime;
    cfg.leave_below = match f.leave_below {
        KrcQuality::Ok => supple_fri::packet::Quality::Ok,
        KrcQuality::Bad => supple_fri::packet::Quality::Bad,
    };
    cfg.strategy = match f.strategy {
        KrcStrategy::Joint => supple_fri::packet::Strategy::JointImpedance,
        KrcStrategy::Cartesian => supple_fri::packet::Strategy::CartesianImpedance,
    };
    cfg
}

/// `start` / `stop` lines typed on standard input, as friStart (true) and friStop (false).
fn fri_start_and_stop_from_stdin() -> std::sync::mpsc::Receiver<bool> {
    let (tx, commands) = std::sync::mpsc::channel::<bool>();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::stdin().lock().lines().map_while(Result::ok) {
            let start = match line.trim() {
                "start" | "friStart" => true,
                "stop" | "friStop" => false,
                "" => continue,
                other => {
                    eprintln!("{other:?}: type start or stop");
                    continue;
                }
            };
            if tx.send(start).is_err() {
                break;
            }
        }
    });
    commands
}
