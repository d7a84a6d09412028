//! The Python package's tests (python/tests, pytest) against the extension module this
//! build made: cargo builds the cdylib beside this test (a dev-dependency), which is put
//! with the package's Python sources into a folder of its own as `supple/_supple.abi3.so`
//! (what maturin's wheel holds), and pytest runs on it with this build's `supple` command.
//! Skipped, with a message, where Python, NumPy or pytest is missing.

mod support;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;
use support::{finish, python_imports, root, text};

/// The package as a wheel lays it out, in `dir`: the Python sources and the module.
fn stage(dir: &Path) {
    let package = dir.join("supple");
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(&package).unwrap();
    let sources = root().join("python/supple");
    for e in std::fs::read_dir(&sources).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, package.join(p.file_name().unwrap())).unwrap();
        }
    }
    let built = std::env::current_exe().unwrap().parent().unwrap().join("lib_supple.so");
    assert!(built.exists(), "{} was not built (supple-python is a dev-dependency of this package)", built.display());
    std::fs::copy(&built, package.join("_supple.abi3.so")).unwrap();
}

#[test]
fn the_python_package_passes_its_tests() {
    if let Err(why) = python_imports("numpy, pytest", "numpy pytest") {
        eprintln!("skipping: {why}");
        return;
    }
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("python-package");
    stage(&dir);
    // from the staged folder, so that the sources in python/ (without the module) are not
    // the `supple` Python imports
    let child = Command::new("python3")
        .args(["-m", "pytest", root().join("python/tests").to_str().unwrap(), "-q", "-p", "no:cacheprovider", "--durations=5"])
        .current_dir(&dir)
        .env("PYTHONPATH", &dir)
        .env("SUPPLE_BIN", env!("CARGO_BIN_EXE_supple"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run pytest");
    // the suite takes about 15 s here; a bound well above it, and the process killed past it
    let (o, _) = finish(child, Duration::from_secs(600));
    let (out, err) = (text(&o.stdout), text(&o.stderr));
    eprintln!("{out}{err}");
    assert!(o.status.success(), "pytest failed:\n{out}\n{err}");
    assert!(out.contains(" passed"), "{out}");
}
