//! What the end-to-end tests that start `supple` processes share: the repository's root,
//! a scratch folder, starting a process and waiting for it within a bound (killing it,
//! by its id, and failing when it outlives the bound).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// An empty scratch folder of this test, removed when it passes.
pub fn tmp(suite: &str, name: &str) -> supple_testing::Scratch {
    supple_testing::Scratch::new(suite, name)
}

/// Starts `supple` with these arguments in the repository's root, its output piped.
pub fn start(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_supple"))
        .args(args)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start supple")
}

/// Waits at most `bound` for the process to end; kills it and fails otherwise.
pub fn finish(mut child: Child, bound: Duration) -> (Output, Duration) {
    let t0 = Instant::now();
    if exited_within(&mut child, bound) {
        return (child.wait_with_output().expect("output"), t0.elapsed());
    }
    let _ = child.kill();
    let out = child.wait_with_output().expect("output");
    panic!("supple did not exit within {bound:?}; stderr: {}", String::from_utf8_lossy(&out.stderr));
}

/// Whether the process ended within `bound` (looked at every 20 ms).
fn exited_within(child: &mut Child, bound: Duration) -> bool {
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return true;
        }
        if t0.elapsed() > bound {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Sends a signal (`INT`, `TERM`, `KILL`) to a process by its id.
pub fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill").arg(format!("-{sig}")).arg(child.id().to_string()).status().expect("kill").success();
    assert!(ok, "kill -{sig} {}", child.id());
}

/// A port on 127.0.0.1 that was free a moment ago, below the kernel's ephemeral range
/// (32768 and up on Linux): a port from that range, once released, can be handed to any
/// outgoing connection (another test's Zenoh session) before the host meant to listen on
/// it does. Ports go round 20000..32000 from a start drawn from the process id.
pub fn free_port() -> u16 {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let base = (std::process::id().wrapping_mul(2654435761) % 12000) as u32;
    for _ in 0..12000 {
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        let port = 20000 + ((base + k * 7) % 12000) as u16;
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
            return port;
        }
    }
    panic!("no free port in 20000..32000 on 127.0.0.1");
}

/// Whether `python3` imports these modules, or why not (`pip` names the packages to
/// install): the tests that use Python skip with that reason where it is missing.
pub fn python_imports(modules: &str, pip: &str) -> Result<(), String> {
    let o = Command::new("python3").args(["-c", &format!("import {modules}")]).output().map_err(|e| format!("no python3 ({e})"))?;
    if o.status.success() {
        Ok(())
    } else {
        let why = String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("").to_string();
        Err(format!("python3 cannot import {modules} ({why}; `python3 -m pip install {pip}`)"))
    }
}

/// A model fitted by the main job's CI pipeline (its demonstrations and fit), once per test
/// process, in `suite`'s folder under cargo's `CARGO_TARGET_TMPDIR` (its demonstrations
/// beside it, under `demos/`): the tests of a suite share it for the process's life, which
/// a scratch folder's guard in a static would outlive, and the next run writes over it.
pub fn main_job_model(suite: &str) -> &'static Path {
    static MODEL: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    MODEL.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("supple-{suite}-main_job"));
        let _ = std::fs::remove_dir_all(&dir);
        let o = finish(start(&["run", "pipelines/assembly/ci.ron", "--out", dir.to_str().unwrap(), "--quiet"]), Duration::from_secs(300)).0;
        assert!(o.status.success(), "the main job: {}", text(&o.stderr));
        dir.join("fit/model-wls-higham.ron")
    })
}

/// A reproduction figure of `reproduction_figures`' JSON.
pub fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

pub fn counter(stats: &serde_json::Value, node: &str, name: &str) -> u64 {
    let n = stats["nodes"].as_array().unwrap().iter().find(|n| n["node"] == node).unwrap_or_else(|| panic!("no node {node}"));
    n["counters"][name].as_u64().unwrap_or_else(|| panic!("no counter {name} of {node}: {n}"))
}

/// The sensor nodes' addresses (`pipelines/assembly/sensors.ron`, `pipelines/assembly-lab.ron`), free ports on 127.0.0.1 over the file's.
pub fn sensor_ports() -> Vec<String> {
    let p = || free_port();
    let (cmd, data, rdt, page) = (p(), p(), p(), p());
    [
        format!("motive.command=\"127.0.0.1:{cmd}\""),
        format!("motive.data=Multicast(group: \"239.255.42.99:{data}\", interface: \"127.0.0.1\", ttl: 0)"),
        format!("mocap.server=\"127.0.0.1:{cmd}\""),
        format!("ftsim.listen=\"127.0.0.1:{rdt}\""),
        format!("ftsim.page=Some(\"127.0.0.1:{page}\")"),
        format!("ft.sensor=\"127.0.0.1:{rdt}\""),
        format!("ft.calibration_page=Some(\"127.0.0.1:{page}\")"),
    ]
    .into_iter()
    .flat_map(|s| ["--set".to_string(), s])
    .collect()
}

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Held by a test whose bounds are timing (a safe mode within 0.4 s, samples that must
/// all arrive): such tests of one binary run one at a time, not beside each other on a
/// 2-core machine, while the light ones run alongside.
pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Waits at most `bound` for a helper process (not the one under test) to end; past it,
/// kills it by its id and says so, without failing the test.
pub fn finish_helper(mut child: Child, bound: Duration, what: &str) {
    if exited_within(&mut child, bound) {
        return;
    }
    let _ = child.kill();
    let _ = child.wait();
    eprintln!("note: {what} (pid {}) had not exited {bound:?} after SIGINT; killed", child.id());
}

/// Writes a CSV demonstration: D = 9 (x, F, T), P = 2 (base, a moved frame), a spring
/// of stiffness `k` (isotropic) pulling towards a point fixed in the moved frame.
pub fn write_demo(path: &Path, seed: u64, rows: usize, k: f64) {
    let mut x: u64 = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut s = String::from("t");
    for c in 0..9 {
        s.push_str(&format!(",xi_{c}"));
    }
    for j in 0..2 {
        for r in 0..9 {
            for c in 0..9 {
                s.push_str(&format!(",A{j}_{r}_{c}"));
            }
        }
        for r in 0..9 {
            s.push_str(&format!(",b{j}_{r}"));
        }
    }
    s.push('\n');
    let p = [0.5 + rnd() * 0.2, rnd() * 0.2, 0.3 + rnd() * 0.1];
    for n in 0..rows {
        let off = [rnd() * 0.04, rnd() * 0.04, rnd() * 0.04];
        let xx = [p[0] - off[0], p[1] - off[1], p[2] - off[2]];
        let f = [k * off[0] + rnd() * 0.2, k * off[1] + rnd() * 0.2, k * off[2] + rnd() * 0.2];
        let mut row = vec![n as f64 * 0.01];
        row.extend_from_slice(&xx);
        row.extend_from_slice(&f);
        row.extend_from_slice(&[rnd() * 0.1, rnd() * 0.1, rnd() * 0.1]);
        for j in 0..2 {
            for r in 0..9 {
                for c in 0..9 {
                    row.push(if r == c { 1.0 } else { 0.0 });
                }
            }
            // b: the frame's origin on the position part, for frame 1 only
            row.extend((0..9).map(|r| if j == 1 && r < 3 { p[r] } else { 0.0 }));
        }
        s.push_str(&row.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(","));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

/// A process's resident memory, KiB (`VmRSS`; 0 once it has ended).
pub fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.split_whitespace().next()?.parse().ok()).unwrap_or(0)
}
