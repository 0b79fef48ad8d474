//! The external torque `F_ext` of MODEL §1: `+F_h` (the human) on the master and
//! `-F_e` (the environment's reaction) on the slave.
//!
//! The scenario describes both as data ([`HumanTorque`]: the operator's scripted
//! push; [`Environment`]: free motion or a wall). Their evaluation belongs to the
//! role crates (`teleop-master`: the operator's side, `teleop-slave`: the remote
//! side), which hand the integrator an [`ExternalTorque`]: the seam where a real
//! input device or a measured contact force would plug in.

mod environment;
mod human;

pub use environment::Environment;
pub use human::{HumanTorque, PiecewiseLinear, TableError};

use crate::plant::Joints;

/// What pushes on one arm from outside, with MODEL §1's sign already applied.
pub trait ExternalTorque<const N: usize> {
    /// `F_ext(t, q, q')` (N m), evaluated at each RK4 stage (MODEL §7 step 5).
    fn external_torque(&self, t_s: f64, q: &Joints<N>, qd: &Joints<N>) -> Joints<N>;

    /// True if it depends on time only: the tick then evaluates it once per RK4
    /// stage time (the stages repeat times) and reuses the same bits.
    fn time_only(&self) -> bool {
        false
    }
}

/// No outside torque (`F_ext = 0`): for tests and for a side whose load does not
/// matter to what is measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NoLoad;

impl<const N: usize> ExternalTorque<N> for NoLoad {
    #[inline]
    fn external_torque(&self, _t_s: f64, _q: &Joints<N>, _qd: &Joints<N>) -> Joints<N> {
        Joints::<N>::zeros()
    }

    fn time_only(&self) -> bool {
        true
    }
}
