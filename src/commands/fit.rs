//! `supple fit`: parses the flags, builds the registry (built-ins and `--load`ed
//! libraries) and calls the fit of `supple_tpgmm::fit_job` with its estimators.

use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use clap::Args;
use std::io::IsTerminal;
use std::path::PathBuf;
use supple_tpgmm::fit_job::{FitArgs, FitFailure};

/// The flags of `supple fit`.
#[derive(Args, Debug)]
pub(super) struct FitFlags {
    /// Demonstration files or folders (.csv, .mcap).
    #[arg(long, num_args = 1.., required = true)]
    demos: Vec<PathBuf>,
    /// K, or a range A..B chosen by --select.
    #[arg(long)]
    components: String,
    /// How K is chosen from a range: bic (the lowest BIC) or cv (the highest held-out
    /// log-likelihood, leaving one demonstration out at a time).
    #[arg(long, default_value = "bic", value_parser = supple_tpgmm::fit_job::parse_select)]
    select: supple_tpgmm::fit_job::Select,
    /// P, the number of frames.
    #[arg(long)]
    frames: usize,
    /// Initialisation: kmeans or time.
    #[arg(long, default_value = "kmeans", value_parser = supple_tpgmm::fit_job::parse_init)]
    init: supple_tpgmm::Init,
    /// Diagonal regularisation of the covariances.
    #[arg(long, default_value_t = 1e-6)]
    reg: f64,
    /// Stop when the mean log-likelihood gains less than this.
    #[arg(long, default_value_t = 1e-6)]
    tol: f64,
    /// Fewest EM iterations.
    #[arg(long, default_value_t = 5)]
    min_iter: usize,
    /// Most EM iterations.
    #[arg(long, default_value_t = 200)]
    max_iter: usize,
    /// Seed of the initialisation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Stiffness estimator (wls-higham, sdp, inverse-covariance, impedance, or a plugin's).
    #[arg(long)]
    estimator: Option<String>,
    /// Estimator parameters, RON, e.g. "(gain: 0.02)".
    #[arg(long, default_value = "()")]
    estimator_params: String,
    /// The arm's stiffness limit, N/m: an estimate with a larger eigenvalue is refused
    /// (the LWR 4+'s is 5000; default: no bound, the policy clamps when it commands).
    #[arg(long)]
    max_stiffness: Option<f64>,
    /// The three force variables of ξ, for the estimator.
    #[arg(long, default_value = "3,4,5")]
    force_vars: String,
    /// Plugin libraries to load (estimators).
    #[arg(long)]
    load: Vec<PathBuf>,
    /// MCAP demonstrations: the tool pose topic.
    #[arg(long, default_value = "/lwr/tool")]
    pose_topic: String,
    /// MCAP demonstrations: the wrench topic.
    #[arg(long, default_value = "/ft/wrench")]
    wrench_topic: String,
    /// MCAP demonstrations: a moving frame's pose topic (frames 1, 2, … in order).
    #[arg(long = "frame-topic")]
    frame_topics: Vec<String>,
    /// MCAP demonstrations: take time steps at most this often, Hz (default: every pose).
    #[arg(long)]
    sample_hz: Option<f64>,
    /// MCAP demonstrations: leave out time steps whose latest frame pose is older than
    /// this, s (motion-capture dropouts; default: keep them, with the last pose).
    #[arg(long)]
    max_frame_age: Option<f64>,
    /// Also write the model as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Threads for EM (0: all).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// k-means initialisations to try; the fit of highest log-likelihood is kept.
    #[arg(long, default_value_t = 1)]
    restarts: usize,
    /// The model file to write (RON).
    #[arg(long)]
    out: PathBuf,
}

/// Runs `supple fit`; prints the JSON summary as the last line of stdout.
pub(super) fn cmd_fit(f: FitFlags) -> i32 {
    let fv: Vec<usize> = match f.force_vars.split(',').map(|v| v.trim().parse()).collect::<Result<Vec<_>, _>>() {
        Ok(v) if v.len() == 3 => v,
        _ => {
            eprintln!("error: --force-vars {}: expected three variable indices like 3,4,5", f.force_vars);
            return EXIT_INVALID;
        }
    };
    let registry = match fit_registry(&f.load, f.estimator.as_deref()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    let args = fit_args(f, [fv[0], fv[1], fv[2]]);
    let terminal = std::io::stderr().is_terminal();
    let load_bar = terminal.then(|| super::styled_bar(0, "loading [{bar:30}] {binary_bytes}/{binary_total_bytes} {binary_bytes_per_sec}"));
    let mut load_progress = |done: u64, total: u64| {
        if let Some(b) = &load_bar {
            b.set_length(total);
            b.set_position(done);
        }
    };
    let bar = terminal.then(|| super::styled_bar(args.opts.max_iter as u64, "EM {msg} [{bar:30}] {pos}/{len} iterations"));
    let mut progress = |k: usize, it: usize, ll: f64| {
        if let Some(b) = &load_bar {
            if !b.is_finished() {
                b.finish_and_clear();
            }
        }
        if let Some(b) = &bar {
            b.set_message(format!("K = {k}, mean log-likelihood {ll:.4}"));
            b.set_position(it as u64);
        }
    };
    let result = supple_tpgmm::fit_job::run(&args, &registry.estimators(), &mut load_progress, &mut progress);
    if let Some(b) = &load_bar {
        b.finish_and_clear();
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(summary) => {
            eprintln!("model written to {}", args.out.display());
            println!("{}", serde_json::to_string(&summary).unwrap_or_default());
            EXIT_OK
        }
        Err(FitFailure::Invalid(m)) => {
            eprintln!("error: {m}");
            EXIT_INVALID
        }
        Err(FitFailure::Failed(m)) => {
            eprintln!("error: {m}");
            EXIT_FAILURE
        }
    }
}

/// The registry with the libraries of `--load`; an `--estimator` that names a plugin of
/// another role is refused.
fn fit_registry(load: &[PathBuf], estimator: Option<&str>) -> Result<supple_runtime::Registry, String> {
    let mut registry = crate::registry();
    for lib in load {
        registry.load(lib).map_err(|e| format!("--load {}: {}", lib.display(), e.message))?;
    }
    if let Some(name) = estimator {
        if let Some(e) = registry.get(name).filter(|e| e.info.role != supple_plugin_api::Role::Estimator) {
            return Err(format!("--estimator {name}: plugin `{name}` is a {}, not an estimator", e.info.role));
        }
    }
    Ok(registry)
}

/// The fit job's arguments from the command's flags.
fn fit_args(f: FitFlags, force_vars: [usize; 3]) -> FitArgs {
    FitArgs {
        demos: f.demos,
        components: f.components,
        select: f.select,
        frames: f.frames,
        opts: supple_tpgmm::FitOptions {
            components: 1,
            reg: f.reg,
            tol: f.tol,
            min_iter: f.min_iter,
            max_iter: f.max_iter,
            init: f.init,
            seed: f.seed,
            threads: f.threads,
            restarts: f.restarts.max(1),
            stop: Default::default(),
        },
        estimator: f.estimator,
        estimator_params: f.estimator_params,
        force_vars,
        max_stiffness: f.max_stiffness,
        out: f.out,
        json: f.json,
        pose_topic: f.pose_topic,
        wrench_topic: f.wrench_topic,
        frame_topics: f.frame_topics,
        sample_hz: f.sample_hz,
        max_frame_age_s: f.max_frame_age,
    }
}
