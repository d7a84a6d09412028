//! Per-node timing: execution time and period, as p50, p99, max and overruns, gathered
//! into a fixed log-linear histogram so that recording a step allocates nothing.

use serde::Serialize;

/// Sub-buckets per power of two: quantiles are exact to within 1/32 (about 3%).
const SUB: usize = 32;
/// Octaves covered: the first holds 0 to 31, the last 2^48 to 2^49 units (31 hours of a
/// 5 GHz time-stamp counter; the largest value is kept exactly beside them).
const OCTAVES: usize = 45;

/// A histogram of durations (nanoseconds, or a clock's units).
#[derive(Clone)]
pub struct Histogram {
    counts: Box<[u64; SUB * OCTAVES]>,
    n: u64,
    max: u64,
    sum: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram { counts: Box::new([0; SUB * OCTAVES]), n: 0, max: 0, sum: 0 }
    }
}

impl Histogram {
    /// Below `SUB` the value itself; from 2^o (o ≥ 5) on, `SUB` buckets an octave. With
    /// no branch: a value below `SUB` is taken in octave 5, shifted by nothing.
    #[inline]
    fn bucket(ns: u64) -> usize {
        let shift = (63 - (ns | SUB as u64).leading_zeros() as usize) - 5;
        (shift * SUB + (ns >> shift) as usize).min(SUB * OCTAVES - 1)
    }
    fn bucket_value(b: usize) -> u64 {
        if b < SUB {
            return b as u64;
        }
        let octave = b / SUB + 4;
        let sub = b % SUB;
        let shift = octave - 5;
        // the middle of the bucket
        (((SUB + sub) as u64) << shift) + ((1u64 << shift) >> 1)
    }
    /// Adds one duration.
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.counts[Self::bucket(ns)] += 1;
        self.n += 1;
        self.max = self.max.max(ns);
        self.sum = self.sum.saturating_add(ns);
    }
    /// How many were recorded.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// The q-quantile (0 ≤ q ≤ 1), ns; 0 when empty.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let rank = ((q * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Self::bucket_value(b).min(self.max);
            }
        }
        self.max
    }
    /// The largest, ns.
    pub fn max(&self) -> u64 {
        self.max
    }
    /// The mean, ns.
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum as f64 / self.n as f64
        }
    }
}

/// A summary of one histogram, in microseconds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// Samples.
    pub count: u64,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// Mean, µs.
    pub mean_us: f64,
}

impl Summary {
    /// A histogram of a clock's units, `ns_per_unit` nanoseconds each.
    pub fn of_units(h: &Histogram, ns_per_unit: f64) -> Self {
        let us = |units: f64| units * ns_per_unit / 1e3;
        Summary {
            count: h.count(),
            p50_us: us(h.quantile(0.5) as f64),
            p99_us: us(h.quantile(0.99) as f64),
            max_us: us(h.max() as f64),
            mean_us: us(h.mean()),
        }
    }
}

/// Timing of one node over a run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct NodeStats {
    /// Node name.
    pub node: String,
    /// Plugin name.
    pub plugin: String,
    /// Configured rate, Hz.
    pub rate_hz: f64,
    /// Execution time of `step`.
    pub exec: Summary,
    /// Wall time between the starts of consecutive steps.
    pub period: Summary,
    /// Steps whose execution took longer than the node's period.
    pub overruns: u64,
    /// The node's own counters ([`supple_plugin_api::Node::counters`]), such as the
    /// messages a recorder dropped.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub counters: std::collections::BTreeMap<String, u64>,
}

/// Steps held before they are folded into the histograms.
const BATCH: usize = 32;

/// Gathers one node's timing during a run. A step's overrun is counted as it is
/// recorded; its times are held and folded into the histograms 32 at a time, off the
/// step's own path: made at each step, the two histograms' updates waited on the clock's
/// read (the timing cost 19 ns of `chain10`'s 57 a node-tick; BENCHMARKS.md, session 34).
#[derive(Clone)]
pub struct NodeTimer {
    exec: Histogram,
    period: Histogram,
    /// Steps whose execution took longer than the budget.
    pub overruns: u64,
    last_start: Option<u64>,
    /// The node's period, in the units its steps are recorded in.
    budget: u64,
    /// (start, execution) of the steps not yet folded.
    held: [(u64, u64); BATCH],
    n_held: usize,
}

impl Default for NodeTimer {
    /// A timer with no budget: no step is an overrun.
    fn default() -> Self {
        NodeTimer::new(u64::MAX)
    }
}

impl NodeTimer {
    /// A timer for a node whose period is `budget` (in the units its steps are recorded
    /// in: a step longer is an overrun).
    pub fn new(budget: u64) -> Self {
        NodeTimer {
            exec: Histogram::default(),
            period: Histogram::default(),
            overruns: 0,
            last_start: None,
            budget,
            held: [(0, 0); BATCH],
            n_held: 0,
        }
    }
    /// Records one step that started at `start` (a monotonic clock's reading) and took
    /// `exec`, in the units of the budget.
    #[inline]
    pub fn record(&mut self, start: u64, exec: u64) {
        self.overruns += (exec > self.budget) as u64;
        self.held[self.n_held] = (start, exec);
        self.n_held += 1;
        if self.n_held == BATCH {
            self.fold();
        }
    }
    #[inline(never)]
    fn fold(&mut self) {
        for &(start, exec) in &self.held[..self.n_held] {
            self.exec.record(exec);
            if let Some(prev) = self.last_start {
                self.period.record(start.saturating_sub(prev));
            }
            self.last_start = Some(start);
        }
        self.n_held = 0;
    }
    /// The execution times and the periods of every step recorded.
    pub fn histograms(&mut self) -> (&Histogram, &Histogram) {
        self.fold();
        (&self.exec, &self.period)
    }
}

/// Formats a table of node statistics for the end of a run.
pub fn table(stats: &[NodeStats]) -> String {
    let mut s = format!(
        "{:<24} {:<14} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10} {:>9}\n",
        "node", "plugin", "rate Hz", "steps", "exec p50", "exec p99", "exec max", "period p50", "overruns"
    );
    for n in stats {
        s.push_str(&format!(
            "{:<24} {:<14} {:>8} {:>10} {:>8.2}µs {:>8.2}µs {:>8.2}µs {:>8.1}µs {:>9}\n",
            n.node, n.plugin, n.rate_hz, n.exec.count, n.exec.p50_us, n.exec.p99_us, n.exec.max_us, n.period.p50_us, n.overruns
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_within_bucket_precision() {
        let mut h = Histogram::default();
        for v in 1..=10_000u64 {
            h.record(v * 100);
        }
        let p50 = h.quantile(0.5) as f64;
        let p99 = h.quantile(0.99) as f64;
        assert!((p50 - 500_000.0).abs() / 500_000.0 < 0.04, "{p50}");
        assert!((p99 - 990_000.0).abs() / 990_000.0 < 0.04, "{p99}");
        assert_eq!(h.max(), 1_000_000);
        assert_eq!(Histogram::default().quantile(0.5), 0);
        let mut one = Histogram::default();
        one.record(7);
        assert_eq!(one.quantile(0.99), 7);
    }

    #[test]
    fn a_value_s_bucket_holds_it_within_half_a_bucket_in_order_and_the_largest_at_the_end() {
        let mut values: Vec<u64> = (0..4096).collect();
        for o in 5..64 {
            values.extend([(1u64 << o) - 1, 1 << o, (1 << o) + 1, (1 << o) + (1 << (o - 1))]);
        }
        values.push(u64::MAX);
        values.sort();
        let last = SUB * OCTAVES - 1;
        let mut before = 0;
        for &v in &values {
            let b = Histogram::bucket(v);
            assert!(b >= before, "{v} in bucket {b}, below {before}");
            before = b;
            if v < SUB as u64 {
                assert_eq!(b, v as usize);
            } else if b < last {
                // the bucket's middle within half a bucket (1/64 of the octave's start)
                let mid = Histogram::bucket_value(b) as f64;
                assert!((mid - v as f64).abs() <= v as f64 / 64.0, "{v} in bucket {b} of middle {mid}");
            }
        }
        assert_eq!(Histogram::bucket(u64::MAX), last);
        assert_eq!(Histogram::bucket((1 << 49) - 1), last);
    }
}
