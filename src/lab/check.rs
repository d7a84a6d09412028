//! `supple lab check`: each device of a lab file reached and judged in a few seconds, one
//! verdict a device with its figures and, when wrong, what to do. Every wait is bounded;
//! every socket is closed before it returns (the session's pipeline binds the same ports).

use super::file::{Devices, KrcDevice, Lab, MotiveDevice, NetFtDevice};
use serde_json::{json, Value};
use std::net::UdpSocket;
use std::path::Path;
use std::time::{Duration, Instant};

/// How a device stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// As the session needs it.
    Ok,
    /// Usable, but worth a look.
    Warn,
    /// Not usable: the session would not start.
    Fail,
}

/// One device's verdict.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Verdict {
    /// `krc`, `motive`, `netft`, `calibration`, `clocks`, `disk`.
    pub device: &'static str,
    /// How it stands.
    pub level: Level,
    /// What was seen, in a line.
    pub summary: String,
    /// What to do, when it is not well.
    pub fix: Option<String>,
    /// The figures behind it.
    pub figures: Value,
}

impl Verdict {
    fn new(device: &'static str, level: Level, summary: String, fix: Option<String>, figures: Value) -> Verdict {
        Verdict { device, level, summary, fix, figures }
    }
}

/// How long each device is watched.
#[derive(Clone, Copy, Debug)]
pub struct Durations {
    /// The KRC's measurements, answered with a hold.
    pub krc: Duration,
    /// Motive's frames.
    pub motive: Duration,
    /// The Net F/T's records.
    pub netft: Duration,
}

impl Default for Durations {
    fn default() -> Self {
        Durations { krc: Duration::from_millis(1500), motive: Duration::from_millis(1500), netft: Duration::from_millis(1000) }
    }
}

/// Checks every device of `devices`, the lab's calibration, the clocks and the free disk
/// under `out` (the KRC, Motive and the Net F/T at once, each on its own thread).
pub fn check(lab: &Lab, devices: &Devices, out: &Path, d: Durations) -> Vec<Verdict> {
    let weight = lab.payload.0 * 9.81;
    let (krc, motive, netft) = std::thread::scope(|s| {
        let k = s.spawn(|| krc(&devices.krc, d.krc));
        let m = s.spawn(|| motive(&devices.motive, d.motive));
        let n = s.spawn(|| netft(&devices.netft, weight, d.netft));
        let lost = |device| Verdict::new(device, Level::Fail, "its check ended in a panic".into(), None, Value::Null);
        (k.join().unwrap_or_else(|_| lost("krc")), m.join().unwrap_or_else(|_| lost("motive")), n.join().unwrap_or_else(|_| lost("netft")))
    });
    vec![krc, motive, netft, calibration(&lab.calibration), clocks(), disk(out, lab.free_disk_mb)]
}

fn fail(device: &'static str, summary: String, fix: &str) -> Verdict {
    Verdict::new(device, Level::Fail, summary, Some(fix.to_string()), Value::Null)
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The KRC: measurements on the lab's address, each answered at once with a hold (the
/// joints where they are measured, the KRC's own hold stiffness), so that the KRC sees a
/// perfect link; their period, the link's quality, the mode, the strategy KRL set.
pub fn krc(k: &KrcDevice, watch: Duration) -> Verdict {
    use supple_fri::packet::{Command, Measurement, State, Strategy};
    let socket = match UdpSocket::bind(k.listen) {
        Ok(s) => s,
        Err(e) => return fail(
            "krc",
            format!("cannot listen on {}: {e}", k.listen),
            "stop what holds the port (a pipeline with the fri sink?), or give this machine's address on the KRC's network as krc.listen",
        ),
    };
    let _ = socket.set_read_timeout(Some(Duration::from_millis(50)));
    let (mut buf, mut out) = ([0u8; 2048], [0u8; supple_fri::packet::COMMAND_LEN]);
    let (mut n, mut refused, mut counter) = (0u64, 0u64, 0u16);
    let (mut periods, mut last_at, mut last, mut from) = (vec![], None::<Instant>, None::<Measurement>, None);
    let mut command_cycles = 0u64;
    let t0 = Instant::now();
    while t0.elapsed() < watch {
        let Ok((len, peer)) = socket.recv_from(&mut buf) else { continue };
        let m = match Measurement::decode(&buf[..len]) {
            Ok(m) if from.is_none_or(|f| f == peer) => m,
            _ => {
                refused += 1;
                continue;
            }
        };
        from = Some(peer);
        let now = Instant::now();
        if let Some(a) = last_at {
            periods.push((now - a).as_secs_f64() * 1e3);
        }
        last_at = Some(now);
        n += 1;
        command_cycles += u64::from(m.interface.state == State::Command);
        let mut c = Command::default();
        c.answering(&m, &mut counter);
        let strategy = Strategy::from_wire(m.robot.control).unwrap_or(Strategy::JointImpedance);
        c.hold(strategy, Some(m.msr_jnt_pos), Some(m.msr_cart_pos), [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0]);
        c.encode(&mut out);
        let _ = socket.send_to(&out, peer);
        last = Some(m);
    }
    drop(socket);
    let Some(m) = last else {
        return fail(
            "krc",
            format!("no measurement from the KRC on {} within {:.1} s", k.listen, watch.as_secs_f64()),
            "start the KRL program (friOpen), and check that the KRC's FRI configuration (the remote address in its init file) names this address and that no firewall drops UDP there",
        );
    };
    let period = median(&mut periods);
    let max = periods.iter().copied().fold(0.0, f64::max);
    let strategy =
        Strategy::from_wire(m.robot.control).map(|s| format!("{s:?}")).unwrap_or_else(|| format!("unknown ({})", m.robot.control));
    let figures = json!({
        "measurements": n, "from": from.map(|f| f.to_string()), "period_ms_p50": period, "period_ms_max": max,
        "desired_cycle_ms": m.interface.desired_msr_sample_time as f64 * 1e3, "quality": format!("{:?}", m.interface.quality),
        "state": format!("{:?}", m.interface.state), "strategy": strategy, "refused": refused, "command_cycles": command_cycles,
    });
    let said = format!(
        "{n} measurements from {}, period {period:.2} ms (max {max:.1}), quality {:?}, {:?} mode, strategy {strategy}",
        from.map_or("?".into(), |f| f.to_string()),
        m.interface.quality,
        m.interface.state
    );
    let (level, fix) = if (period - k.cycle_ms).abs() > 0.1 * k.cycle_ms {
        (Level::Fail, Some(format!("the lab expects a {} ms cycle: set it in friOpen, or krc.cycle_ms in the lab file", k.cycle_ms)))
    } else if strategy != k.strategy {
        (
            Level::Fail,
            Some(format!(
                "the lab expects {}: set the strategy in the KRL program before friStart (joint impedance 10, Cartesian 20)",
                k.strategy
            )),
        )
    } else if m.interface.state != State::Command {
        let q = m.interface.quality;
        if q == supple_fri::packet::Quality::Perfect {
            (Level::Fail, Some("the link is perfect but the KRC stays in monitor mode: call friStart in the KRL program".into()))
        } else {
            (
                Level::Fail,
                Some(format!(
                    "the link's quality is {q:?}: answers arrive late or not at all; a direct cable, and no other load on this machine"
                )),
            )
        }
    } else {
        (Level::Ok, None)
    };
    Verdict::new("krc", level, said, fix, figures)
}

/// Motive: its server information (the NatNet version), its model definitions holding
/// every body the lab names, each tracked in the frames, and the frame rate.
pub fn motive(m: &MotiveDevice, watch: Duration) -> Verdict {
    use supple_optitrack::client::{server_addr, ClientConfig, DataChannel, MotiveClient};
    let server = match server_addr(&m.server) {
        Ok(s) => s,
        Err(e) => return fail("motive", e, "give Motive's address as motive.server (host or host:port)"),
    };
    let data = m.multicast.map_or(DataChannel::FromServer, DataChannel::Multicast);
    let mut c = match MotiveClient::open(ClientConfig { server, local: m.local, data, version: None }) {
        Ok(c) => c,
        Err(e) => return fail("motive", e, "give this machine's address on Motive's network as motive.local"),
    };
    let t0 = Instant::now();
    let (mut frames, mut first_frame) = (0u64, None::<Instant>);
    let mut tracked = vec![0u64; m.bodies.len()];
    while t0.elapsed() < watch {
        let got = c.poll() as u64;
        if got > 0 && first_frame.is_none() {
            first_frame = Some(Instant::now());
        }
        frames += got;
        if let Some(f) = c.take_frame() {
            let ids: Vec<(i32, bool)> = f.bodies().map(|b| (b.id, b.tracking_valid())).collect();
            for (i, name) in m.bodies.iter().enumerate() {
                if let Some(id) = c.id_of(name) {
                    tracked[i] += u64::from(ids.iter().any(|&(b, ok)| b == id && ok));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    c.disconnect();
    let Some(info) = c.server_info().cloned() else {
        return fail(
            "motive",
            format!("no answer from Motive at {server} within {:.1} s", watch.as_secs_f64()),
            "start streaming in Motive (Streaming pane: NatNet on, the local interface on this network), and open UDP 1510-1511",
        );
    };
    let natnet = format!("{}.{}", info.protocol_version.major, info.protocol_version.minor);
    let names: Vec<String> = c.names().iter().map(|(_, n)| n.clone()).collect();
    let span = first_frame.map_or(0.0, |f| f.elapsed().as_secs_f64());
    let rate = if span > 0.2 { frames as f64 / span } else { 0.0 };
    let figures = json!({
        "application": info.application_name, "natnet": natnet, "bodies_defined": names, "frames": frames, "rate_hz": rate,
        "tracked_frames": m.bodies.iter().zip(&tracked).map(|(b, t)| (b.clone(), json!(t))).collect::<serde_json::Map<_, _>>(),
        "malformed": c.stats.malformed, "foreign": c.stats.foreign,
    });
    let said = format!("{} NatNet {natnet}, {frames} frames at {rate:.0} Hz, bodies {}", info.application_name, names.join(", "));
    let missing: Vec<&String> = m.bodies.iter().filter(|b| c.id_of(b).is_none()).collect();
    let untracked: Vec<&String> = m.bodies.iter().zip(&tracked).filter(|(b, t)| c.id_of(b).is_some() && **t == 0).map(|(b, _)| b).collect();
    let (level, fix) = if !missing.is_empty() {
        let list = missing.iter().map(|b| format!("{b:?}")).collect::<Vec<_>>().join(", ");
        (
            Level::Fail,
            Some(format!(
                "no rigid body {list} in Motive: create it from its markers and name it so, or name Motive's body in motive.bodies"
            )),
        )
    } else if frames == 0 {
        (
            Level::Fail,
            Some(
                "Motive answers but sends no frame here: check the multicast group (motive.multicast) and that this interface joins it"
                    .into(),
            ),
        )
    } else if !untracked.is_empty() {
        let list = untracked.iter().map(|b| format!("{b:?}")).collect::<Vec<_>>().join(", ");
        (Level::Fail, Some(format!("{list} defined but not tracked: are its markers in view of the cameras?")))
    } else if (rate - m.rate_hz).abs() > 0.15 * m.rate_hz {
        (
            Level::Warn,
            Some(format!(
                "frames at {rate:.0} Hz where the lab expects {} Hz: Motive's frame rate, or frames lost on the network",
                m.rate_hz
            )),
        )
    } else {
        (Level::Ok, None)
    };
    Verdict::new("motive", level, said, fix, figures)
}

/// The Net F/T: its counts per unit from its page, records at the rate set, their status
/// words, and the force at rest against the payload's weight (the bias: with the table on
/// the wrist and no tare, the sensor reads the table's weight).
pub fn netft(n: &NetFtDevice, payload_weight_n: f64, watch: Duration) -> Verdict {
    use supple_netft::client::RdtClient;
    use supple_netft::rdt::Command as Rdt;
    let mut c = match RdtClient::open(&n.sensor, None) {
        Ok(c) => c,
        Err(e) => return fail("netft", e, "give the sensor's address as netft.sensor"),
    };
    let page = n.page.clone().unwrap_or_else(|| c.sensor().ip().to_string());
    let scale = match supple_netft::calibration::fetch(&page, Duration::from_secs(1)) {
        Ok(s) => s,
        Err(e) => {
            return fail(
                "netft",
                e,
                "the sensor serves netftapi2.xml on its port 80: check its address (netft.page), and its web server on",
            )
        }
    };
    if let Err(e) = c.send(Rdt::StartRealTime, 0) {
        return fail("netft", e, "check the sensor's address");
    }
    let t0 = Instant::now();
    let (mut first, mut sum, mut k, mut status) = (None::<Instant>, [0.0f64; 3], 0u64, 0u32);
    while t0.elapsed() < watch {
        c.wait(Duration::from_millis(20), |r| {
            let v = r.scaled(&scale);
            for i in 0..3 {
                sum[i] += v[i];
            }
            k += 1;
            if r.status != 0 {
                status = r.status;
            }
        });
        if k > 0 && first.is_none() {
            first = Some(Instant::now());
        }
    }
    let _ = c.send(Rdt::Stop, 0);
    let s = c.stats;
    if s.records == 0 {
        return fail(
            "netft",
            format!("no record from the Net F/T at {} within {:.1} s", c.sensor(), watch.as_secs_f64()),
            "is the sensor powered and on this network? RDT is UDP 49152",
        );
    }
    let span = first.map_or(0.0, |f| f.elapsed().as_secs_f64());
    let rate = if span > 0.2 { s.records as f64 / (span + 1.0 / n.rate_hz) } else { 0.0 };
    let mean = sum.map(|x| x / k.max(1) as f64);
    let rest = (mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]).sqrt();
    let figures = json!({
        "records": s.records, "rate_hz": rate, "lost": s.lost, "status_errors": s.status_errors, "last_status": format!("{status:#010x}"),
        "malformed": s.malformed, "counts_per_force": scale.force, "counts_per_torque": scale.torque, "force_at_rest_n": rest,
        "payload_weight_n": payload_weight_n,
    });
    let said = format!(
        "{} records at {rate:.0} Hz, {} lost, {} with an error status, {:.0} counts/N, {:.0} counts/N·m, |F| at rest {rest:.1} N",
        s.records, s.lost, s.status_errors, scale.force, scale.torque
    );
    let (level, fix) = if s.status_errors > 0 {
        (Level::Fail, Some(format!("the sensor reports errors (status {status:#010x}): see its page's status word (saturation, a loose cable, the power supply)")))
    } else if (rate - n.rate_hz).abs() > 0.1 * n.rate_hz {
        (
            Level::Fail,
            Some(format!(
                "records at {rate:.0} Hz where the lab expects {} Hz: set the RDT output rate on the sensor's page, or netft.rate_hz",
                n.rate_hz
            )),
        )
    } else if (rest - payload_weight_n).abs() > 0.15 * payload_weight_n.max(5.0) {
        (
            Level::Warn,
            Some(format!(
                "the force at rest ({rest:.1} N) is not the payload's weight ({payload_weight_n:.1} N): tare the sensor with nothing on it (`supple netft bias`), then put the table back"
            )),
        )
    } else {
        (Level::Ok, None)
    };
    Verdict::new("netft", level, said, fix, figures)
}

/// The mocap calibration: present, its residual and its age.
pub fn calibration(path: &Path) -> Verdict {
    let fix = format!("make it: `supple calibrate mocap --recording STATIONS.mcap ... --out {}`", path.display());
    if !path.exists() {
        return fail("calibration", format!("no calibration file at {}", path.display()), &fix);
    }
    let c = match supple_optitrack::calibration::Calibration::read(path) {
        Ok(c) => c,
        Err(e) => return fail("calibration", e, &fix),
    };
    let age_days =
        std::fs::metadata(path).and_then(|m| m.modified()).ok().and_then(|t| t.elapsed().ok()).map(|d| d.as_secs_f64() / 86400.0);
    let residual = c.rms_residual_m;
    let said = format!(
        "{}: residual {}, {} pairs, {} old",
        path.display(),
        residual.map_or("not recorded".into(), |r| format!("{:.1} mm", r * 1e3)),
        c.pairs.map_or("?".into(), |p| p.to_string()),
        age_days.map_or("?".into(), |d| format!("{d:.0} days"))
    );
    let figures = json!({"file": path.display().to_string(), "rms_residual_m": residual, "pairs": c.pairs, "age_days": age_days});
    let (level, fix) = match (residual, age_days) {
        (Some(r), _) if r > 0.005 => {
            (Level::Fail, Some(format!("a residual of {:.1} mm: calibrate again, with more stations spread over the workspace", r * 1e3)))
        }
        (None, _) => (
            Level::Warn,
            Some("the file records no residual (written by hand?): calibrate with `supple calibrate mocap` to know it".into()),
        ),
        (_, Some(d)) if d > 30.0 => (Level::Warn, Some("older than 30 days: calibrate again if a camera or the robot moved".into())),
        _ => (Level::Ok, None),
    };
    Verdict::new("calibration", level, said, fix, figures)
}

/// The clocks: a session on one host stamps every stream with this host's clock.
pub fn clocks() -> Verdict {
    let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0);
    Verdict::new(
        "clocks",
        Level::Ok,
        "one host: the devices' streams are stamped on this machine's clock as they arrive".into(),
        None,
        json!({"hosts": 1, "unix_time_s": unix}),
    )
}

/// Free disk where the recordings go.
pub fn disk(out: &Path, need_mb: f64) -> Verdict {
    // the folder may not exist yet: its nearest existing parent's file system
    let mut at = out.to_path_buf();
    while !at.exists() {
        if !at.pop() {
            at = ".".into();
            break;
        }
    }
    if at.as_os_str().is_empty() {
        at = ".".into();
    }
    match nix::sys::statvfs::statvfs(&at) {
        Ok(s) => {
            let free_mb = s.blocks_available() as f64 * s.fragment_size() as f64 / 1e6;
            let said = format!("{free_mb:.0} MB free under {}", at.display());
            let figures = json!({"free_mb": free_mb, "needed_mb": need_mb, "at": at.display().to_string()});
            if free_mb < need_mb {
                Verdict::new(
                    "disk",
                    Level::Fail,
                    said,
                    Some(format!("the session needs {need_mb:.0} MB: free some, or give another --out")),
                    figures,
                )
            } else {
                Verdict::new("disk", Level::Ok, said, None, figures)
            }
        }
        Err(e) => fail("disk", format!("cannot read the free space under {}: {e}", at.display()), "give another --out"),
    }
}

/// The verdicts as the terminal shows them: a line a device, what to do under it.
pub fn render(verdicts: &[Verdict]) -> String {
    let mut s = String::new();
    for v in verdicts {
        let mark = match v.level {
            Level::Ok => "ok  ",
            Level::Warn => "warn",
            Level::Fail => "FAIL",
        };
        s.push_str(&format!("{mark} {:<12} {}\n", v.device, v.summary));
        if let Some(f) = &v.fix {
            s.push_str(&format!("     {:<12} → {f}\n", ""));
        }
    }
    s
}

/// True when no device failed.
pub fn all_well(verdicts: &[Verdict]) -> bool {
    verdicts.iter().all(|v| v.level != Level::Fail)
}
