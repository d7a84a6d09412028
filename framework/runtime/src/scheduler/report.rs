//! What a run did ([`RunReport`]): its clock, its ticks, each node's timing and counters,
//! the links received from other hosts, the tap's counts.

use super::{RemoteInput, Run, RunReport, Ticks};
use crate::stats::{NodeStats, Summary};
use supple_plugin_api::ClockKind;

/// The report of a run that has stopped.
pub(super) fn report(r: &mut Run<'_, '_, '_>, t: &Ticks, wall: f64, tap: std::collections::BTreeMap<String, u64>) -> RunReport {
    let (plan, rate) = (r.plan, r.pacer.rate);
    let clock_seconds = t.tick as f64 / rate as f64;
    let unit = r.clock.ns_per_unit();
    RunReport {
        pipeline: plan.pipeline.name.clone(),
        clock: if r.pacer.clock == ClockKind::Sim { "sim" } else { "wall" },
        rate_hz: rate,
        ticks: t.tick,
        clock_seconds,
        wall_seconds: wall,
        real_time_factor: if wall > 0.0 { clock_seconds / wall } else { f64::INFINITY },
        late_ticks: r.pacer.late_ticks,
        nodes: plan
            .nodes
            .iter()
            .zip(r.nodes.iter_mut())
            .zip(&r.local)
            .filter(|(_, l)| **l)
            .map(|((pn, rn), _)| {
                let (exec, period) = rn.timer.histograms();
                NodeStats {
                    node: pn.name.clone(),
                    plugin: pn.info.name.clone(),
                    rate_hz: pn.rate_hz,
                    exec: Summary::of_units(exec, unit),
                    period: Summary::of_units(period, unit),
                    overruns: rn.timer.overruns,
                    counters: rn.node.counters().into_iter().collect(),
                }
            })
            .collect(),
        interrupted: t.stopping_since.is_some(),
        stopping_ticks: t.stopping_since.map_or(0, |s| t.tick - s),
        not_ready_to_stop: t.not_ready.clone(),
        remote_inputs: r
            .links
            .feeds
            .iter()
            .map(|f| RemoteInput {
                key: f.key.clone(),
                delivered: f.delivered,
                refused: f.refused,
                overflowed: f.sub.overflowed(),
                missed: f.sub.missed(),
                oversized: f.sub.oversized(),
            })
            .collect(),
        tap,
        handing: if r.handing.count() > 0 { Some(Summary::of_units(&r.handing, unit)) } else { None },
        receiving: if r.receiving.count() > 0 { Some(Summary::of_units(&r.receiving, unit)) } else { None },
    }
}
