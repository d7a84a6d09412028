//! The lab's devices from the command line: the simulators (`supple sim natnet-server`,
//! `supple sim netft`, `supple sim krc`) and the tools that check a setup (`supple natnet
//! listen|decode`, `supple netft stream|bias`). Output is in the device's own units and
//! axes: no calibration applied. One file a device; the device logic is its crate's.

mod krc;
mod natnet;
mod netft;

pub(super) use krc::{cmd_sim_krc, KrcFlags};
pub(super) use natnet::{cmd_natnet_decode, cmd_natnet_listen, cmd_sim_natnet, NatNetListenFlags, NatNetServerFlags};
pub(super) use netft::{cmd_netft_bias, cmd_netft_stream, cmd_sim_netft, NetFtSimFlags, NetFtStreamFlags};

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A flag set by the first SIGINT or SIGTERM (the tools and simulators end cleanly on it).
pub(super) fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGINT, SIGTERM};
        if let Ok(mut s) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) {
            let f = flag.clone();
            std::thread::spawn(move || {
                if s.forever().next().is_some() {
                    f.store(true, Ordering::SeqCst);
                }
            });
        }
    }
    flag
}

pub(super) fn fail(e: impl std::fmt::Display, code: i32) -> i32 {
    eprintln!("error: {e}");
    code
}

/// A simulator's counts as its last line: `name value, …`.
pub(super) fn summary(counts: &[(&str, u64)]) -> String {
    counts.iter().map(|(k, v)| format!("{} {v}", k.replace('_', " "))).collect::<Vec<_>>().join(", ")
}

/// Runs until the duration passes or a signal comes.
pub(super) fn serve(duration: Option<f64>, stop: &AtomicBool) {
    let t0 = Instant::now();
    while !stop.load(Ordering::SeqCst) && duration.is_none_or(|d| t0.elapsed().as_secs_f64() < d) {
        std::thread::sleep(Duration::from_millis(20));
    }
}
