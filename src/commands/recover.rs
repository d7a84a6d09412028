//! `supple recover FILE.mcap.tmp`: the readable part of an unfinished recording (every
//! message of its whole chunks) written as a finished MCAP file, summary and index
//! rebuilt, with the same topics, schemas, log times and sequence numbers.

use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use std::path::{Path, PathBuf};
use supple_recording::{read_recording_partial, Backpressure, McapRecorder};

pub(super) fn cmd_recover(file: &Path, out: Option<&Path>) -> i32 {
    let target: PathBuf = match out {
        Some(o) => o.to_path_buf(),
        None => match file.to_str().and_then(|s| s.strip_suffix(".tmp")) {
            Some(s) => PathBuf::from(s),
            None => {
                eprintln!("error: {}: expected an unfinished recording `NAME.mcap.tmp` (or give --out)", file.display());
                return EXIT_INVALID;
            }
        },
    };
    if target.exists() {
        eprintln!("error: {} exists; it is not overwritten (give another --out)", target.display());
        return EXIT_INVALID;
    }
    let (rec, unfinished) = match read_recording_partial(file) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    if unfinished.is_none() {
        eprintln!("note: {} is a finished recording; it is copied as it reads", file.display());
    }
    let topics: Vec<(String, supple_msgs::MsgType)> = rec.topics.iter().map(|t| (t.name.clone(), t.ty)).collect();
    let written = (|| -> Result<PathBuf, supple_recording::RecordingError> {
        let mut w = McapRecorder::create(&target, &topics, Backpressure::Block)?;
        for (ti, log_time, msg) in &rec.messages {
            w.write(*ti, msg, *log_time)?;
        }
        w.finish()
    })();
    match written {
        Ok(path) => {
            let span = match (rec.messages.first(), rec.messages.last()) {
                (Some(a), Some(b)) => format!("log times {:.3} s to {:.3} s", a.1 as f64 * 1e-9, b.1 as f64 * 1e-9),
                _ => "no messages".into(),
            };
            println!("recovered {} messages on {} topics ({span}) into {}", rec.messages.len(), rec.topics.len(), path.display());
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_FAILURE
        }
    }
}
