//! `supple new plugin NAME --role ROLE`: a plugin crate that builds as it stands, made the
//! way `dora new` makes a node: Cargo.toml (a cdylib on supple-plugin-api, by path into
//! the checkout this supple was built from, or by git), a skeleton of the role with a unit
//! test, a README; then it says how to build it and load it.

use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use std::path::{Path, PathBuf};

/// Where the new crate gets supple-plugin-api from.
pub(super) enum ApiSource {
    /// A path into the checkout this supple was built from.
    Checkout,
    /// A git repository, at a revision if one is given.
    Git { url: String, rev: Option<String> },
}

impl ApiSource {
    pub(super) fn from_flags(git: Option<String>, rev: Option<String>) -> Self {
        match git {
            Some(url) => ApiSource::Git { url, rev },
            None => ApiSource::Checkout,
        }
    }
}

/// The checkout this binary was built from (its package's folder is the workspace's root).
fn checkout() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub(super) fn cmd_new_plugin(name: &str, role: &str, path: Option<&Path>, api: ApiSource) -> i32 {
    if let Err(e) = check_name(name) {
        eprintln!("error: plugin name `{name}`: {e}");
        return EXIT_INVALID;
    }
    let dir = path.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(name));
    if std::fs::read_dir(&dir).is_ok_and(|mut d| d.next().is_some()) || dir.is_file() {
        eprintln!("error: {} exists and is not empty; give --path a new or empty folder", dir.display());
        return EXIT_INVALID;
    }
    let files = match crate_files(name, role, &dir, &api) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    if let Err(e) = write_all(&dir, &files) {
        eprintln!("error: {e}");
        return EXIT_FAILURE;
    }
    let lib = library_file(name);
    let so = dir.join("target/release").join(&lib);
    println!("made the {role} plugin `{name}` in {}", dir.display());
    println!("build it:  cd {} && cargo build --release", dir.display());
    println!("library:   {}", so.display());
    println!("load it:   supple plugins --load {}", so.display());
    if role == "estimator" {
        println!(
            "use it:    supple fit --demos DEMOS --components K --frames P --out model.ron --load {} --estimator {name}",
            so.display()
        );
    } else {
        println!("use it:    `plugins: [\"{}\"]` in a pipeline, and a node with `plugin: \"{name}\"`", so.display());
    }
    EXIT_OK
}

/// A name that is a Cargo package's, a plugin's and a library's at once.
fn check_name(name: &str) -> Result<(), String> {
    let ok = name.chars().next().is_some_and(|c| c.is_ascii_lowercase())
        && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        && !name.ends_with('-')
        && !name.contains("--");
    if ok {
        Ok(())
    } else {
        Err("expected lower-case letters, digits and single `-`, starting with a letter (like `my-estimator`)".into())
    }
}

/// `my-est` → `libmy_est.so` (the platform's prefix and suffix).
fn library_file(name: &str) -> String {
    format!("{}{}{}", std::env::consts::DLL_PREFIX, name.replace('-', "_"), std::env::consts::DLL_SUFFIX)
}

/// `my-est` → `MyEst`, the skeleton's type names.
fn type_name(name: &str) -> String {
    name.split('-').map(|w| w[..1].to_ascii_uppercase() + &w[1..]).collect()
}

/// The crate's files, by path inside it.
fn crate_files(name: &str, role: &str, dir: &Path, api: &ApiSource) -> Result<Vec<(&'static str, String)>, String> {
    let skeleton = match role {
        "estimator" => include_str!("new_plugin/estimator.rs.in"),
        "processor" => include_str!("new_plugin/processor.rs.in"),
        "source" => include_str!("new_plugin/source.rs.in"),
        "sink" => include_str!("new_plugin/sink.rs.in"),
        _ => return Err(format!("--role {role}: expected estimator, processor, source or sink")),
    };
    let abi = supple_plugin_api::abi::ABI_VERSION;
    let (dependency, from) = api_dependency(dir, api, abi)?;
    let usage = if role == "estimator" {
        format!("and use it in a fit:\n\n    supple fit --demos DEMOS --components K --frames P --out model.ron \\\n        --load target/release/{} --estimator {name}", library_file(name))
    } else {
        format!("and in a pipeline: `plugins: [\"path/to/{}\"]` and a node with `plugin: \"{name}\"`.", library_file(name))
    };
    let fill = |t: &str| {
        t.replace("__NAME__", name)
            .replace("__TYPE__", &type_name(name))
            .replace("__ROLE__", role)
            .replace("__LIB__", &library_file(name))
            .replace("__USE__", &usage)
            .replace("__APIFROM__", &from)
            .replace("__ABI__", &abi.to_string())
    };
    let cargo_toml = format!(
        "[package]\nname = \"{name}\"\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\n\
         # the shared library supple loads (`--load`, a pipeline's `plugins: [...]`)\n[lib]\ncrate-type = [\"cdylib\"]\n\n\
         [dependencies]\n{dependency}\n\n\
         # its own workspace: it builds wherever it is made\n[workspace]\n"
    );
    let mut files = vec![
        ("Cargo.toml", cargo_toml),
        ("src/lib.rs", fill(skeleton)),
        ("README.md", fill(include_str!("new_plugin/README.md.in"))),
        (".gitignore", "/target\n".into()),
    ];
    // the versions supple itself is built and tested with (cargo drops what the plugin
    // does not use), so that the plugin builds offline beside a built supple
    if let (ApiSource::Checkout, Ok(lock)) = (api, std::fs::read_to_string(checkout().join("Cargo.lock"))) {
        files.push(("Cargo.lock", lock));
    }
    Ok(files)
}

/// The dependency line, and how the README says where it comes from.
fn api_dependency(dir: &Path, api: &ApiSource, abi: u32) -> Result<(String, String), String> {
    match api {
        ApiSource::Git { url, rev } => {
            let rev = rev.as_ref().map(|r| format!(", rev = \"{r}\"")).unwrap_or_default();
            Ok((format!("supple-plugin-api = {{ git = \"{url}\"{rev}, version = \"0.{abi}\" }}"), format!("from git ({url})")))
        }
        ApiSource::Checkout => {
            let api = checkout().join("framework/plugin-api");
            if !api.join("Cargo.toml").is_file() {
                return Err(format!(
                    "this supple was built from {}, where framework/plugin-api is no longer: give --git URL (and --rev) to depend on it from its repository",
                    checkout().display()
                ));
            }
            let path = relative_to(&api, dir).unwrap_or(api);
            let shown = path.display().to_string();
            Ok((format!("supple-plugin-api = {{ path = \"{shown}\", version = \"0.{abi}\" }}"), format!("by path ({shown})")))
        }
    }
}

/// `target` as seen from the folder `from` when both lie in the checkout (so that a
/// plugin made inside it keeps working when the checkout moves); None otherwise.
fn relative_to(target: &Path, from: &Path) -> Option<PathBuf> {
    let from = std::path::absolute(from).ok()?;
    let root = checkout();
    let inside = from.strip_prefix(root).ok()?;
    let up = inside.components().count();
    let mut p: PathBuf = std::iter::repeat_n("..", up).collect();
    p.push(target.strip_prefix(root).ok()?);
    Some(p)
}

/// Writes the files into a folder beside `dir`, then renames it to `dir`: a failure
/// leaves no half-made crate.
fn write_all(dir: &Path, files: &[(&str, String)]) -> Result<(), String> {
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| format!("cannot make {}: {e}", parent.display()))?;
    let stem = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "plugin".into());
    let tmp = parent.join(format!(".{stem}.new-{}", std::process::id()));
    let result = (|| {
        for (path, text) in files {
            let f = tmp.join(path);
            if let Some(p) = f.parent() {
                std::fs::create_dir_all(p).map_err(|e| format!("cannot make {}: {e}", p.display()))?;
            }
            std::fs::write(&f, text).map_err(|e| format!("cannot write {}: {e}", f.display()))?;
        }
        if dir.is_dir() {
            std::fs::remove_dir(dir).map_err(|e| format!("cannot replace the empty folder {}: {e}", dir.display()))?;
        }
        std::fs::rename(&tmp, dir).map_err(|e| format!("cannot move the crate into {}: {e}", dir.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_become_a_crate_a_library_and_types() {
        assert_eq!(library_file("my-est"), format!("{}my_est{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX));
        assert_eq!(type_name("my-est2"), "MyEst2");
        for bad in ["", "My-est", "2est", "my_est", "my--est", "est-", "my est"] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
        assert!(check_name("diagonal-ls").is_ok());
    }

    #[test]
    fn a_crate_inside_the_checkout_reaches_the_api_by_a_relative_path() {
        let inside = checkout().join("plugins/mine");
        assert_eq!(relative_to(&checkout().join("framework/plugin-api"), &inside), Some(PathBuf::from("../../framework/plugin-api")));
        assert_eq!(relative_to(&checkout().join("framework/plugin-api"), Path::new("/")), None);
    }
}
