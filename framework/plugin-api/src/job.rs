//! An offline job: a stage of a staged pipeline file that is not a pipeline (fitting a
//! model to the recordings of the stage before, writing a report). The runtime runs the
//! stages in order, so no plugin has to drive another.

use crate::estimator::Estimator;
use crate::params::{ParamError, ParamSpec, Params};
use crate::plugin::{Plugin, Role};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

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

/// The estimator plugins a registry knows, by name: what a job is handed so that it can
/// make estimators without knowing the registry (or the command that built it).
#[derive(Clone, Default)]
pub struct Estimators(BTreeMap<String, Arc<dyn Plugin>>);

impl Estimators {
    /// Adds an estimator plugin under its name; a plugin of another role is not added
    /// (returns false).
    pub fn insert(&mut self, plugin: Arc<dyn Plugin>) -> bool {
        let info = plugin.info();
        if info.role != Role::Estimator {
            return false;
        }
        self.0.insert(info.name, plugin);
        true
    }
    /// Whether an estimator of that name is known.
    pub fn contains(&self, name: &str) -> bool {
        self.0.contains_key(name)
    }
    /// Every name, in order.
    pub fn names(&self) -> Vec<&str> {
        self.0.keys().map(String::as_str).collect()
    }
    /// Makes the estimator `name` with its parameters; an unknown name is an error listing
    /// the known ones.
    pub fn create(&self, name: &str, params: &Params) -> Result<Box<dyn Estimator>, String> {
        let plugin = self.0.get(name).ok_or_else(|| format!("no such estimator `{name}`; expected one of {}", self.names().join(", ")))?;
        plugin.create_estimator(params).map_err(|e| format!("estimator `{name}`: {e}"))
    }
}

impl std::fmt::Debug for Estimators {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.0.keys()).finish()
    }
}

/// Where a job runs, and what it is handed.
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
    /// The estimators of the registry the stages run with (built in and loaded).
    pub estimators: Estimators,
}

/// An offline job.
pub trait Job: Send + Sync {
    /// Name, documentation, parameters.
    fn info(&self) -> JobInfo;
    /// Checks the parameters before any stage runs (with the context the job will run in,
    /// so that, for example, the estimators it names are known to exist).
    fn check(&self, params: &Params, ctx: &JobContext) -> Result<(), ParamError>;
    /// Runs; returns a one-line summary. `progress` takes short status messages.
    fn run(&self, params: &Params, ctx: &JobContext, progress: &mut dyn FnMut(&str)) -> Result<String, String>;
}
