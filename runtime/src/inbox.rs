//! A side's inbox (MODEL §7 "Real time"): the remote sample it acts on at tick
//! `k` is the freshest one due by `k`, exactly as the virtual clock decides,
//! however early the channel handed it over.
//!
//! The channel releases a sample up to its *release lead* before the due time
//! (`WireSample::due_ns`, on the receiver's own tick grid), so that its wake-up
//! latency never makes a sample miss the tick it is due at. The inbox keeps
//! what came early in a fixed array of [`EARLY_SLOTS`] and moves it to
//! [`Inbox::latest`] at the first tick whose time reaches its due time: a
//! sample is never used before its due tick.
//!
//! Only samples that can still be the freshest one day are kept: a sample due
//! no earlier and no fresher than another is *dominated* and set aside (counted
//! as stale). What is kept is then a staircase, due times and sequence numbers
//! both increasing, at most one per due tick within the lead (at most
//! `MAX_RELEASE_LEAD_PERIODS` + 1 of them), so the array never fills in a run
//! whose receiver keeps up.
//!
//! Nothing here allocates.

use crate::wire::WireSample;

/// Early samples a side can hold: twice the longest lead in periods.
pub const EARLY_SLOTS: usize = 2 * teleop_common::scenario::limits::MAX_RELEASE_LEAD_PERIODS as usize;

/// The remote samples of a side: the one in use and those not due yet.
#[derive(Debug, Clone)]
pub struct Inbox {
    latest: Option<WireSample>,
    early: [WireSample; EARLY_SLOTS],
    len: usize,
    stale: u64,
}

impl Default for Inbox {
    fn default() -> Self {
        Self { latest: None, early: [WireSample::default(); EARLY_SLOTS], len: 0, stale: 0 }
    }
}

impl Inbox {
    /// The freshest sample due so far (`None`: MODEL §2's history).
    #[inline]
    pub fn latest(&self) -> Option<WireSample> {
        self.latest
    }

    /// Samples set aside unused: older than one in use or dominated by one held
    /// (possible only if the channel reorders), or, should the early slots ever
    /// be full, the one due last.
    #[inline]
    pub fn stale(&self) -> u64 {
        self.stale
    }

    /// Samples held, not due yet.
    #[inline]
    pub fn early(&self) -> &[WireSample] {
        &self.early[..self.len]
    }

    /// Moves every held sample due by `tick_ns` (the tick's own time, ns) into
    /// use.
    #[inline]
    pub fn promote_due(&mut self, tick_ns: u64) {
        let due = self.early[..self.len].partition_point(|w| w.due_ns <= tick_ns);
        if due == 0 {
            return;
        }
        // The staircase's sequence numbers increase: the last one due is the
        // freshest, and fresher than `latest` (offer keeps only such).
        self.latest = Some(self.early[due - 1]);
        self.early.copy_within(due..self.len, 0);
        self.len -= due;
    }

    /// Takes one sample delivered by the channel, at tick time `tick_ns`.
    #[inline]
    pub fn offer(&mut self, w: WireSample, tick_ns: u64) {
        if self.latest.is_some_and(|l| w.seq <= l.seq) {
            self.stale += 1;
            return;
        }
        let early = &self.early[..self.len];
        // Dominated by a held one: due no later and at least as fresh.
        if early.iter().any(|e| e.due_ns <= w.due_ns && e.seq >= w.seq) {
            self.stale += 1;
            return;
        }
        if w.due_ns <= tick_ns {
            self.latest = Some(w);
            // Held ones no fresher than it can never be used.
            self.retain(|e| e.seq > w.seq);
            return;
        }
        // Held ones due no earlier and no fresher than it can never be used.
        self.retain(|e| !(e.due_ns >= w.due_ns && e.seq <= w.seq));
        if self.len == EARLY_SLOTS {
            // Not reached while the receiver keeps up (see the module doc): the
            // sample due last goes, counted, never one used before its time.
            self.stale += 1;
            if self.early[self.len - 1].due_ns <= w.due_ns {
                return;
            }
            self.len -= 1;
        }
        let at = self.early[..self.len].partition_point(|e| e.due_ns <= w.due_ns);
        self.early.copy_within(at..self.len, at + 1);
        self.early[at] = w;
        self.len += 1;
    }

    /// Keeps the held samples for which `keep` is true (in order), counting the
    /// others as stale.
    #[inline]
    fn retain(&mut self, keep: impl Fn(&WireSample) -> bool) {
        let mut n = 0;
        for i in 0..self.len {
            if keep(&self.early[i]) {
                self.early[n] = self.early[i];
                n += 1;
            }
        }
        self.stale += (self.len - n) as u64;
        self.len = n;
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn w(seq: u64, due_ns: u64) -> WireSample {
        WireSample { seq, due_ns, ..WireSample::default() }
    }

    #[test]
    fn an_early_sample_waits_for_its_due_tick() {
        let mut inbox = Inbox::default();
        inbox.offer(w(0, 5_000), 4_000);
        assert!(inbox.latest().is_none(), "used a sample due at 5 µs at 4 µs");
        inbox.promote_due(4_999);
        assert!(inbox.latest().is_none());
        inbox.promote_due(5_000);
        assert_eq!(inbox.latest().map(|l| l.seq), Some(0));
        assert!(inbox.early().is_empty());
    }

    #[test]
    fn a_fresher_sample_due_no_later_sets_held_ones_aside() {
        let mut inbox = Inbox::default();
        inbox.offer(w(3, 9_000), 0);
        inbox.offer(w(5, 8_000), 0);
        assert_eq!(inbox.early().len(), 1, "seq 3 due later than seq 5 can never be used");
        inbox.offer(w(4, 9_000), 0);
        assert_eq!(inbox.early().len(), 1, "seq 4 is dominated by seq 5");
        assert_eq!(inbox.stale(), 2);
    }

    /// What the virtual clock uses at tick time `t`: the freshest sample
    /// delivered with `due_ns <= t`.
    fn expected(delivered: &[WireSample], t: u64) -> Option<u64> {
        delivered.iter().filter(|x| x.due_ns <= t).map(|x| x.seq).max()
    }

    proptest! {
        /// Any delays, jitter, loss, reordering and duplication; any lead; any
        /// receiver lateness: at every tick the sample in use is exactly the
        /// freshest one due by then among those delivered, never one not due.
        #[test]
        fn the_sample_in_use_is_the_freshest_due_one(
            delays in proptest::collection::vec((0u64..40, any::<bool>(), any::<bool>()), 1..200),
            lead in 0u64..8,
            late in proptest::collection::vec(0u64..3, 1..50),
        ) {
            let period = 1_000u64;
            // Sample `seq` is sent at tick `seq` and due `d` ticks later, lost or
            // doubled as drawn; the channel releases it `lead` ticks early (but
            // not before it was sent), in due order.
            let mut queued: Vec<(u64, WireSample)> = Vec::new();
            for (seq, &(d, lost, twice)) in delays.iter().enumerate() {
                if lost { continue; }
                let seq = seq as u64;
                let due = (seq + d.max(1)) * period;
                let release = due.saturating_sub(lead * period).max(seq * period);
                queued.push((release, w(seq, due)));
                if twice { queued.push((release, w(seq, due))); }
            }
            queued.sort_by_key(|(r, x)| (x.due_ns, *r));
            let mut inbox = Inbox::default();
            let mut delivered: Vec<WireSample> = Vec::new();
            let end = (delays.len() as u64 + 45) * period;
            let mut t = 0u64;
            let mut i = 0;
            let mut step = 0usize;
            while t <= end {
                // The receiver may wake late: it reads at t + its lateness.
                let now = t + late[step % late.len()] * period / 2;
                step += 1;
                inbox.promote_due(t);
                while i < queued.len() && queued[i].1.due_ns.saturating_sub(lead * period) <= now {
                    delivered.push(queued[i].1);
                    inbox.offer(queued[i].1, t);
                    i += 1;
                }
                let used = inbox.latest().map(|l| l.seq);
                prop_assert_eq!(used, expected(&delivered, t), "tick time {}", t);
                if let Some(l) = inbox.latest() {
                    prop_assert!(l.due_ns <= t, "seq {} due {} used at {}", l.seq, l.due_ns, t);
                }
                t += period;
            }
        }
    }
}
