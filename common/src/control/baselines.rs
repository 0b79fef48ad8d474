//! The classic baselines P+d, PD+d and DFF (MODEL §6, paper eq. 42-44).
//!
//! Their errors are written `local - remote_delayed` in MODEL §6; the outputs still
//! report MODEL §2's `e = remote - local`, so every controller's results compare.
//! Diagonal gain matrices are stored as their diagonals.

use super::{ControlInput, ControlOutput, Role, undefined};
use crate::plant::Joints;

fn output<const N: usize>(input: &ControlInput<N>, tau: Joints<N>) -> ControlOutput<N> {
    let (e, ed) = input.errors();
    ControlOutput { tau, e, ed, s: undefined(), basis: undefined() }
}

/// P+d (eq. 42): `tau = -L (q - q_r) - N q' + g(q)`. Paper: `L = N = 30`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PPlusD<const N: usize> {
    /// Position gain `L` (N m/rad).
    pub l: Joints<N>,
    /// Damping `N` (N m s/rad).
    pub n: Joints<N>,
}

impl<const N: usize> PPlusD<N> {
    /// The torque.
    #[inline]
    pub fn compute(&self, i: &ControlInput<N>) -> ControlOutput<N> {
        let tau = -self.l.component_mul(&(i.q - i.remote.q)) - self.n.component_mul(&i.qd) + i.gravity;
        output(i, tau)
    }
}

/// PD+d (eq. 43): `tau = -Z (q - q_r) - V (q' - q_r') - I q' + g(q)`. Paper: 30 each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdPlusD<const N: usize> {
    /// Position gain `Z` (N m/rad).
    pub z: Joints<N>,
    /// Velocity-error gain `V` (N m s/rad).
    pub v: Joints<N>,
    /// Damping `I` (N m s/rad).
    pub i: Joints<N>,
}

impl<const N: usize> PdPlusD<N> {
    /// The torque.
    #[inline]
    pub fn compute(&self, i: &ControlInput<N>) -> ControlOutput<N> {
        let tau = -self.z.component_mul(&(i.q - i.remote.q))
            - self.v.component_mul(&(i.qd - i.remote.qd))
            - self.i.component_mul(&i.qd)
            + i.gravity;
        output(i, tau)
    }
}

/// Direct force feedback (eq. 44). The master reflects the slave's torque,
/// `tau_m = -tau_s(t - T_s) - B q_m'`; the slave tracks the master,
/// `tau_s = -D (q_s - q_m(t - T_m)) - F q_s'`. Paper: `B = D = F = 30`. Neither side
/// compensates gravity: that is the scheme as the paper states it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dff<const N: usize> {
    /// Which equation this side runs.
    pub role: Role,
    /// Master damping `B` (N m s/rad).
    pub b: Joints<N>,
    /// Slave position gain `D` (N m/rad).
    pub d: Joints<N>,
    /// Slave damping `F` (N m s/rad).
    pub f: Joints<N>,
}

impl<const N: usize> Dff<N> {
    /// The torque.
    #[inline]
    pub fn compute(&self, i: &ControlInput<N>) -> ControlOutput<N> {
        let tau = match self.role {
            Role::Master => -i.remote.tau - self.b.component_mul(&i.qd),
            Role::Slave => -self.d.component_mul(&(i.q - i.remote.q)) - self.f.component_mul(&i.qd),
        };
        output(i, tau)
    }
}
