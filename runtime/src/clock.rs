//! CLOCK_MONOTONIC and absolute deadlines.
//!
//! Loops sleep with `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` to
//! `epoch + k · period`, so a late wake-up never shifts the following deadlines
//! (a relative sleep would accumulate every lateness). CLOCK_MONOTONIC is one
//! timebase for every process on the host, so stamps compare across processes.

use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

/// Now on CLOCK_MONOTONIC (ns).
#[inline]
pub fn monotonic_ns() -> u64 {
    // CLOCK_MONOTONIC cannot fail on Linux; 0 would only make a wake look late.
    clock_gettime(ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
        .unwrap_or(0)
}

/// CPU time this process has used (ns, CLOCK_PROCESS_CPUTIME_ID).
pub fn process_cpu_ns() -> u64 {
    clock_gettime(ClockId::CLOCK_PROCESS_CPUTIME_ID)
        .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
        .unwrap_or(0)
}

/// Sleeps until CLOCK_MONOTONIC reads `deadline_ns` (absolute; returns at once if
/// it has passed). Restarts after signals.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = nix::sys::time::TimeSpec::new(
        (deadline_ns / 1_000_000_000) as nix::libc::time_t,
        (deadline_ns % 1_000_000_000) as nix::libc::c_long,
    );
    while let Err(nix::errno::Errno::EINTR) =
        clock_nanosleep(ClockId::CLOCK_MONOTONIC, ClockNanosleepFlags::TIMER_ABSTIME, &ts)
    {}
}

/// Asks the kernel for the smallest timer slack (1 ns) for this thread. Without it
/// Linux adds about 50 µs to every SCHED_OTHER timed wake-up. Returns whether it
/// took effect.
pub fn minimise_timer_slack() -> bool {
    nix::sys::prctl::set_timerslack(1).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeping_to_an_absolute_deadline_never_returns_early() {
        let start = monotonic_ns();
        for k in 1..=20u64 {
            let deadline = start + k * 500_000;
            sleep_until_ns(deadline);
            assert!(monotonic_ns() >= deadline);
        }
        // A deadline in the past returns at once.
        sleep_until_ns(start);
    }
}
