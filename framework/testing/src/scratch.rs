//! A test's scratch folder, removed when the test passes.

use std::ops::Deref;
use std::path::{Path, PathBuf};

/// An empty folder under the system's temporary one, named for the suite, the test
/// process and the test (`supple-<suite>-<pid>-<name>`), removed when dropped. A test that
/// fails keeps it, and says where, for a look at what it wrote: the guard is dropped while
/// the test's thread unwinds. (Tests that left theirs behind filled 1.4 GB of `/tmp` a run.)
#[derive(Debug)]
pub struct Scratch {
    path: PathBuf,
}

impl Scratch {
    /// Makes the folder, empty (what an earlier process of the same id left is removed).
    pub fn new(suite: &str, name: &str) -> Scratch {
        let path = std::env::temp_dir().join(format!("supple-{suite}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).unwrap_or_else(|e| panic!("scratch folder {}: {e}", path.display()));
        Scratch { path }
    }
}

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl From<&Scratch> for PathBuf {
    fn from(s: &Scratch) -> PathBuf {
        s.path.clone()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("the failed test's files are kept in {}", self.path.display());
        } else if let Err(e) = std::fs::remove_dir_all(&self.path) {
            // a test may remove its folder itself; anything else is worth a line
            if e.kind() != std::io::ErrorKind::NotFound {
                eprintln!("could not remove the scratch folder {}: {e}", self.path.display());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Scratch;

    #[test]
    fn a_passing_test_leaves_nothing_and_a_failing_one_keeps_its_files() {
        let s = Scratch::new("scratch", "passing");
        std::fs::write(s.join("a"), "x").unwrap();
        let path = s.to_path_buf();
        drop(s);
        assert!(!path.exists(), "{} removed", path.display());

        let kept = std::thread::spawn(|| {
            let s = Scratch::new("scratch", "failing");
            std::fs::write(s.join("a"), "x").unwrap();
            let path = s.to_path_buf();
            std::panic::panic_any(path);
        })
        .join()
        .expect_err("the thread panicked");
        let path = kept.downcast::<std::path::PathBuf>().expect("the path");
        assert!(path.join("a").exists(), "{} kept", path.display());
        std::fs::remove_dir_all(*path).unwrap();
    }
}
