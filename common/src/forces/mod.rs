//! The external torque `F_ext` of MODEL §1: `+F_h` (the human) on the master and
//! `-F_e` (the environment's reaction) on the slave.

mod environment;
mod human;

pub use environment::Environment;
pub use human::{HumanTorque, PiecewiseLinear, TableError};

use crate::plant::Joints;

/// What pushes on one arm from outside, with MODEL §1's sign already applied.
#[derive(Debug, Clone, PartialEq)]
pub enum ExternalLoad<const N: usize> {
    /// The master's operator: `F_ext = +F_h(t)`.
    Human(HumanTorque<N>),
    /// The slave's surroundings: `F_ext = -F_e(q, q')`.
    Environment(Environment),
}

impl<const N: usize> ExternalLoad<N> {
    /// `F_ext(t, q, q')` (N m), evaluated at each RK4 stage (MODEL §7 step 5).
    #[inline]
    pub fn external_torque(&self, t: f64, q: &Joints<N>, qd: &Joints<N>) -> Joints<N> {
        match self {
            Self::Human(h) => h.torque(t),
            Self::Environment(e) => -e.reaction(q, qd),
        }
    }
}
