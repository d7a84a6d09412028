//! The live figures of a demonstration while it records: a runtime `Tap` that follows the
//! device streams (the tool pose from the KRC, the task frame from Motive, the wrist
//! wrench from the Net F/T, the spring wrench the fit reads) and hands a copy to the
//! terminal's thread twenty times a second. On the ticks' thread it only counts and
//! keeps numbers: nothing allocated after its start, the shared copy taken with
//! `try_lock` (a busy terminal skips an update, never holds a tick).

use std::sync::{Arc, Mutex};
use supple_msgs::{Msg, Time};
use supple_runtime::tap::{Tap, TapOutput};

/// How many |F| samples the force chart holds (20 a second: 10 s).
pub const FORCE_HISTORY: usize = 200;

/// One device stream's figures.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StreamFigures {
    /// `/node/port`.
    pub topic: String,
    /// What it is, for the terminal ("KRC", "Motive", "Net F/T").
    pub device: &'static str,
    /// Messages so far.
    pub count: u64,
    /// Messages in the last second.
    pub rate_hz: f64,
    /// Intervals longer than three expected periods.
    pub gaps: u64,
    /// The longest interval, s.
    pub longest_gap_s: f64,
}

/// What the terminal shows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Figures {
    /// Pipeline time since the first tick, s.
    pub elapsed_s: f64,
    /// |F| of the spring wrench now, N.
    pub force_n: f64,
    /// Its peak so far.
    pub peak_force_n: f64,
    /// The last [`FORCE_HISTORY`] values of |F| at 20 Hz, N.
    pub force_history: Vec<f64>,
    /// The tool's speed now, m/s.
    pub speed_m_s: f64,
    /// The task frame seen within three of its periods.
    pub tracked: bool,
    /// Times it was lost.
    pub dropouts: u64,
    /// The device streams.
    pub streams: Vec<StreamFigures>,
}

/// A stream the tap follows: its topic, its device's name, its expected period (s).
#[derive(Clone, Debug)]
pub struct Followed {
    /// `/node/port`.
    pub topic: String,
    /// The device's name.
    pub device: &'static str,
    /// The expected interval between messages, s.
    pub period_s: f64,
}

/// The tap.
pub struct LiveTap {
    shared: Arc<Mutex<Figures>>,
    followed: Vec<Followed>,
    /// Per output of the run: the followed stream's index.
    index_of: Vec<Option<usize>>,
    pose: Option<usize>,
    wrench: Option<usize>,
    frame: Option<usize>,
    pose_topic: String,
    wrench_topic: String,
    frame_topic: String,
    figures: Figures,
    last_at: Vec<Option<f64>>,
    window: Vec<(f64, u64)>,
    last_pose: Option<(f64, [f64; 3])>,
    t0: Option<f64>,
    last_share: f64,
    last_history: f64,
}

impl LiveTap {
    /// A tap following `followed`, the pose, wrench and task-frame topics among them or
    /// not; its figures in `shared`.
    pub fn new(shared: Arc<Mutex<Figures>>, followed: Vec<Followed>, pose: &str, wrench: &str, frame: &str) -> LiveTap {
        let streams = followed.iter().map(|f| StreamFigures { topic: f.topic.clone(), device: f.device, ..Default::default() }).collect();
        let n = followed.len();
        LiveTap {
            shared,
            followed,
            index_of: vec![],
            pose: None,
            wrench: None,
            frame: None,
            pose_topic: pose.into(),
            wrench_topic: wrench.into(),
            frame_topic: frame.into(),
            figures: Figures { streams, force_history: Vec::with_capacity(FORCE_HISTORY), ..Default::default() },
            last_at: vec![None; n],
            window: vec![(0.0, 0); n],
            last_pose: None,
            t0: None,
            last_share: f64::NEG_INFINITY,
            last_history: f64::NEG_INFINITY,
        }
    }
}

impl Tap for LiveTap {
    fn start(&mut self, outputs: &[TapOutput]) -> Result<(), String> {
        self.index_of = outputs.iter().map(|o| self.followed.iter().position(|f| f.topic == o.topic)).collect();
        let at = |t: &str| outputs.iter().position(|o| o.topic == t);
        (self.pose, self.wrench, self.frame) = (at(&self.pose_topic), at(&self.wrench_topic), at(&self.frame_topic));
        Ok(())
    }

    fn message(&mut self, index: usize, now: Time, msg: &Msg) {
        let t = now.as_secs_f64();
        self.t0.get_or_insert(t);
        if let Some(Some(k)) = self.index_of.get(index) {
            let (k, s) = (*k, &mut self.figures.streams[*k]);
            s.count += 1;
            if let Some(prev) = self.last_at[k] {
                let dt = t - prev;
                s.longest_gap_s = s.longest_gap_s.max(dt);
                if dt > 3.0 * self.followed[k].period_s {
                    s.gaps += 1;
                    if Some(index) == self.frame {
                        self.figures.dropouts += 1;
                    }
                }
            }
            self.last_at[k] = Some(t);
        }
        if Some(index) == self.wrench {
            if let Msg::WrenchStamped(w) = msg {
                self.figures.force_n = nalgebra::Vector3::from(w.wrench.force.to_array()).norm();
                self.figures.peak_force_n = self.figures.peak_force_n.max(self.figures.force_n);
            }
        }
        if Some(index) == self.pose {
            if let Msg::PoseStamped(p) = msg {
                let x = [p.pose.position.x, p.pose.position.y, p.pose.position.z];
                match self.last_pose {
                    Some((t1, x1)) if t - t1 >= 0.01 => {
                        let d: f64 = (0..3).map(|a| (x[a] - x1[a]).powi(2)).sum::<f64>().sqrt();
                        self.figures.speed_m_s = d / (t - t1);
                        self.last_pose = Some((t, x));
                    }
                    None => self.last_pose = Some((t, x)),
                    _ => {}
                }
            }
        }
    }

    fn end_tick(&mut self, now: Time) {
        let t = now.as_secs_f64();
        let t0 = *self.t0.get_or_insert(t);
        self.figures.elapsed_s = t - t0;
        if t - self.last_history >= 0.05 {
            self.last_history = t;
            if self.figures.force_history.len() == FORCE_HISTORY {
                self.figures.force_history.remove(0);
            }
            self.figures.force_history.push(self.figures.force_n);
        }
        // the task frame: seen within three of its periods
        if let Some(k) = self.frame.and_then(|i| self.index_of.get(i).copied().flatten()) {
            self.figures.tracked = self.last_at[k].is_some_and(|a| t - a <= 3.0 * self.followed[k].period_s);
        }
        if t - self.last_share < 0.05 {
            return;
        }
        for (k, s) in self.figures.streams.iter_mut().enumerate() {
            let (at, count) = self.window[k];
            if at == 0.0 {
                self.window[k] = (t, s.count);
            } else if t - at >= 1.0 {
                s.rate_hz = (s.count - count) as f64 / (t - at);
                self.window[k] = (t, s.count);
            }
        }
        self.last_share = t;
        if let Ok(mut shared) = self.shared.try_lock() {
            shared.clone_from(&self.figures);
        }
    }
}
