//! The remote side: what the slave arm touches (MODEL §1). The scenario's
//! `[slave.environment]` (free motion or a one-sided wall) is modelled by
//! [`ModelledEnvironment`]; a measured contact force would plug in the same way,
//! through [`ExternalTorque`].

use teleop_common::forces::{Environment, ExternalTorque};
use teleop_common::plant::Joints;

/// The scenario's environment, as the outside torque on the slave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelledEnvironment {
    environment: Environment,
}

impl ModelledEnvironment {
    /// Models `environment`.
    pub fn new(environment: Environment) -> Self {
        Self { environment }
    }
}

impl<const N: usize> ExternalTorque<N> for ModelledEnvironment {
    /// `F_ext = -F_e(q, q')` (MODEL §1).
    #[inline]
    fn external_torque(&self, _t_s: f64, q: &Joints<N>, qd: &Joints<N>) -> Joints<N> {
        -reaction(&self.environment, q, qd)
    }
}

/// `F_e(q, q')` of `environment` (N m), positive when it pushes the joint back
/// towards lower angles.
#[inline]
pub fn reaction<const N: usize>(environment: &Environment, q: &Joints<N>, qd: &Joints<N>) -> Joints<N> {
    let mut f = Joints::<N>::zeros();
    if let Environment::Wall { joint, position_rad, stiffness_nm_per_rad, damping_nms_per_rad } = *environment
    {
        let depth = q[joint] - position_rad;
        if depth > 0.0 {
            f[joint] = (stiffness_nm_per_rad * depth + damping_nms_per_rad * qd[joint]).max(0.0);
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_pushes_only_when_penetrated() {
        let w = Environment::Wall {
            joint: 1,
            position_rad: 0.5,
            stiffness_nm_per_rad: 100.0,
            damping_nms_per_rad: 10.0,
        };
        let q = Joints::<2>::new(0.0, 0.6);
        let f = reaction(&w, &q, &Joints::<2>::zeros());
        assert!((f[1] - 10.0).abs() < 1e-12);
        assert_eq!(f[0], 0.0);
        // Leaving fast: the damper would pull, the wall does not.
        assert_eq!(reaction(&w, &q, &Joints::<2>::new(0.0, -5.0))[1], 0.0);
        assert_eq!(reaction(&w, &Joints::<2>::new(0.0, 0.4), &Joints::<2>::zeros())[1], 0.0);
        assert_eq!(reaction(&Environment::Free, &q, &q), Joints::<2>::zeros());
    }
}
