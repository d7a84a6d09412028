//! A demonstration's summary, read back from its recording: its duration, the samples of
//! each stream and their gaps, the task frame's tracking dropouts, the peak force and
//! the tool's top speed. What a person needs to decide keep, redo or discard.

use serde_json::{json, Value};
use std::path::Path;
use supple_msgs::Msg;

/// The topics a summary looks at.
#[derive(Clone, Debug)]
pub struct Streams<'a> {
    /// The tool pose.
    pub pose: &'a str,
    /// The wrench the fit reads (the load-compensated spring).
    pub wrench: &'a str,
    /// The task frame's motion capture.
    pub frame: &'a str,
}

/// One stream's figures.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StreamSummary {
    /// Topic.
    pub topic: String,
    /// Messages.
    pub samples: u64,
    /// Their rate, Hz.
    pub rate_hz: f64,
    /// Intervals longer than three times the median.
    pub gaps: u64,
    /// The longest interval, s.
    pub longest_gap_s: f64,
}

/// A demonstration's summary.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// From the first message to the last, s.
    pub duration_s: f64,
    /// Every stream of the recording.
    pub streams: Vec<StreamSummary>,
    /// Gaps in the task frame's stream (the body not tracked, or frames lost).
    pub tracking_dropouts: u64,
    /// The largest |F| of the wrench stream, N.
    pub peak_force_n: f64,
    /// The tool's top speed, m/s (over 10 ms windows).
    pub top_speed_m_s: f64,
}

impl Summary {
    /// As JSON (the session file keeps it).
    pub fn json(&self) -> Value {
        json!(self)
    }
    /// Why it may be worth a redo, if it may: a stream missing or too short.
    pub fn concern(&self, streams: &Streams<'_>) -> Option<String> {
        for t in [streams.pose, streams.wrench, streams.frame] {
            match self.streams.iter().find(|s| s.topic == t) {
                None => return Some(format!("{t} is missing: the fit needs it")),
                Some(s) if s.samples < 10 => return Some(format!("{t} has {} samples only", s.samples)),
                _ => {}
            }
        }
        (self.duration_s < 1.0).then(|| format!("{:.1} s only", self.duration_s))
    }
}

/// Reads the recording at `path` and summarises it.
pub fn summarise(path: &Path, streams: &Streams<'_>) -> Result<Summary, String> {
    let rec = supple_recording::read_recording(path).map_err(|e| e.to_string())?;
    let (mut t0, mut t1) = (u64::MAX, 0u64);
    let mut out = vec![];
    let mut dropouts = 0;
    for (i, topic) in rec.topics.iter().enumerate() {
        let times: Vec<u64> = rec.of_topic(i).map(|(t, _)| t).collect();
        if let (Some(a), Some(b)) = (times.first(), times.last()) {
            t0 = t0.min(*a);
            t1 = t1.max(*b);
        }
        let mut dt: Vec<f64> = times.windows(2).map(|w| (w[1].saturating_sub(w[0])) as f64 * 1e-9).collect();
        let longest = dt.iter().copied().fold(0.0, f64::max);
        let span = match (times.first(), times.last()) {
            (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-9,
            _ => 0.0,
        };
        dt.sort_by(f64::total_cmp);
        let median = dt.get(dt.len() / 2).copied().unwrap_or(0.0);
        let gaps = dt.iter().filter(|&&d| median > 0.0 && d > 3.0 * median).count() as u64;
        if topic.name == streams.frame {
            dropouts = gaps;
        }
        let rate = if span > 0.0 { (times.len() as f64 - 1.0) / span } else { 0.0 };
        out.push(StreamSummary { topic: topic.name.clone(), samples: times.len() as u64, rate_hz: rate, gaps, longest_gap_s: longest });
    }
    let peak = rec.topic(streams.wrench).map_or(0.0, |i| {
        rec.of_topic(i)
            .filter_map(
                |(_, m)| if let Msg::WrenchStamped(w) = m { Some(nalgebra::Vector3::from(w.wrench.force.to_array()).norm()) } else { None },
            )
            .fold(0.0, f64::max)
    });
    let speed = rec.topic(streams.pose).map_or(0.0, |i| {
        let p: Vec<(f64, [f64; 3])> = rec
            .of_topic(i)
            .filter_map(|(t, m)| {
                if let Msg::PoseStamped(p) = m {
                    Some((t as f64 * 1e-9, [p.pose.position.x, p.pose.position.y, p.pose.position.z]))
                } else {
                    None
                }
            })
            .collect();
        let mut top = 0.0f64;
        let mut j = 0;
        for k in 0..p.len() {
            while p[k].0 - p[j].0 > 0.01 {
                j += 1;
            }
            let dt = p[k].0 - p[j].0;
            if dt >= 0.005 {
                let d: f64 = (0..3).map(|a| (p[k].1[a] - p[j].1[a]).powi(2)).sum::<f64>().sqrt();
                top = top.max(d / dt);
            }
        }
        top
    });
    let duration = if t1 > t0 { (t1 - t0) as f64 * 1e-9 } else { 0.0 };
    Ok(Summary { duration_s: duration, streams: out, tracking_dropouts: dropouts, peak_force_n: peak, top_speed_m_s: speed })
}

/// The summary as the terminal shows it, a line each.
pub fn lines(s: &Summary) -> Vec<String> {
    let mut l = vec![format!(
        "{:.1} s, peak force {:.1} N, top speed {:.2} m/s, tracking dropouts {}",
        s.duration_s, s.peak_force_n, s.top_speed_m_s, s.tracking_dropouts
    )];
    for t in &s.streams {
        l.push(format!(
            "  {:<16} {:>7} samples  {:>7.1} Hz  {:>3} gaps (longest {:.0} ms)",
            t.topic,
            t.samples,
            t.rate_hz,
            t.gaps,
            t.longest_gap_s * 1e3
        ));
    }
    l
}
