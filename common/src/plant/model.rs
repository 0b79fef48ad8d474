//! The built-in plant: a model [`Arm`] with its outside load, integrated by
//! [`rk4_zoh`] over each tick with the torque held (MODEL §7 step 5).

use super::{Arm, ArmState, Joints, Plant, PlantReading, rk4_zoh};
use crate::forces::ExternalTorque;
use crate::tick::Timing;

/// A simulated arm as a [`Plant`]: `arm`'s dynamics (MODEL §1) under the
/// controller's torque and `load`'s `F_ext` (the operator's push on the
/// master, the environment on the slave), integrated in
/// `timing.substeps` RK4 steps per tick.
#[derive(Debug, Clone)]
pub struct ModelPlant<A, L, const N: usize> {
    arm: A,
    load: L,
    timing: Timing,
    /// The tick whose start `reading` is (the next to apply).
    k: u64,
    /// The state at `t_k`, with `q''` of tick `k-1`'s torque (0 at `k = 0`).
    reading: PlantReading<N>,
}

impl<A: Arm<N>, L: ExternalTorque<N>, const N: usize> ModelPlant<A, L, N> {
    /// The arm at `initial` at tick 0, at rest in acceleration (`q'' = 0`:
    /// no torque has been applied yet, MODEL §7 step 1).
    pub fn new(arm: A, load: L, timing: Timing, initial: ArmState<N>) -> Self {
        let f_ext = load.external_torque(0.0, &initial.q, &initial.qd);
        let reading = PlantReading { q: initial.q, qd: initial.qd, qdd: Joints::<N>::zeros(), f_ext };
        Self { arm, load, timing, k: 0, reading }
    }

    /// The arm it integrates.
    pub fn arm(&self) -> &A {
        &self.arm
    }

    /// The outside load.
    pub fn load(&self) -> &L {
        &self.load
    }
}

impl<A: Arm<N>, L: ExternalTorque<N>, const N: usize> Plant<N> for ModelPlant<A, L, N> {
    #[inline]
    fn read(&mut self, k: u64) -> PlantReading<N> {
        debug_assert_eq!(k, self.k, "a model plant is read at the tick it is at");
        self.reading
    }

    #[inline]
    fn apply(&mut self, k: u64, tau: &Joints<N>) {
        debug_assert_eq!(k, self.k, "a model plant is driven tick after tick");
        let dt = self.timing.dt_s();
        let t = self.timing.tick_time_s(k);
        // A torque of time only (the operator's push) is memoised per stage
        // time (RK4 repeats stage times; the memo returns the same bits).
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
        let start = ArmState { q: self.reading.q, qd: self.reading.qd };
        let next = rk4_zoh(&self.arm, &start, t, dt, self.timing.substeps, tau, external);
        // Step 1 of the next tick: q'' at t_{k+1} with tau_k.
        let t_next = self.timing.tick_time_s(k + 1);
        let f_ext = external(t_next, &next.q, &next.qd);
        let qdd = self.arm.acceleration(t_next, &next.q, &next.qd, &(tau + f_ext));
        self.reading = PlantReading { q: next.q, qd: next.qd, qdd, f_ext };
        self.k = k + 1;
    }

    #[inline]
    fn latest(&self) -> PlantReading<N> {
        self.reading
    }

    fn place(&mut self, k: u64, state: ArmState<N>, qdd: Joints<N>) -> PlantReading<N> {
        let f_ext = self.load.external_torque(self.timing.tick_time_s(k), &state.q, &state.qd);
        self.reading = PlantReading { q: state.q, qd: state.qd, qdd, f_ext };
        self.k = k;
        self.reading
    }
}
