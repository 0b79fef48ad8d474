//! The plant a side process drives (issue 27, MODEL §7 steps 1 and 5): the
//! built-in model arm, or an outside plant over iceoryx2 (docs/WIRE.md's
//! `<role>_plant_*` services).
//!
//! An outside plant takes tick `k`'s torque ([`PlantTorque`]) and answers with
//! its state at `t_{k+1}` ([`PlantState`]); its initial state (`seq` 0) waits
//! in the state service's history. In virtual time the side waits for each
//! state (a lockstep run is as deterministic as the built-in plant's); a plant
//! silent for `wait_ms` fails the run naming the tick. In real time the side
//! never waits: it takes the newest state there at its tick, and one older
//! than the tick is the safety layer's business (MODEL §7a: `plant_late`,
//! and past `link_timeout_ms` `plant_lost`, the role's safe state until the
//! plant's states are on time again for `resume_after_ms`).

use std::time::Duration;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc;
use teleop_common::alloc_count::thread_allocations;
use teleop_common::control::Role;
use teleop_common::forces::ExternalTorque;
use teleop_common::plant::{ArmState, Joints, ModelPlant, Plant, PlantFault, PlantReading, TwoLinkArm};
use teleop_common::scenario::{PlantSpec, Scenario};
use teleop_common::vocab::{ClockMode, Process};

use crate::RuntimeError;
use crate::clock::monotonic_ns;
use crate::ipc::Ipc;
use crate::wake::EventWaiter;
use crate::wire::{N, PlantState, PlantTorque, Status, plant_code, process_code, services};

/// The plant of a side process: what `[<side>.plant]` selects.
#[derive(Debug)]
pub enum SidePlant<L> {
    /// The scenario's arm under the role's outside load `L`, in this process.
    BuiltIn(ModelPlant<TwoLinkArm, L, N>),
    /// A plant in another process (boxed: its ports are large; made once,
    /// before the first tick).
    External(Box<ExternalPlant>),
}

impl<L: ExternalTorque<N>> SidePlant<L> {
    /// `role`'s plant as `sc` selects it; an outside one's ports open on `ipc`.
    pub fn of(sc: &Scenario, role: Role, load: L, ipc: &Ipc, clock: ClockMode) -> Result<Self, RuntimeError> {
        let me = sc.side_spec(role);
        Ok(match me.plant {
            PlantSpec::BuiltIn => {
                Self::BuiltIn(ModelPlant::new(TwoLinkArm::new(me.arm), load, sc.timing, me.initial))
            }
            PlantSpec::External { wait_ms, .. } => {
                let wait = Duration::from_secs_f64(wait_ms / 1e3);
                let lockstep = clock == ClockMode::Virtual;
                Self::External(Box::new(ExternalPlant::open(ipc, role, sc, wait, lockstep)?))
            }
        })
    }

    /// The run starts with tick 0 at `epoch_ns` (CLOCK_MONOTONIC; 0 in
    /// virtual time): an outside plant stamps its torques from it.
    pub fn start(&mut self, epoch_ns: u64) {
        if let Self::External(p) = self {
            p.epoch_ns = epoch_ns;
        }
    }
}

impl<L: ExternalTorque<N>> Plant<N> for SidePlant<L> {
    #[inline]
    fn read(&mut self, k: u64) -> PlantReading<N> {
        match self {
            Self::BuiltIn(p) => p.read(k),
            Self::External(p) => p.read(k),
        }
    }

    #[inline]
    fn apply(&mut self, k: u64, tau: &Joints<N>) {
        match self {
            Self::BuiltIn(p) => p.apply(k, tau),
            Self::External(p) => p.apply(k, tau),
        }
    }

    #[inline]
    fn latest(&self) -> PlantReading<N> {
        match self {
            Self::BuiltIn(p) => p.latest(),
            Self::External(p) => p.latest(),
        }
    }

    fn place(&mut self, k: u64, state: ArmState<N>, qdd: Joints<N>) -> PlantReading<N> {
        match self {
            Self::BuiltIn(p) => p.place(k, state, qdd),
            Self::External(p) => p.place(k, state, qdd),
        }
    }

    fn fault(&self) -> Option<PlantFault> {
        match self {
            Self::BuiltIn(p) => p.fault(),
            Self::External(p) => p.fault(),
        }
    }

    #[inline]
    fn behind(&self, k: u64) -> u64 {
        match self {
            Self::BuiltIn(p) => p.behind(k),
            Self::External(p) => p.behind(k),
        }
    }

    fn transport_allocations(&self) -> u64 {
        match self {
            Self::BuiltIn(p) => p.transport_allocations(),
            Self::External(p) => p.transport_allocations(),
        }
    }

    fn report(&self) -> Option<String> {
        match self {
            Self::BuiltIn(p) => p.report(),
            Self::External(p) => p.report(),
        }
    }
}

/// The longest a side of `sc` may wait for its outside plant's state (zero
/// with none): how long the virtual clock may stand still on a plant.
pub fn longest_wait(sc: &Scenario) -> Duration {
    [Role::Master, Role::Slave]
        .into_iter()
        .filter_map(|r| match sc.side_spec(r).plant {
            PlantSpec::External { wait_ms, .. } => Some(Duration::from_secs_f64(wait_ms / 1e3)),
            PlantSpec::BuiltIn => None,
        })
        .max()
        .unwrap_or(Duration::ZERO)
}

/// A side's end of an outside plant: in lockstep (virtual clock) or, in real
/// time, taking the newest state there at each tick.
#[derive(Debug)]
pub struct ExternalPlant {
    /// Wait for each tick's state (virtual clock).
    lockstep: bool,
    /// Tick 0's time (ns, CLOCK_MONOTONIC; 0 in virtual time).
    epoch_ns: u64,
    torque: Publisher<ipc::Service, PlantTorque, ()>,
    state: Subscriber<ipc::Service, PlantState, ()>,
    wake: Notifier<ipc::Service>,
    ready: EventWaiter,
    period_ns: u64,
    wait: Duration,
    /// The newest state received, and its tick.
    latest: PlantReading<N>,
    latest_seq: Option<u64>,
    fault: Option<PlantFault>,
    /// Allocations inside its sends ([`Plant::transport_allocations`]).
    allocations: u64,
    /// The last torque sent: its tick and when (ns, CLOCK_MONOTONIC).
    sent: Option<(u64, u64)>,
    /// Real time: torque `k` sent → state `k + 1` published by the plant (ns),
    /// the seam's round trip (made before the first tick; recording a value
    /// in its range does not allocate).
    round_trip_ns: hdrhistogram::Histogram<u64>,
}

impl ExternalPlant {
    /// Opens `role`'s plant services. The plant may start before or after.
    pub fn open(
        ipc: &Ipc,
        role: Role,
        sc: &Scenario,
        wait: Duration,
        lockstep: bool,
    ) -> Result<Self, RuntimeError> {
        let (torque, state, wake, ready) = services::plant(role);
        let initial = sc.side_spec(role).initial;
        Ok(Self {
            lockstep,
            epoch_ns: 0,
            torque: ipc.publisher(torque)?,
            state: ipc.subscriber(state)?,
            wake: ipc.notifier(wake)?,
            ready: EventWaiter::new(ipc.listener(ready)?),
            period_ns: sc.timing.period_ns(),
            wait,
            latest: PlantReading {
                q: initial.q,
                qd: initial.qd,
                qdd: Joints::<N>::zeros(),
                f_ext: Joints::<N>::zeros(),
            },
            latest_seq: None,
            fault: None,
            allocations: 0,
            sent: None,
            round_trip_ns: latency_histogram()?,
        })
    }

    /// Takes every state the plant has published, keeping the newest. What
    /// iceoryx2 allocates in it (connecting to a plant that was restarted) is
    /// the transport's ([`Plant::transport_allocations`]).
    #[inline]
    fn drain(&mut self) {
        let before = thread_allocations();
        self.take_states();
        self.allocations += thread_allocations() - before;
    }

    #[inline]
    fn take_states(&mut self) {
        while let Ok(Some(s)) = self.state.receive() {
            let s = *s.payload();
            if let Some((k, at_ns)) = self.sent
                && s.seq == k + 1
                && !self.lockstep
            {
                let _ = self.round_trip_ns.record(s.publish_ns.saturating_sub(at_ns).max(1));
            }
            if self.latest_seq.is_none_or(|seq| s.seq >= seq) {
                self.latest = PlantReading {
                    q: Joints::<N>::from(s.q),
                    qd: Joints::<N>::from(s.qd),
                    qdd: Joints::<N>::from(s.qdd),
                    f_ext: Joints::<N>::from(s.f_ext),
                };
                self.latest_seq = Some(s.seq);
            }
        }
    }
}

impl Plant<N> for ExternalPlant {
    /// Waits (virtual clock) for the state at `t_k`, at most `wait_ms`; a
    /// plant that stays silent leaves [`Plant::fault`] set and the newest state
    /// it gave. In real time: the newest state there, without waiting
    /// ([`Plant::behind`] says how old).
    #[inline]
    fn read(&mut self, k: u64) -> PlantReading<N> {
        if !self.lockstep {
            self.drain();
            return self.latest;
        }
        let deadline = monotonic_ns().saturating_add(self.wait.as_nanos() as u64);
        loop {
            self.drain();
            if self.latest_seq.is_some_and(|seq| seq >= k) {
                return self.latest;
            }
            let now = monotonic_ns();
            if now >= deadline {
                self.fault.get_or_insert(PlantFault { k, waited_ms: self.wait.as_secs_f64() * 1e3 });
                return self.latest;
            }
            // A short slice: a notification lost to a race costs a millisecond.
            self.ready.wait_for(Duration::from_nanos((deadline - now).min(1_000_000)));
        }
    }

    fn apply(&mut self, k: u64, tau: &Joints<N>) {
        let msg = PlantTorque {
            seq: k,
            tick_mono_ns: self.epoch_ns + k * self.period_ns,
            period_ns: self.period_ns,
            tau: (*tau).into(),
        };
        // A failed send is the plant's silence at the next read.
        let before = thread_allocations();
        self.sent = Some((k, monotonic_ns()));
        let _ = self.torque.send_copy(msg);
        let _ = self.wake.notify();
        self.allocations += thread_allocations() - before;
    }

    fn latest(&self) -> PlantReading<N> {
        self.latest
    }

    /// An outside arm cannot be moved by the side: the side's view takes
    /// `state` (a non-finite reading replaced by the last finite one), with
    /// the plant's outside torque where it is finite.
    fn place(&mut self, _k: u64, state: ArmState<N>, qdd: Joints<N>) -> PlantReading<N> {
        let f = self.latest.f_ext;
        let f_ext = if f.iter().all(|x| x.is_finite()) { f } else { Joints::<N>::zeros() };
        PlantReading { q: state.q, qd: state.qd, qdd, f_ext }
    }

    fn fault(&self) -> Option<PlantFault> {
        self.fault
    }

    /// Ticks between `t_k` and the newest state's (none yet: the initial
    /// state, tick 0's).
    #[inline]
    fn behind(&self, k: u64) -> u64 {
        k.saturating_sub(self.latest_seq.unwrap_or(0))
    }

    fn transport_allocations(&self) -> u64 {
        self.allocations
    }

    /// Real time: the round trip torque sent → state published, µs.
    fn report(&self) -> Option<String> {
        let h = &self.round_trip_ns;
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
        (!h.is_empty()).then(|| {
            format!(
                "plant round trip, torque sent -> state published (µs): p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} over {} ticks",
                us(0.5),
                us(0.99),
                us(0.999),
                h.max() as f64 / 1e3,
                h.len()
            )
        })
    }
}

/// Drills of an outside plant (`teleop plant --stall-at-s/--stall-s/--nan-at-s`,
/// issue 27): what a real arm's driver does wrong, on purpose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantDrills {
    /// Before answering this tick's torque, stop answering for `stall`.
    pub stall_at_tick: Option<u64>,
    /// How long the stall lasts.
    pub stall: Duration,
    /// Answer this tick's torque with a non-finite state (`q` NaN).
    pub nan_at_tick: Option<u64>,
}

/// What [`serve`] did.
#[derive(Debug, Clone)]
pub struct Served {
    /// Ticks the plant moved through.
    pub ticks: u64,
    /// Of those, ticks whose torque never came (real time: lost while the
    /// plant was not reading), held with the previous torque (ZOH).
    pub held_without_torque: u64,
    /// The side announced STOPPED (it ended before its last tick): the plant
    /// ended with it instead of waiting `idle` for torques that cannot come.
    pub side_stopped: bool,
    /// Real time: from tick `k`'s instant (`tick_mono_ns`) to the state of
    /// `k + 1` published, ns: what a side's next tick waits on (empty in
    /// virtual time, whose epoch is 0).
    pub answer_ns: hdrhistogram::Histogram<u64>,
}

/// How [`serve`] serves its side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Serving {
    /// Once the run has begun, a plant without a torque this long gives up
    /// (the side is gone).
    pub idle: Duration,
    /// What it does wrong on purpose.
    pub drills: PlantDrills,
    /// Launched by Teleop (`[<side>.plant] launch`, MODEL §7a): a part of the
    /// run, it reports READY, then DONE or STOPPED, on the status service.
    pub launched: bool,
    /// A restart under `on_fault = "hold"`: the plant rejoins the run going
    /// on with the arm where its side last saw it ([`side_last_seen`]).
    pub rejoin: Option<(u64, ArmState<N>)>,
    /// Real time: from this long before the next tick's instant the plant
    /// polls for its torque instead of sleeping on the wake event (0: it
    /// sleeps), up to half a period past it: its wake-up latency leaves the
    /// round trip, for this much CPU a tick.
    pub spin: Duration,
}

/// Where `role`'s side last saw its arm: the tick and `q, q'` of the newest
/// sample it publishes to the channel (a restarted plant's arm did not
/// vanish with the process that died: the side's view is its last state).
/// Waits at most `wait` for one.
pub fn side_last_seen(ipc: &Ipc, role: Role, wait: Duration) -> Result<(u64, ArmState<N>), RuntimeError> {
    let leaf = match role {
        Role::Master => services::MASTER_TO_CHANNEL,
        Role::Slave => services::SLAVE_TO_CHANNEL,
    };
    let samples = ipc.subscriber::<crate::wire::WireSample>(leaf)?;
    let deadline = monotonic_ns().saturating_add(wait.as_nanos() as u64);
    loop {
        let mut newest = None;
        while let Ok(Some(w)) = samples.receive() {
            newest = Some(*w.payload());
        }
        if let Some(w) = newest {
            let state = ArmState { q: Joints::<N>::from(w.q), qd: Joints::<N>::from(w.qd) };
            return Ok((w.seq, state));
        }
        if monotonic_ns() >= deadline {
            return Err(RuntimeError::Refused(format!(
                "{leaf}: no sample from the {} within {:.1} s: a restarted plant cannot tell where its arm is",
                role.name(),
                wait.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Serves `role`'s plant services with `plant` until it has held the run's
/// `ticks` torques (or a stop, or `serving.idle` without a torque once the
/// side has begun): the mirror plant of `teleop plant`, the built-in arm as an
/// outside process. It publishes its initial state at once (the side may
/// start before or after it), then answers each tick's torque with the next
/// state. A torque that skips ticks (real time: the ones between were lost
/// while the plant was not reading) moves the arm through them with the
/// previous torque, as a drive holds its last command; a torque for a tick
/// already passed is refused (two sides driving one plant). A plant that
/// rejoins (`serving.rejoin`) publishes no initial state: at the first torque
/// it places the arm where the side last saw it, at that torque's tick.
pub fn serve<P: Plant<N>>(
    ipc: &Ipc,
    role: Role,
    (ticks, mut plant): (u64, P),
    serving: Serving,
    stop: &crate::signals::StopFlag,
) -> Result<Served, RuntimeError> {
    let Serving { idle, drills, launched, mut rejoin, spin } = serving;
    let (torque, state, wake, ready) = services::plant(role);
    let torques = ipc.subscriber::<PlantTorque>(torque)?;
    let states = ipc.publisher::<PlantState>(state)?;
    let notifier = ipc.notifier(ready)?;
    let waiter = EventWaiter::new(ipc.listener(wake)?);
    let status = StatusPorts::open(ipc, role, launched)?;
    let send = |k: u64, r: PlantReading<N>| -> Result<(), RuntimeError> {
        let q = if drills.nan_at_tick == Some(k) { [f64::NAN; N] } else { r.q.into() };
        let (qd, qdd, f_ext) = (r.qd.into(), r.qdd.into(), r.f_ext.into());
        let msg = PlantState { seq: k, publish_ns: monotonic_ns(), q, qd, qdd, f_ext };
        states.send_copy(msg).map_err(|e| RuntimeError::ipc(format!("publishing {state}"), e))?;
        let _ = notifier.notify();
        Ok(())
    };
    if rejoin.is_none() {
        send(0, plant.read(0))?;
    }
    status.announce(Status::READY);
    let (mut k, mut held_without_torque) = (0u64, 0u64);
    let (mut answer_ns, mut tau_prev) = (latency_histogram()?, Joints::<N>::zeros());
    let (mut last_torque_ns, mut side_stopped) = (monotonic_ns(), false);
    // Real time: the next torque's tick instant, and the period.
    let mut next_tick: Option<(u64, u64)> = None;
    while k < ticks && !stop.is_set() && !side_stopped {
        let mut got = false;
        while let Ok(Some(t)) = torques.receive() {
            let t = *t.payload();
            if let Some((_, arm)) = rejoin.take() {
                k = t.seq.min(ticks);
                plant.place(k, arm, Joints::<N>::zeros());
            }
            if t.seq < k {
                return Err(RuntimeError::Refused(format!(
                    "{torque}: a torque for tick {} while the plant is at tick {k}: allowed: one torque a tick, in order (is another side of this instance driving it?)",
                    t.seq
                )));
            }
            if drills.stall_at_tick.is_some_and(|at| (k..=t.seq).contains(&at)) {
                std::thread::sleep(drills.stall);
            }
            held_without_torque += hold_through(&mut plant, &mut k, t.seq.min(ticks), &tau_prev);
            tau_prev = Joints::<N>::from(t.tau);
            plant.apply(k, &tau_prev);
            k += 1;
            send(k, plant.read(k))?;
            // A real-time epoch is CLOCK_MONOTONIC's, never 0.
            if t.tick_mono_ns > t.seq.saturating_mul(t.period_ns) {
                let _ = answer_ns.record(monotonic_ns().saturating_sub(t.tick_mono_ns).max(1));
                next_tick = Some((t.tick_mono_ns + t.period_ns, t.period_ns));
            }
            got = true;
        }
        let now = monotonic_ns();
        if got {
            last_torque_ns = now;
        } else if (k > 0 || rejoin.is_some()) && now.saturating_sub(last_torque_ns) > idle.as_nanos() as u64 {
            status.announce(Status::STOPPED);
            return Err(RuntimeError::Refused(format!(
                "{torque}: no torque for {:.1} s at tick {k} of {ticks}: the side is gone",
                idle.as_secs_f64()
            )));
        }
        // A side that stopped early sends no more torques.
        side_stopped |= status.side_stopped();
        // A side that subscribes late gets the state in the history.
        let _ = states.update_connections();
        wait_for_torque(&waiter, next_tick, spin.as_nanos() as u64);
    }
    status.announce(if k >= ticks { Status::DONE } else { Status::STOPPED });
    Ok(Served { ticks: k, held_without_torque, side_stopped, answer_ns })
}

/// Waits for the next torque: on the wake event (at most 2 ms), or, within
/// `spin_ns` of the next tick's instant `next_tick.0` (and up to half a
/// period `next_tick.1` past it), not at all: the caller polls.
#[inline]
fn wait_for_torque(waiter: &EventWaiter, next_tick: Option<(u64, u64)>, spin_ns: u64) {
    const LONGEST_NS: u64 = 2_000_000;
    let now = monotonic_ns();
    let wait_ns = match next_tick.filter(|_| spin_ns > 0) {
        Some((at, period)) if now + spin_ns >= at => {
            if now < at + period / 2 {
                std::hint::spin_loop();
                return;
            }
            LONGEST_NS
        }
        Some((at, _)) => (at - spin_ns - now).min(LONGEST_NS),
        None => LONGEST_NS,
    };
    waiter.wait_for(Duration::from_nanos(wait_ns));
}

/// A plant's view of the status service: its side's STOPPED, and (launched
/// by Teleop) its own READY, DONE or STOPPED.
struct StatusPorts {
    statuses: Subscriber<ipc::Service, Status, ()>,
    own: Option<Publisher<ipc::Service, Status, ()>>,
    role: Role,
}

impl StatusPorts {
    fn open(ipc: &Ipc, role: Role, launched: bool) -> Result<Self, RuntimeError> {
        let own = if launched { Some(ipc.publisher::<Status>(services::STATUS)?) } else { None };
        Ok(Self { statuses: ipc.subscriber::<Status>(services::STATUS)?, own, role })
    }

    /// Says `state` as the launched plant of its role's side (nothing for a
    /// plant the user started: it is no part of the run).
    fn announce(&self, state: u32) {
        if let Some(p) = &self.own {
            let pid = u64::from(std::process::id());
            let _ = p.send_copy(Status { process: plant_code(self.role), state, pid });
        }
    }

    /// The side announced STOPPED since last asked.
    fn side_stopped(&self) -> bool {
        let side = process_code(Process::from(self.role));
        let mut stopped = false;
        while let Ok(Some(st)) = self.statuses.receive() {
            stopped |= st.payload().process == side && st.payload().state == Status::STOPPED;
        }
        stopped
    }
}

/// Moves `plant` from tick `*k` up to `until` with `tau` held (torques that
/// never came: a drive holds its last command); returns how many ticks.
fn hold_through<P: Plant<N>>(plant: &mut P, k: &mut u64, until: u64, tau: &Joints<N>) -> u64 {
    let from = *k;
    while *k < until {
        plant.read(*k);
        plant.apply(*k, tau);
        *k += 1;
    }
    *k - from
}

/// A latency histogram, ns from 1 ns to 60 s at 3 significant digits: made
/// once, before a loop; recording a value in range does not allocate.
fn latency_histogram() -> Result<hdrhistogram::Histogram<u64>, RuntimeError> {
    hdrhistogram::Histogram::new_with_bounds(1, 60_000_000_000, 3)
        .map_err(|e| RuntimeError::Refused(format!("histogram: {e}")))
}
