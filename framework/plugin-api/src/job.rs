//! An offline job: a stage of a staged pipeline file that is not a pipeline (fitting a
//! model to the recordings of the stage before, writing a report). The runtime runs the
//! stages in order, so no plugin has to drive another.

use crate::estimator::{ComponentData, Estimator, EstimatorError, Motion};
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

/// Where an estimator comes from, as a model and `fit.json` record it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum EstimatorSource {
    /// Linked into supple.
    BuiltIn,
    /// Loaded from a plugin library.
    Library {
        /// The library's path, as it was loaded.
        path: String,
        /// The SHA-256 of the library's file when it was loaded, hex.
        sha256: String,
    },
    /// A Python callable (`py:module:function`, or one handed to `supple.fit`).
    Python {
        /// `module:function` (the callable's module and qualified name).
        callable: String,
        /// The module's file where it has one, as it was imported.
        file: Option<String>,
        /// The SHA-256 of that file when it was imported, hex (empty without a file).
        sha256: String,
    },
}

impl std::fmt::Display for EstimatorSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EstimatorSource::BuiltIn => f.write_str("built-in"),
            EstimatorSource::Library { path, .. } => write!(f, "library {path}"),
            EstimatorSource::Python { callable, .. } => write!(f, "Python {callable}"),
        }
    }
}

/// The estimator plugins a registry knows, by name, with where each comes from: what a
/// job is handed so that it can make estimators without knowing the registry (or the
/// command that built it).
#[derive(Clone, Default)]
pub struct Estimators {
    plugins: BTreeMap<String, (Arc<dyn Plugin>, EstimatorSource)>,
    families: BTreeMap<String, (EstimatorFamily, String)>,
}

/// Makes the estimators of a family from what follows its prefix in the name (for
/// `py:`, `module:function`) and the parameters: the estimator and where it comes from.
pub type EstimatorFamily = Arc<dyn Fn(&str, &Params) -> Result<(Box<dyn Estimator>, EstimatorSource), String> + Send + Sync>;

impl Estimators {
    /// Adds an estimator plugin under its name; a plugin of another role is not added
    /// (returns false).
    pub fn insert(&mut self, plugin: Arc<dyn Plugin>, source: EstimatorSource) -> bool {
        let info = plugin.info();
        if info.role != Role::Estimator {
            return false;
        }
        self.plugins.insert(info.name, (plugin, source));
        true
    }
    /// Adds a family of estimators named `prefix` + the rest (`py:` + `module:function`);
    /// `shape` is what the rest looks like, for the list of names (`py:MODULE:FUNCTION`).
    pub fn insert_family(&mut self, prefix: &str, shape: &str, make: EstimatorFamily) {
        self.families.insert(prefix.to_string(), (make, shape.to_string()));
    }
    /// Whether an estimator of that name is known (a family's by its prefix).
    pub fn contains(&self, name: &str) -> bool {
        self.plugins.contains_key(name) || self.family_of(name).is_some()
    }
    /// Every name, in order, then each family's shape (`py:MODULE:FUNCTION`).
    pub fn names(&self) -> Vec<String> {
        let families = self.families.iter().map(|(p, (_, shape))| format!("{p}{shape}"));
        self.plugins.keys().cloned().chain(families).collect()
    }
    fn family_of<'a>(&'a self, name: &'a str) -> Option<(&'a EstimatorFamily, &'a str)> {
        self.families.iter().find_map(move |(p, (make, _))| name.strip_prefix(p.as_str()).map(|rest| (make, rest)))
    }
    /// Makes the estimator `name` with its parameters (RON), held to the stiffness
    /// contract ([`crate::check_stiffness`]), its eigenvalues unbounded until
    /// [`CheckedEstimator::with_max_eigenvalue`] says the arm's limit. An unknown name is an
    /// error listing the known ones and how a plugin's is loaded; parameters that do not
    /// parse are an error naming the estimator and its library.
    pub fn create(&self, name: &str, params: &Params) -> Result<CheckedEstimator, String> {
        if !self.plugins.contains_key(name) {
            if let Some((make, rest)) = self.family_of(name) {
                let (inner, source) = make(rest, params).map_err(|e| format!("estimator `{name}`: {e}"))?;
                let provenance = Provenance { estimator: name.to_string(), params: params.text().to_string(), source };
                return Ok(CheckedEstimator { inner, provenance, max_eigenvalue: f64::INFINITY });
            }
        }
        let (plugin, source) = self.plugins.get(name).ok_or_else(|| {
            format!(
                "no estimator `{name}`; the estimators are {} (a plugin's is known once its library is loaded: \
                 `--load LIB`, or `plugins: [\"LIB\"]` in the pipeline or stages file)",
                self.names().iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
            )
        })?;
        let inner = plugin.create_estimator(params).map_err(|e| format!("estimator `{name}` ({source}): {e}"))?;
        Ok(CheckedEstimator {
            inner,
            provenance: Provenance { estimator: name.to_string(), params: params.text().to_string(), source: source.clone() },
            max_eigenvalue: f64::INFINITY,
        })
    }
}

impl std::fmt::Debug for Estimators {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

/// What made a stiffness: the estimator's name, its parameters and where it comes from.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// The estimator's name.
    pub estimator: String,
    /// Its parameters, RON.
    pub params: String,
    /// Built in, or the library and its hash.
    pub source: EstimatorSource,
}

/// An estimator held to the stiffness contract where its result crosses into supple:
/// what [`Estimators::create`] gives. Its errors name the estimator, its library and the
/// component.
pub struct CheckedEstimator {
    inner: Box<dyn Estimator>,
    provenance: Provenance,
    max_eigenvalue: f64,
}

impl CheckedEstimator {
    /// `inner` held to the contract, made by what `provenance` says (an estimator a
    /// front-end made itself: a Python callable handed to `supple.fit`).
    pub fn new(inner: Box<dyn Estimator>, provenance: Provenance) -> Self {
        CheckedEstimator { inner, provenance, max_eigenvalue: f64::INFINITY }
    }
    /// Bounds the eigenvalues by the arm's limit, N/m (the LWR's is
    /// [`crate::LWR_MAX_TRANSLATIONAL_STIFFNESS`]), where the caller knows the arm.
    pub fn with_max_eigenvalue(mut self, max_eigenvalue: f64) -> Self {
        self.max_eigenvalue = max_eigenvalue;
        self
    }
    /// What makes the stiffness, for the model to record.
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }
    /// KP_i of component `component` (for the messages), checked and made symmetric.
    pub fn estimate(&self, component: usize, data: &ComponentData<'_>) -> Result<[f64; 9], String> {
        self.checked(component, |e| e.estimate(data))
    }
    /// The same with the motion behind the points ([`Estimator::estimate_with_motion`]).
    pub fn estimate_with_motion(&self, component: usize, data: &ComponentData<'_>, motion: &Motion<'_>) -> Result<[f64; 9], String> {
        self.checked(component, |e| e.estimate_with_motion(data, motion))
    }
    fn checked(&self, component: usize, run: impl FnOnce(&dyn Estimator) -> Result<[f64; 9], EstimatorError>) -> Result<[f64; 9], String> {
        let who = || format!("estimator `{}` ({}), component {component}", self.provenance.estimator, self.provenance.source);
        let k = run(self.inner.as_ref()).map_err(|e| format!("{}: {e}", who()))?;
        crate::contract::check_stiffness(&k, self.max_eigenvalue).map_err(|e| format!("{}: the stiffness {k:?} was refused: {e}", who()))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::EstimatorError;
    use crate::plugin::PluginInfo;

    /// Returns `k`·I, whatever the data.
    struct Scaled(f64);
    impl Estimator for Scaled {
        fn estimate(&self, _: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
            let k = self.0;
            Ok([k, 0.0, 0.0, 0.0, k, 0.0, 0.0, 0.0, k])
        }
    }
    struct Named(&'static str);
    impl Plugin for Named {
        fn info(&self) -> PluginInfo {
            PluginInfo { name: self.0.into(), role: Role::Estimator, doc: String::new(), params: vec![] }
        }
        fn create_estimator(&self, _: &Params) -> Result<Box<dyn Estimator>, crate::NodeError> {
            Ok(Box::new(Scaled(1.0)))
        }
    }

    #[test]
    fn a_family_makes_its_estimators_from_the_rest_of_the_name() {
        let mut e = Estimators::default();
        e.insert(Arc::new(Named("fam:exact")), EstimatorSource::BuiltIn);
        let make: EstimatorFamily = Arc::new(|rest: &str, params: &Params| {
            let k: f64 = rest.parse().map_err(|_| format!("`{rest}`: expected a number"))?;
            let source = EstimatorSource::Python { callable: format!("m:{rest}"), file: None, sha256: String::new() };
            assert_eq!(params.text(), "(x: 1)");
            Ok((Box::new(Scaled(k)) as Box<dyn Estimator>, source))
        });
        e.insert_family("fam:", "K", make);
        assert_eq!(e.names(), ["fam:exact", "fam:K"]);
        assert!(e.contains("fam:250") && e.contains("fam:exact") && !e.contains("other"));
        let c = [[1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4]];
        let d = ComponentData { offsets: &[[0.01, 0.0, 0.0]], forces: &[[1.0, 0.0, 0.0]], weights: &[1.0], covariances: &c };
        let made = e.create("fam:250", &Params::from_ron("(x: 1)")).unwrap();
        assert_eq!(made.estimate(0, &d).unwrap()[4], 250.0);
        assert_eq!(made.provenance().estimator, "fam:250");
        assert_eq!(made.provenance().source.to_string(), "Python m:250");
        // a plugin of the exact name comes before the family
        assert_eq!(e.create("fam:exact", &Params::from_ron("()")).unwrap().estimate(0, &d).unwrap()[0], 1.0);
        // the family's refusal names the estimator; the contract holds its results
        let err = e.create("fam:x", &Params::from_ron("(x: 1)")).err().unwrap();
        assert_eq!(err, "estimator `fam:x`: `x`: expected a number");
        let negative = e.create("fam:-5", &Params::from_ron("(x: 1)")).unwrap();
        assert!(negative.estimate(2, &d).unwrap_err().contains("estimator `fam:-5` (Python m:-5), component 2"));
        // an unknown name lists the family's shape among the estimators
        assert!(e.create("nope", &Params::from_ron("()")).err().unwrap().contains("`fam:exact`, `fam:K`"));
    }
}
