//! One direction of the channel: samples waiting for their release, scheduled by
//! the direction's delay profile (the same `LinkModel` the simulator uses).

use std::collections::VecDeque;

use teleop_common::network::{LinkModel, Profile, SegmentSource, release_tick};
use teleop_common::telemetry::{ChannelEntry, ChannelSample, DropCause};
use teleop_common::vocab::Direction;
use teleop_runtime::wire::WireSample;

/// A sample the link let out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Released {
    /// Its log entry.
    pub entry: ChannelEntry,
    /// False if the transport refused to deliver it.
    pub delivered: bool,
}

/// A sample waiting in the channel.
#[derive(Debug, Clone, Copy)]
struct Held {
    sample: WireSample,
    arrival_ns: u64,
    /// The receiver's tick time it is due at ([`Link::due_on_receiver_grid`]).
    due_ns: u64,
    /// The sender's tick time plus the profile's delay (ns), unrounded: the
    /// order among samples due at the same tick.
    exact_due_ns: u64,
    /// Virtual clock: the receiver tick at which it becomes visible.
    due_tick: u64,
}

/// One direction: a queue sorted by release time, allocated once for the
/// profile's longest delay at the run's rate.
#[derive(Debug)]
pub struct Link {
    direction: Direction,
    model: LinkModel,
    rate_hz: f64,
    /// Virtual clock: no sample is visible sooner than this many ticks after it
    /// was sent (the constant delay, or one tick).
    min_delay_ticks: u64,
    queue: VecDeque<Held>,
    capacity: usize,
    last_seq: Option<u64>,
    last_released_seq: Option<u64>,
    closed: bool,
    received: u64,
    released: u64,
    lost: u64,
    duplicated: u64,
    reordered: u64,
    overflowed: u64,
    /// Scheduled switches `(at_s, profile, index among this direction's)`, in
    /// time order.
    pending: VecDeque<(f64, Profile, u64)>,
    /// A live swap waiting for the next sample, with its id.
    staged: Option<(Profile, u64)>,
    /// Samples a `[[faults]]` drill dropped.
    dropped: u64,
    /// When the last sample came in (ns).
    last_arrival_ns: Option<u64>,
    /// True while the sender is silent past the link timeout.
    silent: bool,
    /// The tick period (ns), for the virtual clock's due times.
    period_ns: u64,
    /// The first sequence number under the profile in force.
    segment_from_seq: u64,
    /// Tick 0 of the receiver's grid (ns, CLOCK_MONOTONIC; 0 in virtual time;
    /// half a period after the sender's when staggered).
    receiver_epoch_ns: u64,
}

/// The most memory one direction's queue may take (bytes): a run that would
/// need more is refused before it starts ([`queue_capacity`]).
pub const MAX_QUEUE_BYTES: usize = 512 << 20;

/// The bytes one queued sample takes.
pub const QUEUE_SAMPLE_BYTES: usize = std::mem::size_of::<Held>();

/// The room a queue gives `profile` at `rate_hz`, with room for `extra_s`
/// more (a channel `freeze` drill holds everything that long; -1 takes the
/// reserve second away: what a live swap needs): everything sent during its
/// longest delay plus one second of reserve (for a channel that wakes late),
/// twice if it duplicates, and a margin of 64.
pub fn in_flight_need(profile: &Profile, rate_hz: f64, extra_s: f64) -> usize {
    let copies = if profile.duplicate > 0.0 { 2 } else { 1 };
    ((profile.max_delay_s() + 1.0 + extra_s).max(0.0) * rate_hz).ceil() as usize * copies + 64
}

/// A run whose queue would be too large.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the channel's {direction} queue would need room for {samples} samples ({mib:.0} MiB) to hold what \
     profile {profile} has in flight (its longest delay {delay_s:.3} s{freeze} plus 1 s at {rate_hz} Hz); \
     allowed: at most {max_mib} MiB a direction: shorten the delay or the freeze, or lower rate_hz"
)]
pub struct QueueTooLarge {
    /// The direction.
    pub direction: Direction,
    /// The profile that needs the most room.
    pub profile: String,
    /// Its longest delay (s).
    pub delay_s: f64,
    /// ", a 30 s channel freeze" or "".
    pub freeze: String,
    /// The run's rate.
    pub rate_hz: f64,
    /// Samples needed.
    pub samples: usize,
    /// Their memory (MiB).
    pub mib: f64,
    /// The limit (MiB).
    pub max_mib: usize,
}

/// The queue capacity of `direction` for a run of `sc`: room for whatever any
/// profile the run can be in force holds in flight: the scenario's own and
/// every `[[channel.schedule]]` entry's (a live swap to a profile that needs
/// more is refused: `Link::room_for`). Refused when over [`MAX_QUEUE_BYTES`].
pub fn queue_capacity(
    sc: &teleop_common::scenario::Scenario,
    direction: Direction,
) -> Result<usize, QueueTooLarge> {
    use teleop_common::scenario::Network;
    let rate = sc.timing.rate_hz;
    let extra_s = sc.faults.longest_channel_freeze_s();
    let first = sc.network.profile(direction);
    let scheduled = Network::direction_schedule(&sc.schedule, direction).into_iter().map(|(_, p)| p);
    let (need, worst) = std::iter::once(first)
        .chain(scheduled)
        .map(|p| (in_flight_need(&p, rate, extra_s), p))
        .max_by_key(|(n, _)| *n)
        .unwrap_or_else(|| unreachable!("the scenario's own profile is always there"));
    if need.saturating_mul(QUEUE_SAMPLE_BYTES) > MAX_QUEUE_BYTES {
        return Err(QueueTooLarge {
            direction,
            profile: worst.name.clone(),
            delay_s: worst.max_delay_s(),
            freeze: if extra_s > 0.0 { format!(", a {extra_s} s channel freeze") } else { String::new() },
            rate_hz: rate,
            samples: need,
            mib: (need * QUEUE_SAMPLE_BYTES) as f64 / f64::from(1u32 << 20),
            max_mib: MAX_QUEUE_BYTES >> 20,
        });
    }
    Ok(need)
}

impl Link {
    /// A link following `profile` at `rate_hz`, its queue allocated once for
    /// `capacity` samples ([`queue_capacity`]).
    pub fn new(direction: Direction, profile: Profile, rate_hz: f64, capacity: usize) -> Self {
        let model = LinkModel::with_salt(profile, LinkModel::direction_salt(direction));
        let min_delay_ticks = model.min_delay_ticks(rate_hz);
        Self {
            direction,
            model,
            rate_hz,
            min_delay_ticks,
            queue: VecDeque::with_capacity(capacity),
            capacity,
            last_seq: None,
            last_released_seq: None,
            closed: false,
            received: 0,
            released: 0,
            lost: 0,
            duplicated: 0,
            reordered: 0,
            overflowed: 0,
            pending: VecDeque::new(),
            staged: None,
            dropped: 0,
            last_arrival_ns: None,
            silent: false,
            period_ns: (1e9 / rate_hz).round() as u64,
            segment_from_seq: 0,
            receiver_epoch_ns: 0,
        }
    }

    /// Sets tick 0 of the receiver's grid (real time, once the run started).
    pub fn set_receiver_epoch(&mut self, epoch_ns: u64) {
        self.receiver_epoch_ns = epoch_ns;
    }

    /// The first tick time of the receiver's grid at or after `t_ns` (MODEL §7
    /// "Real time"): the sender's tick plus the delay in whole ticks
    /// (`release_tick`, as the virtual clock and the simulator count it) lies
    /// on the grid of an unstaggered receiver, so its due time is exactly that
    /// tick's; a staggered receiver takes it at its next tick, never sooner.
    #[inline]
    pub fn due_on_receiver_grid(&self, t_ns: u64) -> u64 {
        let e = self.receiver_epoch_ns;
        if t_ns <= e {
            return e;
        }
        e + (t_ns - e).div_ceil(self.period_ns) * self.period_ns
    }

    /// A restarted channel: the sender is at sequence number `seq` already. The
    /// profile's random stream is advanced over the samples this process never
    /// saw (before the loop, so that no tick pays for it).
    pub fn skip_to(&mut self, seq: u64) {
        self.model.skip_to(seq);
        // What was sent before is not a gap of this process: it went with the
        // dead channel (or into no channel at all) and is counted from the logs.
        self.last_seq = seq.checked_sub(1);
    }

    /// The channel's watch of the sender (realtime): an entry when it has sent
    /// nothing for `timeout_ns` (counting from `epoch_ns` before its first
    /// sample). A closed direction is not watched.
    #[inline]
    pub fn watch(&mut self, now_ns: u64, epoch_ns: u64, timeout_ns: u64) -> Option<ChannelEntry> {
        if self.closed || self.silent {
            return None;
        }
        let since = self.last_arrival_ns.unwrap_or(epoch_ns);
        (now_ns.saturating_sub(since) > timeout_ns).then(|| {
            self.silent = true;
            ChannelEntry::SenderSilent {
                direction: self.direction,
                last_seq: self.last_seq.unwrap_or(u64::MAX),
                at_ns: now_ns,
            }
        })
    }

    /// Adds scheduled switches (`[[channel.schedule]]`). The virtual clock's
    /// look-ahead shrinks to the smallest delay any of them can give.
    pub fn schedule(&mut self, switches: Vec<(f64, Profile)>) {
        for (_, p) in &switches {
            let d = LinkModel::new(p.clone()).min_delay_ticks(self.rate_hz);
            self.min_delay_ticks = self.min_delay_ticks.min(d);
        }
        self.pending.extend(switches.into_iter().enumerate().map(|(i, (at, p))| (at, p, i as u64)));
    }

    /// Whether the queue has room for what `profile` holds in flight (a live
    /// swap to it is refused otherwise: the queue never grows in the loop).
    pub fn room_for(&self, profile: &Profile) -> bool {
        // The second of reserve the queue was sized with is the swap's to use.
        in_flight_need(profile, self.rate_hz, -1.0) <= self.capacity
    }

    /// A live swap, `id` as `channel.swaps.jsonl` names it: the profile is in
    /// force from the next sample taken in. Samples already queued keep their
    /// release times. (The virtual clock's look-ahead drops to one tick: a
    /// live swap comes at no predictable tick.)
    pub fn stage(&mut self, profile: Profile, id: u64) {
        self.min_delay_ticks = 1;
        self.staged = Some((profile, id));
    }

    /// The direction this link carries.
    pub fn direction(&self) -> Direction {
        self.direction
    }

    /// The profile in force.
    pub fn profile(&self) -> &Profile {
        self.model.profile()
    }

    /// The first sequence number under the profile in force (0 for the
    /// scenario's own).
    pub fn segment_from_seq(&self) -> u64 {
        self.segment_from_seq
    }

    /// Queue capacity (samples).
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Takes a sample in and schedules it by the profile; returns the log entries
    /// this makes: a silent sender back, a gap if sequence numbers were skipped
    /// on the way in, a switch, a loss if the profile drops it or a drop if a
    /// drill does (`blackout`: the sample was sent during a blackout of this
    /// direction; a withheld sample is a frozen sender's), and a drop of the
    /// oldest queued sample if the queue was full (which sizing rules out:
    /// logged as `Dropped` with `QueueFull`, so that it is counted, never
    /// silent, and the queue never grows).
    #[inline]
    pub fn arrive(
        &mut self,
        sample: WireSample,
        arrival_ns: u64,
        blackout: bool,
    ) -> [Option<ChannelEntry>; 5] {
        self.last_arrival_ns = Some(arrival_ns);
        let back = self.silent.then(|| {
            self.silent = false;
            ChannelEntry::SenderBack { direction: self.direction, seq: sample.seq, at_ns: arrival_ns }
        });
        if sample.flags & WireSample::WITHHELD != 0 {
            // As if never sent: the simulator does not push it either.
            self.last_seq = Some(self.last_seq.map_or(sample.seq, |l| l.max(sample.seq)));
            self.dropped += 1;
            let cause = DropCause::SenderFrozen;
            return [
                back,
                None,
                None,
                Some(ChannelEntry::Dropped { direction: self.direction, seq: sample.seq, cause }),
                None,
            ];
        }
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
        // The sender's tick time in seconds, exactly as the simulator computes it.
        let t_s = sample.seq as f64 / self.rate_hz;
        let mut switched = None;
        while self.pending.front().is_some_and(|(at, _, _)| *at <= t_s) {
            if let Some((_, p, index)) = self.pending.pop_front() {
                self.model.swap(p);
                switched = Some((SegmentSource::Schedule, index));
            }
        }
        if let Some((p, id)) = self.staged.take() {
            self.model.swap(p);
            switched = Some((SegmentSource::LiveSwap, id));
        }
        if switched.is_some() {
            self.segment_from_seq = sample.seq;
        }
        let switch = switched.map(|(source, id)| {
            ChannelEntry::segment(
                self.direction,
                sample.seq,
                arrival_ns,
                source,
                id,
                &self.model.profile().name,
            )
        });
        let fate = self.model.fate(sample.seq, t_s);
        if fate.lost {
            self.lost += 1;
            return [
                back,
                gap,
                switch,
                Some(ChannelEntry::Lost { direction: self.direction, seq: sample.seq }),
                None,
            ];
        }
        if blackout {
            self.dropped += 1;
            let cause = DropCause::Blackout;
            return [
                back,
                gap,
                switch,
                Some(ChannelEntry::Dropped { direction: self.direction, seq: sample.seq, cause }),
                None,
            ];
        }
        let delay_ns = ((fate.release_s - t_s) * 1e9).round().max(0.0) as u64;
        let due_tick = release_tick(sample.seq, t_s, &fate, self.rate_hz);
        let held = Held {
            sample,
            arrival_ns,
            due_ns: self.due_on_receiver_grid(sample.tick_mono_ns + (due_tick - sample.seq) * self.period_ns),
            exact_due_ns: sample.tick_mono_ns + delay_ns,
            due_tick,
        };
        let copies = if fate.duplicate { 2 } else { 1 };
        self.duplicated += copies - 1;
        let mut overflow = None;
        for _ in 0..copies {
            if self.queue.len() == self.capacity
                && let Some(oldest) = self.queue.pop_front()
            {
                self.overflowed += 1;
                overflow = Some(ChannelEntry::Dropped {
                    direction: self.direction,
                    seq: oldest.sample.seq,
                    cause: DropCause::QueueFull,
                });
            }
            let at = self
                .queue
                .partition_point(|h| (h.due_ns, h.exact_due_ns) <= (held.due_ns, held.exact_due_ns));
            self.queue.insert(at, held);
        }
        [back, gap, switch, None, overflow]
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
            lost: self.lost,
            duplicated: self.duplicated,
            reordered: self.reordered,
        }
    }

    /// Samples a drill dropped.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Samples dropped because the queue was full.
    pub fn overflowed(&self) -> u64 {
        self.overflowed
    }

    /// The least time from a sample's send tick to its release (ns): the
    /// shortest delay any profile of the run can give it (one tick after a live
    /// swap) less the release lead. Real time: a sample arriving now cannot need
    /// releasing sooner than this after its tick.
    pub fn min_tick_to_release_ns(&self, lead_ns: u64) -> u64 {
        (self.min_delay_ticks * self.period_ns).saturating_sub(lead_ns)
    }

    /// When the earliest held sample is due (ns).
    pub fn next_due_ns(&self) -> Option<u64> {
        self.queue.front().map(|h| h.due_ns)
    }

    fn release_front(
        &mut self,
        now_ns: u64,
        virtual_clock: Option<u64>,
        send: impl FnOnce(&WireSample) -> bool,
    ) -> Option<Released> {
        let mut h = self.queue.pop_front()?;
        h.sample.release_ns = now_ns;
        h.sample.due_ns = if virtual_clock.is_some() { h.due_tick * self.period_ns } else { h.due_ns };
        // The log's release time: the wall clock in real time; in virtual time
        // the receiver tick it was released for, on the sender's timebase (so
        // that release minus tick time is the delay in whole ticks, as in sim).
        let logged_release_ns = virtual_clock.map_or(now_ns, |tick| {
            h.sample.tick_mono_ns + tick.saturating_sub(h.sample.seq) * self.period_ns
        });
        let delivered = send(&h.sample);
        self.released += 1;
        if self.last_released_seq.is_some_and(|s| h.sample.seq < s) {
            self.reordered += 1;
        }
        self.last_released_seq = Some(self.last_released_seq.map_or(h.sample.seq, |s| s.max(h.sample.seq)));
        let entry = ChannelEntry::Sample(ChannelSample {
            direction: self.direction,
            seq: h.sample.seq,
            tick_mono_ns: h.sample.tick_mono_ns,
            publish_ns: h.sample.publish_ns,
            arrival_ns: h.arrival_ns,
            due_ns: h.due_ns,
            release_ns: logged_release_ns,
        });
        Some(Released { entry, delivered })
    }

    /// Realtime: releases the earliest sample if it is due at `now_ns` less the
    /// release lead `lead_ns` (MODEL §7 "Real time"), through `send`, and
    /// returns its log entry.
    #[inline]
    pub fn release_due(
        &mut self,
        now_ns: u64,
        lead_ns: u64,
        send: impl FnOnce(&WireSample) -> bool,
    ) -> Option<Released> {
        if self.queue.front().is_some_and(|h| h.due_ns.saturating_sub(lead_ns) <= now_ns) {
            self.release_front(now_ns, None, send)
        } else {
            None
        }
    }

    /// Virtual: releases the earliest sample if it is visible by receiver tick `tick`.
    #[inline]
    pub fn release_through_tick(
        &mut self,
        tick: u64,
        now_ns: u64,
        send: impl FnOnce(&WireSample) -> bool,
    ) -> Option<Released> {
        if self.queue.front().is_some_and(|h| h.due_tick <= tick) {
            self.release_front(now_ns, Some(tick), send)
        } else {
            None
        }
    }

    /// Virtual: true if every sample visible by receiver tick `tick` has arrived:
    /// the next one the sender will publish, `last_seq + 1`, cannot be visible
    /// before `last_seq + 1 + min_delay_ticks` (or the sender has published all
    /// `ticks`).
    pub fn complete_through_tick(&self, tick: u64, ticks: u64) -> bool {
        let next_seq = self.last_seq.map_or(0, |s| s + 1);
        next_seq >= ticks || next_seq + self.min_delay_ticks > tick
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64) -> WireSample {
        WireSample { seq, tick_mono_ns: seq * 1_000_000, ..WireSample::default() }
    }

    fn constant(delay_s: f64) -> Profile {
        Profile::constant("c", delay_s)
    }

    #[test]
    fn releases_in_order_exactly_once_at_the_due_time() {
        let mut l = Link::new(Direction::MasterToSlave, constant(0.003), 1000.0, 1064);
        for s in 0..5 {
            assert_eq!(l.arrive(sample(s), s * 1_000_000, false), [None, None, None, None, None]);
        }
        assert_eq!(l.next_due_ns(), Some(3_000_000));
        assert!(l.release_due(2_999_999, 0, |_| true).is_none());
        let mut out = Vec::new();
        while let Some(Released { entry: ChannelEntry::Sample(s), delivered: true }) =
            l.release_due(5_000_000, 0, |_| true)
        {
            out.push(s.seq);
        }
        assert_eq!(out, [0, 1, 2]);
        assert_eq!(l.released(), 3);
    }

    #[test]
    fn a_refused_delivery_is_reported_and_the_sample_still_leaves_the_queue() {
        let mut l = Link::new(Direction::MasterToSlave, constant(0.0), 1000.0, 1064);
        l.arrive(sample(0), 0, false);
        let r = l.release_due(1_000_000, 0, |_| false).expect("due");
        assert!(!r.delivered);
        assert!(l.next_due_ns().is_none());
    }

    #[test]
    fn gaps_are_reported() {
        let mut l = Link::new(Direction::SlaveToMaster, constant(0.0), 1000.0, 1064);
        assert_eq!(l.arrive(sample(0), 0, false), [None, None, None, None, None]);
        assert!(matches!(
            l.arrive(sample(4), 0, false),
            [None, Some(ChannelEntry::Gap { missing: 3, seq: 4, .. }), None, None, None]
        ));
    }

    #[test]
    fn virtual_completeness_follows_the_delay() {
        let mut l = Link::new(Direction::MasterToSlave, constant(0.002), 1000.0, 1064);
        // Nothing in yet: ticks 0 and 1 see only the initial history.
        assert!(l.complete_through_tick(1, 100));
        assert!(!l.complete_through_tick(2, 100));
        l.arrive(sample(0), 0, false);
        assert!(l.complete_through_tick(2, 100));
        assert!(!l.complete_through_tick(3, 100));
    }

    #[test]
    fn a_staged_swap_applies_from_the_next_sample_and_keeps_queued_releases() {
        let mut l = Link::new(Direction::MasterToSlave, constant(0.010), 1000.0, 1064);
        l.arrive(sample(0), 0, false);
        l.stage(constant(0.002), 7);
        let [_, _, switch, _, _] = l.arrive(sample(1), 1_000_000, false);
        assert!(matches!(
            switch,
            Some(ChannelEntry::Segment { from_seq: 1, source: SegmentSource::LiveSwap, id: 7, .. })
        ));
        // Sample 1 (new profile, 2 ms) is due at 3 ms; sample 0 keeps 10 ms.
        assert_eq!(l.next_due_ns(), Some(3_000_000));
        assert_eq!(l.profile().is_constant(), Some(0.002));
    }

    #[test]
    fn a_blackout_drops_after_drawing_the_fate_and_the_release_carries_the_due_time() {
        let mut l = Link::new(Direction::MasterToSlave, constant(0.002), 1000.0, 1064);
        assert!(matches!(
            l.arrive(sample(0), 0, true),
            [None, None, None, Some(ChannelEntry::Dropped { seq: 0, cause: DropCause::Blackout, .. }), None]
        ));
        l.arrive(sample(1), 1_000_000, false);
        let mut due = None;
        l.release_due(3_000_000, 0, |w| {
            due = Some(w.due_ns);
            true
        });
        assert_eq!(due, Some(3_000_000));
        assert_eq!(l.dropped(), 1);
    }

    #[test]
    fn a_silent_sender_is_reported_once_and_its_return_too() {
        let mut l = Link::new(Direction::SlaveToMaster, constant(0.0), 1000.0, 1064);
        let ms = 1_000_000;
        assert_eq!(l.watch(40 * ms, 0, 50 * ms), None);
        assert!(matches!(
            l.watch(51 * ms, 0, 50 * ms),
            Some(ChannelEntry::SenderSilent { last_seq: u64::MAX, .. })
        ));
        assert_eq!(l.watch(80 * ms, 0, 50 * ms), None);
        assert!(matches!(
            l.arrive(sample(90), 90 * ms, false),
            [Some(ChannelEntry::SenderBack { seq: 90, .. }), ..]
        ));
        assert_eq!(l.watch(120 * ms, 0, 50 * ms), None);
    }

    #[test]
    fn a_withheld_sample_counts_as_sent_and_is_dropped() {
        let mut l = Link::new(Direction::MasterToSlave, constant(0.001), 1000.0, 1064);
        let w = WireSample { flags: WireSample::WITHHELD, ..sample(0) };
        assert!(matches!(
            l.arrive(w, 0, false),
            [None, None, None, Some(ChannelEntry::Dropped { cause: DropCause::SenderFrozen, .. }), None]
        ));
        assert_eq!(l.last_seq(), Some(0));
        assert!(l.next_due_ns().is_none());
    }

    #[test]
    fn a_lossy_profile_drops_and_counts() {
        let p = Profile { loss: teleop_common::network::Loss::Bernoulli { p: 1.0 }, ..constant(0.001) };
        let mut l = Link::new(Direction::MasterToSlave, p, 1000.0, 1064);
        assert!(matches!(
            l.arrive(sample(0), 0, false),
            [None, None, None, Some(ChannelEntry::Lost { seq: 0, .. }), None]
        ));
        assert!(l.next_due_ns().is_none());
        assert!(matches!(l.counts(), ChannelEntry::Counts { lost: 1, received: 1, .. }));
    }

    #[test]
    fn a_full_queue_drops_its_oldest_sample_and_says_so() {
        let mut l = Link::new(Direction::MasterToSlave, constant(1.0), 1000.0, 2);
        l.arrive(sample(0), 0, false);
        l.arrive(sample(1), 1_000_000, false);
        let out = l.arrive(sample(2), 2_000_000, false);
        assert!(matches!(out[4], Some(ChannelEntry::Dropped { seq: 0, cause: DropCause::QueueFull, .. })));
        assert_eq!(l.overflowed(), 1);
    }

    #[test]
    fn the_queue_is_sized_for_every_profile_the_run_can_have_and_refuses_more() {
        use teleop_common::scenario::{Scenario, Switch};
        let mut sc = Scenario::paper();
        sc.network.m2s = Some(constant(0.1));
        sc.network.s2m = Some(constant(0.1));
        let short = queue_capacity(&sc, Direction::MasterToSlave).expect("fits");
        sc.schedule.push(Switch { at_s: 1.0, m2s: Some(constant(2.0)), s2m: None });
        let long = queue_capacity(&sc, Direction::MasterToSlave).expect("fits");
        assert!(long >= short + 1900, "{short} -> {long}");
        assert_eq!(queue_capacity(&sc, Direction::SlaveToMaster), Ok(short));
        let l = Link::new(Direction::MasterToSlave, constant(0.1), 1000.0, short);
        assert!(l.room_for(&constant(0.1)));
        assert!(l.room_for(&constant(1.0)));
        assert!(!l.room_for(&constant(2.0)));
        // A day-long run whose channel freezes for most of it.
        let text = "duration_s = 86400\nrate_hz = 1000\n[[faults]]\nkind = \"freeze\"\ntarget = \"channel\"\n\
                    at_s = 1\nduration_s = 80000\n";
        let sc = Scenario::from_toml_str(text, "t", std::path::Path::new(".")).expect("valid");
        let e = queue_capacity(&sc, Direction::MasterToSlave).expect_err("too large").to_string();
        assert!(
            e.contains("m2s queue would need room for 80001")
                && e.contains("a 80000 s channel freeze")
                && e.contains("at most 512 MiB"),
            "{e}"
        );
    }
}
