//! How a side's ticks are paced (MODEL §7, step 7): the one seam between the
//! loop and time. [`RealtimePacer`] sleeps to absolute CLOCK_MONOTONIC deadlines
//! `epoch + k · period`; [`VirtualPacer`] waits for the channel's grant of tick
//! `k`, which makes the run lockstep and bit-identical to `teleop sim`;
//! [`SteppedPacer`] is an in-memory one (a clock of its own that each tick
//! steps to its deadline, late by what a test asks), for tests. One
//! conformance suite (`runtime/tests/pacer_conformance.rs`) holds all three to
//! the same contract.

use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::RuntimeError;
use crate::clock::monotonic_ns;
use crate::wake::EventWaiter;
use crate::wire::Grant;

/// Virtual clock: how long a side waits for a grant before giving up.
pub const GRANT_TIMEOUT: Duration = Duration::from_secs(10);

/// What pacing tick `k` found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Paced {
    /// When the loop woke (ns, CLOCK_MONOTONIC).
    pub woke_ns: u64,
    /// Actual minus scheduled wake-up (ns), however many periods it spans; 0 in
    /// virtual time.
    pub wake_latency_ns: i64,
    /// Whole periods missed before this wake-up: the loop holds the plant over
    /// them (zero-order hold) and runs tick `k + missed`.
    pub missed: u64,
}

/// Waits until a tick may run.
pub trait Pacer {
    /// Waits until tick `k` (of `ticks`) may run; `None` if the wait was ended by
    /// a stop request. `missed` never reaches past the last tick.
    fn pace(&mut self, k: u64, ticks: u64, stop: &dyn Fn() -> bool) -> Result<Option<Paced>, RuntimeError>;
}

/// Absolute deadlines on CLOCK_MONOTONIC, with an optional spin window.
#[derive(Debug, Clone, Copy)]
pub struct RealtimePacer {
    /// Tick 0 is due then (ns).
    pub epoch_ns: u64,
    /// The period (ns).
    pub period_ns: u64,
    /// Spin this long before each deadline instead of sleeping through it (ns).
    pub spin_ns: u64,
}

impl Pacer for RealtimePacer {
    #[inline]
    fn pace(&mut self, k: u64, ticks: u64, _stop: &dyn Fn() -> bool) -> Result<Option<Paced>, RuntimeError> {
        let deadline = self.epoch_ns + k * self.period_ns;
        crate::rt::wait_until(deadline, self.spin_ns);
        let now = monotonic_ns();
        let late = now.saturating_sub(deadline);
        let missed = (late / self.period_ns).min(ticks.saturating_sub(1 + k));
        // The lateness against the deadline this wake was for, however many
        // periods it spans (what cyclictest reports too).
        Ok(Some(Paced { woke_ns: now, wake_latency_ns: late as i64, missed }))
    }
}

/// Lockstep: tick `k` runs once the channel has granted it.
#[derive(Debug)]
pub struct VirtualPacer {
    grants: Subscriber<ipc::Service, Grant, ()>,
    wake: EventWaiter,
    granted: Option<u64>,
    timeout: Duration,
}

impl VirtualPacer {
    /// Waits on `grants`, woken by `wake`, at most [`GRANT_TIMEOUT`] a tick.
    pub fn new(grants: Subscriber<ipc::Service, Grant, ()>, wake: EventWaiter) -> Self {
        Self { grants, wake, granted: None, timeout: GRANT_TIMEOUT }
    }

    /// The same pacer waiting at most `timeout` a tick (a run whose sides
    /// wait for outside plants: the grant waits for them too).
    pub fn with_timeout(self, timeout: Duration) -> Self {
        Self { timeout, ..self }
    }
}

impl Pacer for VirtualPacer {
    fn pace(&mut self, k: u64, _ticks: u64, stop: &dyn Fn() -> bool) -> Result<Option<Paced>, RuntimeError> {
        let t0 = Instant::now();
        loop {
            while let Ok(Some(g)) = self.grants.receive() {
                let tick = g.payload().tick;
                self.granted = Some(self.granted.map_or(tick, |x| x.max(tick)));
            }
            if self.granted.is_some_and(|g| g >= k) {
                return Ok(Some(Paced { woke_ns: monotonic_ns(), wake_latency_ns: 0, missed: 0 }));
            }
            if stop() {
                return Ok(None);
            }
            if t0.elapsed() > self.timeout {
                return Err(RuntimeError::GrantTimeout { tick: k, timeout_s: self.timeout.as_secs() });
            }
            self.wake.wait_for(Duration::from_millis(20));
        }
    }
}

/// In memory: a clock of its own, stepped to each deadline `epoch + k ·
/// period` at once and past it by `late_ns(k)`, so that a test drives a loop's
/// pacing (and its held ticks) without sleeping.
#[derive(Debug, Clone)]
pub struct SteppedPacer<F: FnMut(u64) -> u64> {
    /// Tick 0 (ns).
    pub epoch_ns: u64,
    /// The period (ns).
    pub period_ns: u64,
    /// How late the wake-up for tick `k` is (ns).
    pub late_ns: F,
    /// The clock (ns): where the last wake-up left it.
    pub now_ns: u64,
}

impl<F: FnMut(u64) -> u64> SteppedPacer<F> {
    /// Tick 0 at `epoch_ns`, every `period_ns`, each wake-up `late_ns(k)` late.
    pub fn new(epoch_ns: u64, period_ns: u64, late_ns: F) -> Self {
        Self { epoch_ns, period_ns, late_ns, now_ns: epoch_ns }
    }
}

impl<F: FnMut(u64) -> u64> Pacer for SteppedPacer<F> {
    fn pace(&mut self, k: u64, ticks: u64, stop: &dyn Fn() -> bool) -> Result<Option<Paced>, RuntimeError> {
        if stop() {
            return Ok(None);
        }
        let deadline = self.epoch_ns + k * self.period_ns;
        self.now_ns = self.now_ns.max(deadline + (self.late_ns)(k));
        let late = self.now_ns.saturating_sub(deadline);
        let missed = (late / self.period_ns).min(ticks.saturating_sub(1 + k));
        Ok(Some(Paced { woke_ns: self.now_ns, wake_latency_ns: late as i64, missed }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_late_wake_counts_the_whole_periods_missed_but_never_past_the_end() {
        let period_ns = 1_000_000;
        // Tick 0 was due 3.5 periods ago.
        let epoch_ns = monotonic_ns() - 3 * period_ns - period_ns / 2;
        let mut p = RealtimePacer { epoch_ns, period_ns, spin_ns: 0 };
        let paced = p.pace(0, 100, &|| false).unwrap().unwrap();
        assert!(paced.missed >= 3, "{paced:?}");
        assert!(paced.wake_latency_ns >= 3_500_000, "{paced:?}");
        // Near the end the count stops at the last tick.
        let paced = p.pace(0, 2, &|| false).unwrap().unwrap();
        assert_eq!(paced.missed, 1);
    }

    #[test]
    fn a_wake_is_never_before_its_deadline() {
        let period_ns = 2_000_000;
        let epoch_ns = monotonic_ns() + period_ns;
        let mut p = RealtimePacer { epoch_ns, period_ns, spin_ns: 0 };
        for k in 0..5 {
            let paced = p.pace(k, 100, &|| false).unwrap().unwrap();
            assert!(paced.woke_ns >= epoch_ns + k * period_ns, "woke before its deadline");
            assert!(paced.wake_latency_ns >= 0);
        }
    }
}
