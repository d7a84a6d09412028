//! `supple lab check` and `supple reproduce`: a lab file's devices judged, and the learned
//! behaviour run on its arm after a preflight. The logic is `supple::lab`'s.

use super::{report_invalid, EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use crate::lab::check::{self, Durations, Verdict};
use crate::lab::{file, rehearsal, Lab};
use std::path::{Path, PathBuf};

/// Reads the lab file, or says what is wrong in it (exit 2).
pub(super) fn read_lab(path: &Path) -> Result<Lab, i32> {
    file::read(path).map_err(|d| report_invalid(&d))
}

/// The devices' verdicts: the lab's, or the rehearsal's simulators', started here for
/// the time of the check.
pub(super) fn verdicts(lab: &Lab, rehearse: bool, out: &Path) -> Result<Vec<Verdict>, String> {
    let sims = if rehearse { Some(rehearsal::start(lab)?) } else { None };
    let (devices, _) = lab.setup(rehearse);
    let v = check::check(lab, devices, out, Durations::default());
    drop(sims);
    Ok(v)
}

pub(super) fn cmd_lab_check(lab: &Path, rehearse: bool, json: bool, out: &Path) -> i32 {
    let lab = match read_lab(lab) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let v = match verdicts(&lab, rehearse, out) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_FAILURE;
        }
    };
    let well = check::all_well(&v);
    if json {
        println!("{}", serde_json::json!({"lab": lab.name, "rehearsed": rehearse, "all_well": well, "devices": v}));
    } else {
        print!("{}", check::render(&v));
        println!("{}", if well { "all well: the session can start" } else { "not ready: mend what FAIL says, then check again" });
    }
    if well {
        EXIT_OK
    } else {
        EXIT_FAILURE
    }
}

/// The model's stiffness against the arm's limits: every component's eigenvalues within
/// 0 and the LWR's Cartesian limit. The range found, or why not.
pub(crate) fn model_preflight(model: &Path) -> Result<String, String> {
    let m = supple_tpgmm::TpGmm::load(model).map_err(|e| e.to_string())?;
    let s = m.stiffness.as_ref().ok_or_else(|| format!("{}: the model holds no stiffness (fit it with an estimator)", model.display()))?;
    let limit = supple_fri::cartesian::MAX_TRANSLATIONAL_STIFFNESS;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (i, k) in s.matrices.iter().enumerate() {
        let (_, l) = supple_stiffness::eigenbasis(&nalgebra::Matrix3::from_row_slice(k));
        for v in l.iter() {
            if !v.is_finite() || *v < -1e-9 || *v > limit {
                return Err(format!(
                    "{}: component {i}'s stiffness has an eigenvalue of {v:.1} N/m: outside 0 to the LWR's {limit} N/m",
                    model.display()
                ));
            }
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    Ok(format!(
        "{} components by {}, stiffness eigenvalues {lo:.0} to {hi:.0} N/m (the LWR takes up to {limit} N/m)",
        s.matrices.len(),
        s.estimator
    ))
}

pub(super) struct ReproduceFlags {
    pub(super) model: PathBuf,
    pub(super) out: Option<PathBuf>,
    pub(super) rehearse: bool,
    pub(super) situation: Option<String>,
    pub(super) live: Option<Option<String>>,
    pub(super) duration: Option<f64>,
}

pub(super) fn cmd_reproduce(lab_path: &Path, f: ReproduceFlags) -> i32 {
    let lab = match read_lab(lab_path) {
        Ok(l) => l,
        Err(code) => return code,
    };
    let out = f.out.clone().unwrap_or_else(|| PathBuf::from("out").join(format!("{}-reproduce", lab.name)));
    eprintln!("preflight:");
    let model = match model_preflight(&f.model) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("FAIL model        {e}");
            return EXIT_INVALID;
        }
    };
    eprintln!("ok   model        {model}");
    let (k, d) = lab.safe_spring;
    eprintln!("ok   safe spring  {k} N/m, {d} N·s/m: where the arm ramps when a command is lost or the run stops");
    let v = match verdicts(&lab, f.rehearse, &out) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_FAILURE;
        }
    };
    eprint!("{}", check::render(&v));
    if !check::all_well(&v) {
        eprintln!("not reproducing: mend what FAIL says (`supple lab check {}`)", lab_path.display());
        return EXIT_FAILURE;
    }
    let (_, files) = lab.setup(f.rehearse);
    let abs = std::fs::canonicalize(&f.model).unwrap_or(f.model.clone());
    let mut set = crate::lab::device_overrides(&lab, f.rehearse);
    set.push(format!("policy.model={:?}", abs.display().to_string()));
    if f.rehearse {
        let situation = f.situation.clone().unwrap_or_else(|| lab.plan[0].situation.clone());
        set.push(format!("scene.situation={situation}"));
    }
    if let Some(d) = f.duration {
        set.push(format!("clock.duration_s={d:?}"));
    }
    let flags = super::run::RunFlags {
        out: Some(out),
        quiet: false,
        host: None,
        ros2_domain: None,
        realtime: None,
        summary_every: None,
        live: f.live,
        live_speed: None,
        live_rate: None,
        load: vec![],
        zenoh: Default::default(),
    };
    super::run::cmd_run(&files.reproduce, &set, flags)
}
