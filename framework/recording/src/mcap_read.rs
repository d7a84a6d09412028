//! Reading supple's recordings back, decoded: a finished file by its chunk index (each
//! chunk decompressed whole, its messages read in place), an unfinished one (the `.tmp` of
//! a process that was killed) record by record up to its last whole chunk. Untrusted
//! bytes: every way a file can be wrong is an error naming the file and what was met.

use crate::RecordingError;
use std::collections::BTreeMap;
use std::path::Path;
use supple_msgs::{Msg, MsgType};

/// One channel of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Topic {
    /// Topic name.
    pub name: String,
    /// Message type.
    pub ty: MsgType,
}

/// A recording read into memory, decoded.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Its topics.
    pub topics: Vec<Topic>,
    /// Messages in log-time order: (topic index, log time ns, message).
    pub messages: Vec<(usize, u64, Msg)>,
}

impl Recording {
    /// The topic of that name.
    pub fn topic(&self, name: &str) -> Option<usize> {
        self.topics.iter().position(|t| t.name == name)
    }
    /// The messages of one topic.
    pub fn of_topic(&self, index: usize) -> impl Iterator<Item = (u64, &Msg)> {
        self.messages.iter().filter(move |m| m.0 == index).map(|m| (m.1, &m.2))
    }
}

/// Reads and decodes a whole, finished recording; a channel whose schema is not one of
/// supple's message types, or whose encoding is not CDR, is an error naming it, and so is
/// an unfinished file (its process was killed: see [`read_recording_partial`]).
pub fn read_recording(path: &Path) -> Result<Recording, RecordingError> {
    match read(path, false, None)? {
        (rec, None) => Ok(rec),
        (_, Some(u)) => Err(RecordingError { path: path.to_path_buf(), message: format!("{u}; `supple recover` saves what it holds") }),
    }
}

/// Where an unfinished recording ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Unfinished {
    /// What the reader met where the readable part ends.
    pub reason: String,
}

impl std::fmt::Display for Unfinished {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the recording is unfinished (its process stopped before completing it): {}", self.reason)
    }
}

/// Reads a recording that may be unfinished (the `.tmp` of a process that was killed or
/// aborted): every message of every whole chunk, and where the readable part ended. A
/// finished file is read as [`read_recording`] reads it (and its errors are errors).
pub fn read_recording_partial(path: &Path) -> Result<(Recording, Option<Unfinished>), RecordingError> {
    read(path, true, None)
}

/// [`read_recording`], keeping the messages of the topics named in `keep` only: the
/// others are listed in `topics` but not decoded (a demonstration's reader needs three
/// topics of a recording that may hold ten, the joint states at 1 kHz among them).
pub fn read_recording_topics(path: &Path, keep: &[&str]) -> Result<Recording, RecordingError> {
    match read(path, false, Some(keep))? {
        (rec, None) => Ok(rec),
        (_, Some(u)) => Err(RecordingError { path: path.to_path_buf(), message: format!("{u}; `supple recover` saves what it holds") }),
    }
}

/// [`read_recording_partial`] keeping only the topics of `keep` (all where None): what a
/// front-end reads of a recording that may be unfinished.
pub fn read_recording_partial_topics(path: &Path, keep: Option<&[&str]>) -> Result<(Recording, Option<Unfinished>), RecordingError> {
    read(path, true, keep)
}

/// The closing magic of an MCAP file.
pub(crate) const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// [`read_recording_partial`] of a recording already in memory (received, or a fuzzer's
/// input); `name` is what its errors call it.
pub fn decode_recording(name: &Path, bytes: &[u8]) -> Result<(Recording, Option<Unfinished>), RecordingError> {
    read_bytes(name, bytes, true, None)
}

fn read(path: &Path, partial: bool, keep: Option<&[&str]>) -> Result<(Recording, Option<Unfinished>), RecordingError> {
    let bytes = std::fs::read(path).map_err(|e| RecordingError { path: path.to_path_buf(), message: format!("cannot read: {e}") })?;
    read_bytes(path, &bytes, partial, keep)
}

fn read_bytes(path: &Path, bytes: &[u8], partial: bool, keep: Option<&[&str]>) -> Result<(Recording, Option<Unfinished>), RecordingError> {
    let fail = |m: String| RecordingError { path: path.to_path_buf(), message: m };
    if !bytes.starts_with(MAGIC) {
        return Err(fail("not an MCAP file (it does not begin with the MCAP magic)".into()));
    }
    let finished = bytes.len() >= 2 * MAGIC.len() && bytes.ends_with(MAGIC);
    if finished {
        if let Some(rec) = read_indexed(bytes, keep, &fail)? {
            return Ok((rec, None));
        }
    }
    read_linear(bytes, finished, partial, keep, &fail)
}

/// The topics of a recording as its messages name them, in the order they first appear,
/// each checked to be a supple message type in CDR, and whether it is kept.
struct Topics<'k> {
    keep: Option<&'k [&'k str]>,
    topics: Vec<Topic>,
    by_channel: BTreeMap<u16, (usize, bool)>,
}

impl<'k> Topics<'k> {
    fn new(keep: Option<&'k [&'k str]>) -> Self {
        Topics { keep, topics: vec![], by_channel: BTreeMap::new() }
    }

    /// The index of channel `id` among the topics and whether it is kept; `describe` gives
    /// its (topic, schema name, message encoding) the first time it is met.
    fn of(&mut self, id: u16, describe: impl FnOnce() -> Result<(String, String, String), String>) -> Result<(usize, bool), String> {
        if let Some(i) = self.by_channel.get(&id) {
            return Ok(*i);
        }
        let (topic, schema, encoding) = describe()?;
        let ty =
            MsgType::parse(&schema).ok_or_else(|| format!("topic `{topic}` has schema `{schema}`, which is not a supple message type"))?;
        if encoding != "cdr" {
            return Err(format!("topic `{topic}` is encoded as `{encoding}`; expected `cdr`"));
        }
        let kept = self.keep.is_none_or(|k| k.contains(&topic.as_str()));
        self.topics.push(Topic { name: topic, ty });
        self.by_channel.insert(id, (self.topics.len() - 1, kept));
        Ok((self.topics.len() - 1, kept))
    }
}

/// The largest chunk (and record) either reader takes, compressed or not: supple writes
/// chunks of 1 MiB, other writers rarely more than tens.
const CHUNK_LIMIT: usize = 256 << 20;

/// A finished file read by its chunk index: each chunk decompressed whole into one buffer
/// and its messages read in place (mcap's `MessageStream`, which this replaced, streamed
/// every chunk through a decompressor's window and copied each message out, at half the
/// rate: BENCHMARKS.md, issue 30). `None` where the file has no chunk
/// index, or holds messages outside its chunks (its statistics say how many), for the
/// linear reader.
fn read_indexed(bytes: &[u8], keep: Option<&[&str]>, fail: &dyn Fn(String) -> RecordingError) -> Result<Option<Recording>, RecordingError> {
    use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder};
    let summary = match mcap::Summary::read(bytes) {
        Ok(Some(s)) if !s.chunk_indexes.is_empty() => s,
        Ok(_) => return Ok(None),
        Err(e) => return Err(fail(format!("corrupt MCAP data: its summary: {e}"))),
    };
    // a changed size in the index must be an error, not an allocation the size of a u64
    let options = IndexedReaderOptions::new().with_order(ReadOrder::File).with_record_length_limit(CHUNK_LIMIT);
    let mut reader =
        IndexedReader::new_with_options(&summary, options).map_err(|e| fail(format!("corrupt MCAP data: its chunk index: {e}")))?;
    let mut topics = Topics::new(keep);
    let (mut messages, mut seen) = (vec![], 0u64);
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| fail(format!("corrupt MCAP data: {e}")))? {
            IndexedReadEvent::ReadChunkRequest { offset, length } => {
                let chunk = usize::try_from(offset).ok().and_then(|o| bytes.get(o..o.checked_add(length)?));
                let chunk = chunk.ok_or_else(|| {
                    fail(format!("corrupt MCAP data: a chunk index points past the end of the file ({length} bytes at byte {offset})"))
                })?;
                reader
                    .insert_chunk_record_data(offset, chunk)
                    .map_err(|e| fail(format!("corrupt MCAP data: the chunk at byte {offset}: {e}")))?;
            }
            IndexedReadEvent::Message { header, data } => {
                seen += 1;
                let (idx, kept) = topics
                    .of(header.channel_id, || {
                        let ch = summary
                            .channels
                            .get(&header.channel_id)
                            .ok_or(format!("a message names channel {}, which the file does not declare", header.channel_id))?;
                        let schema = ch.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
                        Ok((ch.topic.clone(), schema, ch.message_encoding.clone()))
                    })
                    .map_err(fail)?;
                if kept {
                    let ty = topics.topics[idx].ty;
                    let msg = ty
                        .decode(data)
                        .map_err(|e| fail(format!("topic `{}`, message {}: {e}", topics.topics[idx].name, header.sequence)))?;
                    messages.push((idx, header.log_time, msg));
                }
            }
        }
    }
    if summary.stats.as_ref().is_some_and(|s| s.message_count != seen) {
        return Ok(None);
    }
    messages.sort_by_key(|m| m.1);
    Ok(Some(Recording { topics: topics.topics, messages }))
}

/// The data section's chunks, each checked to decompress to at most [`CHUNK_LIMIT`]: the
/// record-by-record reader makes room for what a chunk's header says before it
/// decompresses (a changed byte there was an allocation of 85 GB: found by
/// `mutated_recordings_are_refused_or_read_never_a_panic` with a long soak). The walk
/// stops at a record that runs past the end (the reader then says where).
fn check_chunk_sizes(bytes: &[u8]) -> Result<(), String> {
    const CHUNK: u8 = 0x06;
    let u64_at = |at: usize| bytes.get(at..at + 8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
    let mut at = MAGIC.len();
    while let (Some(&op), Some(len)) = (bytes.get(at), u64_at(at + 1)) {
        let body = at + 9;
        // a chunk's body: message start and end times, then the uncompressed size (checked
        // even where the chunk runs past the end: the reader streams it)
        if op == CHUNK {
            if let Some(size) = u64_at(body + 16).filter(|&s| s > CHUNK_LIMIT as u64) {
                return Err(format!("the chunk at byte {at} says it holds {size} bytes; at most {CHUNK_LIMIT} are read"));
            }
        }
        let Some(end) = usize::try_from(len).ok().and_then(|l| body.checked_add(l)).filter(|&e| e <= bytes.len()) else { break };
        at = end;
    }
    Ok(())
}

/// The file record by record, decompressing each chunk as it streams (a file that is
/// unfinished, or has no chunk index).
fn read_linear(
    bytes: &[u8],
    finished: bool,
    partial: bool,
    keep: Option<&[&str]>,
    fail: &dyn Fn(String) -> RecordingError,
) -> Result<(Recording, Option<Unfinished>), RecordingError> {
    use mcap::records::Record;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    check_chunk_sizes(bytes).map_err(|e| fail(format!("corrupt MCAP data: {e}")))?;
    // every record's length bounded (a changed byte inside a chunk's data can claim any)
    let options = LinearReaderOptions::default().with_skip_end_magic(!finished).with_record_length_limit(CHUNK_LIMIT);
    let mut reader = LinearReader::new_with_options(options);
    let mut fed = false;
    // schema id → name; channel id → (topic, schema id, encoding)
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, u16, String)> = BTreeMap::new();
    let mut topics = Topics::new(keep);
    let mut messages = vec![];
    let mut unfinished = None;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(_)) => {
                // the whole file at the first request; then its end
                let n = if fed { 0 } else { bytes.len() };
                reader.insert(n).copy_from_slice(&bytes[..n]);
                reader.notify_read(n);
                fed = true;
                continue;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => mcap::parse_record(opcode, data),
            Err(e) => Err(e),
        };
        let record = match record {
            Ok(r) => r,
            // an unfinished file ends inside its last chunk (or inside a record)
            Err(e) if !finished => {
                unfinished = Some(Unfinished { reason: format!("it ends inside a record ({e})") });
                break;
            }
            Err(e) => return Err(fail(format!("corrupt MCAP data: {e}"))),
        };
        match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
            }
            Record::Message { header, data } => {
                let (idx, kept) = topics
                    .of(header.channel_id, || {
                        let (topic, schema_id, encoding) = channels
                            .get(&header.channel_id)
                            .ok_or(format!("a message names channel {}, which the file has not declared", header.channel_id))?;
                        Ok((topic.clone(), schemas.get(schema_id).cloned().unwrap_or_default(), encoding.clone()))
                    })
                    .map_err(fail)?;
                if kept {
                    let t = &topics.topics[idx];
                    let msg = t.ty.decode(&data).map_err(|e| fail(format!("topic `{}`, message {}: {e}", t.name, header.sequence)))?;
                    messages.push((idx, header.log_time, msg));
                }
            }
            _ => {}
        }
    }
    if !finished && unfinished.is_none() {
        unfinished = Some(Unfinished { reason: "it has no summary and no closing magic".into() });
    }
    if unfinished.is_some() && !partial {
        // the strict reader refuses it (with the reason) without sorting what it read
        return Ok((Recording { topics: vec![], messages: vec![] }, unfinished));
    }
    messages.sort_by_key(|m| m.1);
    Ok((Recording { topics: topics.topics, messages }, unfinished))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Backpressure, Compression, McapRecorder};
    use supple_msgs::{PoseStamped, WrenchStamped};

    /// Three topics at 1 kHz of log time, the pose written after the wrench at each tick
    /// and the frame every tenth (chunks close at each second of log time).
    fn record(path: &Path, c: Compression, ticks: u64) {
        let topics = [("/w".into(), MsgType::WrenchStamped), ("/p".into(), MsgType::PoseStamped), ("/frame".into(), MsgType::PoseStamped)];
        let mut r = McapRecorder::create_compressed(path, &topics, Backpressure::Block, c).unwrap();
        for k in 0..ticks {
            let mut w = WrenchStamped::default();
            w.wrench.force.x = k as f64;
            r.write(0, &Msg::WrenchStamped(w), k * 1_000_000).unwrap();
            let mut p = PoseStamped::default();
            p.pose.position.y = -(k as f64);
            r.write(1, &Msg::PoseStamped(p.clone()), k * 1_000_000).unwrap();
            if k % 10 == 5 {
                r.write(2, &Msg::PoseStamped(p), k * 1_000_000 + 1).unwrap();
            }
        }
        r.finish().unwrap();
    }

    fn fail(m: String) -> RecordingError {
        RecordingError { path: "test.mcap".into(), message: m }
    }

    #[test]
    fn the_chunk_index_reads_what_the_linear_reader_reads() {
        let d = supple_testing::Scratch::new("mcap-read", "indexed");
        for c in [Compression::None, Compression::Lz4, Compression::Zstd] {
            let p = d.join(format!("{}.mcap", c.name()));
            record(&p, c, 6000);
            let bytes = std::fs::read(&p).unwrap();
            for keep in [None, Some(&["/frame", "/w"][..]), Some(&["/none"][..])] {
                let indexed = read_indexed(&bytes, keep, &fail).unwrap().expect("a finished file with a chunk index");
                let (linear, unfinished) = read_linear(&bytes, true, false, keep, &fail).unwrap();
                assert!(unfinished.is_none());
                assert_eq!(indexed.topics, linear.topics, "{c:?} {keep:?}");
                assert_eq!(indexed.messages, linear.messages, "{c:?} {keep:?}");
            }
            let all = read_indexed(&bytes, None, &fail).unwrap().unwrap();
            assert_eq!(all.messages.len(), 6000 * 2 + 600, "{c:?}");
        }
    }

    /// A finished file with a byte changed anywhere (a chunk's compressed data, a record's
    /// length, the summary's offsets): an error or a recording, never a panic.
    #[test]
    fn a_changed_byte_is_an_error_or_a_recording_never_a_panic() {
        let d = supple_testing::Scratch::new("mcap-read", "flipped");
        let p = d.join("whole.mcap");
        record(&p, Compression::Zstd, 2500);
        let bytes = std::fs::read(&p).unwrap();
        let (mut errors, mut read) = (0, 0);
        for at in (0..bytes.len()).step_by(bytes.len() / 700).chain(bytes.len() - 200..bytes.len()) {
            for flip in [0x01u8, 0x80, 0xff] {
                let mut b = bytes.clone();
                b[at] ^= flip;
                match std::panic::catch_unwind(|| read_indexed(&b, None, &fail)) {
                    Ok(Ok(_)) => read += 1,
                    Ok(Err(e)) => {
                        assert!(!e.message.is_empty());
                        errors += 1
                    }
                    Err(_) => panic!("a changed byte at {at} (xor {flip:#x}) panicked the reader"),
                }
            }
        }
        assert!(errors > 0 && read > 0, "{errors} errors, {read} read");
    }

    /// Found by the mutations below with a long soak: a record inside a chunk whose length
    /// says 80 GiB made the record-by-record reader reserve it (an abort). Both readers now
    /// bound every record.
    #[test]
    fn a_record_claiming_80_gib_inside_a_chunk_is_an_error_not_an_abort() {
        let d = supple_testing::Scratch::new("mcap-read", "huge-record");
        let p = d.join("raw.mcap");
        record(&p, Compression::None, 50);
        let b = std::fs::read(&p).unwrap();
        // the first chunk (opcode 6) after the header record; its records start after the
        // times, the size, the CRC, the empty compression name and the records' length
        let header_len = u64::from_le_bytes(b[9..17].try_into().unwrap()) as usize;
        let chunk = MAGIC.len() + 9 + header_len;
        assert_eq!(b[chunk], 0x06, "a chunk follows the header");
        // the chunk's records: after the times, the size, the CRC, the empty compression
        // name and the records' length; the first one's length made 80 GiB
        let at = chunk + 9 + 8 + 8 + 8 + 4 + 4;
        let records_len = u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize;
        let mut records = b[at + 8..at + 8 + records_len].to_vec();
        records[1..9].copy_from_slice(&0x14_0000_0009u64.to_le_bytes());
        // the chunk again, zstd-compressed (where the reader decompresses into room it makes
        // for each record), and the file cut after it: an unfinished recording
        let packed = zstd::encode_all(&records[..], 3).unwrap();
        let mut body = b[chunk + 9..chunk + 9 + 24].to_vec();
        body.extend(0u32.to_le_bytes()); // no CRC
        body.extend(4u32.to_le_bytes());
        body.extend(b"zstd");
        body.extend((packed.len() as u64).to_le_bytes());
        body.extend(&packed);
        let mut cut = b[..chunk].to_vec();
        cut.push(0x06);
        cut.extend((body.len() as u64).to_le_bytes());
        cut.extend(body);
        match read_bytes(&p, &cut, true, None) {
            Ok((rec, unfinished)) => assert!(unfinished.is_some() && rec.messages.is_empty(), "{:?}", rec.messages.len()),
            Err(e) => assert!(e.message.contains("corrupt MCAP"), "{e}"),
        }
    }

    /// Mutations of a whole recording (bytes changed, cut out, inserted, the file cut
    /// short) through both readers as a caller meets them (`read_recording_partial` of a
    /// file: the index where the file is finished, else record by record): an error
    /// naming the file, or messages each of its topic's type, never a panic.
    #[test]
    fn mutated_recordings_are_refused_or_read_never_a_panic() {
        let d = supple_testing::Scratch::new("mcap-read", "mutated");
        let p = d.join("whole.mcap");
        record(&p, Compression::Zstd, 2500);
        let good = std::fs::read(&p).unwrap();
        let mut rng = supple_testing::Xorshift::new(0x9E3779B97F4A7C15);
        let mut next = move || rng.next();
        let iterations = supple_testing::fuzz_cases(600, 300);
        let (mut read, mut refused) = (0, 0);
        let path = d.join("fuzz.mcap");
        for i in 0..iterations {
            let mut b = good.clone();
            for _ in 0..1 + next() % 3 {
                let at = (next() as usize) % b.len().max(1);
                match next() % 4 {
                    0 => b[at] = next() as u8,
                    1 => {
                        let n = ((next() % 64) as usize).min(b.len() - at);
                        b.drain(at..at + n);
                    }
                    2 => b.truncate(at.max(1)),
                    _ => b.splice(at..at, (0..next() % 16).map(|_| next() as u8)).for_each(drop),
                }
                if b.is_empty() {
                    break;
                }
            }
            std::fs::write(&path, &b).unwrap();
            match std::panic::catch_unwind(|| read_recording_partial(&path)) {
                Ok(Ok((rec, _))) => {
                    read += 1;
                    // each message of a topic the recording lists, of that topic's type
                    assert!(rec.messages.iter().all(|(t, _, m)| rec.topics.get(*t).is_some_and(|tp| tp.ty == m.msg_type())), "case {i}");
                }
                Ok(Err(e)) => {
                    refused += 1;
                    assert!(e.to_string().contains("fuzz.mcap"), "case {i}: {e}");
                }
                Err(_) => panic!("case {i}: a mutated recording panicked the reader"),
            }
        }
        assert!(read > 0 && refused > 0, "{read} read, {refused} refused");
    }
}
