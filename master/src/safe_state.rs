//! The master's safe state (MODEL §7a): stop rendering the slave as force
//! feedback. The control torque ramps to zero at the rate limit (the tick does
//! the ramp), leaving the arm's own joint damping only, so the operator's hand
//! is free and feels no stale forces.

use teleop_common::plant::Joints;
use teleop_common::safety::SafeState;

/// Zero control torque: the operator holds a passive, damped arm.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReleaseHand;

impl<const N: usize> SafeState<N> for ReleaseHand {
    #[inline]
    fn safe_torque(
        &self,
        _hold_q: &Joints<N>,
        _q: &Joints<N>,
        _qd: &Joints<N>,
        _gravity: &Joints<N>,
    ) -> Joints<N> {
        Joints::<N>::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hand_is_released_whatever_the_state() {
        let q = Joints::<2>::new(0.3, -0.2);
        let g = Joints::<2>::new(12.0, 4.0);
        assert_eq!(ReleaseHand.safe_torque(&q, &(q * 2.0), &q, &g), Joints::<2>::zeros());
    }
}
