//! Stopping a run as a user does: real `supple run` processes on the wall clock, stopped
//! with SIGINT, SIGTERM, two SIGINTs or SIGKILL, and what each leaves behind, read with
//! supple's reader and, where Python has the `mcap` packages, with theirs.
//!
//! Every wait here is bounded (a process that outlives its bound is killed and the test
//! fails); signals go only to the processes the test started, by their id.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod support;
use support::{finish, root, signal, start, text};

fn tmp(name: &str) -> supple_testing::Scratch {
    support::tmp("stop", name)
}

/// Waits (at most 20 s) until `path` exists; returns when it appeared.
fn appears(path: &Path) -> Instant {
    let t0 = Instant::now();
    while !path.exists() {
        assert!(t0.elapsed() < Duration::from_secs(20), "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(5));
    }
    Instant::now()
}

/// A 1 kHz wall-clock pipeline of 30 s recording a signal to MCAP and CSV.
fn wall_pipeline(dir: &Path) -> PathBuf {
    let f = dir.join("wall.ron");
    std::fs::write(
        &f,
        r#"Pipeline(
    name: "wall",
    clock: Wall(rate_hz: 1000, duration_s: Some(30.0)),
    nodes: { "gen": (plugin: "signal", params: (shape: Sine, amplitude: [1, 0, 0, 0, 0, 0], noise_std: 0.1)) },
    recordings: [(file: "gen.mcap", ports: ["gen.out"]), (file: "gen.csv", ports: ["gen.out"])],
)"#,
    )
    .unwrap();
    f
}

/// Python with the `mcap` and `mcap-ros2-support` packages, or why not.
fn python_mcap() -> Result<(), String> {
    support::python_imports("mcap, mcap_ros2", "mcap mcap-ros2-support")
}

/// Runs a Python snippet with `path` as its argument; its stdout.
fn python(script: &str, path: &Path) -> String {
    let out = Command::new("python3").args(["-c", script, path.to_str().unwrap()]).output().expect("python3");
    assert!(out.status.success(), "python: {}", text(&out.stderr));
    text(&out.stdout)
}

/// Every message, decoded by the ros2 reader of a finished file: count and last stamp.
const PY_FINISHED: &str = r#"
import sys
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
with open(sys.argv[1], "rb") as f:
    r = make_reader(f, decoder_factories=[DecoderFactory()])
    n = 0
    for _, _, m, d in r.iter_decoded_messages():
        n += 1
        last = m.log_time
    print(n, r.get_summary().statistics.message_count, last)
"#;

/// Streams an unfinished file as the Python reader allows (no summary to seek by): the
/// messages up to where it ends, then the reader's complaint.
const PY_UNFINISHED: &str = r#"
import sys
from mcap.reader import NonSeekingReader
n, last, why = 0, 0, "none"
with open(sys.argv[1], "rb") as f:
    try:
        for _, _, m in NonSeekingReader(f).iter_messages(log_time_order=False):
            n += 1
            last = m.log_time
    except Exception as e:
        why = type(e).__name__
print(n, last, why)
"#;

fn stats(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("stats.json")).expect("stats.json")).expect("stats.json parses")
}

fn interrupted_run_keeps_everything(sig: &str, code: i32) {
    let dir = tmp(sig);
    let f = wall_pipeline(&dir);
    let out = dir.join("out");
    let child = start(&["run", f.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    appears(&out.join("gen.mcap.tmp"));
    std::thread::sleep(Duration::from_millis(1000));
    signal(&child, sig);
    let (o, took) = finish(child, Duration::from_secs(10));
    let (stdout, stderr) = (text(&o.stdout), text(&o.stderr));
    assert_eq!(o.status.code(), Some(code), "{sig}: {stderr}");
    assert!(took < Duration::from_secs(3), "{sig}: the stop took {took:?}");
    let last = stdout.lines().last().unwrap_or_default();
    assert!(last.starts_with(&format!("interrupted by SIG{sig}")) && last.contains("gen.mcap, gen.csv, stats.json"), "{sig}: {stdout}");
    // complete files under their names, nothing left half-written
    assert!(!out.join("gen.mcap.tmp").exists() && !out.join("gen.csv.tmp").exists());
    let s = stats(&out);
    assert_eq!(s["interrupted"], true);
    let ticks = s["ticks"].as_u64().unwrap();
    // a second of a 1 kHz clock (fewer ticks when a loaded machine starts some late)
    assert!(ticks >= 200, "{sig}: only {ticks} ticks ran");
    // every message up to the stop: one per tick, in order, none dropped
    let rec = supple_recording::read_recording(&out.join("gen.mcap")).expect("a finished recording");
    assert_eq!(rec.messages.len() as u64, ticks, "{sig}: one message per tick");
    assert!(rec.messages.windows(2).all(|w| w[1].1 > w[0].1));
    let rec_node = s["nodes"].as_array().unwrap().iter().find(|n| n["node"] == "record:gen.mcap").unwrap();
    assert_eq!(rec_node["counters"]["dropped"], 0);
    let csv = std::fs::read_to_string(out.join("gen.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, ticks + 1, "{sig}: a header and one row per tick");
    match python_mcap() {
        Ok(()) => {
            let py = python(PY_FINISHED, &out.join("gen.mcap"));
            let v: Vec<u64> = py.split_whitespace().map(|x| x.parse().unwrap()).collect();
            assert_eq!((v[0], v[1]), (ticks, ticks), "{sig}: python reads {py}");
            assert_eq!(v[2], rec.messages.last().unwrap().1);
        }
        Err(why) => eprintln!("skipped the Python reader: {why}"),
    }
}

#[test]
fn sigint_stops_cleanly_with_exit_130() {
    interrupted_run_keeps_everything("INT", 130);
}

#[test]
fn sigterm_stops_cleanly_with_exit_143() {
    interrupted_run_keeps_everything("TERM", 143);
}

#[test]
fn sigkill_leaves_a_recording_readable_up_to_its_last_chunk() {
    let dir = tmp("kill");
    let f = wall_pipeline(&dir);
    let out = dir.join("out");
    let child = start(&["run", f.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let t0 = appears(&out.join("gen.mcap.tmp"));
    std::thread::sleep(Duration::from_millis(3300));
    let ran = t0.elapsed().as_secs_f64();
    signal(&child, "KILL");
    let (o, _) = finish(child, Duration::from_secs(10));
    assert_eq!(o.status.code(), None, "killed by a signal");
    let tmp_file = out.join("gen.mcap.tmp");
    // everything older than the chunk bound (1 s of log time) is there: the run had been
    // going for `ran` s since its file appeared (the clock starts after that)
    let (rec, unfinished) = supple_recording::read_recording_partial(&tmp_file).expect("readable");
    assert!(unfinished.is_some());
    // log times are Unix time on the wall clock: measured from the first message (tick 0)
    let first = rec.messages.first().expect("messages").1;
    let last = (rec.messages.last().expect("messages").1 - first) as f64 * 1e-9;
    // (0.5 s of slack: the start of the clock after the file, and the writer thread's
    // turn on a loaded machine)
    assert!(last >= ran - 1.0 - 0.5, "read up to {last:.3} s of a run killed after {ran:.3} s");
    let n = rec.messages.len();
    // in order and without a hole (a lost chunk would leave one of a second or so)
    assert!(rec.messages.windows(2).all(|w| w[1].1 > w[0].1 && w[1].1 - w[0].1 < 50_000_000), "contiguous");
    // the strict reader refuses it, saying why and what to do
    let e = supple_recording::read_recording(&tmp_file).unwrap_err().to_string();
    assert!(e.contains("unfinished") && e.contains("supple recover"), "{e}");
    // replay reads it, with a warning
    let o = Command::new(env!("CARGO_BIN_EXE_supple")).args(["replay", tmp_file.to_str().unwrap(), "--summary"]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("unfinished") && text(&o.stdout).contains(&format!("{n} messages")), "{}", text(&o.stdout));
    // the CSV ends after a whole row
    let csv = std::fs::read_to_string(out.join("gen.csv.tmp")).unwrap();
    assert!(csv.ends_with('\n') && csv.lines().skip(1).all(|l| l.split(',').count() == 7), "whole rows only");
    assert!(csv.lines().count() >= 1000, "{} rows", csv.lines().count());
    let py = python_mcap();
    if let Err(why) = &py {
        eprintln!("skipped the Python reader: {why}");
    } else {
        let s = python(PY_UNFINISHED, &tmp_file);
        let v: Vec<&str> = s.split_whitespace().collect();
        assert_eq!(v[0].parse::<usize>().unwrap(), n, "python streams as many messages: {s}");
    }
    // supple recover completes it
    let o = Command::new(env!("CARGO_BIN_EXE_supple")).args(["recover", tmp_file.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let said = text(&o.stdout);
    assert!(
        said.contains(&format!("recovered {n} messages")) && said.contains(&format!("log times {:.3} s to", first as f64 * 1e-9)),
        "{said}"
    );
    let done = out.join("gen.mcap");
    let again = supple_recording::read_recording(&done).expect("a finished file");
    assert_eq!(again.messages, rec.messages);
    if py.is_ok() {
        let s = python(PY_FINISHED, &done);
        let v: Vec<u64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
        assert_eq!((v[0], v[1]), (n as u64, n as u64), "{s}");
    }
    // recover never overwrites
    let o = Command::new(env!("CARGO_BIN_EXE_supple")).args(["recover", tmp_file.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("exists"), "{}", text(&o.stderr));
    // and refuses what is not a recording
    let junk = dir.join("junk.mcap.tmp");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_supple")).args(["recover", junk.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("junk.mcap.tmp") && !dir.join("junk.mcap").exists(), "{}", text(&o.stderr));
}

#[test]
fn a_second_sigint_aborts_at_once_naming_the_unfinished_recordings() {
    let dir = tmp("double");
    let out = dir.join("out");
    // the arm takes 30 s to wind down: the first SIGINT starts that, the second cuts it
    let child = start(&[
        "run",
        "pipelines/lwr_float.ron",
        "--set",
        "clock=Wall(rate_hz: 1000, duration_s: Some(60.0))",
        "--set",
        "lwr.stop_ramp_s=30.0",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    appears(&out.join("lwr.mcap.tmp"));
    // past the first chunk's second of log time, so a chunk is on disk when it aborts
    std::thread::sleep(Duration::from_millis(1500));
    signal(&child, "INT");
    std::thread::sleep(Duration::from_millis(500));
    signal(&child, "INT");
    let (o, took) = finish(child, Duration::from_secs(10));
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{e}");
    assert!(took < Duration::from_secs(2), "aborting took {took:?}");
    assert!(e.contains("SIGINT again: aborting") && e.contains("lwr.mcap.tmp"), "{e}");
    // the aborted recording is readable up to its last chunk
    let (rec, unfinished) = supple_recording::read_recording_partial(&out.join("lwr.mcap.tmp")).unwrap();
    assert!(unfinished.is_some() && !rec.messages.is_empty());
}

#[test]
fn a_staged_run_stops_after_the_run_in_progress_and_names_what_did_not_run() {
    let dir = tmp("stages");
    let f = wall_pipeline(&dir);
    let s = dir.join("s.ron");
    std::fs::write(
        &s,
        format!(
            r#"Stages(name: "s", stages: [
    Runs(name: "first", pipeline: {p:?}, repeat: 3),
    Runs(name: "second", pipeline: {p:?}),
])"#,
            p = f.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let child = start(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    appears(&out.join("first/00/gen.mcap.tmp"));
    std::thread::sleep(Duration::from_millis(700));
    signal(&child, "INT");
    let (o, _) = finish(child, Duration::from_secs(10));
    let stdout = text(&o.stdout);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    let last = stdout.lines().last().unwrap_or_default();
    assert!(last.contains("interrupted by SIGINT during stage first") && last.contains("did not run: second"), "{stdout}");
    // the run in progress is whole; the later ones were never made
    assert!(supple_recording::read_recording(&out.join("first/00/gen.mcap")).is_ok());
    assert!(!out.join("first/01").exists() && !out.join("second").exists());
    assert!(out.join("stages.json").exists());
}

/// The issue's scene: the simulated arm holding the table while a person screws a leg in,
/// on the wall clock, stopped with SIGINT mid-screwing. The commanded stiffness must ramp
/// from the stiff level to the safe one over the policy's `ramp_s` (0.5 s by default)
/// before the process exits, and the recording must show it.
#[test]
fn sigint_while_screwing_ramps_the_stiffness_to_the_safe_value_before_exiting() {
    let dir = tmp("screwing");
    // a model: the reduced main job (its demonstrations and fit)
    let learnt = dir.join("learnt");
    let o = Command::new(env!("CARGO_BIN_EXE_supple"))
        .args(["run", "pipelines/assembly/ci.ron", "--out", learnt.to_str().unwrap(), "--quiet"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let model = learnt.join("fit/model-wls-higham.ron");
    let out = dir.join("out");
    let set_model = format!("policy.model={:?}", model.display().to_string());
    let set_view = format!("view.model=Some({:?})", model.display().to_string());
    let child = start(&[
        "run",
        "pipelines/assembly/reproduce.ron",
        "--set",
        "clock=Wall(rate_hz: 1000, duration_s: None)",
        "--set",
        &set_model,
        "--set",
        &set_view,
        "--set",
        "scene.situation=Leg(2)",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    appears(&out.join("reproduction.mcap.tmp"));
    // the table is moved for about 3 s, the leg handed over in about 0.4 s, then screwed
    // for about 5 s: 5.5 s in, the person is screwing
    std::thread::sleep(Duration::from_millis(5500));
    signal(&child, "INT");
    let (o, _) = finish(child, Duration::from_secs(15));
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    let s = stats(&out);
    let wind_down = s["stopping_ticks"].as_u64().unwrap();
    // both the policy and the arm ramp over 0.5 s: at most 500 ticks of 1 kHz, fewer when
    // a loaded machine starts ticks late (a late tick covers more than a millisecond);
    // the ramp's duration is checked in time below
    assert!((1..=510).contains(&wind_down), "{wind_down} ticks to stop");
    let rec = supple_recording::read_recording(&out.join("reproduction.mcap")).unwrap();
    let cmd = rec.topic("/policy/cmd").unwrap();
    let truth = rec.topic("/scene/truth").unwrap();
    let mut series = vec![]; // (t, trace, safe mode)
    let mut blend = vec![]; // (t, the teacher's stiff weight: 1 while screwing)
    for (ti, _, m) in &rec.messages {
        if let supple_msgs::Msg::Impedance(i) = m {
            let t = i.header.stamp.as_secs_f64();
            if *ti == cmd {
                series.push((t, i.stiffness[0] + i.stiffness[4] + i.stiffness[8], i.safe_mode));
            } else if *ti == truth {
                blend.push((t, i.activations.get(1).copied().unwrap_or(0.0)));
            }
        }
    }
    // the last entry into safe mode (the policy also starts in it, waiting for its inputs)
    let first_safe = (1..series.len()).rev().find(|&k| series[k].2 && !series[k - 1].2).expect("the stop's safe command");
    let (t_stop, k_before) = (series[first_safe].0, series[first_safe - 1].1);
    let b = blend.iter().rev().find(|x| x.0 <= t_stop).unwrap().1;
    assert!(b > 0.99, "the signal came while screwing (teacher's blend {b:.2} at {t_stop:.3} s)");
    assert!(k_before > 2000.0, "stiff before the stop: trace {k_before:.0} N/m");
    let ramp = &series[first_safe..];
    // monotonic down to 3 × safe_stiffness (200 N/m isotropic), reached after ramp_s
    assert!(ramp.windows(2).all(|w| w[1].1 <= w[0].1 + 1e-9), "the ramp goes down");
    let end = ramp.last().unwrap();
    assert!((end.1 - 600.0).abs() < 1e-6 && end.2, "ends at the safe stiffness: {end:?}");
    // reached at the first tick 0.5 s or more after the stop began (a late tick on a
    // loaded machine comes some milliseconds after that)
    let reached = ramp.iter().find(|x| (x.1 - 600.0).abs() < 1e-6).unwrap().0;
    let took = reached - t_stop;
    assert!((0.5 - 1e-6..0.6).contains(&took), "ramped over {took:.3} s");
    // it went through the middle, not in a jump
    assert!(ramp.iter().any(|x| x.1 < k_before * 0.75 && x.1 > k_before * 0.25 + 600.0 * 0.75));
}
