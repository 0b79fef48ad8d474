//! The operator's side: where the master's outside torque `F_h` comes from
//! (MODEL §1, §8).
//!
//! Today the operator is scripted: [`ScriptedOperator`] plays the scenario's
//! `[master.human]` push. A real input device (a haptic handle's measured
//! torque) plugs in the same way: anything implementing
//! [`ExternalTorque`] can stand in for the operator in [`crate::side`]'s place.

use teleop_common::forces::{ExternalTorque, HumanTorque};
use teleop_common::plant::Joints;

/// The scenario's scripted push, as the operator's torque on the master.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedOperator<const N: usize> {
    push: HumanTorque<N>,
}

impl<const N: usize> ScriptedOperator<N> {
    /// Plays `push`.
    pub fn new(push: HumanTorque<N>) -> Self {
        Self { push }
    }

    /// `F_h(t)` (N m per joint).
    #[inline]
    pub fn torque(&self, t_s: f64) -> Joints<N> {
        scripted_torque(&self.push, t_s)
    }
}

impl<const N: usize> ExternalTorque<N> for ScriptedOperator<N> {
    /// `F_ext = +F_h(t)` (MODEL §1).
    #[inline]
    fn external_torque(&self, t_s: f64, _q: &Joints<N>, _qd: &Joints<N>) -> Joints<N> {
        self.torque(t_s)
    }

    fn time_only(&self) -> bool {
        true
    }
}

/// `F_h(t)` of a scripted push (N m per joint).
#[inline]
pub fn scripted_torque<const N: usize>(push: &HumanTorque<N>, t: f64) -> Joints<N> {
    match push {
        HumanTorque::None => Joints::<N>::zeros(),
        HumanTorque::Paper { amplitude_nm, duration_s } => {
            if (0.0..=*duration_s).contains(&t) {
                let f = amplitude_nm * (1.0 - (2.0 * std::f64::consts::PI * t / duration_s).cos());
                Joints::<N>::repeat(f)
            } else {
                Joints::<N>::zeros()
            }
        }
        HumanTorque::Constant(v) => *v,
        HumanTorque::Step { at_s, before_nm, after_nm } => {
            if t < *at_s {
                *before_nm
            } else {
                *after_nm
            }
        }
        HumanTorque::Sinusoid { amplitude_nm, frequency_hz, phase_rad, offset_nm } => {
            let s = (2.0 * std::f64::consts::PI * frequency_hz * t + phase_rad).sin();
            offset_nm + amplitude_nm * s
        }
        HumanTorque::Table(table) => table.eval(t),
        HumanTorque::Periodic { inner, period_s } => scripted_torque(inner, t.rem_euclid(*period_s)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_common::forces::PiecewiseLinear;

    #[test]
    fn paper_profile_peaks_at_three_seconds() {
        let h = ScriptedOperator::<2>::new(HumanTorque::paper());
        assert!((h.torque(3.0)[0] - 20.0).abs() < 1e-12);
        assert_eq!(h.torque(0.0)[1], 0.0);
        assert_eq!(h.torque(6.5)[0], 0.0);
    }

    #[test]
    fn a_periodic_push_repeats_its_inner_profile() {
        let inner = HumanTorque::<2>::paper();
        let h =
            ScriptedOperator::new(HumanTorque::Periodic { inner: Box::new(inner.clone()), period_s: 6.0 });
        for t in [0.5, 2.0, 3.0, 5.9] {
            let (again, first) = (h.torque(t + 12.0), ScriptedOperator::new(inner.clone()).torque(t));
            assert!((again - first).norm() < 1e-9, "t = {t}: {again:?} vs {first:?}");
        }
    }

    #[test]
    fn a_table_is_interpolated_and_a_step_switches() {
        let t = PiecewiseLinear::<2>::from_csv("t_s,tau\n0,0\n1,2\n".as_bytes()).expect("table");
        assert!((ScriptedOperator::new(HumanTorque::Table(t)).torque(0.5)[1] - 1.0).abs() < 1e-12);
        let step = HumanTorque::Step {
            at_s: 1.0,
            before_nm: Joints::<2>::repeat(1.0),
            after_nm: Joints::<2>::repeat(-1.0),
        };
        let h = ScriptedOperator::new(step);
        assert_eq!((h.torque(0.999)[0], h.torque(1.0)[0]), (1.0, -1.0));
    }
}
