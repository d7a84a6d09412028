//! The live view (the `live` part): `supple run --live`'s server and tap, and `supple
//! replay --live`, a recording served over the Foxglove WebSocket protocol.

use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use std::path::Path;

/// `supple run --live`: the live view's tap, and the pace of a Sim clock's run.
pub(super) struct LiveRun {
    tap: supple_live::LiveTap,
    pace: Option<f64>,
}

impl LiveRun {
    /// The server on `addr` (the default address when None) and its tap; a run on the Sim
    /// clock is paced to `live_speed` times real time (1 by default), to have something to watch.
    /// Each channel is served at most `live_rate` times a pipeline second (the default
    /// rate when None).
    pub(super) fn start(
        addr: Option<&str>,
        plan: &supple_runtime::Plan,
        live_speed: Option<f64>,
        live_rate: Option<f64>,
    ) -> Result<LiveRun, i32> {
        let addr = addr.unwrap_or(supple_live::DEFAULT_ADDR);
        let server = supple_live::LiveServer::start(addr, &format!("supple: {}", plan.pipeline.name), 1024).map_err(|e| {
            eprintln!("error: --live: {e}");
            EXIT_FAILURE
        })?;
        let rate = live_rate.unwrap_or(supple_live::DEFAULT_RATE_HZ);
        let tap = supple_live::LiveTap::new(server, supple_live::LiveOptions { rate_hz: Some(rate), ..Default::default() });
        eprintln!(
            "live view on {} (Foxglove: Open connection → Foxglove WebSocket → this address), each channel at most {rate} Hz (--live-rate)",
            tap.url()
        );
        let sim = matches!(plan.pipeline.clock, supple_runtime::pipeline::ClockSpec::Sim { .. });
        if sim {
            eprintln!(
                "the Sim clock is paced to {} for the live view (--live-speed X to change it)",
                live_speed.map_or("real time".to_string(), |x| format!("{x}× real time"))
            );
        }
        Ok(LiveRun { tap, pace: sim.then(|| live_speed.unwrap_or(1.0)) })
    }

    /// Hands the tap (and the pace) to the run.
    pub(super) fn attach<'a>(&'a mut self, opts: &mut supple_runtime::RunOptions<'a>) {
        opts.tap = Some(&mut self.tap);
        opts.pace = self.pace;
    }
}

/// `supple replay FILE --live [ADDR] [--speed X]`: the recording served over the Foxglove
/// WebSocket protocol, paced by its log times, until its end or Ctrl-C.
pub(super) fn cmd_replay_live(file: &Path, addr: Option<&str>, speed: f64) -> i32 {
    let addr = addr.unwrap_or(supple_live::DEFAULT_ADDR);
    if !(speed.is_finite() && speed > 0.0) {
        eprintln!("error: --speed {speed}: expected a finite multiple of the recording's speed above 0, such as 1 or 4");
        return EXIT_INVALID;
    }
    let bytes = match std::fs::read(file) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot read {}: {e}", file.display());
            return EXIT_INVALID;
        }
    };
    let server = match supple_live::LiveServer::start(addr, &format!("supple replay: {}", file.display()), 1024) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: --live: {e}");
            return EXIT_FAILURE;
        }
    };
    eprintln!(
        "live view of {} on {} at {speed}× (Foxglove: Open connection → Foxglove WebSocket → this address)",
        file.display(),
        server.url()
    );
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, stop.clone());
    }
    let r = supple_live::replay(&server, &bytes, speed, &stop);
    server.stop();
    match r {
        Ok(rep) => {
            if let Some(cut) = &rep.cut {
                eprintln!("warning: {}: the recording ends early ({cut}); served up to there", file.display());
            }
            println!("served {} messages on {} channels, {:.3} s of the recording", rep.messages, rep.channels, rep.seconds);
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {}: {e}", file.display());
            EXIT_INVALID
        }
    }
}
