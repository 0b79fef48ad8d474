//! The arms (MODEL §1) and their integration in time (MODEL §7 step 5).
//!
//! An arm is `M(q) q'' + C(q, q') q' + F q' + fc(q') + g(q) + tau_d(q, q', t) = tau + F_ext`.
//! [`Arm`] exposes each term so that the physical properties can be tested term by
//! term, and [`Arm::acceleration`] solves for `q''`. [`TwoLinkArm`] is the shipped
//! planar arm; [`rk4_zoh`] integrates any arm.
//!
//! A side's loop does not integrate an arm itself: it drives a [`Plant`], the
//! seam between the control law and whatever moves (MODEL §7 steps 1 and 5).
//! [`ModelPlant`] is the built-in one, a model arm and its outside load.

mod model;
mod rk4;
mod two_link;

pub use model::ModelPlant;
pub use rk4::{ArmState, rk4_zoh};
pub use two_link::{TwoLinkArm, TwoLinkParams};

use nalgebra::{SMatrix, SVector};

/// A vector of `N` joint quantities (rad, rad/s, rad/s², N m, … as documented by its use).
pub type Joints<const N: usize> = SVector<f64, N>;

/// The rigid-body model of an `N`-joint arm (MODEL §1, paper eq. 1).
///
/// Units: angles in rad, velocities in rad/s, torques in N m, time in s.
pub trait Arm<const N: usize> {
    /// Inertia matrix `M(q)` (kg m²). Symmetric positive definite (property 1).
    fn inertia(&self, q: &Joints<N>) -> SMatrix<f64, N, N>;
    /// Time derivative `M'(q, q')` of the inertia matrix, used to check property 2.
    fn inertia_derivative(&self, q: &Joints<N>, qd: &Joints<N>) -> SMatrix<f64, N, N>;
    /// Coriolis and centripetal matrix `C(q, q')`; `M' - 2C` is skew-symmetric (property 2).
    fn coriolis(&self, q: &Joints<N>, qd: &Joints<N>) -> SMatrix<f64, N, N>;
    /// Gravity torque `g(q)` (N m).
    fn gravity(&self, q: &Joints<N>) -> Joints<N>;
    /// Viscous plus Coulomb friction `F q' + fc(q')` (N m).
    fn friction(&self, qd: &Joints<N>) -> Joints<N>;
    /// Bounded disturbance `tau_d(q, q', t)` (N m).
    fn disturbance(&self, t: f64, q: &Joints<N>, qd: &Joints<N>) -> Joints<N>;
    /// Bounds `(min, max)` of the eigenvalues of `M(q)` over every configuration,
    /// needed by Theorem 2 (MODEL §9: `mm2`, `ms2` are the upper bounds).
    fn inertia_eigenvalue_bounds(&self) -> (f64, f64);
    /// Kinetic energy `1/2 q'^T M(q) q'` (J).
    fn kinetic_energy(&self, q: &Joints<N>, qd: &Joints<N>) -> f64 {
        0.5 * qd.dot(&(self.inertia(q) * qd))
    }

    /// Joint acceleration `q''` for the total applied torque `tau_applied = tau + F_ext`:
    /// `q'' = M^-1 (tau_applied - C q' - F q' - fc(q') - g - tau_d)`.
    ///
    /// Implementations may override this with a faster equivalent; the default is
    /// the reference composition of the terms above. A singular `M` (impossible for
    /// a physical arm) yields NaN, which the caller's finiteness checks catch.
    fn acceleration(&self, t: f64, q: &Joints<N>, qd: &Joints<N>, tau_applied: &Joints<N>) -> Joints<N> {
        let rhs = tau_applied
            - self.coriolis(q, qd) * qd
            - self.friction(qd)
            - self.gravity(q)
            - self.disturbance(t, q, qd);
        match self.inertia(q).cholesky() {
            Some(chol) => chol.solve(&rhs),
            None => Joints::<N>::repeat(f64::NAN),
        }
    }
}

/// What a plant reports for tick `k` (MODEL §7 step 1): its state at `t_k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantReading<const N: usize> {
    /// `q(t_k)` (rad).
    pub q: Joints<N>,
    /// `q'(t_k)` (rad/s).
    pub qd: Joints<N>,
    /// `q''(t_k)` with tick `k-1`'s torque (rad/s²; 0 at `k = 0`).
    pub qdd: Joints<N>,
    /// The outside torque `F_ext(t_k)` on the arm (N m): the operator's push on
    /// the master, the environment's reaction on the slave, as measured.
    pub f_ext: Joints<N>,
}

/// What a side's loop drives each tick (MODEL §7): it reads the state at
/// `t_k`, computes its torque, and applies it for one period (zero-order
/// hold); the state at `t_{k+1}` is the next tick's reading.
pub trait Plant<const N: usize> {
    /// The state at `t_k`, where tick `k-1`'s torque left it (the initial
    /// state at `k = 0`).
    fn read(&mut self, k: u64) -> PlantReading<N>;
    /// Holds `tau` (N m, already limited) over tick `k`'s period
    /// `[t_k, t_{k+1})`.
    fn apply(&mut self, k: u64, tau: &Joints<N>);
    /// The latest state it reported or holds for the next read (at the end of
    /// a run: where the arm stopped).
    fn latest(&self) -> PlantReading<N>;
    /// Puts a simulated plant at `state` with `qdd` for tick `k` (a non-finite
    /// state replaced by the last finite one, a restarted process rejoining
    /// where its arm was) and returns the reading there.
    fn place(&mut self, k: u64, state: ArmState<N>, qdd: Joints<N>) -> PlantReading<N>;
    /// Why the plant could not give the last state asked of it (an outside
    /// plant that stopped answering); `None` while it answers. The built-in
    /// plant always does.
    fn fault(&self) -> Option<PlantFault> {
        None
    }
    /// How many ticks older than `t_k` the state the last [`Plant::read`] of
    /// tick `k` gave is: an outside plant in real time whose state for `k` had
    /// not come yet (the side acts on the newest, and its watchdog counts it,
    /// MODEL §7a). 0 for a plant that always has it (built-in, lockstep).
    fn behind(&self, _k: u64) -> u64 {
        0
    }
    /// Heap allocations made so far inside an outside plant's transport calls
    /// (iceoryx2 0.10 allocates one small `Rc` per loaned sample), which the
    /// loop counts apart from its own, as its sample transport's. 0 for a
    /// plant in the process.
    fn transport_allocations(&self) -> u64 {
        0
    }
    /// What the side says of its plant at the end of a run, in words (an
    /// outside plant's round trip); `None` for the built-in plant.
    fn report(&self) -> Option<String> {
        None
    }
}

/// An outside plant that did not give tick `k`'s state.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "no state for tick {k} from the outside plant within {waited_ms} ms (is it running, on this instance?)"
)]
pub struct PlantFault {
    /// The tick whose state never came.
    pub k: u64,
    /// How long the side waited (ms).
    pub waited_ms: f64,
}
