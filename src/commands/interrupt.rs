//! Ctrl-C and SIGTERM during a run. The first signal sets the runtime's stop flag: the
//! run ends at the end of the current tick, its nodes wind down (an arm ramps to its safe
//! stiffness) and stop, its recordings are completed, and the command exits with 128 +
//! the signal (130, 143). A second signal during that stop aborts at once, naming the
//! recordings it leaves unfinished (readable up to their last chunk; `supple recover`).
//!
//! The signals are taken by a thread of signal-hook's (never in a signal handler), so
//! what it does there may allocate and print.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// The flag the run polls, and which signal set it. SIGINT and SIGTERM are taken while
/// it lives: dropped, it gives them back (a process that goes on after the run, as
/// Python does after `supple.run`, has its own Ctrl-C again).
pub(super) struct Interrupts {
    stop: &'static AtomicBool,
    signal: &'static AtomicI32,
    /// Held for its `Drop`, which gives the signals back.
    #[cfg(unix)]
    _taken: Option<unix::Taken>,
}

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);

impl Interrupts {
    /// Takes SIGINT and SIGTERM from now on, for a run writing under `out_dir`.
    pub(super) fn install(out_dir: &Path) -> Interrupts {
        // a run of its own: what an earlier run in this process received is forgotten
        STOP.store(false, Ordering::SeqCst);
        SIGNAL.store(0, Ordering::SeqCst);
        #[cfg(not(unix))]
        let _ = out_dir; // no handler: the platform's default ends the process
        Interrupts {
            stop: &STOP,
            signal: &SIGNAL,
            #[cfg(unix)]
            _taken: unix::install(out_dir.to_path_buf()),
        }
    }
    /// The flag for [`supple_runtime::RunOptions::stop`].
    pub(super) fn flag(&self) -> &'static AtomicBool {
        self.stop
    }
    /// The signal that stopped the run, if one did: its name and the exit code it gives.
    pub(super) fn received(&self) -> Option<(&'static str, i32)> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some((name(s), 128 + s)),
        }
    }
}

fn name(signal: i32) -> &'static str {
    match signal {
        2 => "SIGINT",
        15 => "SIGTERM",
        _ => "a signal",
    }
}

/// The unfinished recordings (`*.tmp`) under `dir`, sorted. A run's folder holds its
/// stages' and runs' folders, two levels deep; the walk stops at four levels and 10,000
/// entries (an `--out` given as a large folder is not searched whole while aborting).
fn unfinished(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    let mut todo = vec![(dir.to_path_buf(), 0)];
    let mut seen = 0;
    while let Some((d, depth)) = todo.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            seen += 1;
            if seen > 10_000 {
                break;
            }
            let p = e.path();
            if p.is_dir() {
                if depth < 4 {
                    todo.push((p, depth + 1));
                }
            } else if p.extension().is_some_and(|x| x == "tmp") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[cfg(unix)]
mod unix {
    use super::{name, unfinished, SIGNAL, STOP};
    use signal_hook::consts::{SIGINT, SIGTERM};
    use signal_hook::iterator::Signals;
    use std::path::PathBuf;
    use std::sync::atomic::Ordering;

    /// The signals taken, and the thread that takes them.
    pub(super) struct Taken {
        handle: signal_hook::iterator::Handle,
        thread: Option<std::thread::JoinHandle<()>>,
    }

    /// Gives the signals back: the thread's loop ends and the handlers are unregistered
    /// (the registry calls the process's earlier handler, Python's, meanwhile).
    impl Drop for Taken {
        fn drop(&mut self) {
            self.handle.close();
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
        }
    }

    pub(super) fn install(out_dir: PathBuf) -> Option<Taken> {
        let mut signals = match Signals::new([SIGINT, SIGTERM]) {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!("cannot take SIGINT and SIGTERM ({e}); Ctrl-C will end the run without completing its recordings");
                return None;
            }
        };
        let handle = signals.handle();
        let spawned = std::thread::Builder::new().name("supple-signals".into()).spawn(move || {
            for sig in signals.forever() {
                if SIGNAL.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst).is_ok() {
                    STOP.store(true, Ordering::SeqCst);
                    eprintln!(
                        "\n{}: stopping at the end of this tick; the nodes wind down and the recordings are completed (again to abort)",
                        name(sig)
                    );
                    continue;
                }
                let left = unfinished(&out_dir);
                if left.is_empty() {
                    eprintln!("{} again: aborting; no recording was left unfinished", name(sig));
                } else {
                    let list: Vec<String> = left.iter().map(|p| p.display().to_string()).collect();
                    eprintln!(
                        "{} again: aborting; unfinished recordings (readable up to their last chunk, `supple recover` completes them): {}",
                        name(sig),
                        list.join(", ")
                    );
                }
                std::process::exit(128 + sig);
            }
        });
        match spawned {
            Ok(thread) => Some(Taken { handle, thread: Some(thread) }),
            Err(e) => {
                tracing::warn!("cannot start the signal thread ({e}); Ctrl-C will end the run without completing its recordings");
                None
            }
        }
    }
}
