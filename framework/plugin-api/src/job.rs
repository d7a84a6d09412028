//! An offline job: a stage of a staged pipeline file that is not a pipeline (fitting a
//! model to the recordings of the stage before, writing a report). The runtime runs the
//! stages in order, so no plugin has to drive another.

use crate::params::{ParamError, ParamSpec, Params};
use std::path::PathBuf;

/// The static description of a job.
#[derive(Clone, Debug, PartialEq)]
pub struct JobInfo {
    /// The name a stage uses in `job: "..."`.
    pub name: String,
    /// One line on what it does.
    pub doc: String,
    /// Its parameters.
    pub params: Vec<ParamSpec>,
}

/// Where a job runs.
#[derive(Clone, Debug)]
pub struct JobContext {
    /// The stage's own output folder.
    pub out_dir: PathBuf,
    /// The whole run's output folder; stage `s` wrote under `run_dir/s`.
    pub run_dir: PathBuf,
    /// The folder of the stages file, against which relative paths resolve.
    pub base_dir: PathBuf,
    /// A seed derived from the file's seed and the stage's name.
    pub seed: u64,
}

/// An offline job.
pub trait Job: Send + Sync {
    /// Name, documentation, parameters.
    fn info(&self) -> JobInfo;
    /// Checks the parameters before any stage runs.
    fn check(&self, params: &Params) -> Result<(), ParamError>;
    /// Runs; returns a one-line summary. `progress` takes short status messages.
    fn run(&self, params: &Params, ctx: &JobContext, progress: &mut dyn FnMut(&str)) -> Result<String, String>;
}
