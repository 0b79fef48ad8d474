//! Classic fourth-order Runge-Kutta over one tick with the torque held (MODEL §7 step 5).

use super::{Arm, Joints};

/// The mechanical state `(q, q')` of an arm (rad, rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState<const N: usize> {
    /// Joint angles `q` (rad), measured from the horizontal for the shipped arm.
    pub q: Joints<N>,
    /// Joint velocities `q'` (rad/s).
    pub qd: Joints<N>,
}

/// Integrates `arm` from `t0` over `dt` seconds in `substeps` equal RK4 steps.
///
/// The controller torque `tau` is held constant over the whole interval
/// (zero-order hold). `external(t, q, q')` is the external torque `F_ext` (the
/// human's `+F_h` on the master, the environment's `-F_e` on the slave) and is
/// evaluated at each RK4 stage's own time and state, as are `tau_d` and friction
/// inside [`Arm::acceleration`] (MODEL §7 step 5). Stage times are computed as
/// `t0 + (i + c) h` from the step index, not accumulated, so long runs do not drift.
#[inline]
pub fn rk4_zoh<A, F, const N: usize>(
    arm: &A,
    state: &ArmState<N>,
    t0: f64,
    dt: f64,
    substeps: u32,
    tau: &Joints<N>,
    external: F,
) -> ArmState<N>
where
    A: Arm<N> + ?Sized,
    F: Fn(f64, &Joints<N>, &Joints<N>) -> Joints<N>,
{
    let h = dt / f64::from(substeps);
    let accel = |t: f64, q: &Joints<N>, qd: &Joints<N>| {
        let applied = tau + external(t, q, qd);
        arm.acceleration(t, q, qd, &applied)
    };
    let mut q = state.q;
    let mut qd = state.qd;
    for i in 0..substeps {
        let t = t0 + f64::from(i) * h;
        let t_mid = t + 0.5 * h;
        let t_end = t0 + f64::from(i + 1) * h;

        let k1q = qd;
        let k1v = accel(t, &q, &qd);

        let q2 = q + k1q * (0.5 * h);
        let v2 = qd + k1v * (0.5 * h);
        let k2q = v2;
        let k2v = accel(t_mid, &q2, &v2);

        let q3 = q + k2q * (0.5 * h);
        let v3 = qd + k2v * (0.5 * h);
        let k3q = v3;
        let k3v = accel(t_mid, &q3, &v3);

        let q4 = q + k3q * h;
        let v4 = qd + k3v * h;
        let k4q = v4;
        let k4v = accel(t_end, &q4, &v4);

        q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
        qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
    }
    ArmState { q, qd }
}
