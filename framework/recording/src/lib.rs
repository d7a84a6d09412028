//! supple's recordings, in one place for the runtime's recorder and replay, the commands
//! and the offline jobs (fit, report): the one MCAP writer and reader (ros2msg schemas,
//! CDR, so Foxglove and `ros2 bag` open them) and the CSV table writer.
//!
//! Plugins may depend on this crate (it knows only the messages); that is why it is not
//! inside the runtime. Every file is written to `NAME.<ext>.tmp` and renamed when whole.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod csv_table;
mod mcap_file;
mod mcap_read;
mod raw;

pub use csv_table::{tabular, CsvRecorder};
pub use mcap_file::{Backpressure, Compression, McapRecorder, WriterStats, CHUNK_AGE_NS, CHUNK_BYTES, QUEUE_BATCHES};
pub use mcap_read::{
    decode_recording, read_recording, read_recording_partial, read_recording_partial_topics, read_recording_topics, Recording, Topic,
    Unfinished,
};
pub use raw::{raw_messages, RawChannel, RawMessage, RawMessages};

/// Puts a recorder's writing thread at the lowest ordinary priority (nice 19): its work
/// (encoding a chunk, compressing it, writing it) comes in bursts of milliseconds, once a
/// chunk is full, and on a machine of few cores the control loop's threads must come first.
/// Where the thread was started by a SCHED_FIFO thread (`supple run --realtime`), it leaves
/// real-time scheduling as well.
pub fn background() {
    use thread_priority::{NormalThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy};
    let _ = thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        ThreadPriority::Min,
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
    );
}

use std::fs::File;
use std::path::{Path, PathBuf};

/// A series of samples read from a recording, (s since its start, value), in time order,
/// played back as a simulator plays it: the sample at or before `t` held until the next
/// (the first before it). `None` for an empty series.
pub fn held_at<T>(series: &[(f64, T)], t: f64) -> Option<&(f64, T)> {
    series.get(series.partition_point(|(ts, _)| *ts <= t).saturating_sub(1))
}

/// As [`held_at`], the series repeated from its start at its end (its last sample's time;
/// a series of one instant holds that sample).
pub fn looped_at<T>(series: &[(f64, T)], t: f64) -> Option<&(f64, T)> {
    let span = series.last().map_or(0.0, |l| l.0);
    held_at(series, if span > 0.0 { t % span } else { t })
}

#[cfg(test)]
mod playback {
    use super::*;

    #[test]
    fn a_series_is_held_between_samples_and_repeated() {
        let s = [(0.0, 'a'), (1.0, 'b'), (2.0, 'c')];
        assert_eq!(held_at(&s, -1.0).map(|x| x.1), Some('a'));
        assert_eq!(held_at(&s, 1.5).map(|x| x.1), Some('b'));
        assert_eq!(held_at(&s, 9.0).map(|x| x.1), Some('c'));
        assert_eq!(looped_at(&s, 2.5).map(|x| x.1), Some('a'));
        assert_eq!(looped_at(&s, 3.5).map(|x| x.1), Some('b'));
        assert_eq!(looped_at(&[(0.0, 'x')], 7.0).map(|x| x.1), Some('x'));
        assert!(held_at::<char>(&[], 1.0).is_none() && looped_at::<char>(&[], 1.0).is_none());
    }
}

/// A recording that could not be written or read.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

impl std::fmt::Display for RecordingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "recording {}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for RecordingError {}

/// Creates the folder of `path` and the file a recording is written to until it is whole,
/// `NAME.<ext>.tmp` beside it (MCAP and CSV recordings alike).
fn create_partial(path: &Path, ext: &str) -> Result<(File, PathBuf), RecordingError> {
    let fail = |m: String| RecordingError { path: path.to_path_buf(), message: m };
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| fail(format!("cannot create the folder: {e}")))?;
        }
    }
    let tmp = path.with_extension(format!("{ext}.tmp"));
    let file = File::create(&tmp).map_err(|e| fail(format!("cannot create: {e}")))?;
    Ok((file, tmp))
}
