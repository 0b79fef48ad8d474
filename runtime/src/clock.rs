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
    }

    #[test]
    #[allow(unsafe_code)]
    fn a_signal_does_not_cut_the_sleep_short() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::{Arc, mpsc};
        // A handler that does nothing but count: the sleep is interrupted (EINTR)
        // and must go back to sleep until its deadline.
        let hits = Arc::new(AtomicUsize::new(0));
        let h = Arc::clone(&hits);
        // SAFETY: the handler only increments an atomic (async-signal-safe).
        let id = unsafe {
            signal_hook::low_level::register(signal_hook::consts::SIGUSR1, move || {
                h.fetch_add(1, Ordering::Relaxed);
            })
        }
        .expect("handler");
        let (tx, rx) = mpsc::channel();
        let sleeper = std::thread::spawn(move || {
            // SAFETY: pthread_self has no preconditions.
            tx.send(unsafe { nix::libc::pthread_self() }).expect("send id");
            let deadline = monotonic_ns() + 200_000_000;
            sleep_until_ns(deadline);
            (deadline, monotonic_ns())
        });
        let thread = rx.recv().expect("thread id");
        for _ in 0..5 {
            std::thread::sleep(std::time::Duration::from_millis(10));
            // SAFETY: the thread is alive (it sleeps for 200 ms and is joined
            // below); SIGUSR1 has a handler installed.
            unsafe { nix::libc::pthread_kill(thread, nix::libc::SIGUSR1) };
        }
        let (deadline, woke) = sleeper.join().expect("sleeper");
        signal_hook::low_level::unregister(id);
        assert!(hits.load(Ordering::Relaxed) > 0, "no signal arrived; the test proved nothing");
        assert!(woke >= deadline, "woke {} ns before its deadline", deadline - woke);
    }
}
