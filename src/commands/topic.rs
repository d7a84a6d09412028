//! `supple topic list | echo | hz`: a running deployment seen from outside, over Zenoh.

use super::network_flags::Ros2Flags;
use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use supple_msgs::MsgType;
use supple_zenoh::tap::{recv_until, Tap, TapSample};
use supple_zenoh::ZenohOptions;

fn open(options: &ZenohOptions) -> Result<Tap, i32> {
    Tap::open(options).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_FAILURE
    })
}

/// A session subscribed to `key_expr`: the samples as they arrive.
fn tap_on(options: &ZenohOptions, key_expr: &str) -> Result<(Tap, std::sync::mpsc::Receiver<TapSample>), i32> {
    let mut tap = open(options)?;
    let rx = tap.subscribe(key_expr).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INVALID
    })?;
    Ok((tap, rx))
}

fn seconds(what: &str, s: f64) -> Result<Duration, i32> {
    if s.is_finite() && s > 0.0 && s < 1e7 {
        Ok(Duration::from_secs_f64(s))
    } else {
        eprintln!("error: {what} {s}: expected a number of seconds > 0");
        Err(EXIT_INVALID)
    }
}

/// Where a session that takes part in ROS 2 meets rmw_zenoh's nodes: `router` (a
/// `ros2:` section's) joins its connect list; by default rmw_zenoh's `tcp/localhost:7447`
/// does, unless the command line's `--connect` (`told_where`) or a configuration file
/// says where to connect; `router: None`, none. Every host of a spread pipeline connects
/// to it: a router does not forward between peers, so a host reached only through
/// another host would be unseen by ROS.
pub(super) fn with_router(mut o: ZenohOptions, router: Option<&Option<String>>, told_where: bool) -> ZenohOptions {
    let endpoint = match router {
        Some(Some(e)) => Some(e.clone()),
        Some(None) => None,
        None if !told_where && o.config_file.is_none() => Some(supple_zenoh::ros2::DEFAULT_ROUTER.to_string()),
        None => None,
    };
    if let Some(e) = endpoint {
        if !o.connect.contains(&e) {
            o.connect.push(e);
        }
    }
    o
}

/// The session `topic --ros2` opens: a client of the router (unless `--zenoh-mode` says
/// otherwise), which answers for the whole ROS 2 graph at once (a peer would first have
/// to meet every other peer, which a router does not forward between).
fn ros2_tool(options: &ZenohOptions, ros2: &Ros2Flags) -> ZenohOptions {
    if !ros2.ros2 {
        return options.clone();
    }
    // a tool's connect list is its flags'
    let mut o = with_router(options.clone(), None, !options.connect.is_empty());
    o.mode.get_or_insert_with(|| "client".into());
    o
}

/// The ROS domain: the flag's, else `ROS_DOMAIN_ID`'s, else 0.
pub(super) fn ros2_domain(flag: Option<u32>) -> Result<u32, i32> {
    if let Some(d) = flag {
        if d > 232 {
            eprintln!("error: --ros2-domain {d}: expected a ROS domain id, a whole number 0 ..= 232");
            return Err(EXIT_INVALID);
        }
        return Ok(d);
    }
    supple_zenoh::ros2::env_domain().map(|d| d.unwrap_or(0)).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INVALID
    })
}

/// The key expression to watch: the argument, or a ROS 2 topic's samples of any type.
fn watched(key_expr: &str, ros2: &Ros2Flags) -> Result<String, i32> {
    if !ros2.ros2 {
        return Ok(key_expr.to_string());
    }
    supple_zenoh::ros2::check_topic(key_expr).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INVALID
    })?;
    Ok(supple_zenoh::ros2::topic_key_expr(ros2_domain(ros2.ros2_domain)?, key_expr))
}

pub(super) fn cmd_list(options: &ZenohOptions, ros2: &Ros2Flags, json: bool, wait: f64) -> i32 {
    let wait = match seconds("--wait", wait) {
        Ok(w) => w,
        Err(c) => return c,
    };
    let domain = match ros2.ros2.then(|| ros2_domain(ros2.ros2_domain)).transpose() {
        Ok(d) => d,
        Err(c) => return c,
    };
    let tap = match open(&ros2_tool(options, ros2)) {
        Ok(t) => t,
        Err(c) => return c,
    };
    if let Some(domain) = domain {
        let (topics, unreadable) = match supple_zenoh::ros2::graph_topics(tap.session(), domain, wait) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: {e}");
                return EXIT_FAILURE;
            }
        };
        if unreadable > 0 {
            eprintln!("warning: {unreadable} liveliness tokens under @ros2_lv/{domain} are not in rmw_zenoh's format (not listed)");
        }
        if json {
            println!("{}", serde_json::to_string_pretty(&topics).unwrap_or_default());
        } else {
            if topics.is_empty() {
                eprintln!("no ROS 2 topic in domain {domain} (is the session connected to the router? --connect tcp/HOST:7447)");
            }
            for t in &topics {
                println!("{} [{}]", t.name, t.types.join(", "));
            }
        }
        return EXIT_OK;
    }
    let hosts = match tap.hosts(wait) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_FAILURE;
        }
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&hosts).unwrap_or_default());
        return EXIT_OK;
    }
    if hosts.is_empty() {
        println!("no supple host alive (is the session connected to them? --connect tcp/HOST:PORT)");
    }
    for h in &hosts {
        println!("{}/{} (pid {}): nodes {}", h.pipeline, h.host, h.pid, h.nodes.join(", "));
        for k in &h.publishes {
            println!("  publishes  {}  {}", k.key, k.ty);
        }
        for k in &h.subscribes {
            println!("  subscribes {}  {}", k.key, k.ty);
        }
    }
    EXIT_OK
}

#[derive(Serialize)]
struct Echoed<'a> {
    key: &'a str,
    #[serde(rename = "type")]
    ty: &'a str,
    seq: Option<u64>,
    /// The header stamp, ns (Unix time on a wall clock).
    stamp_ns: i64,
    message: serde_json::Value,
}

/// The sample decoded, or why not.
fn decode(s: &TapSample) -> Result<(MsgType, supple_msgs::Msg), String> {
    let Some(name) = &s.ty else { return Err("its encoding names no type (expected `application/cdr;<ros2 type>`)".into()) };
    let Some(ty) = MsgType::parse(name) else { return Err(format!("type `{name}` is not one supple knows")) };
    let m = ty.decode(&s.payload).map_err(|e| format!("{ty}: {e}"))?;
    Ok((ty, m))
}

pub(super) fn cmd_echo(
    options: &ZenohOptions,
    key_expr: &str,
    ros2: &Ros2Flags,
    count: Option<u64>,
    duration: Option<f64>,
    json: bool,
) -> i32 {
    let bound = match duration.map(|d| seconds("--duration", d)).transpose() {
        Ok(b) => b,
        Err(c) => return c,
    };
    let key_expr = match watched(key_expr, ros2) {
        Ok(k) => k,
        Err(c) => return c,
    };
    let (_tap, rx) = match tap_on(&ros2_tool(options, ros2), &key_expr) {
        Ok(t) => t,
        Err(c) => return c,
    };
    // without a bound, until interrupted (a year is as good as forever here)
    let deadline = Instant::now() + bound.unwrap_or(Duration::from_secs(365 * 24 * 3600));
    let mut shown = 0u64;
    while count.is_none_or(|c| shown < c) {
        let Some(s) = recv_until(&rx, deadline) else { break };
        match decode(&s) {
            Ok((ty, m)) => {
                // the message itself, without serde's enum tag
                let message = match serde_json::to_value(&m) {
                    Ok(serde_json::Value::Object(mut o)) if o.len() == 1 => o.remove(ty.short_name()).unwrap_or_default(),
                    Ok(v) => v,
                    Err(_) => serde_json::Value::Null,
                };
                let stamp_ns = m.header().stamp.as_nanos();
                if json {
                    let e = Echoed { key: &s.key, ty: ty.ros_name(), seq: s.seq, stamp_ns, message };
                    println!("{}", serde_json::to_string(&e).unwrap_or_default());
                } else {
                    let seq = s.seq.map_or("-".to_string(), |q| q.to_string());
                    println!("{} #{seq} {} t={:.6} {message}", s.key, ty.short_name(), stamp_ns as f64 * 1e-9);
                }
                shown += 1;
            }
            Err(why) => eprintln!("warning: {} (seq {:?}): not decoded: {why}", s.key, s.seq),
        }
    }
    EXIT_OK
}

/// One key's rate, as `topic hz` measures it.
#[derive(Serialize, Default)]
struct Rate {
    key: String,
    #[serde(rename = "type")]
    ty: String,
    samples: u64,
    /// Samples per second between the first and the last arrival.
    rate_hz: f64,
    /// Mean, standard deviation (jitter), smallest and largest time between arrivals, s.
    period_mean_s: f64,
    jitter_s: f64,
    period_min_s: f64,
    period_max_s: f64,
    /// Samples missing by sequence number (gaps), and times the sequence went back (a
    /// publisher that restarted).
    lost: u64,
    restarts: u64,
    /// The first and last sequence numbers seen.
    first_seq: Option<u64>,
    last_seq: Option<u64>,
    /// The first gaps: (the sequence number before the gap, how many were missing).
    gaps: Vec<(u64, u64)>,
    #[serde(skip)]
    first: Option<Instant>,
    #[serde(skip)]
    last: Option<Instant>,
    #[serde(skip)]
    sum: f64,
    #[serde(skip)]
    sum_sq: f64,
}

impl Rate {
    fn add(&mut self, s: &TapSample) {
        if let Some(prev) = self.last {
            let dt = (s.arrived - prev).as_secs_f64();
            self.sum += dt;
            self.sum_sq += dt * dt;
            self.period_min_s = if self.samples == 1 { dt } else { self.period_min_s.min(dt) };
            self.period_max_s = self.period_max_s.max(dt);
        }
        self.first.get_or_insert(s.arrived);
        self.last = Some(s.arrived);
        self.samples += 1;
        if let Some(q) = s.seq {
            match self.last_seq {
                Some(p) if q > p => {
                    if q > p + 1 && self.gaps.len() < 10 {
                        self.gaps.push((p, q - p - 1));
                    }
                    self.lost += q - p - 1
                }
                Some(_) => self.restarts += 1,
                None => {}
            }
            self.last_seq = Some(q);
            self.first_seq.get_or_insert(q);
        }
        if self.ty.is_empty() {
            self.ty = s.ty.clone().unwrap_or_default();
        }
    }
    fn finish(&mut self) {
        let n = self.samples.saturating_sub(1) as f64;
        if n > 0.0 {
            self.period_mean_s = self.sum / n;
            self.jitter_s = (self.sum_sq / n - self.period_mean_s * self.period_mean_s).max(0.0).sqrt();
            let span = (self.last.unwrap_or(Instant::now()) - self.first.unwrap_or(Instant::now())).as_secs_f64();
            self.rate_hz = if span > 0.0 { n / span } else { 0.0 };
        }
    }
}

pub(super) fn cmd_hz(options: &ZenohOptions, key_expr: &str, ros2: &Ros2Flags, duration: f64, settle: f64, json: bool) -> i32 {
    let d = match seconds("--duration", duration) {
        Ok(d) => d,
        Err(c) => return c,
    };
    let key_expr = match watched(key_expr, ros2) {
        Ok(k) => k,
        Err(c) => return c,
    };
    let key_expr = key_expr.as_str();
    if !(settle.is_finite() && settle >= 0.0) {
        eprintln!("error: --settle {settle}: expected a number of seconds ≥ 0");
        return EXIT_INVALID;
    }
    let (_tap, rx) = match tap_on(&ros2_tool(options, ros2), key_expr) {
        Ok(t) => t,
        Err(c) => return c,
    };
    let settled = Instant::now() + Duration::from_secs_f64(settle);
    while recv_until(&rx, settled).is_some() {}
    let deadline = Instant::now() + d;
    let mut rates: BTreeMap<String, Rate> = BTreeMap::new();
    while let Some(s) = recv_until(&rx, deadline) {
        rates.entry(s.key.clone()).or_insert_with(|| Rate { key: s.key.clone(), ..Default::default() }).add(&s);
    }
    let mut rates: Vec<Rate> = rates.into_values().collect();
    rates.iter_mut().for_each(Rate::finish);
    if json {
        println!("{}", serde_json::to_string_pretty(&rates).unwrap_or_default());
        return EXIT_OK;
    }
    if rates.is_empty() {
        println!("no samples on {key_expr} in {duration} s");
    }
    for r in &rates {
        println!(
            "{}  {}: {} samples, {:.1} Hz, period {:.3} ms ± {:.3} ms (min {:.3}, max {:.3}), lost {}{}",
            r.key,
            r.ty,
            r.samples,
            r.rate_hz,
            r.period_mean_s * 1e3,
            r.jitter_s * 1e3,
            r.period_min_s * 1e3,
            r.period_max_s * 1e3,
            r.lost,
            if r.restarts > 0 { format!(", {} restarts", r.restarts) } else { String::new() }
        );
    }
    EXIT_OK
}

/// `supple router`: a Zenoh router until SIGINT or SIGTERM.
pub(super) fn cmd_router(listen: &[String], config: Option<&std::path::Path>) -> i32 {
    let listen: Vec<String> = if listen.is_empty() { vec![supple_zenoh::ros2::ROUTER_LISTEN.to_string()] } else { listen.to_vec() };
    let router = match supple_zenoh::ros2::open_router(&listen, config) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_FAILURE;
        }
    };
    println!(
        "Zenoh router {} listening on {}; ROS 2 nodes with RMW_IMPLEMENTATION=rmw_zenoh_cpp and supple runs meet here (Ctrl-C stops it)",
        router.zid(),
        listen.join(", ")
    );
    wait_for_stop();
    drop(router);
    EXIT_OK
}

#[cfg(unix)]
fn wait_for_stop() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    match signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) {
        Ok(mut s) => {
            let _ = s.forever().next();
        }
        Err(e) => {
            eprintln!("warning: cannot wait for signals ({e}); the router runs until killed");
            loop {
                std::thread::park();
            }
        }
    }
}

#[cfg(not(unix))]
fn wait_for_stop() {
    loop {
        std::thread::park();
    }
}
