//! The registry: every plugin a pipeline can name, built in or loaded from a library.

use crate::loader::{load_library, Library, LoadError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use supple_plugin_api::{EstimatorFamily, EstimatorSource, Estimators, Job, JobInfo, Plugin, PluginInfo, Role};

/// Where a plugin comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Origin {
    /// Linked into the running binary.
    BuiltIn,
    /// Loaded from a shared library.
    Library(PathBuf),
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::BuiltIn => f.write_str("built-in"),
            Origin::Library(p) => write!(f, "{}", p.display()),
        }
    }
}

/// One registered plugin.
#[derive(Clone)]
pub struct Entry {
    /// The plugin.
    pub plugin: Arc<dyn Plugin>,
    /// Its description (asked once).
    pub info: PluginInfo,
    /// Where it comes from.
    pub origin: Origin,
}

/// Plugins by name.
#[derive(Clone, Default)]
pub struct Registry {
    entries: BTreeMap<String, Entry>,
    jobs: BTreeMap<String, (Arc<dyn Job>, JobInfo)>,
    libraries: Vec<Arc<Library>>,
    not_built: BTreeMap<String, String>,
    estimator_families: Vec<(String, String, EstimatorFamily)>,
}

impl Registry {
    /// Registers a built-in plugin; a later one of the same name replaces the earlier.
    pub fn register(&mut self, plugin: impl Plugin + 'static) {
        self.register_arc(Arc::new(plugin), Origin::BuiltIn);
    }
    /// Registers a boxed built-in plugin.
    pub fn register_boxed(&mut self, plugin: Box<dyn Plugin>) {
        self.register_arc(Arc::from(plugin), Origin::BuiltIn);
    }
    /// Registers a family of estimators named by a prefix (`py:` + `module:function`),
    /// made when a job asks for one; `shape` is the rest's form, for the list of names.
    pub fn register_estimator_family(&mut self, prefix: &str, shape: &str, make: EstimatorFamily) {
        self.estimator_families.retain(|(p, _, _)| p != prefix);
        self.estimator_families.push((prefix.to_string(), shape.to_string(), make));
    }
    fn register_arc(&mut self, plugin: Arc<dyn Plugin>, origin: Origin) {
        let info = plugin.info();
        self.entries.insert(info.name.clone(), Entry { plugin, info, origin });
    }
    /// Loads a plugin library (ABI version and roles checked) and registers its plugins.
    /// Returns the names it added.
    pub fn load(&mut self, path: &Path) -> Result<Vec<String>, LoadError> {
        if let Some(lib) = self.libraries.iter().find(|l| l.path == path) {
            return Ok(lib.plugin_names());
        }
        let lib = Arc::new(load_library(path)?);
        let mut names = vec![];
        for p in Library::plugins(&lib) {
            let name = p.info().name.clone();
            if let Some(e) = self.entries.get(&name) {
                return Err(LoadError {
                    path: path.to_path_buf(),
                    message: format!("plugin `{name}` is already registered (from {})", e.origin),
                });
            }
            names.push(name);
            self.register_arc(Arc::new(p), Origin::Library(path.to_path_buf()));
        }
        self.libraries.push(lib);
        Ok(names)
    }
    /// Registers an offline job (a stage kind of staged pipeline files).
    pub fn register_job(&mut self, job: Box<dyn Job>) {
        let info = job.info();
        self.jobs.insert(info.name.clone(), (Arc::from(job), info));
    }
    /// The job of that name.
    pub fn job(&self, name: &str) -> Option<&(Arc<dyn Job>, JobInfo)> {
        self.jobs.get(name)
    }
    /// Every job name.
    pub fn job_names(&self) -> Vec<&str> {
        self.jobs.keys().map(String::as_str).collect()
    }
    /// The plugin of that name.
    pub fn get(&self, name: &str) -> Option<&Entry> {
        self.entries.get(name)
    }
    /// Every plugin, by name.
    pub fn entries(&self) -> impl Iterator<Item = &Entry> {
        self.entries.values()
    }
    /// The estimator plugins, for a job's context.
    pub fn estimators(&self) -> Estimators {
        let mut e = Estimators::default();
        for entry in self.entries.values().filter(|e| e.info.role == Role::Estimator) {
            let source = match &entry.origin {
                Origin::BuiltIn => EstimatorSource::BuiltIn,
                Origin::Library(path) => match self.libraries.iter().find(|l| &l.path == path) {
                    Some(l) => EstimatorSource::Library { path: l.canonical.display().to_string(), sha256: l.sha256.clone() },
                    None => EstimatorSource::Library { path: path.display().to_string(), sha256: String::new() },
                },
            };
            e.insert(entry.plugin.clone(), source);
        }
        for (prefix, shape, make) in &self.estimator_families {
            e.insert_family(prefix, shape, make.clone());
        }
        e
    }
    /// Every plugin name.
    pub fn names(&self) -> Vec<&str> {
        self.entries.keys().map(String::as_str).collect()
    }
    /// Marks a plugin this build left out, with how to get it (a build with a feature,
    /// say), so that a pipeline naming it is told so instead of "unknown plugin".
    pub fn not_built(&mut self, name: &str, how_to_get_it: &str) {
        self.not_built.insert(name.to_string(), how_to_get_it.to_string());
    }
    /// How to get a plugin this build left out; None for a plugin it has or never knew.
    pub fn left_out(&self, name: &str) -> Option<&str> {
        self.not_built.get(name).filter(|_| !self.entries.contains_key(name)).map(String::as_str)
    }
    /// The plugins this build left out, with how to get each.
    pub fn left_out_all(&self) -> impl Iterator<Item = (&str, &str)> {
        self.not_built.iter().filter(|(n, _)| !self.entries.contains_key(*n)).map(|(n, h)| (n.as_str(), h.as_str()))
    }
}
