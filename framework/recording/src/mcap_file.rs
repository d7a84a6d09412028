//! MCAP recordings: ros2msg schemas, CDR messages, one channel per recorded port, so a
//! recording opens in Foxglove or `ros2 bag`. A recording is written to `NAME.tmp` and
//! renamed when it is complete: a crash never leaves a half-written file under its name.

use crate::{create_partial, RecordingError};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use supple_msgs::{ros2msg_schema, Msg, MsgType};

/// An MCAP file being written.
pub struct McapRecorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    tmp: PathBuf,
    path: PathBuf,
    channels: Vec<u16>,
    sequence: Vec<u32>,
    buf: Vec<u8>,
}

impl McapRecorder {
    /// Starts a recording of these topics (name, type) at `path`.
    pub fn create(path: &Path, topics: &[(String, MsgType)]) -> Result<Self, RecordingError> {
        let fail = |m: String| RecordingError { path: path.to_path_buf(), message: m };
        let (file, tmp) = create_partial(path, "mcap")?;
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .library(concat!("supple ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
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
        Ok(McapRecorder {
            writer: Some(w),
            tmp,
            path: path.to_path_buf(),
            sequence: vec![0; channels.len()],
            channels,
            buf: Vec::with_capacity(1024),
        })
    }

    /// Writes one message on topic `index` at `log_time_ns`.
    pub fn write(&mut self, index: usize, msg: &Msg, log_time_ns: u64) -> Result<(), RecordingError> {
        msg.encode_into(&mut self.buf);
        let publish = msg.header().stamp.as_nanos().max(0) as u64;
        self.sequence[index] = self.sequence[index].wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[index],
            sequence: self.sequence[index],
            log_time: log_time_ns,
            publish_time: publish,
        };
        let w = self.writer.as_mut().ok_or_else(|| RecordingError { path: self.path.clone(), message: "already finished".into() })?;
        w.write_to_known_channel(&header, &self.buf).map_err(|e| RecordingError { path: self.path.clone(), message: e.to_string() })
    }

    /// Completes the file and moves it to its name.
    pub fn finish(&mut self) -> Result<PathBuf, RecordingError> {
        let fail = |m: String| RecordingError { path: self.path.clone(), message: m };
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| fail(e.to_string()))?;
            let mut inner = w.into_inner();
            std::io::Write::flush(&mut inner).map_err(|e| fail(e.to_string()))?;
            drop(inner);
            std::fs::rename(&self.tmp, &self.path).map_err(|e| fail(format!("cannot move into place: {e}")))?;
        }
        Ok(self.path.clone())
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        if self.writer.is_some() {
            // never finished: leave no partial file behind
            self.writer = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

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

/// Reads and decodes a whole recording; a channel whose schema is not one of supple's
/// message types, or whose encoding is not CDR, is an error naming it.
pub fn read_recording(path: &Path) -> Result<Recording, RecordingError> {
    let fail = |m: String| RecordingError { path: path.to_path_buf(), message: m };
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read: {e}")))?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| fail(format!("not a readable MCAP file: {e}")))?;
    let mut topics: Vec<Topic> = vec![];
    let mut by_channel: BTreeMap<u16, usize> = BTreeMap::new();
    let mut messages = vec![];
    for m in stream {
        let m = m.map_err(|e| fail(format!("corrupt MCAP data: {e}")))?;
        let ch = &m.channel;
        let idx = match by_channel.get(&ch.id) {
            Some(i) => *i,
            None => {
                let schema = ch.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
                let ty = MsgType::parse(&schema)
                    .ok_or_else(|| fail(format!("topic `{}` has schema `{schema}`, which is not a supple message type", ch.topic)))?;
                if ch.message_encoding != "cdr" {
                    return Err(fail(format!("topic `{}` is encoded as `{}`; expected `cdr`", ch.topic, ch.message_encoding)));
                }
                topics.push(Topic { name: ch.topic.clone(), ty });
                by_channel.insert(ch.id, topics.len() - 1);
                topics.len() - 1
            }
        };
        let msg = topics[idx].ty.decode(&m.data).map_err(|e| fail(format!("topic `{}`, message {}: {e}", ch.topic, m.sequence)))?;
        messages.push((idx, m.log_time, msg));
    }
    messages.sort_by_key(|m| m.1);
    Ok(Recording { topics, messages })
}
