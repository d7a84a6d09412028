//! Fitting from recorded demonstrations: [`run`] is what `supple fit` calls once it has
//! parsed its flags (CSV or MCAP demonstrations → a TP-GMM, optionally with stiffness),
//! and [`FitJob`] is the `tpgmm-fit` stage of a staged file (a stage's MCAP recordings →
//! one model per estimator, with their errors against a truth topic where one is
//! recorded). Both read MCAP demonstrations with [`read_mcap_demo`].

use crate::data::pose_frame;
use crate::{FitOptions, Init, TaskData};
use std::path::{Path, PathBuf};
use supple_msgs::Msg;
use supple_plugin_api::{CheckedEstimator, DeclaredParams, Estimators, Params};
use supple_recording::read_recording;
use supple_stiffness::relative_frobenius;

/// What `fit` is asked to do.
#[derive(Debug, Clone)]
pub struct FitArgs {
    /// Files or folders of demonstrations.
    pub demos: Vec<PathBuf>,
    /// `K` or `A..B`.
    pub components: String,
    /// How K is chosen from a range.
    pub select: Select,
    /// P.
    pub frames: usize,
    /// EM settings.
    pub opts: FitOptions,
    /// Estimator name.
    pub estimator: Option<String>,
    /// Estimator parameters (RON).
    pub estimator_params: String,
    /// Force variables for the estimator.
    pub force_vars: [usize; 3],
    /// The arm's stiffness limit, N/m: an estimate with a larger eigenvalue is refused
    /// (None: no bound; the LWR's is `supple_plugin_api::LWR_MAX_TRANSLATIONAL_STIFFNESS`).
    pub max_stiffness: Option<f64>,
    /// Model output.
    pub out: PathBuf,
    /// JSON export.
    pub json: Option<PathBuf>,
    /// MCAP topic of the tool pose.
    pub pose_topic: String,
    /// MCAP topic of the wrench.
    pub wrench_topic: String,
    /// MCAP topics of the moving frames, in frame order after the base.
    pub frame_topics: Vec<String>,
    /// MCAP demonstrations: take time steps at most this often, Hz (all poses if None).
    pub sample_hz: Option<f64>,
    /// MCAP demonstrations: leave out time steps whose latest frame pose is older than
    /// this, s (a motion-capture dropout freezes the frame where it was last seen; a
    /// model learnt from those steps places the frame wrongly). None keeps them.
    pub max_frame_age_s: Option<f64>,
}

/// The command's defaults (its flags' defaults; no demonstrations, K or output yet): what
/// a front-end fills in the rest of.
impl Default for FitArgs {
    fn default() -> Self {
        FitArgs {
            demos: vec![],
            components: String::new(),
            select: Select::default(),
            frames: 1,
            opts: FitOptions::default(),
            estimator: None,
            estimator_params: "()".into(),
            force_vars: [3, 4, 5],
            max_stiffness: None,
            out: PathBuf::new(),
            json: None,
            pose_topic: "/lwr/tool".into(),
            wrench_topic: "/ft/wrench".into(),
            frame_topics: vec![],
            sample_hz: None,
            max_frame_age_s: None,
        }
    }
}

/// How `fit` chooses K from a range `A..B`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Select {
    /// The lowest BIC on all the data ([`crate::select_by_bic`]).
    #[default]
    Bic,
    /// The highest mean held-out log-likelihood, leaving one demonstration out at a time
    /// ([`crate::select_by_cv`]).
    Cv,
}

/// `bic` or `cv`, for `--select`.
pub fn parse_select(s: &str) -> Result<Select, String> {
    match s {
        "bic" => Ok(Select::Bic),
        "cv" => Ok(Select::Cv),
        _ => Err(format!("`{s}`: expected bic or cv")),
    }
}

/// Input problems (exit 2) and failures (exit 1).
#[derive(Debug)]
pub enum FitFailure {
    /// Bad input.
    Invalid(String),
    /// Failed while fitting.
    Failed(String),
}

fn components_range(s: &str) -> Result<std::ops::RangeInclusive<usize>, String> {
    let bad = || format!("--components {s}: expected a number K or a range A..B");
    if let Some((a, b)) = s.split_once("..") {
        let a: usize = a.trim().parse().map_err(|_| bad())?;
        let b: usize = b.trim().trim_start_matches('=').parse().map_err(|_| bad())?;
        if a == 0 || b < a {
            return Err(bad());
        }
        Ok(a..=b)
    } else {
        let k: usize = s.trim().parse().map_err(|_| bad())?;
        if k == 0 {
            return Err(bad());
        }
        Ok(k..=k)
    }
}

/// The demonstration files `paths` name: files as given, and each folder's .csv and
/// .mcap files in name order.
pub fn demo_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = vec![];
    for p in paths {
        if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: cannot list: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| matches!(f.extension().and_then(|e| e.to_str()), Some("csv") | Some("mcap")))
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(format!("{}: no .csv or .mcap demonstrations in this folder", p.display()));
            }
            out.extend(files);
        } else if p.exists() {
            out.push(p.clone());
        } else {
            return Err(format!("{}: no such file or folder", p.display()));
        }
    }
    if out.is_empty() {
        return Err("no demonstrations given (--demos)".into());
    }
    Ok(out)
}

/// Fits every K in `range` and keeps the one `select` chooses, with each criterion's
/// curve over K as the JSON fields `selected_by`, `bic_by_components` and, for cv,
/// `cv_by_components` (what `supple fit` prints and the `tpgmm-fit` job writes).
pub fn select_components(
    data: &TaskData,
    range: std::ops::RangeInclusive<usize>,
    select: Select,
    opts: &FitOptions,
    progress: impl FnMut(usize, usize, f64),
) -> Result<(crate::Fit, serde_json::Map<String, serde_json::Value>), crate::em::FitError> {
    let bic_curve = |bics: &[(usize, f64)]| bics.iter().map(|(k, b)| serde_json::json!({"components": k, "bic": b})).collect::<Vec<_>>();
    let mut curves = serde_json::Map::new();
    let fit = match select {
        Select::Bic => {
            let (f, bics) = crate::select_by_bic(data, range, opts, progress)?;
            curves.insert("selected_by".into(), "bic".into());
            curves.insert("bic_by_components".into(), bic_curve(&bics).into());
            f
        }
        Select::Cv => {
            let sel = crate::select_by_cv(data, range, opts, progress)?;
            curves.insert("selected_by".into(), "cv".into());
            curves.insert("bic_by_components".into(), bic_curve(&sel.bics).into());
            let cv: Vec<_> = sel
                .scores
                .iter()
                .map(|s| serde_json::json!({"components": s.components, "mean_heldout_log_likelihood": s.mean, "per_demo": s.per_demo}))
                .collect();
            curves.insert("cv_by_components".into(), cv.into());
            sel.fit
        }
    };
    Ok((fit, curves))
}

/// Reads demonstration files (CSV or MCAP, by extension) on up to `threads` threads (0:
/// as many as the machine has, at most one per file) and joins them in the files' order.
/// `progress` is called on this thread with (bytes read, bytes in all) about every 50 ms.
/// The first file's error in the files' order is the one returned.
pub fn load_demos(files: &[PathBuf], args: &FitArgs, threads: usize, progress: &mut dyn FnMut(u64, u64)) -> Result<TaskData, String> {
    use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
    use std::sync::Mutex;
    let total: u64 = files.iter().filter_map(|f| std::fs::metadata(f).ok()).map(|m| m.len()).sum();
    let threads = if threads == 0 { std::thread::available_parallelism().map(|t| t.get()).unwrap_or(1) } else { threads };
    let threads = threads.min(files.len()).max(1);
    let next = AtomicUsize::new(0);
    let done = AtomicU64::new(0);
    let parts: Mutex<Vec<Option<Result<TaskData, String>>>> = Mutex::new((0..files.len()).map(|_| None).collect());
    let work = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        let Some(f) = files.get(i) else { break };
        let mut part = TaskData::new(0, args.frames);
        let r = match f.extension().and_then(|e| e.to_str()) {
            Some("mcap") => {
                let r = read_mcap_demo(f, args, &mut part);
                done.fetch_add(std::fs::metadata(f).map(|m| m.len()).unwrap_or(0), Ordering::Relaxed);
                r
            }
            _ => crate::data::read_csv_with_progress(f, &mut part, &mut |b| {
                done.fetch_add(b, Ordering::Relaxed);
            })
            .map_err(|e| e.to_string()),
        };
        parts.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r.map(|()| part));
    };
    // each thread says when it has finished, so that the load ends with the last file, not
    // at the next of the progress's 50 ms
    let (finished_tx, finished) = std::sync::mpsc::channel::<()>();
    std::thread::scope(|s| {
        for _ in 0..threads {
            let tx = finished_tx.clone();
            let work = &work;
            s.spawn(move || {
                work();
                let _ = tx.send(());
            });
        }
        drop(finished_tx);
        loop {
            progress(done.load(Ordering::Relaxed), total);
            match finished.recv_timeout(std::time::Duration::from_millis(50)) {
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            }
        }
    });
    progress(done.load(Ordering::Relaxed), total);
    // joined in order; each part is dropped once appended, so the peak is the data and one part
    let mut data: Option<TaskData> = None;
    for r in parts.into_inner().unwrap_or_else(|e| e.into_inner()) {
        let part = r.unwrap_or_else(|| Err("a loading thread stopped before its file".into()))?;
        match &mut data {
            None => data = Some(part),
            Some(all) => all.append(part).map_err(|e| e.to_string())?,
        }
    }
    data.ok_or_else(|| "no demonstrations given (--demos)".into())
}

/// A frame's pose as the data take it: rotation (rows) and origin.
type FramePose = ([[f64; 3]; 3], [f64; 3]);

/// Reads an MCAP demonstration: one time step per message on the pose topic, with the
/// latest wrench and frame poses at that time (ξ = [x; F; T], D = 9; frame 0 is the
/// robot base, A = I; frame j ≥ 1 comes from frame topic j − 1, A = blockdiag(R, R, R)).
pub fn read_mcap_demo(path: &Path, args: &FitArgs, data: &mut TaskData) -> Result<(), String> {
    let name = path.display().to_string();
    // the pose, wrench and frame topics only: the others are not decoded
    let mut keep: Vec<&str> = vec![args.pose_topic.as_str(), args.wrench_topic.as_str()];
    keep.extend(args.frame_topics.iter().map(String::as_str));
    let rec = supple_recording::read_recording_topics(path, &keep).map_err(|e| e.to_string())?;
    let topic = |t: &str| {
        rec.topic(t).ok_or_else(|| {
            let have: Vec<&str> = rec.topics.iter().map(|t| t.name.as_str()).collect();
            format!("{name}: no topic `{t}`; the recording has {}", have.join(", "))
        })
    };
    let pose_t = topic(&args.pose_topic)?;
    let wrench_t = topic(&args.wrench_topic)?;
    let frame_ts: Vec<usize> = args.frame_topics.iter().map(|t| topic(t)).collect::<Result<_, _>>()?;
    if data.dim == 0 {
        data.dim = 9;
    }
    if data.dim != 9 || data.frames != 1 + frame_ts.len() {
        return Err(format!(
            "{name}: an MCAP demonstration gives D = 9 and P = 1 + {} frame topics; expected D = {} and --frames {}",
            frame_ts.len(),
            data.dim,
            data.frames
        ));
    }
    let d = 9;
    let mut wrench: Option<[f64; 6]> = None;
    let mut frames: Vec<Option<FramePose>> = vec![None; frame_ts.len()];
    let mut frame_stamps = vec![f64::NEG_INFINITY; frame_ts.len()];
    let (mut t, mut xi, mut a, mut b) = (vec![], vec![], vec![], vec![]);
    let mut ab = vec![0.0; d * d];
    let mut bb = vec![0.0; d];
    for (ti, _, m) in &rec.messages {
        match m {
            Msg::WrenchStamped(w) if *ti == wrench_t => {
                let (f, q) = (w.wrench.force, w.wrench.torque);
                wrench = Some([f.x, f.y, f.z, q.x, q.y, q.z]);
            }
            Msg::PoseStamped(ps) if frame_ts.contains(ti) => {
                let j = frame_ts.iter().position(|x| x == ti).expect("contained");
                let rr = crate::node::rotation(&ps.pose.orientation)
                    .ok_or_else(|| format!("{name}: a pose on `{}` has a zero quaternion", rec.topics[*ti].name))?;
                frames[j] = Some((rr, [ps.pose.position.x, ps.pose.position.y, ps.pose.position.z]));
                frame_stamps[j] = ps.header.stamp.as_secs_f64();
            }
            Msg::PoseStamped(ps) if *ti == pose_t => {
                let (Some(w), true) = (wrench, frames.iter().all(|f| f.is_some())) else { continue };
                let now = ps.header.stamp.as_secs_f64();
                if let Some(max) = args.max_frame_age_s {
                    if frame_stamps.iter().any(|&s| now - s > max) {
                        continue;
                    }
                }
                if let (Some(hz), Some(last)) = (args.sample_hz, t.last()) {
                    if now - last < 1.0 / hz - 1e-9 {
                        continue;
                    }
                }
                t.push(now);
                let x = ps.pose.position;
                xi.extend_from_slice(&[x.x, x.y, x.z]);
                xi.extend_from_slice(&w);
                // frame 0: the robot base
                for r in 0..d {
                    for c in 0..d {
                        a.push(if r == c { 1.0 } else { 0.0 });
                    }
                }
                b.extend_from_slice(&[0.0; 9]);
                for (r, pos) in frames.iter().flatten() {
                    pose_frame(r, *pos, d, &mut ab, &mut bb);
                    a.extend_from_slice(&ab);
                    b.extend_from_slice(&bb);
                }
            }
            _ => {}
        }
    }
    if t.is_empty() {
        return Err(format!("{name}: no time step has a pose, a wrench and every frame"));
    }
    data.push_demo(&name, &t, &xi, &a, &b, None).map_err(|e| e.to_string())
}

/// Runs `supple fit` with the estimators the command's registry knows; `load_progress`
/// is called while the demonstrations load with (bytes read, bytes in all), and
/// `progress` after each E-step with (K, iteration, mean log-likelihood). Returns the
/// JSON summary (the command prints it as the last line of stdout).
pub fn run(
    args: &FitArgs,
    estimators: &Estimators,
    load_progress: &mut dyn FnMut(u64, u64),
    progress: &mut dyn FnMut(usize, usize, f64),
) -> Result<serde_json::Value, FitFailure> {
    let range = check_args(args)?;
    // the estimator and the output files are checked before any work
    let estimator = make_estimator(args, estimators)?;
    prepare_output("--out", &args.out).map_err(FitFailure::Invalid)?;
    if let Some(j) = &args.json {
        prepare_output("--json", j).map_err(FitFailure::Invalid)?;
    }
    let (data, loaded) = load_files(&args.demos, args, load_progress).map_err(FitFailure::Invalid)?;
    let (model, summary) = fit_data(&data, args, range, estimator.as_ref(), loaded, progress)?;
    model.save(&args.out).map_err(|e| FitFailure::Failed(e.to_string()))?;
    if let Some(j) = &args.json {
        model.save_json(j).map_err(|e| FitFailure::Failed(e.to_string()))?;
    }
    Ok(summary)
}

/// Reads the demonstrations `paths` name (files, and folders' .csv and .mcap files) on
/// every core, with how long it took and how many bytes of file it read; `progress` as
/// for [`load_demos`].
pub fn load_files(paths: &[PathBuf], args: &FitArgs, progress: &mut dyn FnMut(u64, u64)) -> Result<(TaskData, Loaded), String> {
    let files = demo_files(paths)?;
    let t_load = std::time::Instant::now();
    let data = load_demos(&files, args, 0, progress)?;
    let bytes = files.iter().filter_map(|f| std::fs::metadata(f).ok()).map(|m| m.len()).sum();
    Ok((data, Loaded { seconds: t_load.elapsed().as_secs_f64(), bytes }))
}

/// Checks what needs no data (K or its range, P, the positive numbers) and returns the
/// range of K.
pub fn check_args(args: &FitArgs) -> Result<std::ops::RangeInclusive<usize>, FitFailure> {
    let range = components_range(&args.components).map_err(FitFailure::Invalid)?;
    if args.frames == 0 {
        return Err(FitFailure::Invalid("--frames must be at least 1".into()));
    }
    for (flag, v) in [("--sample-hz", args.sample_hz), ("--max-frame-age", args.max_frame_age_s), ("--max-stiffness", args.max_stiffness)] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(FitFailure::Invalid(format!("{flag} {v}: expected a positive number")));
            }
        }
    }
    Ok(range)
}

/// The estimator `args` names, made with its parameters and bounded by the arm's limit.
pub fn make_estimator(args: &FitArgs, estimators: &Estimators) -> Result<Option<CheckedEstimator>, FitFailure> {
    let Some(name) = &args.estimator else { return Ok(None) };
    let e = estimators
        .create(name, &Params::from_ron(&args.estimator_params))
        .map_err(|e| FitFailure::Invalid(format!("--estimator {name}: {e}")))?;
    Ok(Some(e.with_max_eigenvalue(args.max_stiffness.unwrap_or(f64::INFINITY))))
}

/// How the demonstrations were loaded, for the summary.
#[derive(Clone, Copy, Debug, Default)]
pub struct Loaded {
    /// Seconds spent reading them.
    pub seconds: f64,
    /// Bytes of file read (0 for data handed over in memory).
    pub bytes: u64,
}

/// The fit of loaded demonstrations, as `supple fit` makes it: K chosen from `range`, the
/// stiffness estimated where an estimator is given, and the JSON summary.
pub fn fit_data(
    data: &TaskData,
    args: &FitArgs,
    range: std::ops::RangeInclusive<usize>,
    estimator: Option<&CheckedEstimator>,
    loaded: Loaded,
    progress: &mut dyn FnMut(usize, usize, f64),
) -> Result<(crate::TpGmm, serde_json::Value), FitFailure> {
    let (fit, curves) =
        select_components(data, range, args.select, &args.opts, progress).map_err(|e| FitFailure::Invalid(e.to_string()))?;
    let mut model = fit.model;
    let mut summary = serde_json::json!({
        "components": model.components,
        "frames": model.frames,
        "dim": model.dim,
        "points": data.len(),
        "demos": data.demos.len(),
        "iterations": fit.iterations,
        "converged": fit.converged,
        "avg_log_likelihood": fit.avg_log_likelihood,
        "bic": fit.bic,
        "em_seconds": fit.em_seconds,
        "load_seconds": loaded.seconds,
        "load_bytes": loaded.bytes,
        "data_bytes": data.bytes(),
        "frame_sets": data.frame_sets(),
        "init": args.opts.init.name(),
    });
    for (key, v) in curves {
        summary[key] = v;
    }
    if let Some(est) = estimator {
        add_stiffness(&mut model, data, args.force_vars, est, &mut summary).map_err(FitFailure::Failed)?;
    }
    Ok((model, summary))
}

/// Estimates each component's stiffness with `estimator` (held to the contract) into the
/// model, and says so in the summary (`estimator`, `made_by`, `stiffness`,
/// `stiffness_trace`).
pub fn add_stiffness(
    model: &mut crate::TpGmm,
    data: &TaskData,
    force_vars: [usize; 3],
    estimator: &CheckedEstimator,
    summary: &mut serde_json::Value,
) -> Result<(), String> {
    let series = crate::stiffness::component_series(model, data, force_vars)?;
    let motion = crate::stiffness::MotionSeries::of(model, data)?;
    let set = crate::stiffness::estimate(&series, &motion, estimator)?;
    let nested: Vec<Vec<Vec<f64>>> = set.matrices.iter().map(|m| m.chunks(3).map(|r| r.to_vec()).collect()).collect();
    let traces: Vec<f64> = set.matrices.iter().map(|m| m[0] + m[4] + m[8]).collect();
    summary["estimator"] = serde_json::json!(estimator.provenance().estimator);
    summary["made_by"] = serde_json::json!(estimator.provenance());
    summary["stiffness"] = serde_json::json!(nested);
    summary["stiffness_trace"] = serde_json::json!(traces);
    model.stiffness = Some(set);
    Ok(())
}

/// Where the estimator `name` stands in the job's `estimators: [...]` (1-based line and
/// column within the parameter text), for the error to point at it.
fn estimator_position(text: &str, name: &str) -> Option<(usize, usize)> {
    let list = text.find("estimators")?;
    let at = list + text[list..].find(&format!("\"{name}\""))?;
    let line = text[..at].matches('\n').count() + 1;
    let col = at - text[..at].rfind('\n').map_or(0, |n| n + 1) + 1;
    Some((line, col))
}

/// Makes the folder a file of `flag` goes into, or says why it cannot be written there,
/// before any work: a fit that ran for minutes is not lost to a missing or read-only folder.
pub fn prepare_output(flag: &str, file: &Path) -> Result<(), String> {
    if file.is_dir() {
        return Err(format!("{flag} {}: is a folder; expected a file name", file.display()));
    }
    let folder = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(folder).map_err(|e| format!("{flag} {}: cannot make the folder {}: {e}", file.display(), folder.display()))?;
    // the model is written atomically beside its name: the folder must take a new file
    let probe = folder.join(format!(".supple-write-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .map_err(|e| format!("{flag} {}: the folder {} cannot be written: {e}", file.display(), folder.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The latest truth stiffness (an Impedance topic) at each of `stamps` (seconds), with the
/// truth's stiff-phase weight (its second activation, where it has one).
fn truth_at(path: &Path, topic: &str, stamps: &[f64]) -> Result<Vec<([f64; 9], f64)>, String> {
    let rec = read_recording(path).map_err(|e| e.to_string())?;
    let ti = rec.topic(topic).ok_or_else(|| format!("{}: no topic `{topic}`", path.display()))?;
    let mut series: Vec<(f64, ([f64; 9], f64))> = vec![];
    for (_, m) in rec.of_topic(ti) {
        if let Msg::Impedance(i) = m {
            series.push((i.header.stamp.as_secs_f64(), (i.stiffness, i.activations.get(1).copied().unwrap_or(0.0))));
        }
    }
    if series.is_empty() {
        return Err(format!("{}: topic `{topic}` holds no Impedance messages", path.display()));
    }
    let mut out = Vec::with_capacity(stamps.len());
    let mut k = 0;
    for &t in stamps {
        while k + 1 < series.len() && series[k + 1].0 <= t + 1e-9 {
            k += 1;
        }
        out.push(series[k].1);
    }
    Ok(out)
}

/// Whether the teacher is blending its two springs at a step of this stiff-phase weight
/// (neither wholly compliant, below 0.01, nor wholly stiff, above 0.99).
fn blending(phase: f64) -> bool {
    (0.01..=0.99).contains(&phase)
}

/// The teacher's stiffness of one component: its activation-weighted mean over the steps,
/// or (`steady`) over the steps where the teacher is not [`blending`].
fn truth_of_component(weights: &[f64], truth: &[([f64; 9], f64)], steady: bool) -> [f64; 9] {
    let mut kt = [0.0; 9];
    let mut w = 0.0;
    for (h, (t, phase)) in weights.iter().zip(truth) {
        if steady && blending(*phase) {
            continue;
        }
        w += h;
        for e in 0..9 {
            kt[e] += h * t[e];
        }
    }
    kt.map(|v| v / w)
}

/// The name of an estimator's model file, without extension: `model-<estimator>`, with
/// every character but letters, digits, `.`, `_` and `-` made `_` (a Python estimator's
/// `py:lab/est.py:wls` gives `model-py_lab_est.py_wls`).
pub fn model_file_stem(estimator: &str) -> String {
    let safe: String = estimator.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') { c } else { '_' }).collect();
    format!("model-{safe}")
}

/// Parses `--init`.
pub fn parse_init(s: &str) -> Result<Init, String> {
    match s {
        "kmeans" => Ok(Init::KMeans),
        "time" => Ok(Init::Time),
        _ => Err(format!("--init {s}: expected kmeans or time")),
    }
}

/// The `tpgmm-fit` job: fits one TP-GMM to the MCAP demonstrations a `Runs` stage recorded
/// and estimates its stiffness with each estimator, writing `model-<estimator>.ron` (and
/// `.json`) and `fit.json` into the job's folder.
#[derive(Default)]
pub struct FitJob;

impl FitJob {
    /// The job.
    pub fn new() -> Self {
        FitJob
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct DemoSource {
    stage: String,
    file: String,
}

#[supple_plugin_api::params]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FitJobParams {
    /// the recordings: <stage>/*/<file>
    #[param(ty = "(stage: String, file: String)")]
    demos: DemoSource,
    /// K, or the range (A, B) it is chosen from by `select`
    #[param(ty = "usize | (usize, usize)")]
    components: ComponentsParam,
    /// with a range of K: bic, or cv (leave-one-demonstration-out)
    #[param(default = "bic")]
    select: String,
    /// P (frame 0 is the base; the others come from frame_topics)
    frames: usize,
    /// kmeans or time
    #[param(default = "kmeans")]
    init: String,
    /// added to every covariance's diagonal (Eq. 3)
    #[param(default = 1e-6)]
    reg: f64,
    /// EM stops when the mean log-likelihood gains less than this
    #[param(default = 1e-6)]
    tol: f64,
    /// EM iterations at least
    #[param(default = 5)]
    min_iter: usize,
    /// EM iterations at most
    #[param(default = 200)]
    max_iter: usize,
    /// the initialisation's seed (None: the job's)
    #[param(default)]
    seed: Option<u64>,
    /// (estimator, its parameters as RON)
    #[param(default, ty = "[(String, String)]")]
    estimators: Vec<(String, String)>,
    /// the tool's pose (PoseStamped, base frame)
    #[param(default = "/lwr/tool")]
    pose_topic: String,
    /// the wrench (WrenchStamped)
    #[param(default = "/ft/wrench")]
    wrench_topic: String,
    /// pose topics of the moving frames
    #[param(default, ty = "[String]")]
    frame_topics: Vec<String>,
    /// the teacher's true stiffness (Impedance), to measure the estimates against
    #[param(default)]
    truth_topic: Option<String>,
    /// take time steps at most this often, Hz (None: every pose)
    #[param(default)]
    sample_hz: Option<f64>,
    /// EM runs from this many initialisations; the best is kept
    #[param(default = 1)]
    restarts: usize,
    /// leave out steps whose latest frame pose is older than this, s
    #[param(default)]
    max_frame_age_s: Option<f64>,
    /// the arm's stiffness limit, N/m: an estimate with a larger eigenvalue is refused (the LWR's is 5000; None: no bound)
    #[param(default)]
    max_stiffness: Option<f64>,
}

/// K, or the range (A, B) it is chosen from.
#[derive(serde::Deserialize, Clone, Copy)]
#[serde(untagged)]
enum ComponentsParam {
    One(usize),
    Range(usize, usize),
}

impl ComponentsParam {
    fn range(self) -> std::ops::RangeInclusive<usize> {
        match self {
            ComponentsParam::One(k) => k..=k,
            ComponentsParam::Range(a, b) => a..=b,
        }
    }
}

impl supple_plugin_api::Job for FitJob {
    fn info(&self) -> supple_plugin_api::JobInfo {
        supple_plugin_api::JobInfo {
            name: "tpgmm-fit".into(),
            doc: "fit a TP-GMM to a stage's MCAP demonstrations and estimate its stiffness".into(),
            params: FitJobParams::specs(),
        }
    }
    fn check(&self, params: &supple_plugin_api::Params, ctx: &supple_plugin_api::JobContext) -> Result<(), supple_plugin_api::ParamError> {
        let p: FitJobParams = params.parse()?;
        parse_init(&p.init).map_err(supple_plugin_api::ParamError::new)?;
        if let Some(a) = p.max_frame_age_s {
            if !(a.is_finite() && a > 0.0) {
                return Err(supple_plugin_api::ParamError::new(format!("max_frame_age_s is {a}; expected a positive number of seconds")));
            }
        }
        if let Some(hz) = p.sample_hz {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(supple_plugin_api::ParamError::new(format!("sample_hz is {hz}; expected a positive rate, Hz")));
            }
        }
        let range = p.components.range();
        if range.is_empty() {
            return Err(supple_plugin_api::ParamError::new(format!(
                "components is ({}, {}); expected a range A ≤ B",
                range.start(),
                range.end()
            )));
        }
        parse_select(&p.select).map_err(|e| supple_plugin_api::ParamError::new(format!("select: {e}")))?;
        if *range.start() == 0 || p.frames != 1 + p.frame_topics.len() {
            return Err(supple_plugin_api::ParamError::new(format!(
                "components must be ≥ 1 and frames (= {}) one more than the frame topics ({})",
                p.frames,
                p.frame_topics.len()
            )));
        }
        if let Some(k) = p.max_stiffness {
            if !(k.is_finite() && k > 0.0) {
                return Err(supple_plugin_api::ParamError::new(format!("max_stiffness is {k}; expected a positive stiffness, N/m")));
            }
        }
        // every estimator is made here, so its parameters are parsed before any stage runs
        for (e, eparams) in &p.estimators {
            ctx.estimators.create(e, &Params::from_ron(eparams)).map_err(|m| supple_plugin_api::ParamError {
                message: format!("estimators: {m}"),
                position: estimator_position(params.text(), e),
            })?;
        }
        Ok(())
    }
    fn run(
        &self,
        params: &supple_plugin_api::Params,
        ctx: &supple_plugin_api::JobContext,
        progress: &mut dyn FnMut(&str),
    ) -> Result<String, String> {
        let p: FitJobParams = params.parse().map_err(|e| e.to_string())?;
        let stage_dir = ctx.run_dir.join(&p.demos.stage);
        let mut runs: Vec<PathBuf> = std::fs::read_dir(&stage_dir)
            .map_err(|e| format!("{}: {e}", stage_dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path().join(&p.demos.file)))
            .filter(|f| f.exists())
            .collect();
        runs.sort();
        if runs.is_empty() {
            return Err(format!("no {} under {}", p.demos.file, stage_dir.display()));
        }
        let range = p.components.range();
        let select = parse_select(&p.select)?;
        let args = FitArgs {
            demos: runs.clone(),
            components: format!("{}..{}", range.start(), range.end()),
            select,
            frames: p.frames,
            opts: FitOptions {
                components: *range.start(),
                reg: p.reg,
                tol: p.tol,
                min_iter: p.min_iter,
                max_iter: p.max_iter,
                init: parse_init(&p.init)?,
                seed: p.seed.unwrap_or(ctx.seed),
                threads: 0,
                restarts: p.restarts.max(1),
                stop: Default::default(),
            },
            estimator: None,
            estimator_params: "()".into(),
            force_vars: [3, 4, 5],
            max_stiffness: p.max_stiffness,
            out: ctx.out_dir.join("model.ron"),
            json: None,
            pose_topic: p.pose_topic.clone(),
            wrench_topic: p.wrench_topic.clone(),
            frame_topics: p.frame_topics.clone(),
            sample_hz: p.sample_hz,
            max_frame_age_s: p.max_frame_age_s,
        };
        let mut data = TaskData::new(0, p.frames);
        let mut truth: Vec<([f64; 9], f64)> = vec![];
        for f in &runs {
            let before = data.len();
            read_mcap_demo(f, &args, &mut data)?;
            if let Some(tt) = &p.truth_topic {
                let stamps: Vec<f64> = data.t[before..].to_vec();
                truth.extend(truth_at(f, tt, &stamps)?);
            }
        }
        let swept = range.start() != range.end();
        progress(&format!(
            "{} demonstrations, {} points; EM with K = {}",
            data.demos.len(),
            data.len(),
            if swept { format!("{}..{} by {}", range.start(), range.end(), p.select) } else { range.start().to_string() }
        ));
        let (fit, sweep) = if !swept {
            (crate::fit(&data, &args.opts, |_, _| {}).map_err(|e| e.to_string())?, None)
        } else {
            // the curve each criterion gives over K, for fit.json and the report's chart
            let (f, curves) = select_components(&data, range.clone(), select, &args.opts, |_, _, _| {}).map_err(|e| e.to_string())?;
            (f, Some(curves))
        };
        let k = fit.model.components;
        let mut summary = serde_json::json!({
            "demos": data.demos.len(), "points": data.len(), "components": k, "frames": p.frames,
            "iterations": fit.iterations, "converged": fit.converged, "avg_log_likelihood": fit.avg_log_likelihood,
            "bic": fit.bic, "em_seconds": fit.em_seconds, "estimators": {},
        });
        if let Some(sw) = sweep {
            for (key, v) in sw {
                summary[key] = v;
            }
        }
        if !truth.is_empty() {
            // which component carries each demonstration's stiff phase
            let n = data.len();
            let mut demos = vec![];
            for (di, d) in data.demos.iter().enumerate() {
                let run = runs[di].parent().map(|r| r.join("overrides.txt"));
                let label = run.and_then(|f| std::fs::read_to_string(f).ok()).unwrap_or_default();
                let situation = label.lines().find_map(|l| l.strip_prefix("scene.situation=")).unwrap_or("?").to_string();
                let pts: Vec<usize> = (d.start..d.start + d.len).filter(|&t| truth[t].1 > 0.99).collect();
                let mean_h: Vec<f64> =
                    (0..k).map(|i| pts.iter().map(|&t| fit.responsibilities[i * n + t]).sum::<f64>() / pts.len().max(1) as f64).collect();
                let (best, h) = mean_h.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, h)| (i, *h)).unwrap_or((0, 0.0));
                demos.push(serde_json::json!({ "situation": situation, "stiff_component": best, "activation": h }));
            }
            summary["demonstrations"] = serde_json::json!(demos);
        }
        fit.model.save(&ctx.out_dir.join("model.ron")).map_err(|e| e.to_string())?;
        // Eq. (5)'s data per component depend on the model and the demonstrations only
        let (series, motion) = match p.estimators.is_empty() {
            true => (vec![], crate::stiffness::MotionSeries::default()),
            false => (
                crate::stiffness::component_series(&fit.model, &data, args.force_vars)?,
                crate::stiffness::MotionSeries::of(&fit.model, &data)?,
            ),
        };
        for (name, eparams) in &p.estimators {
            let est =
                ctx.estimators.create(name, &Params::from_ron(eparams))?.with_max_eigenvalue(p.max_stiffness.unwrap_or(f64::INFINITY));
            let set = crate::stiffness::estimate(&series, &motion, &est)?;
            let traces: Vec<f64> = set.matrices.iter().map(|m| m[0] + m[4] + m[8]).collect();
            summary["estimators"][name] =
                serde_json::json!({ "stiffness": set.matrices, "stiffness_trace": traces, "made_by": est.provenance() });
            if !truth.is_empty() {
                // the activation-weighted ground truth of each component, and the relative
                // Frobenius error of the estimate against it; and the same over the steps
                // where the teacher is wholly compliant or wholly stiff (while it blends, its
                // force is two springs about two rest positions, which no one stiffness is)
                for (key, steady) in [("", false), ("_steady", true)] {
                    let mut errs = vec![];
                    let mut truths = vec![];
                    for (i, s) in series.iter().enumerate() {
                        let kt = truth_of_component(&s.weights, &truth, steady);
                        errs.push(relative_frobenius(&set.matrices[i], &kt, 1.0));
                        truths.push(kt);
                    }
                    summary["estimators"][name][format!("truth_stiffness{key}")] = serde_json::json!(truths);
                    summary["estimators"][name][format!("relative_error{key}")] = serde_json::json!(errs);
                }
                // how much of each component's weight falls where the teacher blends
                let blending: Vec<f64> = series
                    .iter()
                    .map(|s| {
                        let all: f64 = s.weights.iter().sum();
                        let b: f64 = s.weights.iter().zip(&truth).filter(|(_, (_, ph))| blending(*ph)).map(|(h, _)| h).sum();
                        b / all
                    })
                    .collect();
                summary["estimators"][name]["truth_blending_share"] = serde_json::json!(blending);
            }
            let mut m = fit.model.clone();
            m.stiffness = Some(set);
            let file = model_file_stem(name);
            m.save(&ctx.out_dir.join(format!("{file}.ron"))).map_err(|e| e.to_string())?;
            m.save_json(&ctx.out_dir.join(format!("{file}.json"))).map_err(|e| e.to_string())?;
            summary["estimators"][name]["model"] = serde_json::json!(format!("{file}.ron"));
            progress(&format!("{name}: stiffness traces {:?}", traces.iter().map(|t| t.round()).collect::<Vec<_>>()));
        }
        let text = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
        supple_plugin_api::fs::write_atomic(&ctx.out_dir.join("fit.json"), text.as_bytes())?;
        Ok(format!("fitted {k} components to {} points of {} demonstrations", data.len(), data.demos.len()))
    }
}
