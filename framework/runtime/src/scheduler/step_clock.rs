//! The clock the steps are timed by: the CPU's time-stamp counter where it is invariant
//! (calibrated once a process against the monotonic clock, by `quanta`), else the
//! monotonic clock itself. Every step is timed, so a read is on the control path ten
//! times a tick of ten nodes: 12 ns here against 35 ns for `Instant::elapsed`
//! (BENCHMARKS.md, issue 30). The steps' histograms hold the clock's own units; the report
//! makes them nanoseconds, so that a step pays no scaling.

use std::time::Duration;

/// A cheap monotonic clock in its own units.
pub(super) struct StepClock {
    clock: quanta::Clock,
    /// Nanoseconds a unit.
    ns_per_unit: f64,
}

impl StepClock {
    /// The process's clock (calibrated at its first use, about half a millisecond).
    pub(super) fn start() -> Self {
        let clock = quanta::Clock::new();
        // the calibration's scale, read off a long span so that rounding does not show
        let span = 1u64 << 40;
        let ns_per_unit = clock.delta_as_nanos(0, span) as f64 / span as f64;
        StepClock { clock, ns_per_unit }
    }

    /// Now, in the clock's units.
    #[inline]
    pub(super) fn raw(&self) -> u64 {
        self.clock.raw()
    }

    /// A duration in the clock's units.
    pub(super) fn units_of(&self, d: Duration) -> u64 {
        (d.as_nanos() as f64 / self.ns_per_unit) as u64
    }

    /// Nanoseconds a unit.
    pub(super) fn ns_per_unit(&self) -> f64 {
        self.ns_per_unit
    }
}

#[cfg(test)]
mod tests {
    use super::StepClock;
    use std::time::{Duration, Instant};

    #[test]
    fn agrees_with_the_monotonic_clock() {
        let c = StepClock::start();
        // each monotonic read bracketed by two of the counter's, so that the thread's being
        // descheduled between reads (a loaded machine) widens the bounds, never breaks them
        let (a0, t, a1) = (c.raw(), Instant::now(), c.raw());
        std::thread::sleep(Duration::from_millis(20));
        let (b0, wall, b1) = (c.raw(), t.elapsed().as_nanos() as f64, c.raw());
        let ns = |units: u64| units as f64 * c.ns_per_unit();
        // within 2 %: the calibration's error
        assert!(
            ns(b0 - a1) <= wall * 1.02 && ns(b1 - a0) >= wall * 0.98,
            "step clock {}..{} ns, monotonic {wall} ns",
            ns(b0 - a1),
            ns(b1 - a0)
        );
        assert_eq!(c.units_of(Duration::from_millis(20)) as f64, (20e6 / c.ns_per_unit()).floor());
    }
}
