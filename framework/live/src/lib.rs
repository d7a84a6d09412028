//! supple's live view: a running pipeline's ports, or a recording, served over the
//! Foxglove WebSocket protocol with the Foxglove SDK (`foxglove`), so that the Foxglove
//! app ("Open connection", `ws://127.0.0.1:8765`) shows them while they happen.
//!
//! Every output is a channel named as in the recordings (`/node/port`), with its
//! `ros2msg` schema and CDR payloads: the same topics and encodings as the MCAP
//! recorder, so one Foxglove layout serves both (`foxglove/supple.json`).
//!
//! **The control loop never waits for a viewer.** [`LiveTap`] runs on the scheduler's
//! thread: it encodes a message into one of the buffers made at the start and hands it
//! to the live thread through a bounded queue; when no buffer is free (the live thread
//! is behind) the message is dropped and counted (`live.dropped`). The live thread gives
//! each message to the SDK, which keeps a bounded queue per client and, for a client that
//! does not read, drops that client's oldest messages (the SDK logs it; it does not count
//! them per client). A client that connects, disconnects or stalls changes neither the
//! scheduler's thread nor the other clients.
//!
//! [`replay`] serves a recording the same way, paced by its log times.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

use foxglove::websocket::Capability;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use supple_msgs::{ros2msg_schema, Msg, Time};
use supple_runtime::tap::{Tap, TapOutput};

/// The address `--live` serves on when none is given.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The rate a channel is served at by default (`--live-rate`), Hz: below the 60 Hz above
/// which Lichtblick warns "High frequency topics detected" (`FREQUENCY_LIMIT`,
/// packages/suite-base/src/players/utils/constants.ts, v1.28.1), and the scene's own rate.
pub const DEFAULT_RATE_HZ: f64 = 50.0;

/// A live view that cannot be served.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveError(pub String);

impl std::fmt::Display for LiveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for LiveError {}

/// Splits `HOST:PORT` (`[::1]:8765` for IPv6), saying what was expected.
pub fn parse_addr(addr: &str) -> Result<(String, u16), LiveError> {
    let bad = || LiveError(format!("live address `{addr}`: expected HOST:PORT, e.g. {DEFAULT_ADDR} or [::1]:8765 (port 0: any free port)"));
    let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
    let port: u16 = port.parse().map_err(|_| bad())?;
    let host = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host);
    if host.is_empty()
        || host.parse::<std::net::IpAddr>().is_err() && !host.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.')
    {
        return Err(bad());
    }
    Ok((host.to_string(), port))
}

/// A Foxglove WebSocket server of its own (its own SDK context: channels made for it
/// are seen by its clients only).
pub struct LiveServer {
    ctx: Arc<Context>,
    handle: Option<WebSocketServerHandle>,
    host: String,
    /// The server's I/O: one worker thread at the lowest ordinary priority, so that the
    /// viewers' sockets come after the control loop on a machine of few cores.
    runtime: Option<tokio::runtime::Runtime>,
}

impl LiveServer {
    /// Serves on `addr` (`HOST:PORT`), naming itself `name` to clients. `backlog` is each
    /// client's queue, in messages.
    pub fn start(addr: &str, name: &str, backlog: usize) -> Result<LiveServer, LiveError> {
        let (host, port) = parse_addr(addr)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("supple-live-io")
            .on_thread_start(supple_recording::background)
            .enable_all()
            .build()
            .map_err(|e| LiveError(format!("cannot start the live view's I/O thread: {e}")))?;
        let ctx = Context::new();
        let handle = WebSocketServer::new()
            .tokio_runtime(runtime.handle())
            .name(name)
            .bind(host.clone(), port)
            .context(&ctx)
            .capabilities([Capability::Time])
            .message_backlog_size(backlog.max(1))
            .start_blocking()
            .map_err(|e| LiveError(format!("cannot serve the live view on {addr}: {e}")))?;
        Ok(LiveServer { ctx, handle: Some(handle), host, runtime: Some(runtime) })
    }
    /// The port it listens on (the one asked, or the one given for port 0).
    pub fn port(&self) -> u16 {
        self.handle.as_ref().map_or(0, |h| h.port())
    }
    /// The address a client connects to, `ws://HOST:PORT`.
    pub fn url(&self) -> String {
        let host = if self.host.contains(':') { format!("[{}]", self.host) } else { self.host.clone() };
        format!("ws://{host}:{}", self.port())
    }
    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle.as_ref().map_or(0, |h| h.client_count())
    }
    /// A channel of this server: `schema` is `(name, encoding, text)`.
    pub fn channel(
        &self,
        topic: &str,
        message_encoding: &str,
        schema: Option<(String, String, Vec<u8>)>,
        metadata: &[(&str, &str)],
    ) -> Result<Arc<RawChannel>, LiveError> {
        let mut b = ChannelBuilder::new(topic).message_encoding(message_encoding).context(&self.ctx);
        if let Some((name, encoding, data)) = schema {
            b = b.schema(Schema::new(name, encoding, data));
        }
        for (k, v) in metadata {
            b = b.add_metadata(k, v);
        }
        b.build_raw().map_err(|e| LiveError(format!("cannot advertise {topic}: {e}")))
    }
    /// Tells the clients the current time (ns), which the app's clock then follows.
    pub fn broadcast_time(&self, ns: u64) {
        if let Some(h) = &self.handle {
            h.broadcast_time(ns);
        }
    }
    /// Closes the connections and stops serving.
    pub fn stop(mut self) {
        self.shutdown();
    }
    /// Stops serving, waiting at most [`SHUTDOWN_BOUND`] for the clients' connections to
    /// close: a client that reads nothing keeps its connection's writer waiting on a full
    /// socket, and must not hold the run's end (its connection is then left to close in
    /// the background, or with the process).
    fn shutdown(&mut self) {
        let Some(h) = self.handle.take() else { return };
        let (done_tx, done) = sync_channel::<()>(1);
        let waiter = std::thread::Builder::new().name("supple-live-stop".into()).spawn(move || {
            h.stop().wait_blocking();
            let _ = done_tx.send(());
        });
        if waiter.is_ok() && done.recv_timeout(SHUTDOWN_BOUND).is_err() {
            tracing::warn!("live view: a client did not close its connection within {SHUTDOWN_BOUND:?}; its connection is dropped");
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

/// How often the live thread looks for messages when it has none (the view's latency).
const POLL: Duration = Duration::from_millis(2);

/// How long stopping a live view waits for its clients' connections to close.
pub const SHUTDOWN_BOUND: Duration = Duration::from_secs(2);

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// How the live thread is handed messages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveOptions {
    /// Buffers between the scheduler's thread and the live thread (messages in flight).
    pub queue: usize,
    /// The bytes each buffer is made with (a larger message grows it once).
    pub buffer_bytes: usize,
    /// Buffers for the scene's messages (SceneUpdate, FrameTransforms), made with
    /// `scene_bytes` each: a scene is kilobytes, at a viewer's rate.
    pub scene_queue: usize,
    /// The bytes each scene buffer is made with.
    pub scene_bytes: usize,
    /// Each client's queue in the SDK, in messages.
    pub client_backlog: usize,
    /// How often the clients are told the pipeline's time, in pipeline seconds.
    pub time_every_s: f64,
    /// The most messages a channel is served at, per pipeline second (None: every one).
    /// A browser app plots a 1 kHz channel tens of seconds late; recordings keep every
    /// sample whatever this is.
    pub rate_hz: Option<f64>,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            queue: 4096,
            buffer_bytes: 1024,
            scene_queue: 64,
            scene_bytes: 64 * 1024,
            client_backlog: 1024,
            time_every_s: 0.02,
            rate_hz: Some(DEFAULT_RATE_HZ),
        }
    }
}

enum Item {
    Message { channel: usize, log_time: u64, buf: Vec<u8> },
    Time(u64),
}

/// The live view of a run: a [`Tap`] over a [`LiveServer`] (see the crate's documentation
/// for what it guarantees the control loop).
pub struct LiveTap {
    server: Option<Arc<LiveServer>>,
    /// The channels, to ask whether a client is subscribed before encoding.
    channels: Vec<Arc<RawChannel>>,
    unwatched: u64,
    opts: LiveOptions,
    free: Option<Receiver<Vec<u8>>>,
    free_scene: Option<Receiver<Vec<u8>>>,
    /// Which outputs are scenes (their buffers are the large ones).
    scene: Vec<bool>,
    tx: Option<SyncSender<Item>>,
    thread: Option<JoinHandle<u64>>,
    sent: u64,
    dropped: u64,
    /// Messages left out by `rate_hz`.
    decimated: u64,
    /// Per channel, the pipeline time from which its next message is served.
    next_ns: Vec<i64>,
    next_time_ns: i64,
}

impl LiveTap {
    /// A tap that serves on `server` once the run starts.
    pub fn new(server: LiveServer, opts: LiveOptions) -> LiveTap {
        LiveTap {
            server: Some(Arc::new(server)),
            channels: vec![],
            unwatched: 0,
            opts,
            free: None,
            free_scene: None,
            scene: vec![],
            tx: None,
            thread: None,
            sent: 0,
            dropped: 0,
            decimated: 0,
            next_ns: vec![],
            next_time_ns: i64::MIN,
        }
    }
    /// The server's address, `ws://HOST:PORT`.
    pub fn url(&self) -> String {
        self.server.as_ref().map(|s| s.url()).unwrap_or_default()
    }
    /// Messages handed to the live thread so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }
    /// Messages dropped because the live thread was behind.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
    /// Messages of channels no client subscribed to (not encoded).
    pub fn unwatched(&self) -> u64 {
        self.unwatched
    }
}

impl Tap for LiveTap {
    fn start(&mut self, outputs: &[TapOutput]) -> Result<(), String> {
        let server = self.server.clone().ok_or("the live view has stopped")?;
        let mut channels = Vec::with_capacity(outputs.len());
        for o in outputs {
            let host = o.host.as_deref().unwrap_or("");
            let schema = (o.ty.ros_name().to_string(), "ros2msg".to_string(), ros2msg_schema(o.ty).into_bytes());
            let meta: &[(&str, &str)] = if host.is_empty() { &[] } else { &[("host", host)] };
            channels.push(server.channel(&o.topic, "cdr", Some(schema), meta).map_err(|e| e.0)?);
        }
        self.channels = channels.clone();
        self.next_ns = vec![i64::MIN; outputs.len()];
        let n = self.opts.queue.max(1);
        let (tx, rx) = sync_channel::<Item>(n);
        // every buffer is made here: after the start, the ticks' thread never allocates
        let (back_tx, free) = sync_channel::<Vec<u8>>(n);
        for _ in 0..n {
            back_tx.send(Vec::with_capacity(self.opts.buffer_bytes)).map_err(|_| "the live queue closed")?;
        }
        let ns = self.opts.scene_queue.max(1);
        let (back_scene, free_scene) = sync_channel::<Vec<u8>>(ns);
        for _ in 0..ns {
            back_scene.send(Vec::with_capacity(self.opts.scene_bytes)).map_err(|_| "the live queue closed")?;
        }
        self.scene =
            outputs.iter().map(|o| matches!(o.ty, supple_msgs::MsgType::SceneUpdate | supple_msgs::MsgType::FrameTransforms)).collect();
        let scene_bytes = self.opts.scene_bytes;
        let thread = std::thread::Builder::new()
            .name("supple-live".into())
            .spawn(move || {
                // below the control loop: a viewer is the first thing to wait
                supple_recording::background();
                let mut logged = 0u64;
                // polled, not parked on the queue: a send to a parked receiver is a wake-up
                // (a system call) on the ticks' thread for every message
                loop {
                    match rx.try_recv() {
                        Ok(Item::Message { channel, log_time, buf }) => {
                            channels[channel].log_with_meta(&buf, PartialMetadata { log_time: Some(log_time) });
                            logged += 1;
                            let _ = if buf.capacity() >= scene_bytes { back_scene.try_send(buf) } else { back_tx.try_send(buf) };
                        }
                        Ok(Item::Time(ns)) => server.broadcast_time(ns),
                        Err(std::sync::mpsc::TryRecvError::Empty) => std::thread::sleep(POLL),
                        Err(std::sync::mpsc::TryRecvError::Disconnected) => break,
                    }
                }
                for c in &channels {
                    c.close();
                }
                logged
            })
            .map_err(|e| format!("cannot start the live thread: {e}"))?;
        self.free = Some(free);
        self.free_scene = Some(free_scene);
        self.tx = Some(tx);
        self.thread = Some(thread);
        tracing::info!("live view on {}: {} channels", self.url(), outputs.len());
        Ok(())
    }

    fn message(&mut self, index: usize, now: Time, msg: &Msg) {
        let (Some(free), Some(free_scene), Some(tx)) = (&self.free, &self.free_scene, &self.tx) else { return };
        let free = if self.scene.get(index).copied().unwrap_or(false) { free_scene } else { free };
        // a channel no client subscribed to costs an atomic load, not an encoding
        if !self.channels.get(index).is_some_and(|c| c.has_sinks()) {
            self.unwatched += 1;
            return;
        }
        // at most `rate_hz` a channel, by the pipeline's clock (so a paced or slowed run
        // gives a viewer the same samples)
        if let (Some(hz), Some(next)) = (self.opts.rate_hz, self.next_ns.get_mut(index)) {
            let ns = now.as_nanos();
            if ns < *next {
                self.decimated += 1;
                return;
            }
            *next = ns.saturating_add((1e9 / hz) as i64);
        }
        let Ok(mut buf) = free.try_recv() else {
            self.dropped += 1;
            return;
        };
        msg.encode_into(&mut buf);
        let item = Item::Message { channel: index, log_time: now.as_nanos().max(0) as u64, buf };
        match tx.try_send(item) {
            Ok(()) => self.sent += 1,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => self.dropped += 1,
        }
    }

    fn end_tick(&mut self, now: Time) {
        let ns = now.as_nanos();
        if ns >= self.next_time_ns {
            self.next_time_ns = ns.saturating_add((self.opts.time_every_s * 1e9) as i64);
            if let Some(tx) = &self.tx {
                let _ = tx.try_send(Item::Time(ns.max(0) as u64));
            }
        }
    }

    fn stop(&mut self) -> Vec<(String, u64)> {
        self.tx = None; // the live thread drains what is queued, then ends
        let logged = self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0);
        if let Some(server) = self.server.take() {
            if let Ok(s) = Arc::try_unwrap(server) {
                s.stop();
            }
        }
        if self.dropped > 0 {
            tracing::warn!("live view: {} messages dropped (the live thread was behind)", self.dropped);
        }
        self.channels.clear();
        vec![
            ("live.sent".into(), self.sent),
            ("live.logged".into(), logged),
            ("live.dropped".into(), self.dropped),
            ("live.unwatched".into(), self.unwatched),
            ("live.decimated".into(), self.decimated),
        ]
    }
}

impl Drop for LiveTap {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = Tap::stop(self);
        }
    }
}

/// What [`replay`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplayReport {
    /// Messages served.
    pub messages: u64,
    /// Channels advertised.
    pub channels: usize,
    /// Recording seconds covered.
    pub seconds: f64,
    /// Where the recording ended early (an unfinished file), if it did.
    pub cut: Option<String>,
}

/// Serves the MCAP recording `bytes` on `server` at `speed` × its log times (every
/// channel as it was recorded, with its own schema and encoding, so a recording of any
/// tool replays), until its end or until `stop` is set. An unfinished file is served up
/// to its last whole chunk, and the report says where it ended.
pub fn replay(server: &LiveServer, bytes: &[u8], speed: f64, stop: &AtomicBool) -> Result<ReplayReport, LiveError> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(LiveError(format!("speed {speed}: expected a finite number above 0")));
    }
    let mut channels: std::collections::BTreeMap<u16, Arc<RawChannel>> = Default::default();
    let mut report = ReplayReport::default();
    let stream = supple_recording::raw_messages(bytes).map_err(LiveError)?;
    let (mut first, mut last) = (None::<u64>, 0u64);
    let start = Instant::now();
    let mut next_time = 0u64;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                report.cut = Some(e);
                break;
            }
        };
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let ch = match channels.get(&m.channel.id) {
            Some(c) => c.clone(),
            None => {
                let c = server.channel(&m.channel.topic, &m.channel.message_encoding, m.channel.schema.clone(), &[])?;
                channels.insert(m.channel.id, c.clone());
                c
            }
        };
        let t0 = *first.get_or_insert(m.log_time);
        let due = Duration::from_secs_f64(m.log_time.saturating_sub(t0) as f64 * 1e-9 / speed);
        let elapsed = start.elapsed();
        if due > elapsed {
            // a stop is seen within a tenth of a second however sparse the recording
            let mut left = due - elapsed;
            while left > Duration::ZERO {
                if stop.load(Ordering::Relaxed) {
                    report.channels = channels.len();
                    report.seconds = last.saturating_sub(t0) as f64 * 1e-9;
                    return Ok(report);
                }
                let nap = left.min(Duration::from_millis(100));
                std::thread::sleep(nap);
                left = left.saturating_sub(nap);
            }
        }
        ch.log_with_meta(&m.data, PartialMetadata { log_time: Some(m.log_time) });
        if m.log_time >= next_time {
            server.broadcast_time(m.log_time);
            next_time = m.log_time + 20_000_000;
        }
        last = m.log_time;
        report.messages += 1;
    }
    report.channels = channels.len();
    report.seconds = first.map_or(0.0, |f| last.saturating_sub(f) as f64 * 1e-9);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_are_read_or_refused_with_the_form_expected() {
        assert_eq!(parse_addr("127.0.0.1:8765").unwrap(), ("127.0.0.1".into(), 8765));
        assert_eq!(parse_addr("[::1]:0").unwrap(), ("::1".into(), 0));
        assert_eq!(parse_addr("localhost:9000").unwrap(), ("localhost".into(), 9000));
        for bad in ["8765", "127.0.0.1", "127.0.0.1:99999", ":8765", "a b:1", "127.0.0.1:x"] {
            let e = parse_addr(bad).unwrap_err();
            assert!(e.0.contains("expected HOST:PORT"), "{bad}: {e}");
        }
    }
}
