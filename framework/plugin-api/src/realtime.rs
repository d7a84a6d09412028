//! Real-time scheduling for the thread of a control loop: SCHED_FIFO at a priority, so that
//! the kernel runs it before every ordinary thread when its socket or timer wakes it (the
//! scheduler's tick thread with `supple run --realtime N`, the simulated KRC's cycle).

/// Puts the calling thread under SCHED_FIFO at `priority` (1 to 99). Needs root, or
/// CAP_SYS_NICE, or an `rtprio` limit of at least `priority` (`ulimit -r`); the error says
/// which was missing. Threads this thread starts after inherit it.
pub fn fifo(priority: u8) -> Result<(), String> {
    use thread_priority::{
        set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue,
        ThreadSchedulePolicy,
    };
    if !(1..=99).contains(&priority) {
        return Err(format!("real-time priority {priority}: expected 1 to 99"));
    }
    let value = ThreadPriorityValue::try_from(priority).map_err(|e| format!("real-time priority {priority}: {e}"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| {
        format!(
            "SCHED_FIFO at priority {priority}: {e:?} (it needs root, CAP_SYS_NICE, or an rtprio limit of {priority} or more: `ulimit -r`)"
        )
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_priority_outside_1_to_99_is_refused_with_the_range() {
        for p in [0, 100, 255] {
            assert!(super::fifo(p).unwrap_err().contains("expected 1 to 99"));
        }
    }

    #[test]
    fn a_thread_of_its_own_goes_real_time_or_says_what_it_needs() {
        // on a thread of its own: the test harness's threads are left as they were
        let r = std::thread::spawn(|| super::fifo(10)).join().unwrap();
        match r {
            Ok(()) => {}
            Err(e) => assert!(e.contains("CAP_SYS_NICE") && e.contains("ulimit -r"), "{e}"),
        }
    }
}
