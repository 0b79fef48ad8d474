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
use crate::forces::ExternalTorque;
use crate::plant::{Arm, ArmState, Joints, rk4_zoh};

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
}

impl<const N: usize> Sample<N> {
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

/// One side (master or slave): its arm, controller, external load `L` (the
/// operator on the master, the environment on the slave) and state.
#[derive(Debug, Clone)]
pub struct Side<A, L, const N: usize> {
    role: Role,
    arm: A,
    controller: Controller<N>,
    load: L,
    timing: Timing,
    state: ArmState<N>,
    /// `q''` at the end of the previous tick with the previous torque (0 at `k = 0`).
    qdd: Joints<N>,
    /// MODEL §2's constant history: the remote arm's initial state, zero rates.
    remote_history: RemoteState<N>,
    /// The torque of the last tick, held by [`Side::hold`].
    tau_prev: Joints<N>,
    /// The applied torque is clamped to `±max_torque_nm` per joint (N m).
    max_torque_nm: f64,
    k: u64,
}

impl<A: Arm<N>, L: ExternalTorque<N>, const N: usize> Side<A, L, N> {
    /// A side at tick 0. `remote_initial` is the other arm's configured initial
    /// position, which this side sees until the first remote sample arrives.
    pub fn new(
        role: Role,
        arm: A,
        controller: Controller<N>,
        load: L,
        timing: Timing,
        initial: ArmState<N>,
        remote_initial_q: Joints<N>,
    ) -> Self {
        Self {
            role,
            arm,
            controller,
            load,
            timing,
            state: initial,
            qdd: Joints::<N>::zeros(),
            remote_history: RemoteState {
                q: remote_initial_q,
                qd: Joints::<N>::zeros(),
                qdd: Joints::<N>::zeros(),
                tau: Joints::<N>::zeros(),
            },
            tau_prev: Joints::<N>::zeros(),
            max_torque_nm: f64::INFINITY,
            k: 0,
        }
    }

    /// The same side with its applied torque clamped to `±max_torque_nm` per
    /// joint (N m; `[safety] max_torque_nm`).
    pub fn with_torque_limit(mut self, max_torque_nm: f64) -> Self {
        self.max_torque_nm = max_torque_nm;
        self
    }

    /// Master or slave.
    pub fn role(&self) -> Role {
        self.role
    }

    /// The arm.
    pub fn arm(&self) -> &A {
        &self.arm
    }

    /// The controller in its current adaptive state.
    pub fn controller(&self) -> &Controller<N> {
        &self.controller
    }

    /// The current mechanical state (at `t_k` of the next tick to run).
    pub fn state(&self) -> &ArmState<N> {
        &self.state
    }

    /// The index of the next tick to run.
    pub fn next_tick(&self) -> u64 {
        self.k
    }

    /// The timing settings.
    pub fn timing(&self) -> &Timing {
        &self.timing
    }

    /// MODEL §2's initial history of the remote side.
    pub fn remote_history(&self) -> &RemoteState<N> {
        &self.remote_history
    }

    /// Runs MODEL §7 steps 1-6 for tick `k` with the freshest delivered remote
    /// sample (`None` before the first one arrives).
    #[inline]
    pub fn tick(&mut self, remote: Option<&Sample<N>>) -> TickOutput<N> {
        let k = self.k;
        let dt = self.timing.dt_s();
        let t = self.timing.tick_time_s(k);
        let ArmState { q, qd } = self.state;

        // Steps 1-2.
        let input = ControlInput {
            q,
            qd,
            qdd: self.qdd,
            gravity: self.arm.gravity(&q),
            remote: remote.map_or(self.remote_history, Sample::remote_state),
        };
        // Step 3, then the torque limit: what is applied, published and recorded
        // is the clamped torque (the adaptive laws use the surface, not tau).
        let mut out = self.controller.compute(&input);
        let limit = self.max_torque_nm;
        out.tau = out.tau.map(|t| t.clamp(-limit, limit));
        let (w_hat, theta) = match self.controller.adaptive_state() {
            Some((w, th)) => (w, *th),
            None => (f64::NAN, SMatrix::<f64, RULES, N>::repeat(f64::NAN)),
        };
        // Step 4.
        let sample = Sample { seq: k, q: q.into(), qd: qd.into(), qdd: self.qdd.into(), tau: out.tau.into() };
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
        };
        // Step 5. A torque of time only (the operator's push) is memoised per
        // stage time (RK4 repeats stage times; the memo returns the same bits).
        let load = &self.load;
        let time_only = load.time_only();
        let memo = std::cell::Cell::new((f64::NAN, Joints::<N>::zeros()));
        let external = |ts: f64, qs: &Joints<N>, qds: &Joints<N>| {
            if !time_only {
                return load.external_torque(ts, qs, qds);
            }
            let (t_memo, v_memo) = memo.get();
            if t_memo == ts {
                v_memo
            } else {
                let v = load.external_torque(ts, qs, qds);
                memo.set((ts, v));
                v
            }
        };
        let next = rk4_zoh(&self.arm, &self.state, t, dt, self.timing.substeps, &out.tau, external);
        // Step 6.
        self.controller.adapt(&out, dt);
        // Step 1 of the next tick: q'' at t_{k+1} with tau_k.
        let t_next = self.timing.tick_time_s(k + 1);
        let applied = out.tau + external(t_next, &next.q, &next.qd);
        self.qdd = self.arm.acceleration(t_next, &next.q, &next.qd, &applied);
        self.state = next;
        self.tau_prev = out.tau;
        self.k = k + 1;
        TickOutput { sample, record }
    }

    /// Lets `ticks` ticks pass without the controller: the plant keeps integrating
    /// with the last torque held (what a real actuator does when its controller
    /// misses deadlines), the adaptive laws stand still, and nothing is published.
    /// This is the runtime's overrun policy: a late loop skips to the next future
    /// tick instead of running a burst of catch-up control ticks.
    pub fn hold(&mut self, ticks: u64) {
        let dt = self.timing.dt_s();
        let load = &self.load;
        let tau = self.tau_prev;
        for _ in 0..ticks {
            let t = self.timing.tick_time_s(self.k);
            self.state = rk4_zoh(&self.arm, &self.state, t, dt, self.timing.substeps, &tau, |ts, qs, qds| {
                load.external_torque(ts, qs, qds)
            });
            self.k += 1;
            let t_next = self.timing.tick_time_s(self.k);
            let applied = tau + load.external_torque(t_next, &self.state.q, &self.state.qd);
            self.qdd = self.arm.acceleration(t_next, &self.state.q, &self.state.qd, &applied);
        }
    }
}
