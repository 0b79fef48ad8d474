//! The adaptive fuzzy sliding-mode controller (MODEL §5, paper eq. 21-23).
//!
//! `tau = G_hat + K1 s + K2 sig(s)^rho + (w_hat + xi) sign(s)`, with the adaptive laws
//! `theta' = varsigma s^T Lambda` and `w_hat' = ||s||`. The surface decides whether it
//! is the paper's NFTSM or the NTSM/FTSM comparison (MODEL §3, §6).

use nalgebra::SMatrix;

use super::fuzzy::{RULES, fuzzy_basis, fuzzy_input, fuzzy_output};
use super::surface::SlidingSurface;
use super::{ControlInput, ControlOutput};
use crate::plant::Joints;
use crate::sig::{sig_vec, sign_vec};

/// Gains of [`AdaptiveFuzzySmc`] (MODEL §5). Diagonal matrices are stored as their
/// diagonals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveFuzzyGains<const N: usize> {
    /// `K1` diagonal, positive. Paper: `diag(1, 0.8)`.
    pub k1: Joints<N>,
    /// `K2` diagonal, positive. Paper: `diag(0.4, 0.6)`.
    pub k2: Joints<N>,
    /// `0 < rho < 1`. Paper: 9/11.
    pub rho: f64,
    /// `xi >= 0` (N m), the fixed part of the switching gain. Not in the paper;
    /// MODEL §5 pins 0.5.
    pub xi: f64,
    /// `Lambda` diagonal, positive: the adaptation rate of `theta`. Paper: identity.
    pub lambda: Joints<N>,
    /// Initial fuzzy weights `theta(0)`, `RULES × N` (MODEL §4).
    pub theta0: SMatrix<f64, RULES, N>,
}

/// NFTSM/NTSM/FTSM adaptive fuzzy controller of one side.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveFuzzySmc<const N: usize> {
    surface: SlidingSurface,
    gains: AdaptiveFuzzyGains<N>,
    /// Fuzzy weights `theta`, `RULES × N`.
    theta: SMatrix<f64, RULES, N>,
    /// Adaptive switching bound `w_hat` (N m), `w_hat(0) = 0`.
    w_hat: f64,
}

impl<const N: usize> AdaptiveFuzzySmc<N> {
    /// A controller at its initial adaptive state.
    pub fn new(surface: SlidingSurface, gains: AdaptiveFuzzyGains<N>) -> Self {
        Self { surface, gains, theta: gains.theta0, w_hat: 0.0 }
    }

    /// The sliding surface.
    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }

    /// The gains.
    pub fn gains(&self) -> &AdaptiveFuzzyGains<N> {
        &self.gains
    }

    /// Current `theta`.
    pub fn theta(&self) -> &SMatrix<f64, RULES, N> {
        &self.theta
    }

    /// Current `w_hat` (N m).
    pub fn w_hat(&self) -> f64 {
        self.w_hat
    }

    /// MODEL §5 eq. 21 at the current adaptive state.
    #[inline]
    pub fn compute(&self, input: &ControlInput<N>) -> ControlOutput<N> {
        let (e, ed) = input.errors();
        let s = self.surface.sliding_surface(&e, &ed);
        let r = &input.remote;
        let basis = fuzzy_basis(fuzzy_input(&r.q, &r.qd, &r.qdd, &input.q, &input.qd));
        let g_hat = fuzzy_output(&self.theta, &basis);
        let g = &self.gains;
        let tau = g_hat
            + g.k1.component_mul(&s)
            + g.k2.component_mul(&sig_vec(&s, g.rho))
            + sign_vec(&s) * (self.w_hat + g.xi);
        ControlOutput { tau, e, ed, s, basis }
    }

    /// MODEL §7 step 6: `theta += dt varsigma s^T Lambda`, `w_hat += dt ||s||`.
    #[inline]
    pub fn adapt(&mut self, out: &ControlOutput<N>, dt_s: f64) {
        let s_lambda = out.s.component_mul(&self.gains.lambda);
        self.theta += (out.basis * s_lambda.transpose()) * dt_s;
        self.w_hat += dt_s * out.s.norm();
    }
}
