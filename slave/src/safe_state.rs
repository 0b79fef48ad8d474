//! The slave's safe state (MODEL §7a): hold the position it had when the link
//! was lost with a damped joint-space brake, gravity compensated,
//!
//! `tau = g(q) + Kp (q_hold - q) - Kd q'`,
//!
//! never tracking stale commands. The tick clamps it to `max_torque_nm` and
//! moves to it at most `max_torque_rate_nm_per_s`.

use teleop_common::plant::Joints;
use teleop_common::safety::SafeState;
use teleop_common::scenario::Safety;

/// A PD brake about the held position with gravity compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedBrake {
    /// `Kp` (N m/rad).
    pub kp_nm_per_rad: f64,
    /// `Kd` (N m s/rad).
    pub kd_nm_s_per_rad: f64,
}

impl From<&Safety> for DampedBrake {
    fn from(s: &Safety) -> Self {
        Self { kp_nm_per_rad: s.brake_kp_nm_per_rad, kd_nm_s_per_rad: s.brake_kd_nm_s_per_rad }
    }
}

impl<const N: usize> SafeState<N> for DampedBrake {
    #[inline]
    fn safe_torque(
        &self,
        hold_q: &Joints<N>,
        q: &Joints<N>,
        qd: &Joints<N>,
        gravity: &Joints<N>,
    ) -> Joints<N> {
        gravity + (hold_q - q) * self.kp_nm_per_rad - qd * self.kd_nm_s_per_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_brake_pulls_back_to_the_held_position_and_damps() {
        let b = DampedBrake { kp_nm_per_rad: 100.0, kd_nm_s_per_rad: 20.0 };
        let hold = Joints::<2>::new(0.5, 0.2);
        let g = Joints::<2>::new(10.0, 3.0);
        // At the held position, at rest: gravity only.
        assert_eq!(b.safe_torque(&hold, &hold, &Joints::<2>::zeros(), &g), g);
        // Past it and moving on: pulled back and braked.
        let q = hold + Joints::<2>::new(0.01, 0.0);
        let qd = Joints::<2>::new(0.1, 0.0);
        let tau = b.safe_torque(&hold, &q, &qd, &g);
        assert!((tau[0] - (10.0 - 1.0 - 2.0)).abs() < 1e-12, "{tau}");
        assert_eq!(tau[1], 3.0);
    }
}
