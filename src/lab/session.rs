//! A session on disk: `session.json` (the plan's demonstrations and what became of each),
//! the kept demonstrations under `demos/` (each a folder named by its situation, with
//! its recording and `overrides.txt` naming the situation, as the fit reads a stage's
//! runs), the demonstration being recorded under `takes/`, and those cut short by an
//! interruption under `interrupted/`.
//!
//! A demonstration is kept by renaming its folder into `demos/`, then writing
//! `session.json` atomically: a kept recording is never lost, and one whose rename
//! happened just before an interruption is found kept again on `--resume`.

use super::file::{Lab, Take};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// What became of one demonstration of the plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Still to do.
    Pending,
    /// Kept: its folder is under `demos/`.
    Kept,
    /// Given up on: not learned from.
    Discarded,
}

/// One demonstration's record.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TakeRecord {
    /// The situation.
    pub situation: String,
    /// Which take of it (from 0).
    pub take: usize,
    /// Its folder's name.
    pub folder: String,
    /// What became of it.
    pub status: Status,
    /// Recordings made of it (redos count).
    pub attempts: u32,
    /// The kept one's summary.
    pub summary: Option<Value>,
}

/// The session file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SessionFile {
    /// The lab's name.
    pub lab: String,
    /// The lab file.
    pub lab_file: String,
    /// On the simulators.
    pub rehearse: bool,
    /// Each demonstration of the plan, in order.
    pub takes: Vec<TakeRecord>,
    /// The model and report made at the end, when they were.
    pub learned: Option<Value>,
}

/// A session in its folder.
pub struct Session {
    /// Its folder.
    pub dir: PathBuf,
    /// Its file.
    pub file: SessionFile,
    /// The plan's demonstrations, as the lab file gives them.
    pub takes: Vec<Take>,
}

impl Session {
    /// A new session in `dir`; refused where one is already (`--resume` goes on with it).
    pub fn create(dir: &Path, lab: &Lab, rehearse: bool) -> Result<Session, String> {
        if dir.join("session.json").exists() {
            return Err(format!("{} holds a session already: `--resume` goes on with it, or give another --out", dir.display()));
        }
        std::fs::create_dir_all(dir.join("demos")).map_err(|e| format!("{}: {e}", dir.display()))?;
        let takes = lab.takes();
        let records = takes
            .iter()
            .map(|t| TakeRecord {
                situation: t.situation.clone(),
                take: t.take,
                folder: t.folder(),
                status: Status::Pending,
                attempts: 0,
                summary: None,
            })
            .collect();
        let file = SessionFile { lab: lab.name.clone(), lab_file: lab.path.display().to_string(), rehearse, takes: records, learned: None };
        let s = Session { dir: dir.to_path_buf(), file, takes };
        s.save()?;
        Ok(s)
    }

    /// The session in `dir`, to go on with: its plan must be the lab's, and a
    /// demonstration whose folder is under `demos/` is kept, whatever the file says.
    pub fn resume(dir: &Path, lab: &Lab, rehearse: bool) -> Result<Session, String> {
        let path = dir.join("session.json");
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e} (no session to resume there)", path.display()))?;
        let mut file: SessionFile = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let takes = lab.takes();
        let same = file.takes.len() == takes.len()
            && file.takes.iter().zip(&takes).all(|(r, t)| r.situation == t.situation && r.folder == t.folder());
        if !same || file.lab != lab.name {
            return Err(format!(
                "{}: the session's plan is not the plan of {} (lab {:?}): resume it with the lab file it began with ({})",
                path.display(),
                lab.path.display(),
                lab.name,
                file.lab_file
            ));
        }
        if file.rehearse != rehearse {
            return Err(format!(
                "{}: the session was {}rehearsed; resume it {} --rehearse",
                path.display(),
                if file.rehearse { "" } else { "not " },
                if file.rehearse { "with" } else { "without" }
            ));
        }
        for r in &mut file.takes {
            if r.status != Status::Kept && dir.join("demos").join(&r.folder).join("demo.mcap").is_file() {
                r.status = Status::Kept;
            }
        }
        let s = Session { dir: dir.to_path_buf(), file, takes };
        s.save()?;
        Ok(s)
    }

    /// Writes `session.json` whole.
    pub fn save(&self) -> Result<(), String> {
        let text = serde_json::to_string_pretty(&self.file).map_err(|e| e.to_string())?;
        supple_plugin_api::fs::write_atomic(&self.dir.join("session.json"), text.as_bytes())
    }

    /// The first demonstration still to do.
    pub fn next(&self) -> Option<usize> {
        self.file.takes.iter().position(|t| t.status == Status::Pending)
    }

    /// How many are kept, discarded, and in all.
    pub fn counts(&self) -> (usize, usize, usize) {
        let n = |s| self.file.takes.iter().filter(|t| t.status == s).count();
        (n(Status::Kept), n(Status::Discarded), self.file.takes.len())
    }

    /// A fresh folder for the next recording of demonstration `i` (under `takes/`).
    pub fn attempt_dir(&mut self, i: usize) -> Result<PathBuf, String> {
        let r = &mut self.file.takes[i];
        r.attempts += 1;
        let d = self.dir.join("takes").join(format!("{}-attempt-{}", r.folder, r.attempts));
        if d.exists() {
            std::fs::remove_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        }
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        self.save()?;
        Ok(d)
    }

    /// Keeps the recording in `attempt` as demonstration `i`: its folder goes to `demos/`
    /// with `overrides.txt` naming its situation, then the session file says so.
    pub fn keep(&mut self, i: usize, attempt: &Path, summary: Value) -> Result<PathBuf, String> {
        let r = &self.file.takes[i];
        let label = format!("scene.situation={}\n", r.situation);
        supple_plugin_api::fs::write_atomic(&attempt.join("overrides.txt"), label.as_bytes())?;
        supple_plugin_api::fs::write_atomic(&attempt.join("summary.json"), summary.to_string().as_bytes())?;
        let to = self.dir.join("demos").join(&r.folder);
        if to.exists() {
            std::fs::remove_dir_all(&to).map_err(|e| format!("{}: {e}", to.display()))?;
        }
        std::fs::rename(attempt, &to).map_err(|e| format!("keeping {} as {}: {e}", attempt.display(), to.display()))?;
        let r = &mut self.file.takes[i];
        r.status = Status::Kept;
        r.summary = Some(summary);
        self.save()?;
        Ok(to)
    }

    /// Drops the recording in `attempt`; with `give_up`, demonstration `i` is discarded
    /// (else it is to be done again).
    pub fn drop_attempt(&mut self, i: usize, attempt: &Path, give_up: bool) -> Result<(), String> {
        if attempt.exists() {
            std::fs::remove_dir_all(attempt).map_err(|e| format!("{}: {e}", attempt.display()))?;
        }
        if give_up {
            self.file.takes[i].status = Status::Discarded;
        }
        self.save()
    }

    /// Sets aside a recording cut short by an interruption (under `interrupted/`, for a
    /// look); demonstration `i` stays to be done. Returns where it went.
    pub fn set_aside(&mut self, attempt: &Path) -> Result<PathBuf, String> {
        let to = self.dir.join("interrupted").join(attempt.file_name().unwrap_or_default());
        std::fs::create_dir_all(self.dir.join("interrupted")).map_err(|e| e.to_string())?;
        if to.exists() {
            std::fs::remove_dir_all(&to).map_err(|e| format!("{}: {e}", to.display()))?;
        }
        std::fs::rename(attempt, &to).map_err(|e| format!("{}: {e}", attempt.display()))?;
        self.save()?;
        Ok(to)
    }
}
