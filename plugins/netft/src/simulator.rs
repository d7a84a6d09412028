//! A Net F/T on the wire: answers RDT requests on a UDP port as the sensor does (start,
//! stop, software bias, latch reset, a sample count), streams records at its rate with
//! the RDT and F/T sequence numbers and status word, serves `netftapi2.xml` over HTTP,
//! and can inject sequence gaps and status bits. What it measures comes from a pipeline
//! (the `netft-sim` node), a recording, or a built-in signal.

use crate::calibration::page_for;
use crate::rdt::{self, Command, CountsPerUnit, Record, Request, MAX_RECORDS, RECORD_LEN, STATUS_ERROR};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How the simulated sensor behaves.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// The RDT port's address.
    pub listen: SocketAddr,
    /// Where `netftapi2.xml` is served (HTTP), if anywhere.
    pub page: Option<SocketAddr>,
    /// Internal samples a second (the Net F/T's 7000 at most; more is refused).
    pub rate_hz: f64,
    /// Counts per unit.
    pub scale: CountsPerUnit,
    /// Records per datagram in buffered mode.
    pub buffer: usize,
    /// Skip one RDT sequence number (a lost datagram) every N records sent.
    pub gap_every: Option<u64>,
    /// Set `status_bits` (and the error summary bit) on every Nth record.
    pub status_every: Option<u64>,
    /// The status bits injected.
    pub status_bits: u32,
    /// The sensor's own zero offset (N, N·m): what a tare removes.
    pub offset: [f64; 6],
    /// Gaussian noise on each axis (N, N·m), one standard deviation.
    pub noise: [f64; 2],
    /// Seed of the noise.
    pub seed: u64,
}

impl SimConfig {
    /// Defaults of a Mini45 behind a Net F/T box: 7 kHz, 1,000,000 counts per unit.
    pub fn new(listen: SocketAddr) -> SimConfig {
        SimConfig {
            listen,
            page: None,
            rate_hz: 7000.0,
            scale: CountsPerUnit { force: 1e6, torque: 1e6 },
            buffer: 10,
            gap_every: None,
            status_every: None,
            status_bits: 0x0001_0000,
            offset: [0.0; 6],
            noise: [0.0; 2],
            seed: 0,
        }
    }
    /// Refuses a configuration the sensor could not have, saying which value.
    pub fn check(&self) -> Result<(), String> {
        if !(self.rate_hz >= 1.0 && self.rate_hz <= 7000.0) {
            return Err(format!("rate_hz {}: the Net F/T samples at 1 to 7000 Hz", self.rate_hz));
        }
        if !(1..=MAX_RECORDS).contains(&self.buffer) {
            return Err(format!("buffer {}: expected 1 to {MAX_RECORDS} records", self.buffer));
        }
        if self.gap_every == Some(0) || self.status_every == Some(0) {
            return Err("gap_every and status_every count records: expected ≥ 1".into());
        }
        if !self.offset.iter().chain(&self.noise).all(|v| v.is_finite()) || self.noise.iter().any(|&n| n < 0.0) {
            return Err("offset and noise must be finite, noise ≥ 0".into());
        }
        Ok(())
    }
}

/// What the sensor reads, as a function of time since the simulator started.
pub enum Drive {
    /// The latest value handed in with [`Simulator::set`] (a pipeline's node).
    Shared,
    /// A function of time (s) to force and torque.
    Signal(Box<dyn Fn(f64) -> [f64; 6] + Send>),
    /// Samples (s since the start, value), held between them, repeated from the start
    /// at the end.
    Samples(Vec<(f64, [f64; 6])>),
}

/// The built-in signal: a slow push along z (10 N, 0.5 Hz) with a twist about z, the
/// other axes small, so every axis is seen to move.
pub fn builtin_signal(t: f64) -> [f64; 6] {
    let w = std::f64::consts::TAU * 0.5 * t;
    [0.5 * w.cos(), 0.3 * (2.0 * w).sin(), 10.0 * w.sin(), 0.01 * w.sin(), -0.01 * w.cos(), 0.2 * w.cos()]
}

/// The wrenches of one topic of a recording (WrenchStamped), as samples for [`Drive`].
pub fn samples_from_recording(path: &std::path::Path, topic: &str) -> Result<Vec<(f64, [f64; 6])>, String> {
    let rec = supple_recording::read_recording(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let i = rec.topic(topic).ok_or_else(|| format!("{}: no topic {topic:?}", path.display()))?;
    let mut out = Vec::new();
    let mut t0 = None;
    for (t_ns, m) in rec.of_topic(i) {
        let Some(w) = <supple_msgs::WrenchStamped as supple_msgs::Message>::from_msg(m) else {
            return Err(format!("{}: topic {topic:?} is not WrenchStamped", path.display()));
        };
        let t0 = *t0.get_or_insert(t_ns);
        let (f, q) = (&w.wrench.force, &w.wrench.torque);
        out.push(((t_ns - t0) as f64 * 1e-9, [f.x, f.y, f.z, q.x, q.y, q.z]));
    }
    if out.is_empty() {
        return Err(format!("{}: topic {topic:?} has no messages", path.display()));
    }
    Ok(out)
}

/// What the simulator did, counted.
#[derive(Debug, Default)]
pub struct SimStats {
    /// Requests taken.
    pub requests: AtomicU64,
    /// Datagrams that were not requests: dropped.
    pub refused: AtomicU64,
    /// Datagrams of records sent.
    pub datagrams: AtomicU64,
    /// Records sent.
    pub records: AtomicU64,
    /// Sequence numbers skipped on purpose.
    pub gaps: AtomicU64,
    /// Software biases taken.
    pub biases: AtomicU64,
}

impl supple_plugin_api::Counts for SimStats {
    fn counts(&self) -> Vec<(&'static str, u64)> {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        vec![
            ("records_sent", l(&self.records)),
            ("datagrams_sent", l(&self.datagrams)),
            ("requests", l(&self.requests)),
            ("biases", l(&self.biases)),
            ("gaps_injected", l(&self.gaps)),
            ("refused", l(&self.refused)),
        ]
    }
}

/// A running simulated sensor; stopped when dropped.
pub struct Simulator {
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<[f64; 6]>>,
    threads: Vec<JoinHandle<()>>,
    addr: SocketAddr,
    page: Option<SocketAddr>,
    /// Its counts.
    pub stats: Arc<SimStats>,
}

impl Simulator {
    /// Binds the sockets (an error names the address) and starts streaming on request.
    pub fn start(cfg: SimConfig, drive: Drive) -> Result<Simulator, String> {
        cfg.check()?;
        let socket = UdpSocket::bind(cfg.listen).map_err(|e| format!("the simulated Net F/T on {}: {e}", cfg.listen))?;
        let addr = socket.local_addr().map_err(|e| e.to_string())?;
        socket.set_read_timeout(Some(Duration::from_millis(1))).map_err(|e| e.to_string())?;
        let stop = Arc::new(AtomicBool::new(false));
        let shared = Arc::new(Mutex::new([0.0; 6]));
        let stats = Arc::new(SimStats::default());
        let mut threads = Vec::new();
        let mut page = None;
        if let Some(p) = cfg.page {
            let listener = TcpListener::bind(p).map_err(|e| format!("the simulated Net F/T's page on {p}: {e}"))?;
            page = Some(listener.local_addr().map_err(|e| e.to_string())?);
            let (stop, text) = (stop.clone(), page_for(&cfg.scale));
            threads.push(
                std::thread::Builder::new()
                    .name("netft-page".into())
                    .spawn(move || serve_page(listener, text, stop))
                    .map_err(|e| e.to_string())?,
            );
        }
        let (st, sh, ss) = (stop.clone(), shared.clone(), stats.clone());
        threads.push(
            std::thread::Builder::new()
                .name("netft-sim".into())
                .spawn(move || Sensor::new(cfg, drive, sh, ss).run(socket, st))
                .map_err(|e| e.to_string())?,
        );
        Ok(Simulator { stop, shared, threads, addr, page, stats })
    }
    /// The RDT port's address (the port the OS chose, for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
    /// The page's address, if served.
    pub fn page_addr(&self) -> Option<SocketAddr> {
        self.page
    }
    /// What the sensor measures now (for [`Drive::Shared`]).
    pub fn set(&self, wrench: [f64; 6]) {
        if let Ok(mut w) = self.shared.lock() {
            *w = wrench;
        }
    }
    /// Stops the threads and waits for them.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for Simulator {
    fn drop(&mut self) {
        self.stop();
    }
}

struct Sensor {
    cfg: SimConfig,
    drive: Drive,
    shared: Arc<Mutex<[f64; 6]>>,
    stats: Arc<SimStats>,
    t0: Instant,
    /// The streaming client, its mode and records left (0 = until stopped).
    client: Option<(SocketAddr, Command, u32)>,
    rdt_sequence: u32,
    /// The next internal sample to send, by index since t0.
    next_sample: u64,
    bias: [i32; 6],
    sent: u64,
    noise: Option<(Normal<f64>, Normal<f64>)>,
    rng: rand_pcg::Pcg64Mcg,
    batch: Vec<u8>,
}

impl Sensor {
    fn new(cfg: SimConfig, drive: Drive, shared: Arc<Mutex<[f64; 6]>>, stats: Arc<SimStats>) -> Sensor {
        let noise = (cfg.noise != [0.0; 2])
            .then(|| (Normal::new(0.0, cfg.noise[0]).ok(), Normal::new(0.0, cfg.noise[1]).ok()))
            .and_then(|(a, b)| Some((a?, b?)));
        let rng = rand_pcg::Pcg64Mcg::seed_from_u64(cfg.seed);
        Sensor {
            cfg,
            drive,
            shared,
            stats,
            t0: Instant::now(),
            client: None,
            rdt_sequence: 0,
            next_sample: 0,
            bias: [0; 6],
            sent: 0,
            noise,
            rng,
            batch: Vec::with_capacity(RECORD_LEN * MAX_RECORDS),
        }
    }

    /// The raw counts at internal sample `k` (offset and noise in, bias not).
    fn raw(&mut self, k: u64) -> [i32; 6] {
        let t = k as f64 / self.cfg.rate_hz;
        let v = match &self.drive {
            Drive::Shared => self.shared.lock().map(|w| *w).unwrap_or([0.0; 6]),
            Drive::Signal(f) => f(t),
            // no samples: the sensor reads nothing
            Drive::Samples(s) => supple_recording::looped_at(s, t).map_or([0.0; 6], |x| x.1),
        };
        let mut c = [0i32; 6];
        for (i, ci) in c.iter_mut().enumerate() {
            let n = match &self.noise {
                Some((nf, nt)) => {
                    if i < 3 {
                        nf.sample(&mut self.rng)
                    } else {
                        nt.sample(&mut self.rng)
                    }
                }
                None => 0.0,
            };
            let per = if i < 3 { self.cfg.scale.force } else { self.cfg.scale.torque };
            // a reading past the counts' range saturates, as the sensor's does
            *ci = ((v[i] + self.cfg.offset[i] + n) * per).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
        }
        c
    }

    fn run(mut self, socket: UdpSocket, stop: Arc<AtomicBool>) {
        let mut buf = [0u8; 2048];
        // idle: wait for a request (the timeout lets the stop flag be seen); streaming:
        // take what is queued without waiting, between the samples
        let _ = socket.set_read_timeout(Some(Duration::from_millis(5)));
        let mut nonblocking = false;
        while !stop.load(Ordering::Relaxed) {
            if self.client.is_some() != nonblocking {
                nonblocking = !nonblocking;
                let _ = socket.set_nonblocking(nonblocking);
            }
            for _ in 0..64 {
                match socket.recv_from(&mut buf) {
                    Ok((n, from)) => self.request(&buf[..n], from),
                    Err(_) => break,
                }
                if !nonblocking {
                    break;
                }
            }
            if self.client.is_some() {
                self.stream(&socket);
                // the next sample's time, at most 1 ms on (loopback takes bursts well; a
                // real sensor sends each on its own)
                let due = self.t0 + Duration::from_secs_f64(self.next_sample as f64 / self.cfg.rate_hz);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep((due - now).min(Duration::from_millis(1)));
                }
            }
        }
    }

    fn request(&mut self, bytes: &[u8], from: SocketAddr) {
        let Ok(Request { command, sample_count }) = Request::decode(bytes) else {
            self.stats.refused.fetch_add(1, Ordering::Relaxed);
            return;
        };
        self.stats.requests.fetch_add(1, Ordering::Relaxed);
        match command {
            Command::Stop => self.client = None,
            Command::StartRealTime | Command::StartBuffered => {
                self.client = Some((from, command, sample_count));
                // a new stream counts its records from 1; samples go on from now
                self.rdt_sequence = 0;
                self.next_sample = (self.t0.elapsed().as_secs_f64() * self.cfg.rate_hz) as u64;
                self.batch.clear();
            }
            Command::SetSoftwareBias => {
                let k = (self.t0.elapsed().as_secs_f64() * self.cfg.rate_hz) as u64;
                self.bias = self.raw(k);
                self.stats.biases.fetch_add(1, Ordering::Relaxed);
            }
            Command::ResetThresholdLatch => {}
        }
    }

    fn stream(&mut self, socket: &UdpSocket) {
        let Some((to, mode, left)) = self.client else { return };
        let now = (self.t0.elapsed().as_secs_f64() * self.cfg.rate_hz) as u64;
        // after a stall the sensor does not send what it missed: at most 0.1 s is caught up
        let behind = (self.cfg.rate_hz * 0.1) as u64;
        if now > self.next_sample + behind {
            self.next_sample = now - behind;
        }
        let per_datagram = if mode == Command::StartBuffered { self.cfg.buffer } else { 1 };
        let mut left = left;
        while self.next_sample <= now {
            let k = self.next_sample;
            self.next_sample += 1;
            let raw = self.raw(k);
            let mut counts = [0i32; 6];
            for i in 0..6 {
                counts[i] = raw[i].saturating_sub(self.bias[i]);
            }
            self.sent += 1;
            self.rdt_sequence = self.rdt_sequence.wrapping_add(1);
            if self.cfg.gap_every.is_some_and(|g| self.sent.is_multiple_of(g)) {
                // this record is "lost": its number is skipped
                self.rdt_sequence = self.rdt_sequence.wrapping_add(1);
                self.stats.gaps.fetch_add(1, Ordering::Relaxed);
            }
            let status =
                if self.cfg.status_every.is_some_and(|s| self.sent.is_multiple_of(s)) { STATUS_ERROR | self.cfg.status_bits } else { 0 };
            let r = Record { rdt_sequence: self.rdt_sequence, ft_sequence: k as u32, status, counts };
            self.batch.extend_from_slice(&r.encode());
            self.stats.records.fetch_add(1, Ordering::Relaxed);
            let last = left == 1;
            if self.batch.len() >= per_datagram * RECORD_LEN || last {
                debug_assert!(rdt::records(&self.batch).is_ok());
                let _ = socket.send_to(&self.batch, to);
                self.batch.clear();
                self.stats.datagrams.fetch_add(1, Ordering::Relaxed);
            }
            if left > 0 {
                left -= 1;
                if left == 0 {
                    self.client = None;
                    return;
                }
            }
        }
        if let Some(c) = self.client.as_mut() {
            c.2 = left;
        }
    }
}

/// A request's head, read to its blank line (at most 4 KiB, within the socket's timeout):
/// closing with part of a request unread would reset the connection under the answer.
fn read_request(s: &mut std::net::TcpStream) -> Vec<u8> {
    let mut req = Vec::with_capacity(256);
    let mut buf = [0u8; 1024];
    while req.len() < 4096 && !req.windows(4).any(|w| w == b"\r\n\r\n") {
        match s.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => req.extend_from_slice(&buf[..n]),
        }
    }
    req
}

/// Serves the configuration page until stopped: one request a connection, HTTP/1.0.
fn serve_page(listener: TcpListener, page: String, stop: Arc<AtomicBool>) {
    let _ = listener.set_nonblocking(true);
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((mut s, _)) => {
                let _ = s.set_nonblocking(false);
                let _ = s.set_read_timeout(Some(Duration::from_secs(1)));
                let req = read_request(&mut s);
                let line = String::from_utf8_lossy(&req);
                let answer = if line.starts_with("GET /netftapi2.xml ") {
                    format!("HTTP/1.0 200 OK\r\nContent-Type: text/xml\r\nContent-Length: {}\r\n\r\n{page}", page.len())
                } else {
                    "HTTP/1.0 404 Not Found\r\nContent-Length: 0\r\n\r\n".to_string()
                };
                let _ = s.write_all(answer.as_bytes());
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}
