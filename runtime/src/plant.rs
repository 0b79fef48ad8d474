//! The plant a side process drives (issue 27, MODEL §7 steps 1 and 5): the
//! built-in model arm, or an outside plant over iceoryx2 (docs/WIRE.md's
//! `<role>_plant_*` services).
//!
//! An outside plant takes tick `k`'s torque ([`PlantTorque`]) and answers with
//! its state at `t_{k+1}` ([`PlantState`]); its initial state (`seq` 0) waits
//! in the state service's history. In virtual time the side waits for each
//! state (a lockstep run is as deterministic as the built-in plant's); a plant
//! silent for `wait_ms` fails the run naming the tick.

use std::time::Duration;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc;
use teleop_common::control::Role;
use teleop_common::forces::ExternalTorque;
use teleop_common::plant::{ArmState, Joints, ModelPlant, Plant, PlantFault, PlantReading, TwoLinkArm};
use teleop_common::scenario::{PlantSpec, Scenario};
use teleop_common::vocab::ClockMode;

use crate::RuntimeError;
use crate::clock::monotonic_ns;
use crate::ipc::Ipc;
use crate::wake::EventWaiter;
use crate::wire::{N, PlantState, PlantTorque, services};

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
        if let Some(refusal) = refusal(sc, clock) {
            return Err(RuntimeError::Refused(refusal));
        }
        Ok(match me.plant {
            PlantSpec::BuiltIn => {
                Self::BuiltIn(ModelPlant::new(TwoLinkArm::new(me.arm), load, sc.timing, me.initial))
            }
            PlantSpec::External { wait_ms } => {
                let wait = Duration::from_secs_f64(wait_ms / 1e3);
                Self::External(Box::new(ExternalPlant::open(ipc, role, sc, wait)?))
            }
        })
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
}

/// Why a run of `sc` on `clock` cannot drive its plants (`None`: it can): the
/// real-time clock does not drive an outside plant yet.
pub fn refusal(sc: &Scenario, clock: ClockMode) -> Option<String> {
    let external = [Role::Master, Role::Slave]
        .into_iter()
        .find(|r| matches!(sc.side_spec(*r).plant, PlantSpec::External { .. }));
    match (external, clock) {
        (Some(role), ClockMode::Realtime) => Some(format!(
            "{}.plant.kind = \"external\" with --clock realtime: allowed: an outside plant under --clock virtual (lockstep); the real-time clock drives only the built-in plant so far (issue 27)",
            role.name()
        )),
        _ => None,
    }
}

/// The longest a side of `sc` may wait for its outside plant's state (zero
/// with none): how long the virtual clock may stand still on a plant.
pub fn longest_wait(sc: &Scenario) -> Duration {
    [Role::Master, Role::Slave]
        .into_iter()
        .filter_map(|r| match sc.side_spec(r).plant {
            PlantSpec::External { wait_ms } => Some(Duration::from_secs_f64(wait_ms / 1e3)),
            PlantSpec::BuiltIn => None,
        })
        .max()
        .unwrap_or(Duration::ZERO)
}

/// A side's end of an outside plant (virtual clock: lockstep).
#[derive(Debug)]
pub struct ExternalPlant {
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
}

impl ExternalPlant {
    /// Opens `role`'s plant services. The plant may start before or after.
    pub fn open(ipc: &Ipc, role: Role, sc: &Scenario, wait: Duration) -> Result<Self, RuntimeError> {
        let (torque, state, wake, ready) = services::plant(role);
        let initial = sc.side_spec(role).initial;
        Ok(Self {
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
        })
    }

    /// Takes every state the plant has published, keeping the newest.
    #[inline]
    fn drain(&mut self) {
        while let Ok(Some(s)) = self.state.receive() {
            let s = *s.payload();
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
    /// it gave.
    fn read(&mut self, k: u64) -> PlantReading<N> {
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
            tick_mono_ns: k * self.period_ns,
            period_ns: self.period_ns,
            tau: (*tau).into(),
        };
        // A failed send is the plant's silence at the next read.
        let _ = self.torque.send_copy(msg);
        let _ = self.wake.notify();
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
}

/// Serves `role`'s plant services with `plant` until it has held the run's
/// `ticks` torques (or a stop, or `idle` without a torque once the side has
/// begun): the mirror plant of `teleop plant`, the built-in arm as an outside
/// process. It publishes its initial state at once (the side may start before
/// or after it), then answers each tick's torque with the next state. Returns
/// the ticks it held.
pub fn serve<P: Plant<N>>(
    ipc: &Ipc,
    role: Role,
    ticks: u64,
    mut plant: P,
    idle: Duration,
    stop: &crate::signals::StopFlag,
) -> Result<u64, RuntimeError> {
    let (torque, state, wake, ready) = services::plant(role);
    let torques = ipc.subscriber::<PlantTorque>(torque)?;
    let states = ipc.publisher::<PlantState>(state)?;
    let notifier = ipc.notifier(ready)?;
    let waiter = EventWaiter::new(ipc.listener(wake)?);
    let send = |k: u64, r: PlantReading<N>| -> Result<(), RuntimeError> {
        let msg = PlantState {
            seq: k,
            publish_ns: monotonic_ns(),
            q: r.q.into(),
            qd: r.qd.into(),
            qdd: r.qdd.into(),
            f_ext: r.f_ext.into(),
        };
        states.send_copy(msg).map_err(|e| RuntimeError::ipc(format!("publishing {state}"), e))?;
        let _ = notifier.notify();
        Ok(())
    };
    send(0, plant.read(0))?;
    let mut k = 0u64;
    let mut last_torque_ns = monotonic_ns();
    while k < ticks && !stop.is_set() {
        let mut got = false;
        while let Ok(Some(t)) = torques.receive() {
            let t = *t.payload();
            if t.seq != k {
                return Err(RuntimeError::Refused(format!(
                    "{torque}: a torque for tick {} while the plant is at tick {k}: allowed: one torque a tick, in order (is another side of this instance driving it?)",
                    t.seq
                )));
            }
            plant.apply(k, &Joints::<N>::from(t.tau));
            k += 1;
            send(k, plant.read(k))?;
            got = true;
        }
        let now = monotonic_ns();
        if got {
            last_torque_ns = now;
        } else if k > 0 && now.saturating_sub(last_torque_ns) > idle.as_nanos() as u64 {
            return Err(RuntimeError::Refused(format!(
                "{torque}: no torque for {:.1} s at tick {k} of {ticks}: the side is gone",
                idle.as_secs_f64()
            )));
        }
        // A side that subscribes late gets the state in the history.
        let _ = states.update_connections();
        waiter.wait_for(Duration::from_millis(2));
    }
    Ok(k)
}
