//! The lab file (`pipelines/lab.ron`): the devices' addresses, the mocap calibration, the
//! payload, the safe spring, the session's pipelines and its plan, read with every error
//! at its line and column (the runtime's RON reader, as a pipeline is).

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::path::{Path, PathBuf};
use supple_runtime::diag::{Diagnostic, Diagnostics, SourceFile};
use supple_runtime::pipeline::Reader;
use supple_runtime::sron::{SKind, SValue};

/// The KRC, over FRI.
#[derive(Clone, Debug, PartialEq)]
pub struct KrcDevice {
    /// Where this machine listens for the KRC's measurements (the KRC's FRI configuration names it).
    pub listen: SocketAddr,
    /// The control strategy KRL sets before friStart: `JointImpedance` or `CartesianImpedance`.
    pub strategy: String,
    /// The FRI cycle the KRC is set to, ms.
    pub cycle_ms: f64,
}

/// OptiTrack Motive, over NatNet.
#[derive(Clone, Debug, PartialEq)]
pub struct MotiveDevice {
    /// Motive's command port: host (port 1510) or host:port.
    pub server: String,
    /// This machine's address on Motive's network.
    pub local: Ipv4Addr,
    /// The multicast group frames come on (`None`: as Motive's server information says).
    pub multicast: Option<SocketAddrV4>,
    /// The rigid bodies the session needs, by Motive's names (the first is the task frame).
    pub bodies: Vec<String>,
    /// The frame rate Motive is set to, Hz.
    pub rate_hz: f64,
}

/// The ATI Net F/T, over RDT.
#[derive(Clone, Debug, PartialEq)]
pub struct NetFtDevice {
    /// The sensor: host (port 49152) or host:port.
    pub sensor: String,
    /// Its calibration page (`netftapi2.xml`), host:port; `None`: the sensor's port 80.
    pub page: Option<String>,
    /// The record rate set on its page, Hz.
    pub rate_hz: f64,
}

/// The three devices.
#[derive(Clone, Debug, PartialEq)]
pub struct Devices {
    /// The arm's controller.
    pub krc: KrcDevice,
    /// Motion capture.
    pub motive: MotiveDevice,
    /// The wrist sensor.
    pub netft: NetFtDevice,
}

/// One situation of the plan, demonstrated `takes` times.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanItem {
    /// What is demonstrated, as the fit labels it (`Leg(0)`; the scene's `situation` when rehearsed).
    pub situation: String,
    /// How many demonstrations of it.
    pub takes: usize,
    /// What the person reads before each.
    pub prompt: String,
}

/// The session's files: the pipeline that records a demonstration, the staged file that
/// learns from the kept ones, the pipeline that reproduces.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionFiles {
    /// Records one demonstration from the devices (resolved against the lab file's folder).
    pub pipeline: PathBuf,
    /// The fit and the report, a staged file reading the `demos` stage of the session's folder.
    pub learn: PathBuf,
    /// The learned behaviour on the arm.
    pub reproduce: PathBuf,
    /// Holds the arm by its safe spring between demonstrations (`None`: the KRC's own
    /// hold in monitor mode does).
    pub hold: Option<PathBuf>,
}

/// What stands in for the lab with `--rehearse`: the simulators' addresses and files.
#[derive(Clone, Debug, PartialEq)]
pub struct Rehearsal {
    /// The simulated devices' addresses (loopback).
    pub devices: Devices,
    /// Its session files (the simulators in the pipelines, driven by the simulated scene).
    pub files: SessionFiles,
    /// The seed of the simulated people and places.
    pub seed: u64,
    /// `--set` overrides of each rehearsed demonstration, with `{situation}`, `{take}` (from
    /// 0) and `{seed}` (the demonstration's own) put in.
    pub set: Vec<String>,
    /// Per take, `(key, values)`: take k of a situation sets `key` to `values[k % len]`.
    pub takes: Vec<(String, Vec<String>)>,
    /// The simulated arm's URDF and its payload's, for the simulators `lab check --rehearse` starts.
    pub urdf: (PathBuf, PathBuf),
}

/// A lab file, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Lab {
    /// Its name.
    pub name: String,
    /// The file it was read from.
    pub path: PathBuf,
    /// The devices.
    pub devices: Devices,
    /// The mocap → base calibration that `supple calibrate mocap` wrote.
    pub calibration: PathBuf,
    /// The payload at the tool: mass, kg, and its centre in the tool frame, m.
    pub payload: (f64, [f64; 3]),
    /// The safe spring: N/m and N·s/m.
    pub safe_spring: (f64, f64),
    /// The longest demonstration, s (a recording stops there).
    pub max_demonstration_s: f64,
    /// The least free disk the session's folder needs, MB.
    pub free_disk_mb: f64,
    /// The lab's session files.
    pub files: SessionFiles,
    /// The simulated lab.
    pub rehearsal: Rehearsal,
    /// The plan.
    pub plan: Vec<PlanItem>,
}

/// One demonstration of the plan, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Take {
    /// Its index in the session (from 0).
    pub index: usize,
    /// The plan item's.
    pub situation: String,
    /// Which take of its situation (from 0).
    pub take: usize,
    /// The prompt.
    pub prompt: String,
}

impl Take {
    /// Its folder's name: the index, then the situation in lower case (`05-leg-2`).
    pub fn folder(&self) -> String {
        let mut s: String = self.situation.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' }).collect();
        while s.contains("--") {
            s = s.replace("--", "-");
        }
        format!("{:02}-{}", self.index + 1, s.trim_matches('-'))
    }
}

impl Lab {
    /// Every demonstration of the plan, in order: each item's takes one after another.
    pub fn takes(&self) -> Vec<Take> {
        let mut out = vec![];
        for item in &self.plan {
            for take in 0..item.takes {
                out.push(Take { index: out.len(), situation: item.situation.clone(), take, prompt: item.prompt.clone() });
            }
        }
        out
    }
    /// The devices and session files in use: the lab's, or the rehearsal's.
    pub fn setup(&self, rehearse: bool) -> (&Devices, &SessionFiles) {
        if rehearse {
            (&self.rehearsal.devices, &self.rehearsal.files)
        } else {
            (&self.devices, &self.files)
        }
    }
}

const LAB_FIELDS: [&str; 10] = ["name", "krc", "motive", "netft", "calibration", "payload", "safe_spring", "session", "rehearsal", "plan"];

/// Reads and checks a lab file; paths in it resolve against its folder.
pub fn read(path: &Path) -> Result<Lab, Diagnostics> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Diagnostics(vec![Diagnostic::plain(path.display().to_string(), format!("cannot read the lab file: {e}"))]))?;
    parse(path, &text)
}

/// [`read`] of a text.
pub fn parse(path: &Path, text: &str) -> Result<Lab, Diagnostics> {
    let src = SourceFile { name: path.display().to_string(), text: text.into() };
    let root = supple_runtime::pipeline::syntax(&src)?;
    // absolute: the paths go into pipelines that resolve relative ones against their own folder
    let base = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let base = std::path::absolute(base).unwrap_or_else(|_| base.to_path_buf());
    let mut r = Reader::new(&src);
    if root.name().is_some_and(|n| n != "Lab") {
        r.err(root.span.clone(), "the file is not a lab file", "`Lab( ... )`");
    }
    let lab = read_lab(&mut r, &root, &base, path);
    match (lab, r.errs.is_empty()) {
        (Some(l), true) => Ok(l),
        _ => Err(Diagnostics(r.errs)),
    }
}

fn read_lab(r: &mut Reader<'_>, root: &SValue, base: &Path, path: &Path) -> Option<Lab> {
    let fields = r.fields(root, "the lab", &LAB_FIELDS)?;
    let get = |n: &str| fields.iter().find(|f| f.0 == n).map(|f| &f.2);
    let need = |r: &mut Reader<'_>, n: &str, what: &str| -> Option<&SValue> {
        let v = get(n);
        if v.is_none() {
            r.err(root.span.start..root.span.start + 3, format!("the lab has no `{n}`"), what.to_string());
        }
        v
    };
    let name = need(r, "name", "`name: \"...\"`").and_then(|v| r.string(v, "the lab's name"));
    let devices = read_devices(r, get("krc"), get("motive"), get("netft"), root);
    let calibration = need(r, "calibration", "`calibration: \"file.ron\"` (what `supple calibrate mocap` wrote)")
        .and_then(|v| r.string(v, "the calibration"))
        .map(|s| base.join(s));
    let payload = need(r, "payload", "`payload: (mass_kg: 3.5, com_m: [0.0, 0.0, 0.009])`").and_then(|v| read_payload(r, v));
    let safe = need(r, "safe_spring", "`safe_spring: (stiffness: 300.0, damping: 60.0)`").and_then(|v| read_safe(r, v));
    let session = need(r, "session", "`session: (pipeline: .., learn: .., reproduce: ..)`").and_then(|v| read_session(r, v, base));
    let rehearsal =
        need(r, "rehearsal", "`rehearsal: (krc: .., motive: .., netft: .., pipeline: .., ...)`").and_then(|v| read_rehearsal(r, v, base));
    let plan = need(r, "plan", "`plan: [(situation: \"Leg(0)\", takes: 4, prompt: \"...\"), ...]`").and_then(|v| read_plan(r, v));
    let (files, max_s, disk) = session?;
    Some(Lab {
        name: name?,
        path: path.to_path_buf(),
        devices: devices?,
        calibration: calibration?,
        payload: payload?,
        safe_spring: safe?,
        max_demonstration_s: max_s,
        free_disk_mb: disk,
        files,
        rehearsal: rehearsal?,
        plan: plan?,
    })
}

fn field<'v>(fields: &'v [(String, supple_runtime::sron::Span, SValue)], n: &str) -> Option<&'v SValue> {
    fields.iter().find(|f| f.0 == n).map(|f| &f.2)
}

/// A required field of a struct, or an error at the struct saying what was expected.
fn required<'v>(
    r: &mut Reader<'_>,
    v: &SValue,
    fields: &'v [(String, supple_runtime::sron::Span, SValue)],
    n: &str,
    what: &str,
    expected: &str,
) -> Option<&'v SValue> {
    let f = field(fields, n);
    if f.is_none() {
        r.err(v.span.clone(), format!("{what} has no `{n}`"), expected.to_string());
    }
    f
}

fn read_devices(r: &mut Reader<'_>, krc: Option<&SValue>, motive: Option<&SValue>, netft: Option<&SValue>, at: &SValue) -> Option<Devices> {
    fn one<'v>(r: &mut Reader<'_>, at: &SValue, v: Option<&'v SValue>, n: &str) -> Option<&'v SValue> {
        if v.is_none() {
            r.err(at.span.start..at.span.start + 3, format!("no `{n}` device"), format!("`{n}: ( ... )`"));
        }
        v
    }
    let (k, m, n) = (one(r, at, krc, "krc"), one(r, at, motive, "motive"), one(r, at, netft, "netft"));
    let k = k.and_then(|v| read_krc(r, v));
    let m = m.and_then(|v| read_motive(r, v));
    let n = n.and_then(|v| read_netft(r, v));
    Some(Devices { krc: k?, motive: m?, netft: n? })
}

fn address(r: &mut Reader<'_>, v: &SValue, what: &str) -> Option<SocketAddr> {
    let s = r.string(v, what)?;
    match s.parse() {
        Ok(a) => Some(a),
        Err(_) => {
            r.err(v.span.clone(), format!("{what} {s:?} is not an address"), "ip:port, as \"192.168.10.2:49938\"");
            None
        }
    }
}

/// A host or host:port (resolved when the device is reached).
fn host(r: &mut Reader<'_>, v: &SValue, what: &str) -> Option<String> {
    let s = r.string(v, what)?;
    let ok = !s.is_empty()
        && !s.contains(char::is_whitespace)
        && s.rsplit_once(':').is_none_or(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok());
    if !ok {
        r.err(v.span.clone(), format!("{what} {s:?} is not a host"), "a host or host:port, as \"192.168.1.1\"");
        return None;
    }
    Some(s)
}

fn read_krc(r: &mut Reader<'_>, v: &SValue) -> Option<KrcDevice> {
    let what = "the KRC";
    let f = r.fields(v, what, &["listen", "strategy", "cycle_ms"])?;
    let listen =
        required(r, v, f, "listen", what, "`listen: \"ip:port\"`, where the KRC sends").and_then(|x| address(r, x, "the KRC's listen"));
    let strategy = match field(f, "strategy") {
        None => Some("JointImpedance".to_string()),
        Some(x) => match &x.kind {
            SKind::Ident(n) if n == "JointImpedance" || n == "CartesianImpedance" => Some(n.clone()),
            _ => {
                r.err(x.span.clone(), "unknown control strategy", "JointImpedance or CartesianImpedance");
                None
            }
        },
    };
    let cycle_ms = match field(f, "cycle_ms") {
        None => Some(1.0),
        Some(x) => r.number(x, "the FRI cycle", 0.0).and_then(|c| {
            if (1.0..=100.0).contains(&c) {
                Some(c)
            } else {
                r.err(x.span.clone(), format!("the FRI cycle is {c} ms"), "1 to 100 ms");
                None
            }
        }),
    };
    Some(KrcDevice { listen: listen?, strategy: strategy?, cycle_ms: cycle_ms? })
}

fn read_motive(r: &mut Reader<'_>, v: &SValue) -> Option<MotiveDevice> {
    let what = "Motive";
    let f = r.fields(v, what, &["server", "local", "multicast", "bodies", "rate_hz"])?;
    let server =
        required(r, v, f, "server", what, "`server: \"host\"` (its command port, 1510)").and_then(|x| host(r, x, "Motive's server"));
    let local = required(r, v, f, "local", what, "`local: \"ip\"`, this machine's address on Motive's network").and_then(|x| {
        let s = r.string(x, "the local address")?;
        s.parse::<Ipv4Addr>()
            .map_err(|_| r.err(x.span.clone(), format!("the local address {s:?} is not an IPv4 address"), "an IPv4 address"))
            .ok()
    });
    let multicast = match field(f, "multicast").and_then(|x| r.option(x)) {
        None => Some(None),
        Some(x) => match address(r, x, "the multicast group") {
            Some(SocketAddr::V4(g)) if g.ip().is_multicast() => Some(Some(g)),
            Some(_) => {
                r.err(x.span.clone(), "the multicast group is not an IPv4 multicast address", "group:port, as \"239.255.42.99:1511\"");
                None
            }
            None => None,
        },
    };
    let bodies = required(r, v, f, "bodies", what, "`bodies: [\"leg\", \"table\"]`, the first the task frame")
        .and_then(|x| strings(r, x, "the rigid bodies"));
    let rate = match field(f, "rate_hz") {
        None => Some(120.0),
        Some(x) => r.number(x, "Motive's frame rate", 0.0),
    };
    Some(MotiveDevice { server: server?, local: local?, multicast: multicast?, bodies: bodies?, rate_hz: rate? })
}

fn read_netft(r: &mut Reader<'_>, v: &SValue) -> Option<NetFtDevice> {
    let what = "the Net F/T";
    let f = r.fields(v, what, &["sensor", "page", "rate_hz"])?;
    let sensor = required(r, v, f, "sensor", what, "`sensor: \"host\"` (its RDT port, 49152)").and_then(|x| host(r, x, "the Net F/T"));
    let page = match field(f, "page").and_then(|x| r.option(x)) {
        None => Some(None),
        Some(x) => host(r, x, "its calibration page").map(Some),
    };
    let rate = match field(f, "rate_hz") {
        None => Some(1000.0),
        Some(x) => r.number(x, "the record rate", 0.0),
    };
    Some(NetFtDevice { sensor: sensor?, page: page?, rate_hz: rate? })
}

fn strings(r: &mut Reader<'_>, v: &SValue, what: &str) -> Option<Vec<String>> {
    let SKind::List(items) = &v.kind else {
        r.err(v.span.clone(), format!("{what} is {}", v.describe()), "a list of strings");
        return None;
    };
    let out: Vec<Option<String>> = items.iter().map(|i| r.string(i, what)).collect();
    if items.is_empty() {
        r.err(v.span.clone(), format!("{what}: none given"), "at least one");
        return None;
    }
    out.into_iter().collect()
}

fn numbers<const N: usize>(r: &mut Reader<'_>, v: &SValue, what: &str) -> Option<[f64; N]> {
    let got: Option<Vec<f64>> = match &v.kind {
        SKind::List(items) | SKind::Tuple { name: None, items } if items.len() == N => {
            items.iter().map(|i| i.as_f64().filter(|x| x.is_finite())).collect()
        }
        _ => None,
    };
    match got {
        Some(x) => x.try_into().ok(),
        None => {
            r.err(v.span.clone(), format!("{what} is not {N} finite numbers"), format!("[{}]", vec!["0.0"; N].join(", ")));
            None
        }
    }
}

fn read_payload(r: &mut Reader<'_>, v: &SValue) -> Option<(f64, [f64; 3])> {
    let what = "the payload";
    let f = r.fields(v, what, &["mass_kg", "com_m"])?;
    let mass = required(r, v, f, "mass_kg", what, "`mass_kg: 3.5`").and_then(|x| r.number(x, "the payload's mass", -1e-12));
    let com = match field(f, "com_m") {
        None => Some([0.0; 3]),
        Some(x) => numbers::<3>(r, x, "the payload's centre"),
    };
    Some((mass?, com?))
}

fn read_safe(r: &mut Reader<'_>, v: &SValue) -> Option<(f64, f64)> {
    let what = "the safe spring";
    let f = r.fields(v, what, &["stiffness", "damping"])?;
    let k = required(r, v, f, "stiffness", what, "`stiffness: 300.0` (N/m)").and_then(|x| {
        let k = r.number(x, "the safe spring's stiffness", 0.0)?;
        if k > supple_fri::cartesian::MAX_TRANSLATIONAL_STIFFNESS {
            r.err(
                x.span.clone(),
                format!("the safe spring's stiffness is {k} N/m"),
                format!("at most the LWR's {} N/m", supple_fri::cartesian::MAX_TRANSLATIONAL_STIFFNESS),
            );
            return None;
        }
        Some(k)
    });
    let d = required(r, v, f, "damping", what, "`damping: 60.0` (N·s/m)").and_then(|x| r.number(x, "the safe spring's damping", 0.0));
    Some((k?, d?))
}

/// A required field naming a file that exists, relative to the lab file's folder (`base`).
fn existing_file(
    r: &mut Reader<'_>,
    v: &SValue,
    f: &[(String, supple_runtime::sron::Span, SValue)],
    n: &str,
    what: &str,
    expected: &str,
    base: &Path,
) -> Option<PathBuf> {
    let x = required(r, v, f, n, what, expected)?;
    let s = r.string(x, &format!("{what}'s {n}"))?;
    let p = base.join(&s);
    if !p.is_file() {
        r.err(
            x.span.clone(),
            format!("{what}'s {n} {s:?}: no such file (looked for {})", p.display()),
            "a file, relative to the lab file's folder",
        );
        return None;
    }
    Some(p)
}

type Session = (SessionFiles, f64, f64);

fn read_files(
    r: &mut Reader<'_>,
    v: &SValue,
    f: &[(String, supple_runtime::sron::Span, SValue)],
    what: &str,
    base: &Path,
) -> Option<SessionFiles> {
    let mut file = |n: &str, expected: &str| existing_file(r, v, f, n, what, expected, base);
    let pipeline = file("pipeline", "`pipeline: \"lab/teach.ron\"`, the pipeline that records a demonstration");
    let learn = file("learn", "`learn: \"lab/learn.ron\"`, the staged file of the fit and the report");
    let reproduce = file("reproduce", "`reproduce: \"lab/reproduce.ron\"`, the pipeline that reproduces");
    let hold = match field(f, "hold") {
        None => Some(None),
        Some(_) => file("hold", "`hold: \"lab/hold.ron\"`, the pipeline that holds the arm between demonstrations").map(Some),
    };
    Some(SessionFiles { pipeline: pipeline?, learn: learn?, reproduce: reproduce?, hold: hold? })
}

fn read_session(r: &mut Reader<'_>, v: &SValue, base: &Path) -> Option<Session> {
    let what = "the session";
    let f = r.fields(v, what, &["pipeline", "learn", "reproduce", "hold", "max_demonstration_s", "free_disk_mb"])?;
    let files = read_files(r, v, f, what, base);
    let max_s = match field(f, "max_demonstration_s") {
        None => Some(120.0),
        Some(x) => r.number(x, "the longest demonstration", 0.0),
    };
    let disk = match field(f, "free_disk_mb") {
        None => Some(500.0),
        Some(x) => r.number(x, "the free disk needed", -1e-12),
    };
    Some((files?, max_s?, disk?))
}

fn read_rehearsal(r: &mut Reader<'_>, v: &SValue, base: &Path) -> Option<Rehearsal> {
    let what = "the rehearsal";
    let f = r.fields(
        v,
        what,
        &["krc", "motive", "netft", "pipeline", "learn", "reproduce", "hold", "seed", "set", "takes", "urdf", "payload_urdf"],
    )?;
    let arm = existing_file(r, v, f, "urdf", what, "`urdf: \"../urdf/kuka_lwr4plus.urdf\"`", base);
    let payload = existing_file(r, v, f, "payload_urdf", what, "`payload_urdf: \"../urdf/table_payload.urdf\"`", base);
    let devices = read_devices(r, field(f, "krc"), field(f, "motive"), field(f, "netft"), v);
    let files = read_files(r, v, f, what, base);
    let seed = match field(f, "seed") {
        None => Some(1),
        Some(x) => x.as_u64().or_else(|| {
            r.err(x.span.clone(), "the rehearsal's seed is not a whole number", "a whole number ≥ 0");
            None
        }),
    };
    let set = match field(f, "set") {
        None => Some(vec![]),
        Some(x) => strings(r, x, "the rehearsal's overrides").and_then(|s| {
            for o in &s {
                let probe = o.replace("{situation}", "X").replace("{take}", "0").replace("{seed}", "0");
                if let Err(e) = supple_runtime::Override::parse(&probe) {
                    r.err(x.span.clone(), format!("the rehearsal's override {o:?}: {e}"), "`node.param=value`");
                    return None;
                }
            }
            Some(s)
        }),
    };
    let takes = match field(f, "takes") {
        None => Some(vec![]),
        Some(x) => read_take_sweep(r, x),
    };
    Some(Rehearsal { devices: devices?, files: files?, seed: seed?, set: set?, takes: takes?, urdf: (arm?, payload?) })
}

fn read_take_sweep(r: &mut Reader<'_>, v: &SValue) -> Option<Vec<(String, Vec<String>)>> {
    let expected = "a list of (\"node.param\", [\"value\", ...])";
    let SKind::List(items) = &v.kind else {
        r.err(v.span.clone(), format!("the rehearsal's takes is {}", v.describe()), expected);
        return None;
    };
    let mut out = vec![];
    for i in items {
        match &i.kind {
            SKind::Tuple { name: None, items: kv } if kv.len() == 2 => {
                let key = r.string(&kv[0], "a take's key");
                let values = strings(r, &kv[1], "a take's values");
                out.push((key?, values?));
            }
            _ => {
                r.err(i.span.clone(), "not a key and its values", expected);
                return None;
            }
        }
    }
    Some(out)
}

fn read_plan(r: &mut Reader<'_>, v: &SValue) -> Option<Vec<PlanItem>> {
    let expected = "(situation: \"Leg(0)\", takes: 4, prompt: \"...\")";
    let SKind::List(items) = &v.kind else {
        r.err(v.span.clone(), format!("the plan is {}", v.describe()), format!("a list of {expected}"));
        return None;
    };
    if items.is_empty() {
        r.err(v.span.clone(), "the plan is empty", format!("at least one {expected}"));
        return None;
    }
    let mut out = vec![];
    let mut ok = true;
    for i in items {
        let what = "a plan item";
        let Some(f) = r.fields(i, what, &["situation", "takes", "prompt"]) else {
            ok = false;
            continue;
        };
        let situation = required(r, i, f, "situation", what, "`situation: \"Leg(0)\"`").and_then(|x| r.string(x, "the situation"));
        let takes = match field(f, "takes") {
            None => Some(1),
            Some(x) => match x.as_u64() {
                Some(n) if (1..=100).contains(&n) => Some(n as usize),
                _ => {
                    r.err(x.span.clone(), "the takes are not a whole number from 1 to 100", "1 to 100");
                    None
                }
            },
        };
        let prompt = required(r, i, f, "prompt", what, "`prompt: \"...\"`, what the person reads").and_then(|x| r.string(x, "the prompt"));
        match (situation, takes, prompt) {
            (Some(situation), Some(takes), Some(prompt)) => out.push(PlanItem { situation, takes, prompt }),
            _ => ok = false,
        }
    }
    ok.then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_lab_file_reads_with_absolute_paths_and_sixteen_takes_named_by_situation() {
        // a relative path, as a person types it: the paths in the lab still resolve from
        // any pipeline's folder
        let here = std::env::current_dir().unwrap();
        let rel = Path::new("pipelines/lab.ron");
        let lab = read(&Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap_or_else(|d| panic!("{}", d.render(false)));
        assert!(lab.calibration.is_absolute() && lab.calibration.is_file(), "{}", lab.calibration.display());
        for f in [&lab.files.pipeline, &lab.files.learn, &lab.files.reproduce, &lab.rehearsal.files.pipeline, &lab.rehearsal.urdf.0] {
            assert!(f.is_absolute() && f.is_file(), "{}", f.display());
        }
        let takes = lab.takes();
        assert_eq!(takes.len(), 16);
        assert_eq!(takes[5].folder(), "06-leg-1");
        assert_eq!((takes[5].situation.as_str(), takes[5].take), ("Leg(1)", 1));
        assert_eq!(std::env::current_dir().unwrap(), here);
        let o = crate::lab::rehearsal_overrides(&lab, &takes[5]);
        assert_eq!(o, ["scene.situation=Leg(1)", "scene.episode_seed=Some(1005)", "scene.scene=(place_corner: Some(1))"]);
        assert!(crate::lab::parse_overrides(&crate::lab::device_overrides(&lab, true)).is_ok());
    }
}
