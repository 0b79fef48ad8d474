//! One direction of the channel: a FIFO of samples waiting for their release.

use std::collections::VecDeque;

use teleop_common::telemetry::{ChannelEntry, ChannelSample, Direction};
use teleop_common::wire::WireSample;

/// A sample waiting in the channel.
#[derive(Debug, Clone, Copy)]
struct Held {
    sample: WireSample,
    arrival_ns: u64,
    due_ns: u64,
    /// Virtual clock: the receiver tick at which it becomes visible.
    due_tick: u64,
}

/// One direction: a queue allocated once for the longest delay at the run's rate.
#[derive(Debug)]
pub struct Link {
    direction: Direction,
    delay_ns: u64,
    delay_ticks: u64,
    queue: VecDeque<Held>,
    capacity: usize,
    last_seq: Option<u64>,
    closed: bool,
    received: u64,
    released: u64,
    overflowed: u64,
}

impl Link {
    /// A link with a constant delay `delay_s` (= `delay_ticks` ticks in virtual
    /// time) at `rate_hz`; the queue holds the delay plus a second of samples.
    pub fn new(direction: Direction, delay_s: f64, delay_ticks: usize, rate_hz: f64) -> Self {
        let capacity = ((delay_s + 1.0) * rate_hz).ceil() as usize + 64;
        Self {
            direction,
            delay_ns: (delay_s * 1e9).round() as u64,
            delay_ticks: delay_ticks as u64,
            queue: VecDeque::with_capacity(capacity),
            capacity,
            last_seq: None,
            closed: false,
            received: 0,
            released: 0,
            overflowed: 0,
        }
    }

    /// Queue capacity (samples).
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Takes a sample in; returns a gap entry if sequence numbers were skipped.
    /// A full queue (which sizing rules out) releases its oldest sample's slot by
    /// dropping it, counted, rather than growing.
    #[inline]
    pub fn arrive(&mut self, sample: WireSample, arrival_ns: u64) -> Option<ChannelEntry> {
        let gap = match self.last_seq {
            Some(last) if sample.seq > last + 1 => Some(ChannelEntry::Gap {
                direction: self.direction,
                seq: sample.seq,
                missing: sample.seq - last - 1,
            }),
            None if sample.seq > 0 => {
                Some(ChannelEntry::Gap { direction: self.direction, seq: sample.seq, missing: sample.seq })
            }
            _ => None,
        };
        self.last_seq = Some(self.last_seq.map_or(sample.seq, |l| l.max(sample.seq)));
        self.received += 1;
        if self.queue.len() == self.capacity {
            self.queue.pop_front();
            self.overflowed += 1;
        }
        self.queue.push_back(Held {
            sample,
            arrival_ns,
            due_ns: sample.t_ns + self.delay_ns,
            due_tick: sample.seq + self.delay_ticks,
        });
        gap
    }

    /// The sender said it is done.
    pub fn close(&mut self) {
        self.closed = true;
    }

    /// True once the sender is done.
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// True once the sender is done and everything was released.
    pub fn finished(&self) -> bool {
        self.closed && self.queue.is_empty()
    }

    /// The highest sequence number taken in.
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    /// Samples released so far.
    pub fn released(&self) -> u64 {
        self.released
    }

    /// The end-of-run totals entry.
    pub fn counts(&self) -> ChannelEntry {
        ChannelEntry::Counts {
            direction: self.direction,
            received: self.received,
            undelivered: self.queue.len() as u64,
        }
    }

    /// Samples dropped because the queue was full.
    pub fn overflowed(&self) -> u64 {
        self.overflowed
    }

    /// When the oldest held sample is due (ns).
    pub fn next_due_ns(&self) -> Option<u64> {
        self.queue.front().map(|h| h.due_ns)
    }

    fn release_front(&mut self, now_ns: u64, send: impl FnOnce(&WireSample) -> bool) -> Option<ChannelEntry> {
        let mut h = self.queue.pop_front()?;
        h.sample.release_ns = now_ns;
        send(&h.sample);
        self.released += 1;
        Some(ChannelEntry::Sample(ChannelSample {
            direction: self.direction,
            seq: h.sample.seq,
            t_ns: h.sample.t_ns,
            publish_ns: h.sample.publish_ns,
            arrival_ns: h.arrival_ns,
            due_ns: h.due_ns,
            release_ns: now_ns,
        }))
    }

    /// Realtime: releases the oldest sample if it is due at `now_ns`, through
    /// `send`, and returns its log entry.
    #[inline]
    pub fn release_due(
        &mut self,
        now_ns: u64,
        send: impl FnOnce(&WireSample) -> bool,
    ) -> Option<ChannelEntry> {
        if self.queue.front().is_some_and(|h| h.due_ns <= now_ns) {
            self.release_front(now_ns, send)
        } else {
            None
        }
    }

    /// Virtual: releases the oldest sample if it is visible by receiver tick `tick`.
    #[inline]
    pub fn release_through_tick(
        &mut self,
        tick: u64,
        now_ns: u64,
        send: impl FnOnce(&WireSample) -> bool,
    ) -> Option<ChannelEntry> {
        if self.queue.front().is_some_and(|h| h.due_tick <= tick) {
            self.release_front(now_ns, send)
        } else {
            None
        }
    }

    /// Virtual: true if every sample visible by receiver tick `tick` has arrived:
    /// the next one the sender will publish, `last_seq + 1`, is due after `tick`
    /// (or the sender has published all `ticks`).
    pub fn complete_through_tick(&self, tick: u64, ticks: u64) -> bool {
        let next_seq = self.last_seq.map_or(0, |s| s + 1);
        next_seq >= ticks || next_seq + self.delay_ticks > tick
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64) -> WireSample {
        WireSample {
            seq,
            t_ns: seq * 1_000_000,
            publish_ns: 0,
            release_ns: 0,
            q: [0.0; 2],
            qd: [0.0; 2],
            qdd: [0.0; 2],
            tau: [0.0; 2],
        }
    }

    #[test]
    fn releases_in_order_exactly_once_at_the_due_time() {
        let mut l = Link::new(Direction::MasterToSlave, 0.003, 3, 1000.0);
        for s in 0..5 {
            assert!(l.arrive(sample(s), s * 1_000_000).is_none());
        }
        assert_eq!(l.next_due_ns(), Some(3_000_000));
        assert!(l.release_due(2_999_999, |_| true).is_none());
        let mut out = Vec::new();
        while let Some(ChannelEntry::Sample(s)) = l.release_due(5_000_000, |_| true) {
            out.push(s.seq);
        }
        assert_eq!(out, [0, 1, 2]);
        assert_eq!(l.released(), 3);
    }

    #[test]
    fn gaps_are_reported() {
        let mut l = Link::new(Direction::SlaveToMaster, 0.0, 1, 1000.0);
        assert!(l.arrive(sample(0), 0).is_none());
        assert!(matches!(l.arrive(sample(4), 0), Some(ChannelEntry::Gap { missing: 3, seq: 4, .. })));
    }

    #[test]
    fn virtual_completeness_follows_the_delay() {
        let mut l = Link::new(Direction::MasterToSlave, 0.002, 2, 1000.0);
        // Nothing in yet: ticks 0 and 1 see only the initial history.
        assert!(l.complete_through_tick(1, 100));
        assert!(!l.complete_through_tick(2, 100));
        l.arrive(sample(0), 0);
        assert!(l.complete_through_tick(2, 100));
        assert!(!l.complete_through_tick(3, 100));
    }
}
