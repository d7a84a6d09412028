//! `supple replay`: a recording's messages as JSON lines, or a summary of its topics. An
//! unfinished recording (the `.tmp` of a process that was killed) is read up to its last
//! whole chunk, with a warning saying so. (`--live`, serving it to Foxglove, is the live
//! part's: `live.rs`.)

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
