//! Both sides in one process, in virtual time (MODEL §2, §7): the reference run.
//!
//! At tick `k` each side sees the remote sample published at tick `k - d`, with
//! `d = round(T / dt)` for its direction, and MODEL §2's initial history while
//! `k < d`. Both sides compute tick `k` at the same instant, so a sample cannot be
//! seen in the tick that publishes it: a delay shorter than half a tick is taken as
//! one tick (`d >= 1`), which is also what a real channel delivers.

use std::collections::VecDeque;

use crate::control::Role;
use crate::forces::ExternalTorque;
use crate::network::{ConfiguredLink, LinkModel, Profile, SegmentSource, release_tick};
use crate::plant::Arm;
use crate::safety::SafeState;
use crate::scenario::FaultPlan;
use crate::stats::DelayHistogram;
use crate::tick::{Remote, Sample, Side, TickOutput};
use crate::vocab::{Direction, Process};

/// One direction of the network in virtual time: samples scheduled by a
/// [`LinkModel`] at the receiver tick [`release_tick`] gives them, lost ones
/// dropped, duplicates delivered twice. The receiver sees the freshest sample
/// released so far; an older one released after it (free ordering) is ignored
/// and counted as stale.
#[derive(Debug, Clone)]
pub struct ProfiledLink<const N: usize> {
    model: LinkModel,
    rate_hz: f64,
    /// Scheduled samples, sorted by release tick (ties keep send order), with
    /// the index of the segment they were sent under.
    queue: VecDeque<(u64, usize, Sample<N>)>,
    /// The freshest sample released so far and the tick it was due.
    freshest: Option<(u64, Sample<N>)>,
    /// The tick period (ns): a sample due at tick `d` is due at `d · period`.
    period_ns: u64,
    /// Scheduled switches `(at_s, profile)` not yet applied, in time order.
    pending: VecDeque<(f64, Profile)>,
    /// Counters: lost, duplicated, stale (ignored as older than one used).
    pub counts: LinkCounts,
    /// The first profile's segment, then one per scheduled switch (made before
    /// the run, so that a switch allocates nothing).
    segments: Vec<LinkSegment>,
    /// The segment in force.
    current: usize,
}

/// One stretch of a link under one profile: what the profile promised and what
/// the samples sent under it got.
#[derive(Debug, Clone)]
pub struct LinkSegment {
    /// The profile's name.
    pub profile: String,
    /// Its one-line description.
    pub description: String,
    /// Where it came from.
    pub source: SegmentSource,
    /// The first sequence number sent under it (`None`: never in force, its
    /// switch came after the end or was overtaken by a later one at the same
    /// sample).
    pub from_seq: Option<u64>,
    /// What it promised.
    pub configured: ConfiguredLink,
    /// Samples sent under it.
    pub sent: u64,
    /// Of those, dropped by the profile.
    pub lost: u64,
    /// Of those, dropped by a `[[faults]]` blackout.
    pub blacked_out: u64,
    /// Copies released to the receiver (duplicates count twice).
    pub released: u64,
    /// Each released copy's delay: release tick minus send tick (ns).
    pub achieved_delay: DelayHistogram,
}

impl LinkSegment {
    fn new(p: &Profile, source: SegmentSource, from_seq: Option<u64>) -> Self {
        Self {
            profile: p.name.clone(),
            description: p.description.clone(),
            source,
            from_seq,
            configured: ConfiguredLink::of(p),
            sent: 0,
            lost: 0,
            blacked_out: 0,
            released: 0,
            achieved_delay: DelayHistogram::new(),
        }
    }
}

/// What a link did to its samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Samples sent into the link.
    pub sent: u64,
    /// Samples the profile dropped.
    pub lost: u64,
    /// Extra copies delivered.
    pub duplicated: u64,
    /// Samples released after a newer one and ignored by the receiver.
    pub stale: u64,
    /// Samples dropped by a `[[faults]]` blackout.
    pub blacked_out: u64,
}

impl<const N: usize> ProfiledLink<N> {
    /// A link following `profile` at `rate_hz` in one direction; the queue is
    /// sized once for the profile's longest delay.
    pub fn new(profile: Profile, rate_hz: f64, direction: Direction) -> Self {
        let capacity = ((profile.max_delay_s() + 1.0) * rate_hz).ceil() as usize + 64;
        let first = LinkSegment::new(&profile, SegmentSource::Scenario, Some(0));
        Self {
            model: LinkModel::with_salt(profile, LinkModel::direction_salt(direction)),
            rate_hz,
            queue: VecDeque::with_capacity(capacity),
            freshest: None,
            period_ns: (1e9 / rate_hz).round() as u64,
            pending: VecDeque::new(),
            counts: LinkCounts::default(),
            segments: vec![first],
            current: 0,
        }
    }

    /// Adds scheduled switches: from the first sample sent at or after `at_s`
    /// the link follows the new profile.
    pub fn schedule(&mut self, switches: Vec<(f64, Profile)>) {
        self.segments
            .extend(switches.iter().map(|(_, p)| LinkSegment::new(p, SegmentSource::Schedule, None)));
        self.pending.extend(switches);
    }

    /// The segments that were in force, in order.
    pub fn segments(&self) -> impl Iterator<Item = &LinkSegment> {
        self.segments.iter().filter(|s| s.from_seq.is_some())
    }

    /// Sends `s` (published at `t_s`) into the link; a blacked-out sample
    /// (`[[faults]]`) draws its fate like any other and is then dropped.
    pub fn push(&mut self, s: Sample<N>, t_s: f64, blackout: bool) {
        let mut switched = false;
        while self.pending.front().is_some_and(|(at, _)| *at <= t_s) {
            if let Some((_, p)) = self.pending.pop_front() {
                self.model.swap(p);
                self.current += 1;
                switched = true;
            }
        }
        if switched && let Some(seg) = self.segments.get_mut(self.current) {
            seg.from_seq = Some(s.seq);
        }
        let current = self.current;
        self.counts.sent += 1;
        let fate = self.model.fate(s.seq, t_s);
        let seg = &mut self.segments[current];
        seg.sent += 1;
        if fate.lost {
            self.counts.lost += 1;
            seg.lost += 1;
            return;
        }
        if blackout {
            self.counts.blacked_out += 1;
            seg.blacked_out += 1;
            return;
        }
        let tick = release_tick(s.seq, t_s, &fate, self.rate_hz);
        let copies = if fate.duplicate { 2 } else { 1 };
        self.counts.duplicated += copies - 1;
        for _ in 0..copies {
            let at = self.queue.partition_point(|(r, _, _)| *r <= tick);
            self.queue.insert(at, (tick, current, s));
        }
    }

    /// Releases everything due by receiver tick `tick` (nothing while the
    /// channel is `frozen`: it is then released late, in a burst) and returns
    /// the freshest sample seen so far with its due time (`None`: MODEL §2's
    /// initial history).
    pub fn visible(&mut self, tick: u64, frozen: bool) -> Option<Remote<'_, N>> {
        while !frozen && self.queue.front().is_some_and(|(r, _, _)| *r <= tick) {
            let Some((due, seg, s)) = self.queue.pop_front() else { break };
            let segment = &mut self.segments[seg];
            segment.released += 1;
            segment.achieved_delay.record(tick.saturating_sub(s.seq) * self.period_ns);
            match &self.freshest {
                Some((_, f)) if s.seq <= f.seq => self.counts.stale += u64::from(s.seq < f.seq),
                _ => self.freshest = Some((due, s)),
            }
        }
        let period_ns = self.period_ns;
        self.freshest.as_ref().map(|(due, s)| Remote { sample: s, due_ns: due * period_ns })
    }
}

/// The two sides and the two directions of the network, and the drills of
/// `[[faults]]`, all in virtual time.
#[derive(Debug, Clone)]
pub struct Simulation<A, LM, RM, LS, RS, const N: usize> {
    master: Side<A, LM, RM, N>,
    slave: Side<A, LS, RS, N>,
    master_to_slave: ProfiledLink<N>,
    slave_to_master: ProfiledLink<N>,
    faults: FaultPlan,
}

impl<A, LM, RM, LS, RS, const N: usize> Simulation<A, LM, RM, LS, RS, N>
where
    A: Arm<N>,
    LM: ExternalTorque<N>,
    RM: SafeState<N>,
    LS: ExternalTorque<N>,
    RS: SafeState<N>,
{
    /// A simulation with a delay profile per direction.
    pub fn with_profiles(
        master: Side<A, LM, RM, N>,
        slave: Side<A, LS, RS, N>,
        m2s: Profile,
        s2m: Profile,
    ) -> Self {
        assert_eq!(master.role(), Role::Master, "first side must be the master");
        assert_eq!(slave.role(), Role::Slave, "second side must be the slave");
        let rate = master.timing().rate_hz;
        Self {
            master,
            slave,
            master_to_slave: ProfiledLink::new(m2s, rate, Direction::MasterToSlave),
            slave_to_master: ProfiledLink::new(s2m, rate, Direction::SlaveToMaster),
            faults: FaultPlan::default(),
        }
    }

    /// Injects a scenario's `[[faults]]` (the queues get room for the longest
    /// channel freeze now, so that no tick allocates).
    pub fn inject(&mut self, faults: FaultPlan) {
        let extra = (faults.longest_channel_freeze_s() * self.master.timing().rate_hz).ceil() as usize;
        self.master_to_slave.queue.reserve(extra);
        self.slave_to_master.queue.reserve(extra);
        self.faults = faults;
    }

    /// Applies a scenario's `[[channel.schedule]]`.
    pub fn schedule(&mut self, schedule: &[crate::scenario::Switch]) {
        use crate::scenario::Network;
        self.master_to_slave.schedule(Network::direction_schedule(schedule, Direction::MasterToSlave));
        self.slave_to_master.schedule(Network::direction_schedule(schedule, Direction::SlaveToMaster));
    }

    /// What each link did: `(master → slave, slave → master)`.
    pub fn link_counts(&self) -> (LinkCounts, LinkCounts) {
        (self.master_to_slave.counts, self.slave_to_master.counts)
    }

    /// The link of `direction`.
    pub fn link(&self, direction: Direction) -> &ProfiledLink<N> {
        match direction {
            Direction::MasterToSlave => &self.master_to_slave,
            Direction::SlaveToMaster => &self.slave_to_master,
        }
    }

    /// The master side.
    pub fn master(&self) -> &Side<A, LM, RM, N> {
        &self.master
    }

    /// The slave side.
    pub fn slave(&self) -> &Side<A, LS, RS, N> {
        &self.slave
    }

    /// Runs one tick of both sides and returns `(master, slave)` outputs. The
    /// drills act where the runtime's do: a non-finite value enters a side's
    /// state before its tick, a frozen side publishes nothing, a frozen channel
    /// releases nothing, a blackout drops what is sent.
    #[inline]
    pub fn step(&mut self) -> (TickOutput<N>, TickOutput<N>) {
        let k = self.master.next_tick();
        let rate = self.master.timing().rate_hz;
        let t = self.master.timing().tick_time_s(k);
        let f = &self.faults;
        if f.non_finite(Role::Master, k, rate) {
            self.master.inject_non_finite();
        }
        if f.non_finite(Role::Slave, k, rate) {
            self.slave.inject_non_finite();
        }
        let channel_frozen = f.frozen(Process::Channel, t);
        let m = self.master.tick(self.slave_to_master.visible(k, channel_frozen));
        let s = self.slave.tick(self.master_to_slave.visible(k, channel_frozen));
        if !f.frozen(Process::Master, t) {
            self.master_to_slave.push(m.sample, t, f.blackout(Direction::MasterToSlave, t));
        }
        if !f.frozen(Process::Slave, t) {
            self.slave_to_master.push(s.sample, t, f.blackout(Direction::SlaveToMaster, t));
        }
        (m, s)
    }

    /// Runs `ticks` ticks, handing each pair of outputs to `sink`.
    pub fn run<F: FnMut(&TickOutput<N>, &TickOutput<N>)>(&mut self, ticks: u64, mut sink: F) {
        for _ in 0..ticks {
            let (m, s) = self.step();
            sink(&m, &s);
        }
    }
}
