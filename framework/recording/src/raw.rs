//! Any MCAP file's messages as they were written, each with its channel's topic, encoding
//! and schema, for a tool that passes them on untouched (the live view's replay serves a
//! recording of any program this way). supple's own recordings are read decoded by
//! `read_recording`.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::sync::Arc;

/// A channel as the file declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct RawChannel {
    /// The channel's id in the file.
    pub id: u16,
    /// Its topic.
    pub topic: String,
    /// The messages' encoding (`cdr`, `json`, ...).
    pub message_encoding: String,
    /// Its schema, if it has one: name, encoding (`ros2msg`, ...), and the schema's bytes.
    pub schema: Option<(String, String, Vec<u8>)>,
}

/// One message, its bytes as written.
#[derive(Debug)]
pub struct RawMessage<'a> {
    /// Its channel (one value for every message of the channel).
    pub channel: Arc<RawChannel>,
    /// Its log time, ns.
    pub log_time: u64,
    /// Its bytes.
    pub data: Cow<'a, [u8]>,
}

/// The messages of an MCAP file in the order they are stored; an error ends the file
/// where it stops being readable (an unfinished file is read to its last whole chunk).
pub struct RawMessages<'a> {
    stream: mcap::MessageStream<'a>,
    channels: BTreeMap<u16, Arc<RawChannel>>,
}

/// The messages of the MCAP file `bytes`; refused when it does not begin as MCAP does.
pub fn raw_messages(bytes: &[u8]) -> Result<RawMessages<'_>, String> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err("not an MCAP file: it does not begin with MCAP's magic bytes".into());
    }
    let stream = mcap::MessageStream::new(bytes).map_err(|e| format!("not an MCAP file: {e}"))?;
    Ok(RawMessages { stream, channels: BTreeMap::new() })
}

impl<'a> Iterator for RawMessages<'a> {
    type Item = Result<RawMessage<'a>, String>;

    fn next(&mut self) -> Option<Self::Item> {
        let m = match self.stream.next()? {
            Ok(m) => m,
            Err(e) => return Some(Err(e.to_string())),
        };
        let channel = self
            .channels
            .entry(m.channel.id)
            .or_insert_with(|| {
                Arc::new(RawChannel {
                    id: m.channel.id,
                    topic: m.channel.topic.clone(),
                    message_encoding: m.channel.message_encoding.clone(),
                    schema: m.channel.schema.as_ref().map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec())),
                })
            })
            .clone();
        Some(Ok(RawMessage { channel, log_time: m.log_time, data: m.data }))
    }
}
