//! The environment's reaction torque `F_e` on the slave (MODEL §1: 0 in free motion).

use crate::plant::Joints;

/// What the slave touches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Environment {
    /// Free motion, `F_e = 0` (the paper's scenario, MODEL §8).
    Free,
    /// A one-sided spring-damper wall on one joint: when `q_j > position`,
    /// `F_e,j = max(0, k (q_j - position) + b q_j')`, else 0. The `max` keeps the
    /// wall from pulling the arm back in as it leaves (a wall pushes, never sticks).
    Wall {
        /// Index of the joint that meets the wall (0-based).
        joint: usize,
        /// Wall position (rad).
        position_rad: f64,
        /// Stiffness `k` (N m/rad).
        stiffness_nm_per_rad: f64,
        /// Damping `b` (N m s/rad).
        damping_nms_per_rad: f64,
    },
}

impl Environment {
    /// `F_e(q, q')` (N m), positive when it pushes the joint back towards lower angles.
    #[inline]
    pub fn reaction<const N: usize>(&self, q: &Joints<N>, qd: &Joints<N>) -> Joints<N> {
        let mut f = Joints::<N>::zeros();
        if let Self::Wall { joint, position_rad, stiffness_nm_per_rad, damping_nms_per_rad } = *self {
            let depth = q[joint] - position_rad;
            if depth > 0.0 {
                f[joint] = (stiffness_nm_per_rad * depth + damping_nms_per_rad * qd[joint]).max(0.0);
            }
        }
        f
    }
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
        let f = w.reaction(&q, &Joints::<2>::zeros());
        assert!((f[1] - 10.0).abs() < 1e-12);
        assert_eq!(f[0], 0.0);
        // Leaving fast: the damper would pull, the wall does not.
        assert_eq!(w.reaction(&q, &Joints::<2>::new(0.0, -5.0))[1], 0.0);
        assert_eq!(w.reaction(&Joints::<2>::new(0.0, 0.4), &Joints::<2>::zeros())[1], 0.0);
        assert_eq!(Environment::Free.reaction(&q, &q), Joints::<2>::zeros());
    }
}
