//! `supple replay`: a recording's messages as JSON lines, or a summary of its topics. An
//! unfinished recording (the `.tmp` of a process that was killed) is read up to its last
//! whole chunk, with a warning saying so.

use super::{EXIT_INVALID, EXIT_OK};
use std::path::Path;

pub(super) fn cmd_replay(file: &Path, topic: Option<&str>, summary: bool) -> i32 {
    let rec = match supple_recording::read_recording_partial(file) {
        Ok((r, None)) => r,
        Ok((r, Some(u))) => {
            eprintln!("warning: {}: {u}; showing the {} messages of its whole chunks", file.display(), r.messages.len());
            r
        }
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    let only = match topic {
        Some(t) => match rec.topic(t) {
            Some(i) => Some(i),
            None => {
                let have: Vec<&str> = rec.topics.iter().map(|t| t.name.as_str()).collect();
                eprintln!("error: {} has no topic `{t}`; expected one of {}", file.display(), have.join(", "));
                return EXIT_INVALID;
            }
        },
        None => None,
    };
    if summary {
        for (i, t) in rec.topics.iter().enumerate() {
            let times: Vec<u64> = rec.of_topic(i).map(|m| m.0).collect();
            let span = match (times.first(), times.last()) {
                (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
                _ => 0.0,
            };
            println!("{:<32} {:<14} {:>8} messages over {:.3} s", t.name, t.ty, times.len(), span);
        }
        return EXIT_OK;
    }
    for (ti, t, m) in &rec.messages {
        if only.is_some_and(|o| o != *ti) {
            continue;
        }
        let json = serde_json::to_string(m).unwrap_or_default();
        println!("{} {:.9} {}", rec.topics[*ti].name, *t as f64 * 1e-9, json);
    }
    EXIT_OK
}

/// `supple replay FILE --live [ADDR] [--speed X]`: the recording served over the Foxglove
/// WebSocket protocol, paced by its log times, until its end or Ctrl-C.
pub(super) fn cmd_replay_live(file: &Path, addr: &str, speed: f64) -> i32 {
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
            return super::EXIT_FAILURE;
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
