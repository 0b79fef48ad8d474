//! The loop of a side process (master or slave): MODEL §7 on a real clock.
//!
//! Both sides run the very `Side::tick` that `teleop sim` runs. Each tick of
//! [`SideLoop::run`] is five named stages: **pace** to tick `k` (a
//! [`Pacer`]: the absolute deadline, or the channel's grant in virtual time; a
//! wake a whole period or more late holds the plant over the missed periods with
//! the last torque and never runs catch-up ticks), **drain** the inbox keeping the
//! freshest remote sample due by tick `k` (MODEL §2's history before the first;
//! [`Inbox`]: the channel hands samples over up to its release lead early and
//! none is used before its due tick, MODEL §7 "Real time"), **tick**,
//! **publish** through the [`SideTransport`], and **record** the telemetry entry.
//!
//! Staggered (`--stagger`), the slave's epoch is half a period after the
//! master's: the two sides never wake together, and every sample is taken
//! exactly `T + period/2` after it was sent (the channel puts its due time on
//! the receiver's grid). In phase (the default) it is taken exactly `T` after,
//! as in virtual time.
//!
//! Nothing in a tick allocates, writes a file or takes a lock.

use std::path::Path;

use teleop_common::control::Role;
use teleop_common::forces::ExternalTorque;
use teleop_common::plant::{Plant, TwoLinkArm};

use crate::plant::SidePlant;
use teleop_common::safety::{Mode, SafeState, SideState};
use teleop_common::scenario::{FaultPlan, Scenario};
use teleop_common::telemetry::{FrameReader, LogHeader, RunEnd, SideEntry, SideTick, TickTiming};
use teleop_common::tick::{Remote, Sample, Side, TickOutput};
use teleop_common::vocab::{ClockMode, Process};

use crate::RuntimeError;
use crate::args::{ProcessConfig, log_name};
use crate::clock::{monotonic_ns, process_cpu_ns};
use crate::control::ControlPorts;
use crate::counters::LoopCounters;
use crate::inbox::Inbox;
use crate::ipc::Ipc;
use crate::pacing::{Paced, Pacer, RealtimePacer, VirtualPacer};
use crate::signals::StopFlag;
use crate::telemetry::TelemetrySink;
use crate::transport::{ShmSideTransport, SideTransport};
use crate::wake::EventWaiter;
use crate::wire::{N, WireSample, services};

/// Telemetry queue length: 65 536 ticks, over a minute at 1 kHz of writer stall.
pub const TELEMETRY_QUEUE: usize = 1 << 16;
/// Ticks after which the loop counts allocations (start-up may allocate).
pub const WARMUP_TICKS: u64 = 10;

/// One side's loop, from its first tick to its end.
#[derive(Debug)]
pub struct SideLoop<P, T, Pl, R> {
    /// The arm, its controller, the plant it drives (`Pl`) and safe state (`R`),
    /// given by the role's crate, and the tick (MODEL §7, §7a).
    pub side: Side<TwoLinkArm, Pl, R, N>,
    /// When each tick may run.
    pub pacer: P,
    /// Where samples go and come from.
    pub transport: T,
    /// STOP and DONE.
    pub control: ControlPorts,
    /// The telemetry queue.
    pub sink: TelemetrySink<SideEntry>,
    /// Tick 0's time (ns, CLOCK_MONOTONIC; 0 in virtual time): sample `k` is
    /// stamped `epoch_ns + k · period_ns`.
    pub epoch_ns: u64,
    /// The period (ns).
    pub period_ns: u64,
    /// Ticks in the run.
    pub ticks: u64,
    /// Soak: log timing only.
    pub timing_only: bool,
    /// The remote sample in use (the freshest due so far; `None`: MODEL §2's
    /// history) and those delivered ahead of their due tick.
    pub inbox: Inbox,
    /// What the loop counts.
    pub counters: LoopCounters,
    /// The scenario's `[[faults]]` drills.
    pub faults: FaultPlan,
    /// Virtual clock: a frozen side still hands its samples over, marked
    /// withheld, so that the channel's clock can go on.
    pub mark_withheld: bool,
    /// The mode logged last.
    pub logged_mode: Option<Mode>,
    /// The last sample published.
    pub last_sample: Option<Sample<N>>,
    /// The last tick logged (held ticks repeat its controller values).
    pub last_tick: Option<SideTick>,
}

impl<P: Pacer, T: SideTransport, Pl: Plant<N>, R: SafeState<N>> SideLoop<P, T, Pl, R> {
    /// Runs every tick from the side's next one (0, or the tick a restarted
    /// process rejoins at) to the end (or a stop), then writes the end of the
    /// log and announces DONE.
    pub fn run(mut self) -> Result<RunEnd, RuntimeError> {
        let mut k = self.side.next_tick();
        let mut run = 0u64;
        let mut plant_allocs_at_warmup = None;
        let rate_hz = self.side.timing().rate_hz;
        let role = self.side.role();
        while k < self.ticks {
            if run == WARMUP_TICKS {
                self.counters.end_warm_up();
                plant_allocs_at_warmup = Some(self.side.plant().transport_allocations());
            }
            run += 1;
            let Some(paced) = self.pace(k)? else { break };
            k += paced.missed;
            if self.control.stop_requested() {
                self.counters.stopped_early = true;
                break;
            }
            if self.faults.non_finite(role, k, rate_hz) {
                self.side.inject_non_finite();
            }
            self.drain_inbox(k);
            let out = match self.inbox.latest().map(|w| (w.sample(), w.due_ns.saturating_sub(self.epoch_ns)))
            {
                Some((sample, due_ns)) => self.side.tick(Some(Remote { sample: &sample, due_ns })),
                None => self.side.tick(None),
            };
            self.publish(&out.sample, k);
            self.record(&out, &paced);
            if let Some(fault) = self.side.plant().fault() {
                // Every tick so far is recorded; the run fails naming the plant.
                self.counters.stopped_early = true;
                self.finish(plant_allocs_at_warmup)?;
                return Err(RuntimeError::Plant { role: role.name(), fault });
            }
            k += 1;
        }
        if self.counters.stopped_early
            && let Some(last) = self.last_sample
        {
            // The peer, the channel and any tap learn that this side is gone.
            self.publish(&Sample { state: SideState::Stopped, ..last }, last.seq);
        }
        self.finish(plant_allocs_at_warmup)
    }

    /// Waits for tick `k`; holds the plant over missed periods (ZOH).
    #[inline]
    fn pace(&mut self, k: u64) -> Result<Option<Paced>, RuntimeError> {
        let control = &self.control;
        let Some(mut paced) = self.pacer.pace(k, self.ticks, &|| control.stop_requested())? else {
            self.counters.stopped_early = true;
            return Ok(None);
        };
        if self.last_sample.is_none() {
            // The first tick runs however late it wakes (a slow start-up): a
            // held tick needs a computed torque to hold the plant with and
            // a computed tick for its row, and there is none yet. The lateness
            // shows as this tick's wake latency; the periods it overran are
            // held from the next tick on, each with its row.
            paced.missed = 0;
        }
        if paced.missed > 0 {
            // Each held tick is a row too (the state it started in and the held
            // torque; the controller's values repeat the last computed tick's).
            let rate_hz = self.side.timing().rate_hz;
            let (side, sink, last) = (&mut self.side, &mut self.sink, &self.last_tick);
            match (last, self.timing_only) {
                (Some(last), false) => side.hold_recording(paced.missed, |h| {
                    sink.push(SideEntry::Held(SideTick {
                        k: h.k,
                        // t_k = k / r, as `Timing::tick_time_s` computes it.
                        t_s: h.k as f64 / rate_hz,
                        q: h.q.into(),
                        qd: h.qd.into(),
                        qdd: h.qdd.into(),
                        tau: h.tau.into(),
                        f_ext: h.f_ext.into(),
                        missed_before: 0,
                        wake_latency_ns: 0,
                        compute_ns: 0,
                        ..*last
                    }));
                }),
                _ => side.hold(paced.missed),
            }
            self.counters.missed += paced.missed;
        }
        Ok(Some(paced))
    }

    /// Takes what the channel delivered and puts in use the freshest remote
    /// sample due by tick `k`'s time, never one due later (MODEL §7 "Real time").
    #[inline]
    fn drain_inbox(&mut self, k: u64) {
        let tick_ns = self.epoch_ns + k * self.period_ns;
        let inbox = &mut self.inbox;
        inbox.promote_due(tick_ns);
        self.transport.receive_all(|w| inbox.offer(w, tick_ns));
        self.counters.stale_dropped = inbox.stale();
    }

    /// Publishes tick `k`'s sample stamped with its tick time (a `freeze` drill
    /// keeps it in, or in virtual time marks it withheld).
    #[inline]
    fn publish(&mut self, sample: &Sample<N>, k: u64) {
        self.last_sample = Some(*sample);
        let t_s = self.side.timing().tick_time_s(k);
        let frozen = self.faults.frozen(Process::from(self.side.role()), t_s);
        if frozen {
            self.sink.push(SideEntry::Withheld { k });
            if !self.mark_withheld {
                return;
            }
        }
        let mut wire = WireSample::from_sample(sample, self.epoch_ns + k * self.period_ns, monotonic_ns());
        if frozen {
            wire.flags |= WireSample::WITHHELD;
        }
        let transport = &mut self.transport;
        if !self.counters.transport(|| transport.publish(&wire)) {
            self.counters.publish_failures += 1;
            self.sink.push(SideEntry::PublishFailed { k });
        }
    }

    /// Queues the tick's telemetry entries: its mode when it changed, its
    /// safety events, the tick.
    #[inline]
    fn record(&mut self, out: &TickOutput<N>, paced: &Paced) {
        let compute_ns = monotonic_ns() - paced.woke_ns;
        if self.logged_mode != Some(out.record.mode) {
            self.logged_mode = Some(out.record.mode);
            self.sink.push(SideEntry::Mode { k: out.record.k, mode: out.record.mode });
        }
        for e in out.record.events.iter() {
            self.sink.push(SideEntry::Safety(*e));
        }
        if out.record.plant_behind_ticks > 0 {
            let behind_ticks = out.record.plant_behind_ticks;
            self.sink.push(SideEntry::PlantLate { k: out.record.k, behind_ticks });
        }
        self.sink.push(if self.timing_only {
            SideEntry::Timing(TickTiming {
                k: out.record.k,
                wake_latency_ns: paced.wake_latency_ns,
                compute_ns,
                missed_before: paced.missed,
                remote_seq: self.inbox.latest().map_or(u64::MAX, |w| w.seq),
            })
        } else {
            let t = SideTick::new(
                &out.record,
                self.inbox.latest().map(|w| w.seq),
                paced.wake_latency_ns,
                compute_ns,
                paced.missed,
            );
            self.last_tick = Some(t);
            SideEntry::Tick(t)
        });
    }

    /// Writes the log's end entry, announces DONE and wakes the channel. An
    /// outside plant's sends since warm-up (`plant_at_warmup`: its count then)
    /// are transport allocations, as the sample transport's are.
    fn finish(mut self, plant_at_warmup: Option<u64>) -> Result<RunEnd, RuntimeError> {
        if let Some(at) = plant_at_warmup {
            self.counters.transport_allocations += self.side.plant().transport_allocations() - at;
        }
        let end = self.counters.into_end(self.side.next_tick(), self.sink.dropped());
        self.sink.finish(SideEntry::End { end, final_q: self.side.state().q.into() })?;
        let _ = self.control.announce_end(!end.stopped_early);
        self.transport.wake_channel();
        // The names and meanings of summary.json (README "Counters").
        tracing::info!(
            ticks_run = end.count - end.missed.min(end.count),
            ticks_held = end.missed,
            stale_dropped_by_receiver = end.stale_dropped,
            publish_failures = self.counters.publish_failures,
            loop_allocations = end.loop_allocations - end.transport_allocations.min(end.loop_allocations),
            transport_allocations = end.transport_allocations,
            stopped_early = end.stopped_early,
            "done"
        );
        if let Some(line) = self.side.plant().report() {
            tracing::info!("{line}");
        }
        Ok(end)
    }
}

/// The grant service and wake event of a side (virtual clock).
fn grant_leaves(role: Role) -> (&'static str, &'static str) {
    match role {
        Role::Master => (services::GRANT_TO_MASTER, services::MASTER_WAKE),
        Role::Slave => (services::GRANT_TO_SLAVE, services::SLAVE_WAKE),
    }
}

/// Runs one side process to the end of the scenario (or a stop); `parts`
/// gives the role's outside load and safe state from the scenario (the master
/// and slave crates own them), and the side drives the plant `[<side>.plant]`
/// selects: the built-in arm under that load, or an outside plant.
pub fn run<L: ExternalTorque<N>, R: SafeState<N>>(
    role: Role,
    config: &ProcessConfig,
    stop: &StopFlag,
    parts: impl FnOnce(&Scenario) -> (L, R),
) -> Result<(), RuntimeError> {
    let sc = config.scenario()?;
    let process = Process::from(role);
    let ipc = Ipc::new(&config.instance, role.name())?;
    let transport = ShmSideTransport::open(&ipc, role, config.split.is_some())?;
    let control = ControlPorts::open(&ipc, process, stop)?;
    let virtual_pacer = match config.clock {
        ClockMode::Virtual => {
            let (grants, wake) = grant_leaves(role);
            // Either side's outside plant may hold the clock for its wait_ms:
            // the plant's own error must come before this side's grant timeout.
            let timeout = crate::pacing::GRANT_TIMEOUT + crate::plant::longest_wait(&sc);
            let pacer = VirtualPacer::new(ipc.subscriber(grants)?, EventWaiter::new(ipc.listener(wake)?));
            Some(pacer.with_timeout(timeout))
        }
        ClockMode::Realtime => None,
    };
    let rt = crate::rt::apply(&config.rt.request(&sc, process));
    let header = LogHeader {
        realtime: rt.describe(),
        process,
        instance: config.instance.clone(),
        rate_hz: sc.timing.rate_hz,
        clock: config.clock,
        controller: sc.side_spec(role).controller.kind.name().into(),
        scenario: sc.name.clone(),
        run_id: config.run_id.clone(),
        release_lead_ns: 0,
    };
    let restart = config.rejoin.map_or(0, |r| r.count);
    let mut sink = TelemetrySink::<SideEntry>::spawn(
        &config.out.join(log_name(process, restart)),
        header,
        TELEMETRY_QUEUE,
        Some(SideEntry::End { end: RunEnd::not_started(0), final_q: [0.0; N] }),
    )?;
    let (load, safe) = parts(&sc);
    let mut side = sc.side_with_plant(role, SidePlant::of(&sc, role, load, &ipc, config.clock)?, safe);
    let (ticks, period_ns) = (sc.ticks(), sc.timing.period_ns());
    tracing::info!(ticks, period_ns, realtime = rt.describe().as_str(), clock = config.clock.name(), "ready");

    let epoch_ns = match config.rejoin {
        // A restart joins the run that is going on: at the next tick, with the
        // arm where the last published sample left it.
        Some(rejoin) => {
            let last = last_published(&config.out, process, rejoin.count);
            let now_tick = monotonic_ns().saturating_sub(rejoin.epoch_ns) / period_ns + 2;
            let fallback = Sample {
                seq: 0,
                q: side.state().q.into(),
                qd: side.state().qd.into(),
                qdd: [0.0; N],
                tau: [0.0; N],
                state: SideState::LinkLost,
            };
            side.rejoin(now_tick.min(ticks), &last.unwrap_or(fallback), rejoin.count);
            sink.push(SideEntry::Rejoined { k: now_tick, count: rejoin.count });
            tracing::warn!(tick = now_tick, from_log = last.is_some(), "restarted: rejoining the run");
            control.announce_ready()?;
            rejoin.epoch_ns
        }
        None => match control.ready_then_wait_for_start(config.start_timeout())? {
            Some(epoch_ns) => epoch_ns,
            None => {
                let end = RunEnd::not_started(process_cpu_ns());
                sink.finish(SideEntry::End { end, final_q: side.state().q.into() })?;
                return Ok(());
            }
        },
    };
    // Staggered, the slave's ticks are half a period after the master's.
    let staggered = config.clock == ClockMode::Realtime && rt.stagger && role == Role::Slave;
    let epoch_ns = if staggered { epoch_ns + period_ns / 2 } else { epoch_ns };
    side.plant_mut().start(epoch_ns);
    let parts = |epoch_ns| (side, control, sink, epoch_ns);
    let faults = sc.faults.clone();
    match virtual_pacer {
        Some(pacer) => {
            let mut l = SideLoop::assemble(parts(epoch_ns), pacer, transport, ticks, period_ns, config);
            l.faults = faults;
            l.run()
        }
        None => {
            let pacer = RealtimePacer { epoch_ns, period_ns, spin_ns: rt.spin_us * 1000 };
            let mut l = SideLoop::assemble(parts(epoch_ns), pacer, transport, ticks, period_ns, config);
            l.faults = faults;
            l.run()
        }
    }
    .map(|_| ())
}

/// The sample of the last tick `process` logged before its `restart`-th
/// restart: the newest tick of the newest earlier log that has one.
pub fn last_published(dir: &Path, process: Process, restart: u32) -> Option<Sample<N>> {
    (0..restart).rev().find_map(|n| {
        let file = std::fs::File::open(dir.join(log_name(process, n))).ok()?;
        let mut r = FrameReader::new(std::io::BufReader::new(file)).ok()?;
        r.header().ok()?;
        let mut last = None;
        while let Ok(Some(e)) = r.next_entry::<SideEntry>() {
            if let SideEntry::Tick(t) = e {
                last = Some(t);
            }
        }
        last.map(|t| Sample {
            seq: t.k,
            q: t.q,
            qd: t.qd,
            qdd: t.qdd,
            tau: t.tau,
            state: SideState::LinkLost,
        })
    })
}

impl<P: Pacer, T: SideTransport, Pl: Plant<N>, R: SafeState<N>> SideLoop<P, T, Pl, R> {
    fn assemble(
        (side, control, sink, epoch_ns): (
            Side<TwoLinkArm, Pl, R, N>,
            ControlPorts,
            TelemetrySink<SideEntry>,
            u64,
        ),
        pacer: P,
        transport: T,
        ticks: u64,
        period_ns: u64,
        config: &ProcessConfig,
    ) -> Self {
        Self {
            side,
            pacer,
            transport,
            control,
            sink,
            epoch_ns,
            period_ns,
            ticks,
            timing_only: config.overrides.soak_s.is_some(),
            inbox: Inbox::default(),
            counters: LoopCounters::start(),
            faults: FaultPlan::default(),
            mark_withheld: config.clock == ClockMode::Virtual,
            logged_mode: None,
            last_sample: None,
            last_tick: None,
        }
    }
}
