//! `supple sim natnet-server`, `supple natnet listen` and `supple natnet decode`.

use super::{fail, serve, stop_flag, summary};
use crate::commands::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use supple_optitrack::client::{parse_version, server_addr, ClientConfig, DataChannel, MotiveClient};
use supple_optitrack::frame::{parse_frame, FrameView};
use supple_plugin_api::Counts;

/// `supple sim natnet-server`'s flags.
#[derive(clap::Args, Debug)]
pub(crate) struct NatNetServerFlags {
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

pub(crate) fn cmd_sim_natnet(f: NatNetServerFlags) -> i32 {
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
pub(crate) struct NatNetListenFlags {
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

pub(crate) fn cmd_natnet_listen(f: NatNetListenFlags) -> i32 {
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
pub(crate) fn cmd_natnet_decode(files: &[PathBuf], version: Option<&str>, json: bool) -> i32 {
    use supple_optitrack::datagram::{Datagram, DatagramReader};
    let mut reader = match version.map(parse_version).transpose() {
        Ok(v) => DatagramReader::new(v),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let mut code = EXIT_OK;
    for path in files {
        let one = |reader: &mut DatagramReader| -> Result<String, String> {
            // sized before it is read: a file longer than a datagram is not one
            let len = std::fs::metadata(path).map_err(|e| e.to_string())?.len();
            if len > supple_optitrack::client::MAX_DATAGRAM as u64 {
                return Err(format!("{len} bytes: longer than a UDP datagram ({} at most)", supple_optitrack::client::MAX_DATAGRAM));
            }
            let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
            Ok(match reader.read(&bytes)? {
                Datagram::ServerInfo(i) if json => json!({"server_info": {"application": i.application_name,
                    "natnet": format!("{}.{}", i.protocol_version.major, i.protocol_version.minor),
                    "clock_hz": i.high_res_clock_frequency, "data_port": i.connection.data_port, "multicast": i.connection.multicast,
                    "multicast_group": std::net::Ipv4Addr::from(i.connection.multicast_group).to_string()}})
                .to_string(),
                Datagram::ServerInfo(i) => format!(
                    "server information: {} streaming NatNet {}, clock {} Hz",
                    i.application_name, i.protocol_version, i.high_res_clock_frequency
                ),
                Datagram::ModelDefinitions(_) if json => {
                    let list: Vec<serde_json::Value> = reader.names().iter().map(|(i, n)| json!({"id": i, "name": n})).collect();
                    json!({"model_definitions": list}).to_string()
                }
                Datagram::ModelDefinitions(_) => format!("model definitions: rigid bodies {:?}", reader.names()),
                Datagram::Frame(frame) => {
                    let name_of = |id| reader.name_of(id).map(str::to_owned);
                    if json {
                        frame_json(&frame, reader.clock_hz(), name_of).to_string()
                    } else {
                        frame_text(&frame, reader.clock_hz(), name_of)
                    }
                }
                Datagram::Other { id, bytes } if json => json!({"message": id, "bytes": bytes}).to_string(),
                Datagram::Other { id, bytes } => format!("message {id}, {bytes} bytes"),
            })
        };
        match one(&mut reader) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("error: {}: {e}", path.display());
                code = EXIT_INVALID;
            }
        }
    }
    code
}
