//! The lab's devices from the command line: the simulators (`supple sim natnet-server`,
//! `supple sim netft`) and the tools that check a setup (`supple natnet listen|decode`,
//! `supple netft stream|bias`). Output is in the device's own units and axes: no
//! calibration applied.

use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use supple_netft::client::RdtClient;
use supple_netft::rdt::{Command as Rdt, CountsPerUnit};
use supple_optitrack::client::{parse_version, server_addr, ClientConfig, DataChannel, MotiveClient};
use supple_optitrack::frame::{parse_frame, FrameView, Layout};

/// A flag set by the first SIGINT or SIGTERM (the tools and simulators end cleanly on it).
fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGINT, SIGTERM};
        if let Ok(mut s) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) {
            let f = flag.clone();
            std::thread::spawn(move || {
                if s.forever().next().is_some() {
                    f.store(true, Ordering::SeqCst);
                }
            });
        }
    }
    flag
}

fn fail(e: impl std::fmt::Display, code: i32) -> i32 {
    eprintln!("error: {e}");
    code
}

/// A simulator's counts as its last line: `name value, …`.
fn summary(counts: &[(&str, u64)]) -> String {
    counts.iter().map(|(k, v)| format!("{} {v}", k.replace('_', " "))).collect::<Vec<_>>().join(", ")
}

/// Runs until the duration passes or a signal comes.
fn serve(duration: Option<f64>, stop: &AtomicBool) {
    let t0 = Instant::now();
    while !stop.load(Ordering::SeqCst) && duration.is_none_or(|d| t0.elapsed().as_secs_f64() < d) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `supple sim natnet-server`'s flags.
#[derive(clap::Args, Debug)]
pub(super) struct NatNetServerFlags {
    /// The command port's address.
    #[arg(long, default_value = "127.0.0.1:1510")]
    command: String,
    /// Frames to this multicast group and port ...
    #[arg(long, default_value = "239.255.42.99:1511", conflicts_with = "unicast")]
    multicast: String,
    /// ... out of this interface (127.0.0.1 keeps them on this machine) ...
    #[arg(long, default_value = "127.0.0.1")]
    interface: String,
    /// ... with this TTL (0: this host only).
    #[arg(long, default_value_t = 0)]
    ttl: u32,
    /// Frames to the clients that send keep-alives instead.
    #[arg(long)]
    unicast: bool,
    /// The NatNet version streamed: 3.0, 3.1, 4.0 or 4.1.
    #[arg(long, default_value = "4.1")]
    version: String,
    /// Frames a second.
    #[arg(long, default_value_t = 120.0)]
    rate: f64,
    /// A rigid body: NAME=ID (repeatable; default leg=1).
    #[arg(long = "body", value_name = "NAME=ID")]
    bodies: Vec<String>,
    /// Drive the bodies from a recording's PoseStamped topics (base frame) ...
    #[arg(long)]
    recording: Option<PathBuf>,
    /// ... one a body: NAME=/topic (repeatable).
    #[arg(long = "topic", value_name = "NAME=TOPIC", requires = "recording")]
    topics: Vec<String>,
    /// The calibration the recording's poses go out through (inverted): a file of
    /// `supple calibrate mocap`, `y-up` or `identity`.
    #[arg(long, default_value = "y-up")]
    calibration: String,
    /// Mid-exposure to transmission, s, as the frames report it.
    #[arg(long, default_value_t = 0.004)]
    latency: f64,
    /// Stop after this long, s (default: at Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
}

fn calibration(text: &str) -> Result<nalgebra::Isometry3<f64>, String> {
    use supple_optitrack::calibration::CalibrationParam as C;
    match text {
        "y-up" => C::YUpToZUp,
        "identity" => C::Identity,
        f => C::File(f.to_string()),
    }
    .isometry(|f| PathBuf::from(f))
}

fn pairs(list: &[String], what: &str) -> Result<Vec<(String, String)>, String> {
    list.iter()
        .map(|s| s.split_once('=').map(|(a, b)| (a.to_string(), b.to_string())).ok_or_else(|| format!("{what} {s:?}: expected NAME=VALUE")))
        .collect()
}

pub(super) fn cmd_sim_natnet(f: NatNetServerFlags) -> i32 {
    use supple_optitrack::server::{builtin_motion, Motion, Server};
    let run = || -> Result<(Server, Option<f64>), (String, i32)> {
        let invalid = |e: String| (e, EXIT_INVALID);
        let bodies: Vec<(String, i32)> = if f.bodies.is_empty() {
            vec![("leg".into(), 1)]
        } else {
            pairs(&f.bodies, "--body")
                .map_err(invalid)?
                .into_iter()
                .map(|(n, id)| id.parse::<i32>().map(|id| (n.clone(), id)).map_err(|_| format!("--body {n}={id}: the id is an integer")))
                .collect::<Result<_, _>>()
                .map_err(invalid)?
        };
        let data = if f.unicast {
            supple_optitrack::ServerDataParam::Unicast
        } else {
            supple_optitrack::ServerDataParam::Multicast { group: f.multicast.clone(), interface: f.interface.clone(), ttl: f.ttl }
        };
        let mut cfg = supple_optitrack::server_config(&f.command, &data, &f.version, bodies.clone()).map_err(invalid)?;
        cfg.rate_hz = f.rate;
        cfg.latency_s = f.latency;
        let motion = match &f.recording {
            None => Motion::Signal(Box::new(builtin_motion(bodies.len()))),
            Some(path) => {
                let to_mocap = calibration(&f.calibration).map_err(invalid)?.inverse();
                let topics = pairs(&f.topics, "--topic").map_err(invalid)?;
                let rec = supple_recording::read_recording(path).map_err(|e| (e.to_string(), EXIT_INVALID))?;
                let mut tracks = Vec::new();
                let t0 = rec.of_topic(0).next().map_or(0, |(t, _)| t);
                for (name, _) in &bodies {
                    let Some((_, topic)) = topics.iter().find(|(n, _)| n == name) else {
                        return Err((format!("body {name}: give its topic, --topic {name}=/some/pose"), EXIT_INVALID));
                    };
                    let i = rec.topic(topic).ok_or_else(|| (format!("{}: no topic {topic}", path.display()), EXIT_INVALID))?;
                    let mut track: Vec<(f64, supple_optitrack::server::MocapPose)> = Vec::new();
                    for (t, m) in rec.of_topic(i) {
                        let supple_msgs::Msg::PoseStamped(p) = m else {
                            return Err((format!("{}: {topic} is not PoseStamped", path.display()), EXIT_INVALID));
                        };
                        track.push(((t.saturating_sub(t0)) as f64 * 1e-9, supple_optitrack::to_mocap(&to_mocap, p)));
                    }
                    if track.is_empty() {
                        return Err((format!("{}: {topic} has no messages", path.display()), EXIT_INVALID));
                    }
                    tracks.push(track);
                }
                let span = tracks.iter().filter_map(|t| t.last().map(|l| l.0)).fold(0.0, f64::max).max(1e-3);
                // the recording again and again; a body is tracked while its topic has a
                // sample within 0.1 s
                Motion::Signal(Box::new(move |t| {
                    let tt = t % span;
                    tracks.iter().map(|tr| supple_recording::held_at(tr, tt).filter(|(ts, _)| tt - ts < 0.1).map(|x| x.1)).collect()
                }))
            }
        };
        let s = Server::start(cfg, motion).map_err(|e| (e, EXIT_FAILURE))?;
        Ok((s, f.duration))
    };
    match run() {
        Ok((mut s, duration)) => {
            println!(
                "a simulated Motive (NatNet {}) on {}, frames {} at {} Hz (Ctrl-C stops it)",
                f.version,
                s.local_addr(),
                if f.unicast { "by unicast".to_string() } else { format!("to {} out of {}", f.multicast, f.interface) },
                f.rate
            );
            let _ = std::io::stdout().flush();
            serve(duration, &stop_flag());
            s.stop();
            println!("{}", summary(&s.stats.counts()));
            EXIT_OK
        }
        Err((e, code)) => fail(e, code),
    }
}

/// `supple sim netft`'s flags.
#[derive(clap::Args, Debug)]
pub(super) struct NetFtSimFlags {
    /// The RDT port's address.
    #[arg(long, default_value = "127.0.0.1:49152")]
    listen: String,
    /// Serve netftapi2.xml over HTTP here (ip:port).
    #[arg(long)]
    page: Option<String>,
    /// Samples a second (1 to 7000).
    #[arg(long, default_value_t = 7000.0)]
    rate: f64,
    /// Counts per N.
    #[arg(long, default_value_t = 1e6)]
    counts_per_force: f64,
    /// Counts per N·m.
    #[arg(long, default_value_t = 1e6)]
    counts_per_torque: f64,
    /// Drive it from a recording's WrenchStamped topic ...
    #[arg(long)]
    recording: Option<PathBuf>,
    /// ... this one.
    #[arg(long, requires = "recording", default_value = "/lwr/wrench")]
    topic: String,
    /// Skip a sequence number every N records.
    #[arg(long)]
    gap_every: Option<u64>,
    /// An error status every N records.
    #[arg(long)]
    status_every: Option<u64>,
    /// Noise: N and N·m (one standard deviation), as F,T.
    #[arg(long, value_delimiter = ',', num_args = 2)]
    noise: Option<Vec<f64>>,
    /// Stop after this long, s (default: at Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
}

pub(super) fn cmd_sim_netft(f: NetFtSimFlags) -> i32 {
    use supple_netft::simulator::{builtin_signal, samples_from_recording, Drive, SimConfig, Simulator};
    let run = || -> Result<Simulator, (String, i32)> {
        let invalid = |e: String| (e, EXIT_INVALID);
        let addr = |s: &str| s.parse::<std::net::SocketAddr>().map_err(|_| (format!("{s:?}: expected ip:port"), EXIT_INVALID));
        let mut c = SimConfig::new(addr(&f.listen)?);
        c.page = f.page.as_deref().map(addr).transpose()?;
        c.rate_hz = f.rate;
        c.scale = CountsPerUnit::new(f.counts_per_force, f.counts_per_torque).map_err(invalid)?;
        c.gap_every = f.gap_every;
        c.status_every = f.status_every;
        if let Some(n) = &f.noise {
            c.noise = [n[0], n[1]];
        }
        c.check().map_err(invalid)?;
        let drive = match &f.recording {
            Some(p) => Drive::Samples(samples_from_recording(p, &f.topic).map_err(invalid)?),
            None => Drive::Signal(Box::new(builtin_signal)),
        };
        Simulator::start(c, drive).map_err(|e| (e, EXIT_FAILURE))
    };
    match run() {
        Ok(mut s) => {
            println!(
                "a simulated Net F/T on {} at {} Hz{} (Ctrl-C stops it)",
                s.local_addr(),
                f.rate,
                s.page_addr().map(|p| format!(", its page on http://{p}/netftapi2.xml")).unwrap_or_default()
            );
            let _ = std::io::stdout().flush();
            serve(f.duration, &stop_flag());
            s.stop();
            println!("{}", summary(&s.stats.counts()));
            EXIT_OK
        }
        Err((e, code)) => fail(e, code),
    }
}

/// One frame as `natnet listen` and `natnet decode` print it.
fn frame_json(f: &FrameView<'_>, clock_hz: Option<u64>, name_of: impl Fn(i32) -> Option<String>) -> serde_json::Value {
    let bodies: Vec<serde_json::Value> = f
        .bodies()
        .map(|b| {
            json!({
                "id": b.id,
                "name": name_of(b.id),
                "position": b.position,
                "orientation": b.orientation,
                "tracking_valid": b.tracking_valid(),
            })
        })
        .collect();
    json!({
        "frame": f.frame_number,
        "timestamp": f.timing.timestamp,
        "latency_s": clock_hz.map(|c| f.timing.latency_s(c)),
        "rigid_bodies": bodies,
    })
}

fn frame_text(f: &FrameView<'_>, clock_hz: Option<u64>, name_of: impl Fn(i32) -> Option<String>) -> String {
    let mut s = format!("frame {} at {:.4} s", f.frame_number, f.timing.timestamp);
    if let Some(c) = clock_hz {
        s += &format!(", latency {:.1} ms", f.timing.latency_s(c) * 1e3);
    }
    for b in f.bodies() {
        let (p, q) = (b.position, b.orientation);
        s += &format!(
            "\n  body {}{}: position [{:.4}, {:.4}, {:.4}] m, orientation [{:.4}, {:.4}, {:.4}, {:.4}]{}",
            b.id,
            name_of(b.id).map(|n| format!(" {n:?}")).unwrap_or_default(),
            p[0],
            p[1],
            p[2],
            q[0],
            q[1],
            q[2],
            q[3],
            if b.tracking_valid() { "" } else { ", not tracked" }
        );
    }
    s
}

/// `supple natnet listen`'s flags.
#[derive(clap::Args, Debug)]
pub(super) struct NatNetListenFlags {
    /// Motive's command port: host (port 1510) or host:port.
    #[arg(long, default_value = "127.0.0.1")]
    server: String,
    /// The local interface to bind and join the group on.
    #[arg(long, default_value = "0.0.0.0")]
    bind: String,
    /// Read frames from this multicast group:port (default: what the server says).
    #[arg(long, conflicts_with = "unicast")]
    multicast: Option<String>,
    /// Ask for unicast frames.
    #[arg(long)]
    unicast: bool,
    /// Read frames as this NatNet version, whatever the server says.
    #[arg(long)]
    version: Option<String>,
    /// Stop after this many frames.
    #[arg(long)]
    count: Option<u64>,
    /// Give up when the server has not answered within this long, s.
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
    /// One JSON object a frame.
    #[arg(long)]
    json: bool,
}

pub(super) fn cmd_natnet_listen(f: NatNetListenFlags) -> i32 {
    let cfg = || -> Result<ClientConfig, String> {
        Ok(ClientConfig {
            server: server_addr(&f.server)?,
            local: f.bind.parse().map_err(|_| format!("--bind {:?}: expected an IPv4 address", f.bind))?,
            data: match (&f.multicast, f.unicast) {
                (Some(g), _) => DataChannel::Multicast(g.parse().map_err(|_| format!("--multicast {g:?}: expected group:port"))?),
                (None, true) => DataChannel::Unicast,
                (None, false) => DataChannel::FromServer,
            },
            version: f.version.as_deref().map(parse_version).transpose()?,
        })
    };
    let cfg = match cfg() {
        Ok(c) => c,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let server = cfg.server;
    let mut c = match MotiveClient::open(cfg) {
        Ok(c) => c,
        Err(e) => return fail(e, EXIT_FAILURE),
    };
    c.keep_every_frame();
    let stop = stop_flag();
    let t0 = Instant::now();
    let mut printed = 0u64;
    let mut out = std::io::stdout().lock();
    while !stop.load(Ordering::SeqCst) && f.count.is_none_or(|n| printed < n) {
        c.poll();
        if let Some(e) = c.fatal.take() {
            return fail(e, EXIT_FAILURE);
        }
        if c.server_info().is_none() && t0.elapsed().as_secs_f64() > f.timeout {
            return fail(
                format!("no answer from Motive at {server} within {} s (is it streaming, and this port open?)", f.timeout),
                EXIT_FAILURE,
            );
        }
        let clock = c.server_info().map(|i| i.high_res_clock_frequency);
        while let Some(d) = c.next_datagram() {
            let Some(layout) = c.layout() else { continue };
            let Ok(frame) = parse_frame(&d, layout) else { continue };
            let name_of = |id| c.name_of(id).map(str::to_string);
            let line = if f.json { frame_json(&frame, clock, name_of).to_string() } else { frame_text(&frame, clock, name_of) };
            if writeln!(out, "{line}").is_err() {
                return EXIT_OK; // the reader went away (a pipe closed)
            }
            printed += 1;
            if f.count.is_some_and(|n| printed >= n) {
                break;
            }
        }
        let _ = out.flush();
        std::thread::sleep(Duration::from_millis(1));
    }
    c.disconnect();
    eprintln!("{printed} frames; {:?}", c.stats);
    EXIT_OK
}

/// `supple natnet decode`: datagrams saved one a file, in order (a server information
/// sets the version and clock, model definitions the names, frames are printed).
pub(super) fn cmd_natnet_decode(files: &[PathBuf], version: Option<&str>, json: bool) -> i32 {
    let mut v = match version.map(parse_version).transpose() {
        Ok(v) => v,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let mut clock = None;
    let mut names: Vec<(i32, String)> = Vec::new();
    let mut code = EXIT_OK;
    for path in files {
        let one = |v: &mut Option<natnet::Version>, clock: &mut Option<u64>, names: &mut Vec<(i32, String)>| -> Result<String, String> {
            // sized before it is read: a file longer than a datagram is not one
            let len = std::fs::metadata(path).map_err(|e| e.to_string())?.len();
            if len > supple_optitrack::client::MAX_DATAGRAM as u64 {
                return Err(format!("{len} bytes: longer than a UDP datagram ({} at most)", supple_optitrack::client::MAX_DATAGRAM));
            }
            let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
            let id =
                if bytes.len() >= 2 { u16::from_le_bytes([bytes[0], bytes[1]]) } else { return Err("shorter than a NatNet header".into()) };
            match id {
                natnet::NAT_SERVERINFO => {
                    let i = natnet::ServerInfo::parse(&bytes).map_err(|e| e.to_string())?;
                    if version.is_none() {
                        *v = Some(i.protocol_version);
                    }
                    *clock = Some(i.high_res_clock_frequency);
                    Ok(if json {
                        json!({"server_info": {"application": i.application_name, "natnet": format!("{}.{}", i.protocol_version.major, i.protocol_version.minor),
                            "clock_hz": i.high_res_clock_frequency, "data_port": i.connection.data_port, "multicast": i.connection.multicast,
                            "multicast_group": std::net::Ipv4Addr::from(i.connection.multicast_group).to_string()}})
                        .to_string()
                    } else {
                        format!(
                            "server information: {} streaming NatNet {}, clock {} Hz",
                            i.application_name, i.protocol_version, i.high_res_clock_frequency
                        )
                    })
                }
                natnet::NAT_MODELDEF => {
                    let ver = v.ok_or("model definitions before any server information: give --version")?;
                    let m = natnet::ModelDef::parse(&bytes, ver).map_err(|e| e.to_string())?;
                    names.clear();
                    for d in &m.datasets {
                        if let natnet::DataSet::RigidBody(b) = d {
                            names.push((b.id, b.name.clone()));
                        }
                    }
                    let list: Vec<serde_json::Value> = names.iter().map(|(i, n)| json!({"id": i, "name": n})).collect();
                    Ok(if json {
                        json!({"model_definitions": list}).to_string()
                    } else {
                        format!("model definitions: rigid bodies {names:?}")
                    })
                }
                natnet::NAT_FRAMEOFDATA => {
                    let ver = v.ok_or("a frame before any server information: give --version")?;
                    let layout = Layout::of(ver).ok_or_else(|| format!("NatNet {ver}: supple reads 3.0 to 4.1"))?;
                    let frame = parse_frame(&bytes, layout).map_err(|e| e.to_string())?;
                    let name_of = |id| names.iter().find(|(i, _)| *i == id).map(|(_, n)| n.clone());
                    Ok(if json { frame_json(&frame, *clock, name_of).to_string() } else { frame_text(&frame, *clock, name_of) })
                }
                other => Ok(if json {
                    json!({"message": other, "bytes": bytes.len()}).to_string()
                } else {
                    format!("message {other}, {} bytes", bytes.len())
                }),
            }
        };
        match one(&mut v, &mut clock, &mut names) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("error: {}: {e}", path.display());
                code = EXIT_INVALID;
            }
        }
    }
    code
}

/// `supple netft stream`'s flags.
#[derive(clap::Args, Debug)]
pub(super) struct NetFtStreamFlags {
    /// The sensor: host (port 49152) or host:port.
    #[arg(long)]
    sensor: String,
    /// Stop after this many records.
    #[arg(long)]
    count: Option<u64>,
    /// One JSON object a record.
    #[arg(long)]
    json: bool,
    /// Tare first (software bias).
    #[arg(long)]
    bias: bool,
    /// Counts per N (with --counts-per-torque; else read from the sensor's page).
    #[arg(long, requires = "counts_per_torque")]
    counts_per_force: Option<f64>,
    /// Counts per N·m.
    #[arg(long, requires = "counts_per_force")]
    counts_per_torque: Option<f64>,
    /// host:port of netftapi2.xml (default: the sensor's host, port 80).
    #[arg(long)]
    page: Option<String>,
    /// Give up when no record came within this long, s.
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
}

pub(super) fn cmd_netft_stream(f: NetFtStreamFlags) -> i32 {
    let mut c = match RdtClient::open(&f.sensor, None) {
        Ok(c) => c,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let scale = match (f.counts_per_force, f.counts_per_torque) {
        (Some(a), Some(b)) => CountsPerUnit::new(a, b),
        _ => supple_netft::calibration::fetch(&f.page.clone().unwrap_or_else(|| c.sensor().ip().to_string()), Duration::from_secs(2)),
    };
    let scale = match scale {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_FAILURE),
    };
    let count = f.count.and_then(|n| u32::try_from(n).ok()).unwrap_or(0);
    let start = if f.bias {
        c.send(Rdt::SetSoftwareBias, 0).and_then(|_| c.send(Rdt::StartRealTime, count))
    } else {
        c.send(Rdt::StartRealTime, count)
    };
    if let Err(e) = start {
        return fail(e, EXIT_FAILURE);
    }
    let stop = stop_flag();
    let mut out = std::io::stdout().lock();
    let mut printed = 0u64;
    let mut last = Instant::now();
    let mut seen = 0u64;
    let mut closed = false;
    while !stop.load(Ordering::SeqCst) && f.count.is_none_or(|n| printed < n) && !closed {
        c.wait(Duration::from_millis(50), |r| {
            if closed || f.count.is_some_and(|n| printed >= n) {
                return;
            }
            let v = r.scaled(&scale);
            let line = if f.json {
                json!({"rdt_sequence": r.rdt_sequence, "ft_sequence": r.ft_sequence, "status": r.status, "force": [v[0], v[1], v[2]], "torque": [v[3], v[4], v[5]]}).to_string()
            } else {
                format!("{:>10} {:>10} {:#010x}  F [{:9.4} {:9.4} {:9.4}] N  T [{:8.5} {:8.5} {:8.5}] N·m", r.rdt_sequence, r.ft_sequence, r.status, v[0], v[1], v[2], v[3], v[4], v[5])
            };
            closed = writeln!(out, "{line}").is_err();
            printed += 1;
        });
        if c.stats.records > seen {
            seen = c.stats.records;
            last = Instant::now();
        } else if last.elapsed().as_secs_f64() > f.timeout {
            let _ = c.send(Rdt::Stop, 0);
            let what = if seen == 0 { "no record".to_string() } else { format!("the stream stopped after {seen} records: none") };
            return fail(format!("{what} from the Net F/T at {} within {} s", c.sensor(), f.timeout), EXIT_FAILURE);
        }
    }
    let _ = out.flush();
    let _ = c.send(Rdt::Stop, 0);
    let s = c.stats;
    eprintln!("{} records, {} lost by sequence, {} with a status error, {} refused", s.records, s.lost, s.status_errors, s.malformed);
    EXIT_OK
}

/// `supple netft bias`: tare a sensor (its software bias) while anything streams from it.
pub(super) fn cmd_netft_bias(sensor: &str) -> i32 {
    match RdtClient::open(sensor, None).and_then(|mut c| c.send(Rdt::SetSoftwareBias, 0).map(|_| c.sensor())) {
        Ok(a) => {
            println!("software bias set on the Net F/T at {a}");
            EXIT_OK
        }
        Err(e) => fail(e, EXIT_FAILURE),
    }
}

/// `supple sim krc`'s flags.
#[derive(clap::Args, Debug)]
pub(super) struct KrcFlags {
    /// The KRC's own socket.
    #[arg(long, default_value = "127.0.0.1:49937")]
    bind: String,
    /// The remote side (the `fri` sink's listen address).
    #[arg(long, default_value = "127.0.0.1:49938")]
    remote: String,
    /// The FRI cycle, ms (1 to 100).
    #[arg(long, default_value_t = 1.0)]
    cycle_ms: f64,
    /// The arm's URDF.
    #[arg(long, default_value = "urdf/kuka_lwr4plus.urdf")]
    urdf: PathBuf,
    /// A payload's URDF at the tool (the table).
    #[arg(long)]
    payload: Option<PathBuf>,
    /// Stay in monitor mode (no friStart).
    #[arg(long)]
    no_start: bool,
    /// The wrench on the arm from a recording's WrenchStamped topic (base frame) ...
    #[arg(long)]
    recording: Option<PathBuf>,
    /// ... this one, replayed in time and again from the start.
    #[arg(long, requires = "recording", default_value = "/scene/partner")]
    topic: String,
    /// The wrench on the arm from a Zenoh key instead, live: a WrenchStamped in supple's
    /// wire format (CDR), base frame, such as a scene's `supple/<pipeline>/scene/partner` on
    /// another host or a script's; none for 0.5 s is no wrench.
    #[arg(long, conflicts_with = "recording", value_name = "KEY")]
    zenoh_key: Option<String>,
    #[command(flatten)]
    zenoh: super::args::ZenohFlags,
    /// The control strategy KRL set before friStart: the commands the KRC takes.
    #[arg(long, value_enum, default_value = "joint")]
    strategy: KrcStrategy,
    /// Leave command mode below this link quality: ok (98 answers of 100, the KRC's), or
    /// bad (90 of 100: a shared machine's stalls of a few milliseconds ridden out).
    #[arg(long, value_enum, default_value = "ok")]
    leave_below: KrcQuality,
    /// Run the cycle under SCHED_FIFO at this priority, 1 to 99, as a KRC's real-time
    /// controller runs (root, CAP_SYS_NICE or an rtprio limit).
    #[arg(long, value_name = "PRIORITY")]
    realtime: Option<u8>,
    /// Stop after this long, s (default: at Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
}

/// `supple sim krc --leave-below`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(super) enum KrcQuality {
    /// Ok: 98 answers of the last 100.
    Ok,
    /// Bad: 90 of 100.
    Bad,
}

/// `supple sim krc --strategy`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(super) enum KrcStrategy {
    /// Joint impedance (the paper's law goes through it).
    Joint,
    /// Cartesian impedance.
    Cartesian,
}

/// The latest wrench from a Zenoh key: decoded, refused when it does not decode or is not
/// finite (counted), and none once the key is silent.
struct ZenohWrench {
    _tap: supple_zenoh::tap::Tap,
    samples: std::sync::mpsc::Receiver<supple_zenoh::tap::TapSample>,
    latest: Option<(Instant, [f64; 6])>,
    taken: u64,
    refused: u64,
}

impl ZenohWrench {
    /// How long a wrench holds without a new sample, s.
    const SILENT_S: f64 = 0.5;

    fn open(key: &str, options: &supple_zenoh::ZenohOptions) -> Result<ZenohWrench, String> {
        let mut tap = supple_zenoh::tap::Tap::open(options)?;
        let samples = tap.subscribe(key)?;
        Ok(ZenohWrench { _tap: tap, samples, latest: None, taken: 0, refused: 0 })
    }

    /// The wrench now (force, torque), base frame.
    fn now(&mut self) -> [f64; 6] {
        while let Ok(s) = self.samples.try_recv() {
            match supple_msgs::MsgType::WrenchStamped.decode(&s.payload) {
                Ok(supple_msgs::Msg::WrenchStamped(w)) => {
                    let (f, t) = (&w.wrench.force, &w.wrench.torque);
                    let v = [f.x, f.y, f.z, t.x, t.y, t.z];
                    if v.iter().all(|x| x.is_finite()) {
                        self.latest = Some((s.arrived, v));
                        self.taken += 1;
                        continue;
                    }
                    if self.refused == 0 {
                        eprintln!("{}: a wrench with a NaN or an infinity: refused (and those after, counted)", s.key);
                    }
                }
                Ok(_) | Err(_) => {
                    if self.refused == 0 {
                        eprintln!(
                            "{}: {} bytes that are no WrenchStamped (CDR): refused (and those after, counted)",
                            s.key,
                            s.payload.len()
                        );
                    }
                }
            }
            self.refused += 1;
        }
        match self.latest {
            Some((at, w)) if at.elapsed().as_secs_f64() < Self::SILENT_S => w,
            _ => [0.0; 6],
        }
    }
}

pub(super) fn cmd_sim_krc(f: KrcFlags) -> i32 {
    use supple_fri::krc::{Krc, KrcConfig};
    use supple_fri::packet::State;
    let addr = |s: &str| s.parse::<std::net::SocketAddr>().map_err(|_| format!("{s:?}: expected ip:port"));
    let (bind, remote) = match (addr(&f.bind), addr(&f.remote)) {
        (Ok(b), Ok(r)) => (b, r),
        (Err(e), _) | (_, Err(e)) => return fail(e, EXIT_INVALID),
    };
    let wrenches = match &f.recording {
        Some(p) => match supple_netft::simulator::samples_from_recording(p, &f.topic) {
            Ok(s) => Some(s),
            Err(e) => return fail(e, EXIT_INVALID),
        },
        None => None,
    };
    let mut live = match &f.zenoh_key {
        Some(key) => match ZenohWrench::open(key, &f.zenoh.options_for(None, 5.0, true)) {
            Ok(z) => Some(z),
            Err(e) => return fail(e, EXIT_FAILURE),
        },
        None => None,
    };
    let mut cfg = KrcConfig::new(bind, remote, f.urdf.clone());
    cfg.payload = f.payload.clone();
    cfg.cycle_s = f.cycle_ms / 1000.0;
    cfg.start = !f.no_start;
    cfg.realtime_priority = f.realtime;
    cfg.leave_below = match f.leave_below {
        KrcQuality::Ok => supple_fri::packet::Quality::Ok,
        KrcQuality::Bad => supple_fri::packet::Quality::Bad,
    };
    cfg.strategy = match f.strategy {
        KrcStrategy::Joint => supple_fri::packet::Strategy::JointImpedance,
        KrcStrategy::Cartesian => supple_fri::packet::Strategy::CartesianImpedance,
    };
    let mut krc = match Krc::start(cfg) {
        Ok(k) => k,
        Err(e) => return fail(e, EXIT_FAILURE),
    };
    println!(
        "a simulated KRC on {}, a {} ms cycle, measurements to {} (type start or stop and Enter for friStart and friStop; Ctrl-C ends it)",
        krc.local_addr(),
        f.cycle_ms,
        remote
    );
    let _ = std::io::stdout().flush();
    // friStart and friStop from the terminal, as the KRL program would call them
    let (tx, commands) = std::sync::mpsc::channel::<bool>();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::stdin().lock().lines().map_while(Result::ok) {
            let start = match line.trim() {
                "start" | "friStart" => true,
                "stop" | "friStop" => false,
                "" => continue,
                other => {
                    eprintln!("{other:?}: type start or stop");
                    continue;
                }
            };
            if tx.send(start).is_err() {
                break;
            }
        }
    });
    let stop = stop_flag();
    let t0 = Instant::now();
    let mut state = krc.stats.state();
    let at = |krc: &Krc| {
        let x = krc.arm().tool;
        format!("tool at [{:.5}, {:.5}, {:.5}] m", x[0], x[1], x[2])
    };
    while !stop.load(Ordering::SeqCst) && f.duration.is_none_or(|d| t0.elapsed().as_secs_f64() < d) {
        if let Some(w) = &wrenches {
            krc.set_external(supple_recording::looped_at(w, t0.elapsed().as_secs_f64()).map_or([0.0; 6], |x| x.1));
        }
        if let Some(z) = live.as_mut() {
            krc.set_external(z.now());
        }
        while let Ok(start) = commands.try_recv() {
            krc.set_start(start);
            println!("{:.3} s: {}", t0.elapsed().as_secs_f64(), if start { "friStart" } else { "friStop" });
            let _ = std::io::stdout().flush();
        }
        let now = krc.stats.state();
        if now != state {
            let q = krc.stats.quality.load(Ordering::Relaxed);
            match now {
                State::Command => println!("{:.3} s: command mode; {}", t0.elapsed().as_secs_f64(), at(&krc)),
                _ => println!("{:.3} s: monitor mode (quality {q} of 3), the arm held; {}", t0.elapsed().as_secs_f64(), at(&krc)),
            }
            let _ = std::io::stdout().flush();
            state = now;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    println!("{:.3} s: stopped; {}", t0.elapsed().as_secs_f64(), at(&krc));
    if let Some(z) = &live {
        println!("wrenches from Zenoh: {} taken, {} refused", z.taken, z.refused);
    }
    krc.stop();
    println!("{}", summary(&krc.stats.counts()));
    EXIT_OK
}
