//! The slave's surroundings as the scenario describes them (MODEL §1: `F_e = 0` in
//! free motion); `teleop-slave` evaluates the reaction torque.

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
