//! Both sides in one process, in virtual time (MODEL §2, §7): the reference run.
//!
//! At tick `k` each side sees the remote sample published at tick `k - d`, with
//! `d = round(T / dt)` for its direction, and MODEL §2's initial history while
//! `k < d`. Both sides compute tick `k` at the same instant, so a sample cannot be
//! seen in the tick that publishes it: a delay shorter than half a tick is taken as
//! one tick (`d >= 1`), which is also what a real channel delivers.

use std::collections::VecDeque;

use crate::control::Role;
use crate::network::{ConfiguredLink, LinkModel, Profile, SegmentSource, release_tick};
use crate::plant::{Arm, Plant};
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

    /// How many ticks after its send tick a sample of this link is released at
    /// the earliest, over every profile the link will follow (its own and its
    /// scheduled switches): [`release_tick`] is always at least `seq` plus this.
    /// One less than the smallest [`LinkModel::min_delay_ticks`] (that rounds
    /// `T r`, [`release_tick`] rounds `((t + T) - t) r`, an ulp apart), at
    /// least 1.
    pub fn look_ahead_ticks(&self) -> u64 {
        let scheduled =
            self.pending.iter().map(|(_, p)| LinkModel::new(p.clone()).min_delay_ticks(self.rate_hz));
        let fewest = scheduled.fold(self.model.min_delay_ticks(self.rate_hz), u64::min);
        fewest.saturating_sub(1).max(1)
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
pub struct Simulation<A, PM, RM, PS, RS, const N: usize> {
    master: Side<A, PM, RM, N>,
    slave: Side<A, PS, RS, N>,
    master_to_slave: ProfiledLink<N>,
    slave_to_master: ProfiledLink<N>,
    faults: FaultPlan,
}

impl<A, PM, RM, PS, RS, const N: usize> Simulation<A, PM, RM, PS, RS, N>
where
    A: Arm<N>,
    PM: Plant<N>,
    RM: SafeState<N>,
    PS: Plant<N>,
    RS: SafeState<N>,
{
    /// A simulation with a delay profile per direction.
    pub fn with_profiles(
        master: Side<A, PM, RM, N>,
        slave: Side<A, PS, RS, N>,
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
    pub fn master(&self) -> &Side<A, PM, RM, N> {
        &self.master
    }

    /// The slave side.
    pub fn slave(&self) -> &Side<A, PS, RS, N> {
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

    /// How far the two sides may run apart (ticks): the smaller of the two
    /// links' [`ProfiledLink::look_ahead_ticks`]. A side at tick `k` needs only
    /// the other's samples of ticks up to `k` minus this.
    pub fn look_ahead_ticks(&self) -> u64 {
        self.master_to_slave.look_ahead_ticks().min(self.slave_to_master.look_ahead_ticks())
    }

    /// [`Simulation::run`] with the master side on a second thread: the same
    /// ticks, the same outputs bit for bit, the same link counts, in about half
    /// the wall time when [`Simulation::look_ahead_ticks`] is at least
    /// [`TWO_THREAD_MIN_LOOK_AHEAD`] (below it the sides wait on each other
    /// nearly every tick, and [`Simulation::run`] is as fast).
    ///
    /// The sides are coupled only through the links, and a sample sent at tick
    /// `j` is released at tick `j + look_ahead` at the earliest: the master at
    /// tick `k` needs the slave's samples up to `k − look_ahead`, the slave
    /// follows the master (it needs the master's tick `k` for `sink`). Each
    /// link's samples enter it in send order, as in [`Simulation::run`], and a
    /// sample entered earlier than there is one not yet due, so every release
    /// is the same. `master_sink` gets each master output on the master's
    /// thread (its CSV rows, say); `sink` gets both on the calling thread.
    pub fn run_on_two_threads<FM, F>(&mut self, ticks: u64, mut master_sink: FM, mut sink: F)
    where
        Side<A, PM, RM, N>: Send,
        FM: FnMut(&TickOutput<N>) + Send,
        F: FnMut(&TickOutput<N>, &TickOutput<N>),
    {
        let look_s2m = self.slave_to_master.look_ahead_ticks();
        // Master outputs not yet taken by the slave's thread: at most the
        // look-ahead (the master waits for the slave beyond it).
        let capacity = (look_s2m as usize + 2).min(TWO_THREAD_RING_MAX);
        let (to_slave, mut from_master) = rtrb::RingBuffer::<TickOutput<N>>::new(capacity);
        let (mut to_master, from_slave) = rtrb::RingBuffer::<Sample<N>>::new(capacity);
        let Self { master, slave, master_to_slave, slave_to_master, faults } = self;
        let faults: &FaultPlan = faults;
        let rate = master.timing().rate_hz;
        let timing = *master.timing();
        std::thread::scope(|scope| {
            let inbox = SlaveSamples { from: from_slave, entered: 0, faults, timing };
            scope.spawn(move || {
                master_ahead(master, slave_to_master, inbox, to_slave, ticks, look_s2m, &mut master_sink)
            });
            for _ in 0..ticks {
                let mut wait = Backoff::default();
                let m = loop {
                    match from_master.pop() {
                        Ok(m) => break m,
                        Err(_) if from_master.is_abandoned() => return,
                        Err(_) => wait.snooze(),
                    }
                };
                let k = slave.next_tick();
                let t = timing.tick_time_s(k);
                if faults.non_finite(Role::Slave, k, rate) {
                    slave.inject_non_finite();
                }
                let s = slave.tick(master_to_slave.visible(k, faults.frozen(Process::Channel, t)));
                if !faults.frozen(Process::Master, t) {
                    master_to_slave.push(m.sample, t, faults.blackout(Direction::MasterToSlave, t));
                }
                let mut wait = Backoff::default();
                let mut out = s.sample;
                while let Err(rtrb::PushError::Full(back)) = to_master.push(out) {
                    if to_master.is_abandoned() {
                        // The master's thread has ended: it needs no more.
                        break;
                    }
                    out = back;
                    wait.snooze();
                }
                sink(&m, &s);
            }
        });
    }
}

/// The slave's samples on the master's thread of
/// [`Simulation::run_on_two_threads`], entered into the slave → master link
/// in send order as they arrive, as [`Simulation::step`] enters them (a
/// frozen slave's none, a blacked-out one dropped by the link).
struct SlaveSamples<'a, const N: usize> {
    from: rtrb::Consumer<Sample<N>>,
    /// How many have arrived: the slave's ticks `0..entered`.
    entered: u64,
    faults: &'a FaultPlan,
    timing: crate::tick::Timing,
}

impl<const N: usize> SlaveSamples<'_, N> {
    /// Enters every sample that has arrived.
    fn enter(&mut self, link: &mut ProfiledLink<N>) {
        while let Ok(s) = self.from.pop() {
            let t = self.timing.tick_time_s(s.seq);
            if !self.faults.frozen(Process::Slave, t) {
                link.push(s, t, self.faults.blackout(Direction::SlaveToMaster, t));
            }
            self.entered += 1;
        }
    }
}

/// The master's thread of [`Simulation::run_on_two_threads`]: each tick once
/// the slave's samples up to `look_ahead` ticks back have entered the link,
/// its output to `master_sink` and to the slave's thread; at the end, the
/// slave's last samples (due after the end, but sent, as in
/// [`Simulation::run`]). Returns early if the slave's thread is gone.
fn master_ahead<A, P, R, FM, const N: usize>(
    master: &mut Side<A, P, R, N>,
    link: &mut ProfiledLink<N>,
    mut inbox: SlaveSamples<'_, N>,
    mut to_slave: rtrb::Producer<TickOutput<N>>,
    ticks: u64,
    look_ahead: u64,
    master_sink: &mut FM,
) where
    A: Arm<N>,
    P: Plant<N>,
    R: SafeState<N>,
    FM: FnMut(&TickOutput<N>),
{
    let (faults, timing) = (inbox.faults, inbox.timing);
    for _ in 0..ticks {
        let k = master.next_tick();
        let t = timing.tick_time_s(k);
        let needed = (k + 1).saturating_sub(look_ahead);
        let mut wait = Backoff::default();
        loop {
            inbox.enter(link);
            if inbox.entered >= needed {
                break;
            }
            if inbox.from.is_abandoned() {
                return;
            }
            wait.snooze();
        }
        if faults.non_finite(Role::Master, k, timing.rate_hz) {
            master.inject_non_finite();
        }
        let m = master.tick(link.visible(k, faults.frozen(Process::Channel, t)));
        master_sink(&m);
        let mut wait = Backoff::default();
        let mut out = m;
        while let Err(rtrb::PushError::Full(back)) = to_slave.push(out) {
            out = back;
            // The slave may be waiting to hand over its samples.
            inbox.enter(link);
            if to_slave.is_abandoned() {
                return;
            }
            wait.snooze();
        }
    }
    let mut wait = Backoff::default();
    while inbox.entered < ticks && !inbox.from.is_abandoned() {
        inbox.enter(link);
        wait.snooze();
    }
    inbox.enter(link);
}

/// [`Simulation::run_on_two_threads`] pays off from this look-ahead (ticks).
pub const TWO_THREAD_MIN_LOOK_AHEAD: u64 = 16;

/// The most outputs in flight between the two threads of
/// [`Simulation::run_on_two_threads`] (a ring of about 2 MB).
const TWO_THREAD_RING_MAX: usize = 4096;

/// Waiting for the other thread: spin a little, then give the core away.
#[derive(Debug, Default)]
struct Backoff(u32);

impl Backoff {
    fn snooze(&mut self) {
        if self.0 < 64 {
            std::hint::spin_loop();
            self.0 += 1;
        } else {
            std::thread::yield_now();
        }
    }
}
