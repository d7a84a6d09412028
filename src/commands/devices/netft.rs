//! `supple sim netft`, `supple netft stream` and `supple netft bias`.

use super::{fail, serve, stop_flag, summary};
use crate::commands::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use supple_netft::client::RdtClient;
use supple_netft::rdt::{Command as Rdt, CountsPerUnit};
use supple_plugin_api::Counts;

/// `supple sim netft`'s flags.
#[derive(clap::Args, Debug)]
pub(crate) struct NetFtSimFlags {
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

pub(crate) fn cmd_sim_netft(f: NetFtSimFlags) -> i32 {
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

/// `supple netft stream`'s flags.
#[derive(clap::Args, Debug)]
pub(crate) struct NetFtStreamFlags {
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

pub(crate) fn cmd_netft_stream(f: NetFtStreamFlags) -> i32 {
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
pub(crate) fn cmd_netft_bias(sensor: &str) -> i32 {
    match RdtClient::open(sensor, None).and_then(|mut c| c.send(Rdt::SetSoftwareBias, 0).map(|_| c.sensor())) {
        Ok(a) => {
            println!("software bias set on the Net F/T at {a}");
            EXIT_OK
        }
        Err(e) => fail(e, EXIT_FAILURE),
    }
}
