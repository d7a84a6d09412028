//! The clock's pacing: when each tick may start. The sim clock runs as fast as the
//! machine allows, or paced for a viewer; the wall clock waits for its timer (a sleep,
//! then a spin for the last fraction of a millisecond) or for the node that owns the
//! cycle (a device's `wait_cycle`: the real arm's measurement).

use super::bus::RtNode;
use super::RunError;
use crate::plan::Plan;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use supple_plugin_api::ClockKind;

/// What the pacing says of the tick due.
pub(super) enum Paced {
    /// Step it.
    Go,
    /// The run is over (a wall-clock run past its duration while its device is silent).
    End,
}

pub(super) struct Pacer<'s> {
    pub(super) clock: ClockKind,
    /// On the sim clock, ticks at most at this multiple of real time.
    pub(super) pace: Option<f64>,
    pub(super) rate: u32,
    /// The run's start.
    pub(super) base: Instant,
    pub(super) period: Duration,
    /// When the next wall-clock tick is due (timer pacing).
    pub(super) deadline: Instant,
    /// The node whose `wait_cycle` starts each tick, if any.
    pub(super) driver: Option<usize>,
    pub(super) duration_s: Option<f64>,
    pub(super) stop: Option<&'s AtomicBool>,
    /// Ticks that started late (a missed timer, a device's cycle not come).
    pub(super) late_ticks: u64,
}

impl Pacer<'_> {
    /// Waits until tick `tick` may start. An error is the driving node's.
    pub(super) fn wait(&mut self, tick: u64, nodes: &mut [RtNode], plan: &Plan) -> Result<Paced, RunError> {
        match self.clock {
            ClockKind::Sim => self.pace_sim(tick),
            ClockKind::Wall => match self.driver {
                Some(d) => return self.wait_for_cycle(d, tick, nodes, plan),
                None => self.wait_for_timer(),
            },
        }
        Ok(Paced::Go)
    }

    /// Tick n starts no earlier than n / (rate × pace) seconds after the start (late
    /// ticks are not caught up in a burst: the sim clock's time does not depend on it).
    fn pace_sim(&self, tick: u64) {
        if let Some(pace) = self.pace {
            let due = self.base + Duration::from_secs_f64(tick as f64 / (self.rate as f64 * pace));
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }

    fn wait_for_cycle(&mut self, d: usize, tick: u64, nodes: &mut [RtNode], plan: &Plan) -> Result<Paced, RunError> {
        loop {
            match nodes[d].node.wait_cycle(self.period * 10) {
                Ok(true) => return Ok(Paced::Go),
                Ok(false) => {
                    self.late_ticks += 1;
                    if self.duration_s.is_some_and(|t| self.base.elapsed().as_secs_f64() > t) {
                        return Ok(Paced::End);
                    }
                    // a silent device does not hold off a stop: the tick goes on without
                    // its cycle, and the nodes wind down
                    if self.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                        return Ok(Paced::Go);
                    }
                }
                Err(e) => return Err(RunError::Node { node: plan.nodes[d].name.clone(), phase: "wait_cycle", tick, message: e.message }),
            }
        }
    }

    fn wait_for_timer(&mut self) {
        let now = Instant::now();
        if now < self.deadline {
            let left = self.deadline - now;
            if left > Duration::from_micros(200) {
                std::thread::sleep(left - Duration::from_micros(100));
            }
            while Instant::now() < self.deadline {
                std::hint::spin_loop();
            }
        } else if now - self.deadline > self.period {
            self.late_ticks += 1;
            self.deadline = now; // do not burst to catch up
        }
        self.deadline += self.period;
    }
}
