//! One tick of one side (MODEL §7), the single function that `teleop sim` and the
//! master and slave processes all run.
//!
//! The order is MODEL §7's: read the local state (with `q''` from the end of the
//! previous tick), take the freshest remote sample (or MODEL §2's initial history
//! before one arrives), compute the torque, publish, integrate the plant over the
//! tick with the torque held, then update the adaptive laws. Waiting for the next
//! tick is the caller's business (virtual time in the simulator, an absolute
//! deadline in the runtime).

use nalgebra::SMatrix;

use crate::control::{ControlInput, Controller, RULES, RemoteState, Role};
use crate::plant::{Arm, ArmState, Joints, Plant, PlantReading};
use crate::safety::{
    EventKind, Events, LossCause, Mode, Quantity, SafeState, SafetyEvent, SafetyLimits, SideState, SideWatch,
    WatchVerdict, rate_limited,
};

/// The state sample a side publishes every tick (MODEL §7 step 4): fixed-size and
/// `#[repr(C)]` so that it can cross shared memory as it is.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const N: usize> {
    /// Sequence number: the sender's tick index `k`, its stamp (`t_k = k dt`).
    pub seq: u64,
    /// `q` (rad).
    pub q: [f64; N],
    /// `q'` (rad/s).
    pub qd: [f64; N],
    /// `q''` (rad/s²).
    pub qdd: [f64; N],
    /// `tau_k` (N m).
    pub tau: [f64; N],
    /// The sender's state (MODEL §7a).
    pub state: SideState,
}

impl<const N: usize> Sample<N> {
    /// True if every number in it is finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        [&self.q, &self.qd, &self.qdd, &self.tau].iter().all(|v| v.iter().all(|x| x.is_finite()))
    }

    /// The sample as the receiver's controller sees it.
    #[inline]
    pub fn remote_state(&self) -> RemoteState<N> {
        RemoteState {
            q: Joints::<N>::from(self.q),
            qd: Joints::<N>::from(self.qd),
            qdd: Joints::<N>::from(self.qdd),
            tau: Joints::<N>::from(self.tau),
        }
    }
}

/// Everything recorded about one tick of one side (a row of `master.csv`/`slave.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord<const N: usize> {
    /// Tick index `k`.
    pub k: u64,
    /// `t_k` (s).
    pub t_s: f64,
    /// `q` (rad).
    pub q: Joints<N>,
    /// `q'` (rad/s).
    pub qd: Joints<N>,
    /// `q''` (rad/s²).
    pub qdd: Joints<N>,
    /// `tau_k` (N m).
    pub tau: Joints<N>,
    /// `e = remote - local` (rad).
    pub e: Joints<N>,
    /// `e'` (rad/s).
    pub ed: Joints<N>,
    /// The sliding variable (NaN for the baselines).
    pub s: Joints<N>,
    /// `w_hat` used at this tick (N m; NaN for the baselines).
    pub w_hat: f64,
    /// `theta` used at this tick (NaN for the baselines).
    pub theta: SMatrix<f64, RULES, N>,
    /// What the side did this tick (MODEL §7a).
    pub mode: Mode,
    /// The safety events of this tick.
    pub events: Events,
    /// The outside world's torque on the arm at `t_k` (N m): the operator's
    /// push on the master, the environment's on the slave (a wall contact).
    pub f_ext: Joints<N>,
    /// The age of the remote sample this tick used, `t_k − t_seq` (ms): the
    /// achieved delay (`t_k` while MODEL §2's history, the state at t = 0,
    /// stands in).
    pub remote_age_ms: f64,
    /// True for a tick the side did not run (its loop was late): the plant was
    /// integrated with the held torque; the controller's values are the last
    /// computed tick's.
    pub held: bool,
    /// Ticks the plant's state used was older than `t_k` ([`Plant::behind`]).
    pub plant_behind_ticks: u64,
}

/// The state of a tick the side held (did not run), for its record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldTick<const N: usize> {
    /// Tick index `k`.
    pub k: u64,
    /// `q` at `t_k` (rad).
    pub q: Joints<N>,
    /// `q'` (rad/s).
    pub qd: Joints<N>,
    /// `q''` (rad/s²).
    pub qdd: Joints<N>,
    /// The held torque (N m).
    pub tau: Joints<N>,
    /// The outside torque at `t_k` (N m).
    pub f_ext: Joints<N>,
    /// The side's mode.
    pub mode: Mode,
}

/// The freshest remote sample as a tick receives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Remote<'a, const N: usize> {
    /// The sample.
    pub sample: &'a Sample<N>,
    /// When it was due (ns in the receiver's timebase, tick `k` at `k · period`):
    /// its send time plus the delay the channel gave it.
    pub due_ns: u64,
}

/// What one tick produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput<const N: usize> {
    /// The sample to publish.
    pub sample: Sample<N>,
    /// The record to log.
    pub record: TickRecord<N>,
}

/// The rate and integration settings shared by both sides (MODEL §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Tick rate `r` (Hz). Default 1000.
    pub rate_hz: f64,
    /// RK4 sub-steps per tick. Default 10.
    pub substeps: u32,
}

impl Timing {
    /// `dt = 1/r` (s).
    #[inline]
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The tick period rounded to whole nanoseconds, the runtime's deadline step.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// `t_k = k dt = k / r` (s), computed from the index so that it never drifts
    /// (division by `r` makes `t_k` exact where `k / r` is representable).
    #[inline]
    pub fn tick_time_s(&self, k: u64) -> f64 {
        k as f64 / self.rate_hz
    }
}

/// One side (master or slave): the controller's model of its arm `A` (for
/// `g(q)` and Theorem 2), its controller, the plant `P` it drives (the built-in
/// [`ModelPlant`](crate::plant::ModelPlant) of a model arm and its outside
/// load, or an outside one), safe state `R` (what the role does when it must
/// not track, MODEL §7a) and state.
#[derive(Debug, Clone)]
pub struct Side<A, P, R, const N: usize> {
    role: Role,
    arm: A,
    controller: Controller<N>,
    plant: P,
    safe: R,
    timing: Timing,
    period_ns: u64,
    /// The plant's state at the start of the tick running (or last run).
    state: ArmState<N>,
    /// `q''` at the end of the previous tick with the previous torque (0 at `k = 0`).
    qdd: Joints<N>,
    /// `F_ext(t_k)` as the plant reported it (N m).
    f_ext: Joints<N>,
    /// MODEL §2's constant history: the remote arm's initial state, zero rates.
    remote_history: RemoteState<N>,
    /// The torque of the last tick, held by [`Side::hold`].
    tau_prev: Joints<N>,
    /// `[safety]` in tick units.
    limits: SafetyLimits,
    /// The link's and the plant's watchdogs.
    watch: SideWatch,
    mode: Mode,
    /// Where the side was when it entered its safe state.
    hold_q: Joints<N>,
    /// The tick it entered it.
    safe_since_k: u64,
    /// The last finite state (a non-finite one is replaced by it, at rest).
    last_finite: ArmState<N>,
    /// True while some joint's torque is at the limit.
    torque_limited: bool,
    /// Events of held ticks, reported with the next tick.
    pending: Events,
    k: u64,
}

impl<A: Arm<N>, P: Plant<N>, R: SafeState<N>, const N: usize> Side<A, P, R, N> {
    /// A side at tick 0, its plant where it starts. `remote_initial` is the
    /// other arm's configured initial position, which this side sees until the
    /// first remote sample arrives. It has no limits and no watchdog until
    /// [`Side::with_safety`].
    pub fn new(
        role: Role,
        arm: A,
        controller: Controller<N>,
        plant: P,
        safe: R,
        timing: Timing,
        remote_initial_q: Joints<N>,
    ) -> Self {
        let limits = SafetyLimits::NONE;
        let PlantReading { q, qd, qdd, f_ext } = plant.latest();
        let initial = ArmState { q, qd };
        Self {
            role,
            arm,
            controller,
            plant,
            safe,
            timing,
            period_ns: timing.period_ns(),
            state: initial,
            qdd,
            f_ext,
            remote_history: RemoteState {
                q: remote_initial_q,
                qd: Joints::<N>::zeros(),
                qdd: Joints::<N>::zeros(),
                tau: Joints::<N>::zeros(),
            },
            tau_prev: Joints::<N>::zeros(),
            limits,
            watch: SideWatch::new(&limits, 0),
            mode: Mode::Tracking,
            hold_q: initial.q,
            safe_since_k: 0,
            last_finite: initial,
            torque_limited: false,
            pending: Events::default(),
            k: 0,
        }
    }

    /// The same side with `[safety]`'s limits and a watchdog whose first remote
    /// sample is due by `first_due_ns` (the initial delay, ns after tick 0).
    pub fn with_safety(mut self, limits: SafetyLimits, first_due_ns: u64) -> Self {
        self.limits = limits;
        self.watch = SideWatch::new(&limits, first_due_ns);
        self
    }

    /// Master or slave.
    pub fn role(&self) -> Role {
        self.role
    }

    /// The controller's model of the arm.
    pub fn arm(&self) -> &A {
        &self.arm
    }

    /// The plant it drives.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The plant it drives, to start (an outside one learns the run's epoch).
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// The controller in its current adaptive state.
    pub fn controller(&self) -> &Controller<N> {
        &self.controller
    }

    /// The current mechanical state (at `t_k` of the next tick to run): the
    /// plant's latest.
    pub fn state(&self) -> ArmState<N> {
        let PlantReading { q, qd, .. } = self.plant.latest();
        ArmState { q, qd }
    }

    /// The index of the next tick to run.
    pub fn next_tick(&self) -> u64 {
        self.k
    }

    /// The timing settings.
    pub fn timing(&self) -> &Timing {
        &self.timing
    }

    /// The limits in force.
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// What the side does now.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// MODEL §2's initial history of the remote side.
    pub fn remote_history(&self) -> &RemoteState<N> {
        &self.remote_history
    }

    /// Drills: makes the state non-finite, as a diverging plant or a corrupted
    /// sensor would; the next tick's guard must catch it.
    pub fn inject_non_finite(&mut self) {
        let PlantReading { mut q, qd, qdd, .. } = self.plant.latest();
        q[0] = f64::NAN;
        self.plant.place(self.k, ArmState { q, qd }, qdd);
    }

    /// A restarted process: the side rejoins at tick `k` with the arm where its
    /// last published sample left it (the physical arm did not vanish with the
    /// process), in its safe state until fresh samples stand for
    /// `resume_after_ms`.
    pub fn rejoin(&mut self, k: u64, last: &Sample<N>, count: u32) {
        self.k = k;
        self.state = ArmState { q: Joints::<N>::from(last.q), qd: Joints::<N>::from(last.qd) };
        self.qdd = Joints::<N>::from(last.qdd);
        self.plant.place(k, self.state, self.qdd);
        self.tau_prev = Joints::<N>::from(last.tau);
        self.last_finite = self.state;
        self.enter_safe(k);
        self.pending.push(SafetyEvent { k, kind: EventKind::Restarted { count } });
        self.pending.push(SafetyEvent {
            k,
            kind: EventKind::LinkLost { cause: LossCause::Restarted, latency_ns: 0 },
        });
    }

    #[cold]
    #[inline(never)]
    fn enter_safe(&mut self, k: u64) {
        if self.mode != Mode::Faulted {
            self.mode = Mode::LinkLost;
        }
        self.hold_q = self.state.q;
        self.safe_since_k = k;
        self.watch.force_lost();
    }

    #[cold]
    #[inline(never)]
    fn fault(&mut self, k: u64, quantity: Quantity, events: &mut Events) {
        if self.mode == Mode::Faulted {
            return;
        }
        events.push(SafetyEvent { k, kind: EventKind::NonFinite { quantity } });
        events.push(SafetyEvent { k, kind: EventKind::Faulted });
        if !self.mode.is_safe() {
            self.hold_q = self.last_finite.q;
            self.safe_since_k = k;
        }
        self.mode = Mode::Faulted;
    }

    /// The role's safe torque at the current state, clamped and rate-limited
    /// from the last torque.
    #[inline(never)]
    fn safe_torque(&self, gravity: &Joints<N>) -> Joints<N> {
        let limit = self.limits.max_torque_nm;
        let target = self.safe.safe_torque(&self.hold_q, &self.state.q, &self.state.qd, gravity);
        let target = if target.iter().all(|t| t.is_finite()) { target } else { Joints::<N>::zeros() };
        rate_limited(&self.tau_prev, &target.map(|t| t.clamp(-limit, limit)), self.limits.max_torque_step_nm)
    }

    /// MODEL §7a before the control law: the guards on the side's own state and
    /// on the remote sample (a non-finite one faults the side and is not used),
    /// then the watch of the link and the plant. Returns the sample to use.
    #[inline]
    fn guard_and_watch<'a>(
        &mut self,
        k: u64,
        remote: Option<Remote<'a, N>>,
        plant_behind_ticks: u64,
        events: &mut Events,
    ) -> Option<Remote<'a, N>> {
        // Guards: nothing non-finite is applied or published.
        let finite = |v: &Joints<N>| v.iter().all(|x| x.is_finite());
        if !(finite(&self.state.q) && finite(&self.state.qd) && finite(&self.qdd)) {
            self.fault(k, Quantity::State, events);
            self.state = ArmState { q: self.last_finite.q, qd: Joints::<N>::zeros() };
            self.qdd = Joints::<N>::zeros();
            self.f_ext = self.plant.place(k, self.state, self.qdd).f_ext;
        }
        let remote = match remote {
            Some(r) if !r.sample.is_finite() => {
                self.fault(k, Quantity::RemoteSample, events);
                None
            }
            r => r,
        };
        if self.mode != Mode::Faulted {
            let peer = remote.map_or(SideState::Tracking, |r| r.sample.state);
            let (now, link) = ((k * self.period_ns, self.period_ns), (remote.map(|r| r.due_ns), peer));
            match self.watch.observe(k, now, link, plant_behind_ticks, events) {
                // Already safe (the link lost before the plant): it stays where it was.
                WatchVerdict::Lost if !self.mode.is_safe() => self.enter_safe(k),
                WatchVerdict::Back if self.mode == Mode::LinkLost => {
                    self.mode = Mode::Resuming;
                    let safe_for_ns = (k - self.safe_since_k) * self.period_ns;
                    events.push(SafetyEvent { k, kind: EventKind::Resumed { safe_for_ns } });
                }
                _ => {}
            }
        }
        remote
    }

    /// MODEL §7a after the control law: the torque the side applies. The
    /// demand clamped to `±max_torque_nm`; while resuming, rate-limited
    /// towards it; in the safe state, the role's safe torque, rate-limited. A
    /// non-finite torque faults the side.
    #[inline]
    fn limit_torque(
        &mut self,
        k: u64,
        demanded: &Joints<N>,
        gravity: &Joints<N>,
        events: &mut Events,
    ) -> Joints<N> {
        let finite = |v: &Joints<N>| v.iter().all(|x| x.is_finite());
        let limit = self.limits.max_torque_nm;
        let target = demanded.map(|t| t.clamp(-limit, limit));
        let mut tau = match self.mode {
            Mode::Tracking => target,
            Mode::Resuming => rate_limited(&self.tau_prev, &target, self.limits.max_torque_step_nm),
            Mode::LinkLost | Mode::Faulted => self.safe_torque(gravity),
        };
        if !finite(&tau) {
            self.fault(k, Quantity::Torque, events);
            tau = self.safe_torque(gravity);
        }
        if self.mode == Mode::Resuming && tau == target {
            self.mode = Mode::Tracking;
        }
        let limited = self.mode != Mode::Faulted && demanded.iter().any(|d| d.abs() > limit);
        if limited && !self.torque_limited {
            let (joint, demanded_nm) = demanded
                .iter()
                .enumerate()
                .find(|(_, d)| d.abs() > limit)
                .map_or((0, f64::NAN), |(j, d)| (j as u8, *d));
            events.push(SafetyEvent { k, kind: EventKind::TorqueLimited { joint, demanded_nm } });
        }
        self.torque_limited = limited;
        tau
    }

    /// Runs MODEL §7 steps 1-6 for tick `k` with the freshest delivered remote
    /// sample (`None` before the first one arrives), under MODEL §7a's guards:
    /// a non-finite state or sample faults the side, the watchdog decides
    /// between tracking and the safe state, and outside plain tracking the
    /// torque moves at most `max_torque_rate_nm_per_s`.
    #[inline]
    pub fn tick(&mut self, remote: Option<Remote<'_, N>>) -> TickOutput<N> {
        let k = self.k;
        let dt = self.timing.dt_s();
        let t = self.timing.tick_time_s(k);
        let mut events = core::mem::take(&mut self.pending);
        // Step 1: the plant's state at t_k.
        let reading = self.plant.read(k);
        let plant_behind_ticks = self.plant.behind(k);
        self.state = ArmState { q: reading.q, qd: reading.qd };
        self.qdd = reading.qdd;
        self.f_ext = reading.f_ext;

        let remote = self.guard_and_watch(k, remote, plant_behind_ticks, &mut events);
        // The achieved delay: the remote sample's age in ticks (MODEL §2's
        // history is the state at t = 0).
        let remote_age_ms = remote.map_or(t, |r| k.saturating_sub(r.sample.seq) as f64 * dt) * 1e3;
        let ArmState { q, qd } = self.state;

        // Steps 1-2.
        let gravity = self.arm.gravity(&q);
        let input = ControlInput {
            q,
            qd,
            qdd: self.qdd,
            gravity,
            remote: remote.map_or(self.remote_history, |r| r.sample.remote_state()),
        };
        // Step 3, then the limits: what is applied, published and recorded is
        // the clamped (and outside tracking, rate-limited) torque; the adaptive
        // laws use the surface, not tau.
        let mut out = self.controller.compute(&input);
        let tau = self.limit_torque(k, &out.tau, &gravity, &mut events);
        out.tau = tau;
        let (w_hat, theta) = match self.controller.adaptive_state() {
            Some((w, th)) => (w, *th),
            None => (f64::NAN, SMatrix::<f64, RULES, N>::repeat(f64::NAN)),
        };
        // Step 4.
        let sample = Sample {
            seq: k,
            q: q.into(),
            qd: qd.into(),
            qdd: self.qdd.into(),
            tau: out.tau.into(),
            state: self.mode.wire_state(),
        };
        let record = TickRecord {
            k,
            t_s: t,
            q,
            qd,
            qdd: self.qdd,
            tau: out.tau,
            e: out.e,
            ed: out.ed,
            s: out.s,
            w_hat,
            theta,
            mode: self.mode,
            events,
            f_ext: self.f_ext,
            remote_age_ms,
            held: false,
            plant_behind_ticks,
        };
        // Step 5: the plant moves over the tick with the torque held.
        self.plant.apply(k, &out.tau);
        // Step 6: the adaptive laws learn only while the side follows.
        if !self.mode.is_safe() {
            self.controller.adapt(&out, dt);
        }
        let next = self.plant.latest();
        if next.q.iter().chain(next.qd.iter()).all(|x| x.is_finite()) {
            self.last_finite = ArmState { q: next.q, qd: next.qd };
        }
        self.tau_prev = out.tau;
        self.k = k + 1;
        TickOutput { sample, record }
    }

    /// Lets `ticks` ticks pass without the controller (the side's process was
    /// late or frozen): the plant keeps integrating, the adaptive laws stand
    /// still, and nothing is published. For the first `link_timeout_ms` the
    /// drive holds the last torque (what a real actuator does when its
    /// controller misses deadlines); past it the drive falls back to the role's
    /// safe state, rate-limited, and the side reports the stall as a lost link.
    /// This is the runtime's overrun policy: a late loop skips to the next future
    /// tick instead of running a burst of catch-up control ticks.
    pub fn hold(&mut self, ticks: u64) {
        self.hold_recording(ticks, |_| {});
    }

    /// [`Side::hold`], handing `record` each held tick's state (at its start,
    /// with the torque held over it).
    pub fn hold_recording(&mut self, ticks: u64, mut record: impl FnMut(HeldTick<N>)) {
        for i in 0..ticks {
            let reading = self.plant.read(self.k);
            self.state = ArmState { q: reading.q, qd: reading.qd };
            self.qdd = reading.qdd;
            let held_ns = (i + 1).saturating_mul(self.period_ns);
            if held_ns > self.limits.link_timeout_ns && !self.mode.is_safe() {
                self.enter_safe(self.k);
                let kind = EventKind::LinkLost { cause: LossCause::OwnStall, latency_ns: held_ns };
                self.pending.push(SafetyEvent { k: self.k, kind });
            }
            let tau = if self.mode.is_safe() && held_ns > self.limits.link_timeout_ns {
                let gravity = self.arm.gravity(&self.state.q);
                self.safe_torque(&gravity)
            } else {
                self.tau_prev
            };
            record(HeldTick {
                k: self.k,
                q: reading.q,
                qd: reading.qd,
                qdd: reading.qdd,
                tau,
                f_ext: reading.f_ext,
                mode: self.mode,
            });
            self.plant.apply(self.k, &tau);
            self.k += 1;
            self.tau_prev = tau;
        }
    }
}
