//! The channel process: subscribes to both directions, holds each sample until
//! its release time (its send stamp plus the delay of its direction, MODEL §2),
//! then delivers it to the other side. Every sample is released exactly once and
//! in order.
//!
//! [`ChannelLoop::run`] is four named stages a wake-up: **take control** (a stop,
//! a side's DONE closing its direction, a staged profile swap), **take
//! arrivals** into each direction's [`Link`], **release** what is due, and
//! **wait**. Releasing and waiting are what differs between the clocks, the two
//! implementations of [`ChannelClock`]:
//!
//! - [`RealtimeRelease`]: releases every sample whose due time has come (what
//!   was already due when it woke first of all, before control and arrivals:
//!   [`ChannelClock::release_first`]), then sleeps until the next due release or the next arrival, whichever is first:
//!   it waits on the `channel_wake` event (the sides notify it after every
//!   publish) with `ppoll` and a deadline at the next release (see
//!   `teleop_runtime::wake`: iceoryx2's own timed wait rounds to milliseconds).
//!   There is no polling.
//! - [`VirtualRelease`]: the channel is the clock. It grants a side tick `k` once
//!   that side has finished tick `k - 1` and every sample due at `k` (published
//!   at `k - round(T/dt)`, MODEL §7) is in and released to it. The run is then
//!   lockstep and bit-identical to `teleop sim`. Its grants go through
//!   [`GrantPorts`]: iceoryx2 ([`ShmGrants`]) in the process, memory
//!   ([`MemGrants`]) in tests.
//!
//! One conformance suite (`channel/tests/clock_conformance.rs`) holds both
//! clocks to the same contract over the in-memory transport.
//!
//! Samples cross through a [`ChannelTransport`] (iceoryx2 today). The queues are
//! allocated at start-up for the longest delay any profile of the run can give
//! (the scenario's and every scheduled switch's, [`queue_capacity`]) at the
//! scenario's rate, so the loop never allocates; a live swap to a profile that
//! needs more room is refused, and a full queue (ruled out by the sizing) is
//! logged as a drop, never silent.

mod clocks;
mod grants;
mod link;
mod swap_server;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};
use std::time::Duration;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use teleop_common::network::Profile;
use teleop_common::scenario::{FaultPlan, Network};
use teleop_common::telemetry::{ChannelEntry, LogHeader, RunEnd};
use teleop_common::vocab::{ClockMode, Direction, PerDirection, Process};
use teleop_runtime::RuntimeError;
use teleop_runtime::args::{ProcessConfig, log_name};
use teleop_runtime::clock::{monotonic_ns, process_cpu_ns};
use teleop_runtime::control::ControlPorts;
use teleop_runtime::counters::LoopCounters;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::side::TELEMETRY_QUEUE;
use teleop_runtime::signals::StopFlag;
use teleop_runtime::telemetry::TelemetrySink;
use teleop_runtime::transport::{ChannelTransport, ShmChannelTransport};
use teleop_runtime::wake::EventWaiter;
use teleop_runtime::wire::{ProfileState, Status, WireSample, process_from_code, services};

pub use clocks::{RealtimeRelease, VirtualRelease};
pub use grants::{GrantPort, GrantPorts, MemGrants, ShmGrants};
pub use link::{Link, MAX_QUEUE_BYTES, QueueTooLarge, Released, in_flight_need, queue_capacity};

/// Longest wait on the event with nothing queued.
const IDLE_WAIT: Duration = Duration::from_millis(20);
/// How often a frozen channel (a `freeze` drill) looks at the time.
const FROZEN_WAIT: Duration = Duration::from_millis(1);
/// Wake-ups after which the loop counts allocations (start-up may allocate).
const WARMUP_WAKES: u64 = 100;

/// Where released samples go: the transport, the log, the counters.
#[derive(Debug)]
pub struct Outlet<'a, T> {
    transport: &'a mut T,
    sink: &'a mut TelemetrySink<ChannelEntry>,
    counters: &'a mut LoopCounters,
}

impl<'a, T: ChannelTransport> Outlet<'a, T> {
    /// Released samples to `transport`, logged to `sink`, counted in `counters`.
    pub fn new(
        transport: &'a mut T,
        sink: &'a mut TelemetrySink<ChannelEntry>,
        counters: &'a mut LoopCounters,
    ) -> Self {
        Self { transport, sink, counters }
    }

    /// Delivers every sample `next` lets out of `link`, logging each and
    /// counting the ones the transport refused.
    #[inline]
    pub fn drain(
        &mut self,
        link: &mut Link,
        mut next: impl FnMut(&mut Link, &mut dyn FnMut(&WireSample) -> bool) -> Option<Released>,
    ) {
        let direction = link.direction();
        loop {
            let released = {
                let (transport, counters) = (&mut *self.transport, &mut *self.counters);
                let mut send = |w: &WireSample| counters.transport(|| transport.deliver(direction, w));
                next(link, &mut send)
            };
            let Some(r) = released else { break };
            self.sink.push(r.entry);
            if !r.delivered {
                self.counters.publish_failures += 1;
                if let ChannelEntry::Sample(s) = r.entry {
                    self.sink.push(ChannelEntry::DeliveryFailed { direction, seq: s.seq });
                }
            }
        }
    }
}

/// How the channel releases and waits: in real time, or as the virtual clock.
pub trait ChannelClock {
    /// Releases what is due (in virtual time also grants every tick that can
    /// run); true once the run is over for the channel.
    fn release<T: ChannelTransport>(
        &mut self,
        links: &mut PerDirection<Link>,
        out: &mut Outlet<'_, T>,
    ) -> Result<bool, RuntimeError>;

    /// Sleeps until there is something to do.
    fn wait(&mut self, links: &PerDirection<Link>, wake: &EventWaiter);

    /// The first thing a wake-up does: in real time, release what is already
    /// due, so that a release waits for nothing but the wake-up itself (taking
    /// control and arrivals, a few µs of cold-cache work, comes after it;
    /// [`Self::release`] then lets out anything due that just arrived). The
    /// virtual clock releases only in [`Self::release`]: its grants follow the
    /// arrivals.
    #[inline]
    fn release_first<T: ChannelTransport>(
        &mut self,
        _links: &mut PerDirection<Link>,
        _out: &mut Outlet<'_, T>,
    ) {
    }
}

/// The channel's loop, from START to its end.
#[derive(Debug)]
pub struct ChannelLoop<T, C> {
    /// One direction each.
    pub links: PerDirection<Link>,
    /// Where samples come from and go.
    pub transport: T,
    /// Release and wait.
    pub clock: C,
    /// STOP and DONE.
    pub control: ControlPorts,
    /// The sides' DONE.
    pub statuses: Subscriber<ipc::Service, Status, ()>,
    /// Validated profile swaps from the control thread.
    pub swaps: rtrb::Consumer<(Direction, Profile, u64)>,
    /// `channel_wake`: a side published.
    pub wake: EventWaiter,
    /// The telemetry queue.
    pub sink: TelemetrySink<ChannelEntry>,
    /// What the loop counts.
    pub counters: LoopCounters,
    /// The drills (`blackout`s drop what is sent during them).
    pub faults: FaultPlan,
    /// The tick rate (Hz): a sample's send time is `seq / rate`.
    pub rate_hz: f64,
}

impl<T: ChannelTransport, C: ChannelClock> ChannelLoop<T, C> {
    /// Runs until both directions are closed and empty (or a stop), then writes
    /// the end of the log and announces DONE.
    pub fn run(mut self) -> Result<RunEnd, RuntimeError> {
        let mut wakes = 0u64;
        // The profiles in force from the start (taps attaching later get it:
        // the service keeps the last one).
        self.announce_profiles();
        loop {
            wakes += 1;
            if wakes == WARMUP_WAKES {
                self.counters.end_warm_up();
            }
            self.clock.release_first(
                &mut self.links,
                &mut Outlet {
                    transport: &mut self.transport,
                    sink: &mut self.sink,
                    counters: &mut self.counters,
                },
            );
            if self.control.stop_requested() {
                self.counters.stopped_early = true;
                break;
            }
            self.take_control();
            self.take_arrivals();
            let mut out =
                Outlet { transport: &mut self.transport, sink: &mut self.sink, counters: &mut self.counters };
            if self.clock.release(&mut self.links, &mut out)? {
                break;
            }
            self.clock.wait(&self.links, &self.wake);
        }
        self.finish(wakes)
    }

    /// A side's DONE closes its direction (status before data: it is published
    /// after the sender's last sample); a staged swap is applied. A side that
    /// STOPPED early leaves its direction open: the launcher may restart it.
    /// (A restarted process's or plant's new status publisher makes iceoryx2
    /// allocate as it connects: the transport's, counted apart.)
    #[inline]
    fn take_control(&mut self) {
        while let Ok(Some(st)) = self.counters.transport(|| self.statuses.receive()) {
            let ended = st.payload().state == Status::DONE;
            if ended && let Some(role) = process_from_code(st.payload().process).and_then(Process::role) {
                self.links[Direction::from_sender(role)].close();
            }
        }
        while let Ok((direction, profile, id)) = self.swaps.pop() {
            self.links[direction].stage(profile, id);
        }
    }

    /// Takes every arrived sample into its direction's link; after a profile
    /// switch, tells the taps which profiles are in force.
    #[inline]
    fn take_arrivals(&mut self) {
        let mut switched = false;
        for (direction, link) in self.links.iter_mut() {
            while let Some(s) = self.transport.receive(direction) {
                let blackout = self.faults.blackout(direction, s.seq as f64 / self.rate_hz);
                for entry in link.arrive(s, monotonic_ns(), blackout).into_iter().flatten() {
                    switched |= matches!(entry, ChannelEntry::Segment { .. });
                    self.sink.push(entry);
                }
            }
        }
        if switched {
            self.announce_profiles();
        }
    }

    /// Publishes the profile in force per direction (copies into a fixed
    /// payload: no allocation).
    fn announce_profiles(&mut self) {
        let (m2s, s2m) = (&self.links.m2s, &self.links.s2m);
        let state = ProfileState::new(
            (m2s.segment_from_seq(), m2s.profile().name.as_str()),
            (s2m.segment_from_seq(), s2m.profile().name.as_str()),
        );
        if !self.transport.announce_profiles(&state) {
            self.counters.publish_failures += 1;
        }
    }

    fn finish(mut self, wakes: u64) -> Result<RunEnd, RuntimeError> {
        for (_, link) in self.links.iter() {
            self.sink.push(link.counts());
        }
        let released: u64 = self.links.iter().map(|(_, l)| l.released()).sum();
        let end = self.counters.into_end(released, self.sink.dropped());
        self.sink.finish(ChannelEntry::End(end))?;
        let _ = self.control.announce_end(!end.stopped_early);
        // The names and meanings of summary.json (README "Counters").
        tracing::info!(
            samples_released = released,
            wakes,
            overflowed = self.links.iter().map(|(_, l)| l.overflowed()).sum::<u64>(),
            delivery_failures = self.counters.publish_failures,
            loop_allocations = end.loop_allocations - end.transport_allocations.min(end.loop_allocations),
            transport_allocations = end.transport_allocations,
            seconds = end.wall_ns as f64 / 1e9,
            stopped_early = end.stopped_early,
            "done"
        );
        Ok(end)
    }
}

/// Runs the channel to the end of the run (or a stop).
pub fn run(config: &ProcessConfig, stop: &StopFlag) -> Result<(), RuntimeError> {
    let sc = config.scenario()?;
    let ipc = Ipc::new(&config.instance, Process::Channel.name())?;
    // Across two hosts, each host's channel holds the direction it receives
    // (the target delay is enforced where the sample arrives); the other
    // direction leaves through the bridge as it is, and is closed here.
    let directions = match &config.split {
        Some(split) => vec![split.incoming()],
        None => Direction::ALL.to_vec(),
    };
    let transport = ShmChannelTransport::open_directions(&ipc, &directions)?;
    let wake = EventWaiter::new(ipc.listener(services::CHANNEL_WAKE)?);
    let control = ControlPorts::open(&ipc, Process::Channel, stop)?;
    let statuses = ipc.subscriber::<Status>(services::STATUS)?;
    let rate = sc.timing.rate_hz;
    let virtual_release = match config.clock {
        ClockMode::Virtual => Some(VirtualRelease::open(&ipc, sc.ticks(), rate, sc.faults.clone())?),
        ClockMode::Realtime => None,
    };
    // Room for whatever any profile of the run holds in flight (its own and
    // every scheduled one's; a live swap needing more is refused).
    let capacities = PerDirection::from_fn(|d| link::queue_capacity(&sc, d));
    for (_, c) in capacities.iter() {
        if let Err(e) = c {
            return Err(RuntimeError::Refused(e.to_string()));
        }
    }
    let capacities = PerDirection::from_fn(|d| capacities[d].clone().unwrap_or(0));
    let mut links = PerDirection::from_fn(|d| {
        let mut link = Link::new(d, sc.network.profile(d), rate, capacities[d]);
        link.schedule(Network::direction_schedule(&sc.schedule, d));
        if !directions.contains(&d) {
            link.close();
        }
        link
    });
    // Live swaps: a control thread serves `teleop profile set`, validates (file
    // I/O, parsing, allocation: never in this loop) and hands validated profiles
    // over through a bounded lock-free queue.
    let (swap_tx, swaps) = rtrb::RingBuffer::<(Direction, Profile, u64)>::new(16);
    let control_stop = Arc::new(AtomicBool::new(false));
    let control_thread = swap_server::spawn(
        &config.instance,
        &config.out,
        directions.clone(),
        swap_server::Room { capacities, rate_hz: rate },
        swap_tx,
        Arc::clone(&control_stop),
    )?;
    let rt = teleop_runtime::rt::apply(&config.rt.request(&sc, Process::Channel));
    let header = LogHeader {
        realtime: rt.describe(),
        process: Process::Channel,
        instance: config.instance.clone(),
        rate_hz: rate,
        clock: config.clock,
        controller: sc.master.controller.kind.name().into(),
        scenario: sc.name.clone(),
        run_id: config.run_id.clone(),
        release_lead_ns: match config.clock {
            ClockMode::Realtime => rt.release_lead_us * 1000,
            ClockMode::Virtual => 0,
        },
    };
    let restart = config.rejoin.map_or(0, |r| r.count);
    let mut sink = TelemetrySink::<ChannelEntry>::spawn(
        &config.out.join(log_name(Process::Channel, restart)),
        header,
        TELEMETRY_QUEUE,
        Some(ChannelEntry::End(RunEnd::not_started(0))),
    )?;
    tracing::info!(
        m2s = links.m2s.profile().name.as_str(),
        s2m = links.s2m.profile().name.as_str(),
        queue_capacity_m2s = links.m2s.capacity(),
        queue_capacity_s2m = links.s2m.capacity(),
        realtime = rt.describe().as_str(),
        clock = config.clock.name(),
        "ready"
    );
    let start = match config.rejoin {
        // A restart starts with empty queues (what the dead channel held is
        // gone) and takes the senders where they are now.
        Some(rejoin) => {
            let seq = monotonic_ns().saturating_sub(rejoin.epoch_ns) / sc.timing.period_ns();
            for (_, link) in links.iter_mut() {
                link.skip_to(seq);
            }
            sink.push(ChannelEntry::Restarted { count: rejoin.count, at_ns: monotonic_ns() });
            tracing::warn!(seq, "restarted: rejoining the run with empty queues");
            control.announce_ready()?;
            Some(rejoin.epoch_ns)
        }
        None => control.ready_then_wait_for_start(config.start_timeout())?,
    };
    let result = match start {
        None => sink.finish(ChannelEntry::End(RunEnd::not_started(process_cpu_ns()))).map(|_| ()),
        Some(epoch_ns) => {
            if virtual_release.is_none() {
                // Each direction's due times lie on its receiver's tick grid
                // (the slave's half a period later when staggered).
                let period_ns = sc.timing.period_ns();
                links.m2s.set_receiver_epoch(if rt.stagger { epoch_ns + period_ns / 2 } else { epoch_ns });
                links.s2m.set_receiver_epoch(epoch_ns);
            }
            let parts = (links, control, statuses, swaps, wake, sink);
            let faults = sc.faults.clone();
            match virtual_release {
                Some(clock) => assemble(parts, transport, clock, faults, rate).run(),
                None => {
                    let clock = RealtimeRelease {
                        spin_ns: rt.spin_us * 1000,
                        lead_ns: rt.release_lead_us * 1000,
                        period_ns: sc.timing.period_ns(),
                        epoch_ns,
                        link_timeout_ns: sc.safety.limits(&sc.timing).link_timeout_ns,
                        faults: faults.clone(),
                    };
                    assemble(parts, transport, clock, faults, rate).run()
                }
            }
            .map(|_| ())
        }
    };
    control_stop.store(true, AtomicOrdering::Relaxed);
    let _ = control_thread.join();
    result
}

type Parts = (
    PerDirection<Link>,
    ControlPorts,
    Subscriber<ipc::Service, Status, ()>,
    rtrb::Consumer<(Direction, Profile, u64)>,
    EventWaiter,
    TelemetrySink<ChannelEntry>,
);

fn assemble<T, C>(
    (links, control, statuses, swaps, wake, sink): Parts,
    transport: T,
    clock: C,
    faults: FaultPlan,
    rate_hz: f64,
) -> ChannelLoop<T, C> {
    ChannelLoop {
        links,
        transport,
        clock,
        control,
        statuses,
        swaps,
        wake,
        sink,
        counters: LoopCounters::start(),
        faults,
        rate_hz,
    }
}
