//! MCAP recordings: ros2msg schemas, CDR messages, one channel per recorded port, so a
//! recording opens in Foxglove or `ros2 bag`. A recording is written to `NAME.tmp` and
//! renamed when it is complete: a crash never leaves a half-written file under its name,
//! and the `.tmp` of a killed process holds every chunk written out before it died, which
//! [`read_recording_partial`] reads.

use crate::{create_partial, RecordingError};
use mcap::write::NoSeek;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use supple_msgs::{ros2msg_schema, Msg, MsgType};

/// How long a chunk may grow before it is written out: this much message data, or this
/// much of the recording's own time (its log times), whichever comes first. A process
/// that is killed loses at most the chunk being built.
pub const CHUNK_BYTES: usize = 1 << 20;
/// See [`CHUNK_BYTES`]: one second of log time, ns.
pub const CHUNK_AGE_NS: u64 = 1_000_000_000;
/// Batches the queue to the writer thread holds: one per step that recorded something,
/// so about a second of a 1 kHz pipeline; each is made at the start.
pub const QUEUE_BATCHES: usize = 1024;
/// The bytes each batch is made with (it grows for a step that records more).
const BATCH_BYTES: usize = 4096;
/// A batch is sent when it holds this many messages even within a step.
const BATCH_MESSAGES: usize = 64;
/// How often the writer thread looks at its queue.
const POLL: Duration = Duration::from_millis(1);

/// What a recorder does when its writer thread has not taken the previous messages yet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backpressure {
    /// Wait for it (the sim clock, where a run has no deadline and every message must be
    /// kept for the run to be reproducible; and offline tools).
    Block,
    /// Drop the messages and count them (the wall clock, where a control step must never
    /// wait for the disk). Chunks are then also written out after a second without
    /// messages, so a quiet stream reaches the disk too.
    Drop,
}

/// One message of a batch: where its CDR bytes end in the batch, and its header.
#[derive(Clone, Copy)]
struct Entry {
    end: usize,
    channel: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
}

/// The messages of one step, encoded back to back: what crosses to the writer thread.
struct Batch {
    bytes: Vec<u8>,
    entries: Vec<Entry>,
}

impl Batch {
    fn new() -> Self {
        Batch { bytes: Vec::with_capacity(BATCH_BYTES), entries: Vec::with_capacity(BATCH_MESSAGES) }
    }
}

/// What the writer thread did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriterStats {
    /// Messages written.
    pub messages: u64,
    /// Chunks written out.
    pub chunks: u64,
}

/// An MCAP file being written. [`McapRecorder::write`] encodes a message into the step's
/// batch (a buffer made at the start) and [`McapRecorder::end_step`] queues the batch; a
/// thread of the recorder's own writes the queue into chunks and writes each chunk out,
/// whole, when it reaches [`CHUNK_BYTES`] or [`CHUNK_AGE_NS`] (the chunk is built in
/// memory: the file never holds half a chunk). So a step makes no system call, allocates
/// nothing and crosses to the other thread once, and a file whose process was killed is
/// readable up to its last chunk (`supple recover`).
pub struct McapRecorder {
    tx: Option<SyncSender<Batch>>,
    back: Receiver<Batch>,
    spare: Vec<Batch>,
    /// The step's batch; `None` once dropped for want of a free one (wall clock).
    current: Option<Batch>,
    scratch: Vec<u8>,
    thread: Option<JoinHandle<Result<WriterStats, String>>>,
    mode: Backpressure,
    tmp: PathBuf,
    path: PathBuf,
    channels: Vec<u16>,
    sequence: Vec<u32>,
    dropped: u64,
    queued: u64,
}

type FileWriter = mcap::Writer<NoSeek<BufWriter<File>>>;

/// How an MCAP recording's chunks are compressed: zstd by default, as Foxglove writes
/// them (every MCAP reader reads all three).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
pub enum Compression {
    /// Chunks as they are.
    None,
    /// LZ4 frames: faster to write, larger.
    Lz4,
    /// Zstandard, level 3.
    #[default]
    Zstd,
}

impl Compression {
    /// Its name in a pipeline file.
    pub fn name(self) -> &'static str {
        match self {
            Compression::None => "None",
            Compression::Lz4 => "Lz4",
            Compression::Zstd => "Zstd",
        }
    }
    /// From its name in a pipeline file.
    pub fn from_name(s: &str) -> Option<Compression> {
        [Compression::None, Compression::Lz4, Compression::Zstd].into_iter().find(|c| c.name() == s)
    }
    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Compression::None => None,
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::Zstd => Some(mcap::Compression::Zstd),
        }
    }
}

impl McapRecorder {
    /// Starts a recording of these topics (name, type) at `path`, its chunks compressed
    /// with zstd.
    pub fn create(path: &Path, topics: &[(String, MsgType)], mode: Backpressure) -> Result<Self, RecordingError> {
        Self::create_compressed(path, topics, mode, Compression::Zstd)
    }

    /// As [`McapRecorder::create`], the chunks compressed as asked.
    pub fn create_compressed(
        path: &Path,
        topics: &[(String, MsgType)],
        mode: Backpressure,
        compression: Compression,
    ) -> Result<Self, RecordingError> {
        let fail = |m: String| RecordingError { path: path.to_path_buf(), message: m };
        let (file, tmp) = create_partial(path, "mcap")?;
        // Without seeking the writer builds each chunk in memory and writes it whole; the
        // size bound is this recorder's (its flush), not the library's. Compression runs
        // on the recorder's own thread (no zstd worker threads beside the control loop).
        let mut w: FileWriter = mcap::WriteOptions::new()
            .compression(compression.mcap())
            .compression_threads(0)
            .profile("ros2")
            .library(concat!("supple ", env!("CARGO_PKG_VERSION")))
            .disable_seeking(true)
            .chunk_size(None)
            .create(NoSeek::new(BufWriter::new(file)))
            .map_err(|e| fail(e.to_string()))?;
        let mut schemas: BTreeMap<MsgType, u16> = BTreeMap::new();
        let mut channels = vec![];
        for (topic, ty) in topics {
            let sid = match schemas.get(ty) {
                Some(id) => *id,
                None => {
                    let id = w.add_schema(ty.ros_name(), "ros2msg", ros2msg_schema(*ty).as_bytes()).map_err(|e| fail(e.to_string()))?;
                    schemas.insert(*ty, id);
                    id
                }
            };
            channels.push(w.add_channel(sid, topic, "cdr", &BTreeMap::new()).map_err(|e| fail(e.to_string()))?);
        }
        // the header, schemas and channels reach the disk before any message
        w.flush().map_err(|e| fail(e.to_string()))?;
        let (tx, rx) = sync_channel::<Batch>(QUEUE_BATCHES);
        let (back_tx, back) = sync_channel::<Batch>(QUEUE_BATCHES + 1);
        let idle_flush = mode == Backpressure::Drop;
        let thread = std::thread::Builder::new()
            .name("supple-mcap".into())
            .spawn(move || write_chunks(w, rx, back_tx, idle_flush))
            .map_err(|e| fail(format!("cannot start the writer thread: {e}")))?;
        let mut spare = Vec::with_capacity(QUEUE_BATCHES + 1);
        spare.extend((0..QUEUE_BATCHES).map(|_| Batch::new()));
        Ok(McapRecorder {
            tx: Some(tx),
            back,
            current: spare.pop(),
            spare,
            scratch: Vec::with_capacity(BATCH_BYTES),
            thread: Some(thread),
            mode,
            tmp,
            path: path.to_path_buf(),
            sequence: vec![0; channels.len()],
            channels,
            dropped: 0,
            queued: 0,
        })
    }

    /// Adds one message on topic `index` at `log_time_ns` to the step's batch. With
    /// [`Backpressure::Drop`] and no free batch, it is dropped (counted in
    /// [`McapRecorder::dropped`]).
    pub fn write(&mut self, index: usize, msg: &Msg, log_time_ns: u64) -> Result<(), RecordingError> {
        if self.current.is_none() {
            self.current = self.free_batch()?;
        }
        self.sequence[index] = self.sequence[index].wrapping_add(1);
        let Some(batch) = self.current.as_mut() else {
            self.dropped += 1;
            return Ok(());
        };
        msg.encode_into(&mut self.scratch);
        batch.bytes.extend_from_slice(&self.scratch);
        batch.entries.push(Entry {
            end: batch.bytes.len(),
            channel: self.channels[index],
            sequence: self.sequence[index],
            log_time: log_time_ns,
            publish_time: msg.header().stamp.as_nanos().max(0) as u64,
        });
        if batch.entries.len() >= BATCH_MESSAGES {
            self.end_step()?;
        }
        Ok(())
    }

    /// Hands the step's messages to the writer thread (a step that wrote none sends none).
    pub fn end_step(&mut self) -> Result<(), RecordingError> {
        let Some(batch) = self.current.take_if(|b| !b.entries.is_empty()) else { return Ok(()) };
        let tx = self.tx.as_ref().ok_or_else(|| RecordingError { path: self.path.clone(), message: "already finished".into() })?;
        let n = batch.entries.len() as u64;
        let sent = match self.mode {
            Backpressure::Block => tx.send(batch).map_err(|e| Some(e.0)),
            Backpressure::Drop => tx.try_send(batch).map_err(|e| match e {
                TrySendError::Full(mut b) => {
                    self.dropped += n;
                    b.bytes.clear();
                    b.entries.clear();
                    self.spare.push(b);
                    None
                }
                TrySendError::Disconnected(b) => Some(b),
            }),
        };
        match sent {
            Ok(()) => {
                self.queued += n;
                Ok(())
            }
            Err(None) => Ok(()),
            Err(Some(_)) => Err(self.thread_failure()),
        }
    }

    /// A batch to fill: one the writer gave back, else (on the sim clock) the next one it
    /// gives back; `None` on the wall clock when every batch is still queued.
    fn free_batch(&mut self) -> Result<Option<Batch>, RecordingError> {
        while let Ok(b) = self.back.try_recv() {
            self.spare.push(b);
        }
        match self.spare.pop() {
            Some(b) => Ok(Some(b)),
            None if self.mode == Backpressure::Block => match self.back.recv() {
                Ok(b) => Ok(Some(b)),
                Err(_) => Err(self.thread_failure()),
            },
            None => Ok(None),
        }
    }

    /// Messages dropped because the writer thread had not kept up (wall clock only).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The writer thread's error, once it has stopped on one.
    fn thread_failure(&mut self) -> RecordingError {
        self.tx = None;
        let message = match self.thread.take().map(|t| t.join()) {
            Some(Ok(Err(e))) => e,
            Some(Err(_)) => "the writer thread panicked".into(),
            _ => "the writer thread stopped".into(),
        };
        RecordingError { path: self.path.clone(), message }
    }

    /// Writes out what is queued, completes the file (summary and index) and moves it to
    /// its name.
    pub fn finish(&mut self) -> Result<PathBuf, RecordingError> {
        if self.thread.is_some() {
            self.end_step()?;
        }
        let fail = |m: String| RecordingError { path: self.path.clone(), message: m };
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let stats = t.join().map_err(|_| fail("the writer thread panicked".into()))?.map_err(fail)?;
            debug_assert_eq!(stats.messages, self.queued);
            std::fs::rename(&self.tmp, &self.path).map_err(|e| fail(format!("cannot move into place: {e}")))?;
        }
        Ok(self.path.clone())
    }
}

/// The writer thread: batches into chunks, each chunk written out whole at its bound,
/// then the summary. Every batch goes back to the recorder.
fn write_chunks(mut w: FileWriter, rx: Receiver<Batch>, back: SyncSender<Batch>, idle_flush: bool) -> Result<WriterStats, String> {
    crate::background();
    let mut stats = WriterStats::default();
    let mut chunk_bytes = 0usize;
    let mut chunk_start: Option<u64> = None;
    let idle = Duration::from_nanos(CHUNK_AGE_NS);
    let mut last_batch = Instant::now();
    loop {
        // The thread polls instead of waiting in `recv`: a receiver parked in `recv` must
        // be woken by a system call in a `send`, which would then be the control step's.
        let mut batch = match rx.try_recv() {
            Ok(b) => b,
            Err(TryRecvError::Disconnected) => break,
            Err(TryRecvError::Empty) => {
                if idle_flush && chunk_start.is_some() && last_batch.elapsed() >= idle {
                    // a quiet stream's last chunk reaches the disk too
                    w.flush().map_err(|e| e.to_string())?;
                    stats.chunks += 1;
                    (chunk_bytes, chunk_start) = (0, None);
                }
                std::thread::sleep(POLL);
                continue;
            }
        };
        last_batch = Instant::now();
        let mut start = 0;
        for e in &batch.entries {
            // a chunk holds at most a second of log time, [start, start + 1 s): one that
            // this message would carry past that is written out first
            if chunk_start.is_some_and(|s| e.log_time.saturating_sub(s) >= CHUNK_AGE_NS) {
                w.flush().map_err(|e| e.to_string())?;
                stats.chunks += 1;
                (chunk_bytes, chunk_start) = (0, None);
            }
            let header = mcap::records::MessageHeader {
                channel_id: e.channel,
                sequence: e.sequence,
                log_time: e.log_time,
                publish_time: e.publish_time,
            };
            w.write_to_known_channel(&header, &batch.bytes[start..e.end]).map_err(|e| e.to_string())?;
            stats.messages += 1;
            chunk_bytes += e.end - start;
            start = e.end;
            chunk_start.get_or_insert(e.log_time);
            if chunk_bytes >= CHUNK_BYTES {
                w.flush().map_err(|e| e.to_string())?;
                stats.chunks += 1;
                (chunk_bytes, chunk_start) = (0, None);
            }
        }
        batch.bytes.clear();
        batch.entries.clear();
        // the recorder may be gone (finishing after an error); the batch is then freed
        let _ = back.try_send(batch);
    }
    w.finish().map_err(|e| e.to_string())?;
    let mut inner = w.into_inner().into_inner();
    inner.flush().map_err(|e| e.to_string())?;
    inner.get_ref().sync_all().map_err(|e| e.to_string())?;
    Ok(stats)
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        if self.thread.is_some() {
            // never finished (an error elsewhere): leave no partial file behind
            self.tx = None;
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_read::{read_recording, read_recording_partial, MAGIC};
    use supple_msgs::WrenchStamped;

    fn dir(name: &str) -> supple_testing::Scratch {
        supple_testing::Scratch::new("mcap", name)
    }

    /// A recording of `n` wrenches at 1 kHz of log time, `pad` bytes of frame id each.
    fn record(path: &Path, n: u64, pad: usize) -> Vec<(usize, u64, Msg)> {
        let mut r = McapRecorder::create(path, &[("/w".into(), MsgType::WrenchStamped)], Backpressure::Block).unwrap();
        let mut sent = vec![];
        for k in 0..n {
            let mut w = WrenchStamped::default();
            w.wrench.force.x = k as f64;
            w.header.frame_id = "f".repeat(pad);
            let m = Msg::WrenchStamped(w);
            r.write(0, &m, k * 1_000_000).unwrap();
            sent.push((0, k * 1_000_000, m));
        }
        r.finish().unwrap();
        sent
    }

    #[test]
    fn every_compression_reads_back_alike_and_zstd_is_the_smallest() {
        let d = dir("compression");
        let mut sizes = vec![];
        for c in [Compression::None, Compression::Lz4, Compression::Zstd] {
            let p = d.join(format!("{}.mcap", c.name()));
            let mut r = McapRecorder::create_compressed(&p, &[("/w".into(), MsgType::WrenchStamped)], Backpressure::Block, c).unwrap();
            let mut sent = vec![];
            for k in 0..3000u64 {
                let mut w = WrenchStamped::default();
                w.wrench.force.x = (k as f64 * 0.01).sin();
                w.header.frame_id = "sensor".into();
                let m = Msg::WrenchStamped(w);
                r.write(0, &m, k * 1_000_000).unwrap();
                sent.push((0, k * 1_000_000, m));
            }
            r.finish().unwrap();
            assert_eq!(read_recording(&p).unwrap().messages, sent, "{c:?}");
            // the chunks say how they were written
            let bytes = std::fs::read(&p).unwrap();
            let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
            let want = match c {
                Compression::None => "",
                Compression::Lz4 => "lz4",
                Compression::Zstd => "zstd",
            };
            assert!(summary.chunk_indexes.iter().all(|i| i.compression == want), "{c:?}");
            sizes.push(bytes.len());
        }
        eprintln!("none, lz4, zstd: {sizes:?} bytes");
        assert!(sizes[2] < sizes[1] && sizes[1] < sizes[0], "{sizes:?}");
    }

    fn chunks(path: &Path) -> usize {
        let bytes = std::fs::read(path).unwrap();
        mcap::Summary::read(&bytes).unwrap().expect("a summary").chunk_indexes.len()
    }

    #[test]
    fn chunks_close_at_one_second_of_log_time_and_at_one_mebibyte() {
        let d = dir("bounds");
        // 2.5 s of small messages: chunks close by age, at 1 s and 2 s, then at the end
        // (after the first chunk, which holds the schemas and channels)
        let p = d.join("age.mcap");
        let sent = record(&p, 2500, 0);
        assert_eq!(chunks(&p), 1 + 3);
        assert_eq!(read_recording(&p).unwrap().messages, sent);
        // 0.5 s of 8 KiB messages (4 MB): chunks close by size, about every 128 messages
        let p = d.join("size.mcap");
        record(&p, 500, 8 << 10);
        let c = chunks(&p) - 1;
        assert!((4..=5).contains(&c), "{c} chunks");
    }

    #[test]
    fn a_cut_recording_reads_up_to_its_last_whole_chunk_and_never_panics() {
        let d = dir("cut");
        let p = d.join("whole.mcap");
        let sent = record(&p, 3500, 0);
        let bytes = std::fs::read(&p).unwrap();
        let cut = d.join("cut.mcap.tmp");
        // every cut: a prefix of the messages, the longer the later the cut (the whole
        // chunks before it, and the whole messages of the chunk it falls in: the reader
        // streams a chunk's records), or an error that the file is not MCAP when the cut
        // falls inside the opening magic
        let mut seen = std::collections::BTreeSet::new();
        let mut before = 0;
        for at in (0..bytes.len()).step_by(997).chain([bytes.len() - 1]) {
            std::fs::write(&cut, &bytes[..at]).unwrap();
            match read_recording_partial(&cut) {
                Ok((rec, unfinished)) => {
                    assert!(unfinished.is_some(), "cut at {at}");
                    assert_eq!(rec.messages[..], sent[..rec.messages.len()], "cut at {at}: a prefix");
                    assert!(rec.messages.len() >= before, "cut at {at}: fewer messages than an earlier cut");
                    before = rec.messages.len();
                    seen.insert(rec.messages.len() / 1000);
                    assert!(read_recording(&cut).is_err());
                }
                Err(e) => {
                    assert!(at < MAGIC.len(), "cut at {at}: {e}");
                    assert!(e.message.contains("not an MCAP file"), "{e}");
                }
            }
        }
        // the cuts fall in every chunk, and one inside the summary leaves every message
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![0, 1, 2, 3], "thousands of messages read");
        assert_eq!(before, 3500);
    }

    #[test]
    fn an_unfinished_recording_is_removed_when_dropped_without_finish() {
        let d = dir("drop");
        let p = d.join("x.mcap");
        {
            let mut r = McapRecorder::create(&p, &[("/w".into(), MsgType::WrenchStamped)], Backpressure::Drop).unwrap();
            r.write(0, &Msg::WrenchStamped(WrenchStamped::default()), 0).unwrap();
        }
        assert!(!p.exists() && !d.join("x.mcap.tmp").exists());
    }
}
