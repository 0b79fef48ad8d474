//! Sliding surfaces NFTSM, NTSM and FTSM with the singularity switch (MODEL §3,
//! paper eq. 12-14, 45, 46).
//!
//! `s = e' + lambda(e)` per joint, with
//! NFTSM `lambda = a1 sig(e)^g1 + a2 beta(e)`, NTSM `lambda = a2 beta(e)`,
//! FTSM `lambda = a1 e + a2 beta(e)`. `beta` replaces `sig(e)^g2` by a quadratic
//! inside `|e| <= mu`, which removes the singularity of its derivative at 0 while
//! keeping `beta` and `beta'` continuous at `|e| = mu`.

use crate::plant::Joints;
use crate::sig::{sig, sign};

/// Which surface (MODEL §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SurfaceKind {
    /// Nonsingular fast terminal sliding mode, the paper's (eq. 12).
    Nftsm,
    /// Nonsingular terminal sliding mode (eq. 45).
    Ntsm,
    /// Fast terminal sliding mode (eq. 46).
    Ftsm,
}

/// Surface parameters (MODEL §3). Paper values on both sides:
/// `a1 = 10, a2 = 5, g1 = 4, g2 = 5/7, mu = 1e-4`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceParams {
    /// `a1 > 0`, weight of the fast term.
    pub a1: f64,
    /// `a2 > 0`, weight of the terminal term.
    pub a2: f64,
    /// `g1 > 1`, exponent of the fast term.
    pub g1: f64,
    /// `0 < g2 < 1`, exponent of the terminal term.
    pub g2: f64,
    /// `mu > 0` (rad), half-width of the quadratic switch around `e = 0`.
    pub mu: f64,
}

impl Default for SurfaceParams {
    fn default() -> Self {
        Self { a1: 10.0, a2: 5.0, g1: 4.0, g2: 5.0 / 7.0, mu: 1e-4 }
    }
}

/// A sliding surface ready to evaluate; the switch coefficients are computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingSurface {
    kind: SurfaceKind,
    p: SurfaceParams,
    /// `k1 = (2 - g2) mu^(g2 - 1)` (eq. 14).
    switch_k1: f64,
    /// `k2 = (g2 - 1) mu^(g2 - 2)` (eq. 14).
    switch_k2: f64,
}

impl SlidingSurface {
    /// Builds the surface; `p` must satisfy MODEL §3's constraints (the scenario
    /// loader validates them).
    pub fn new(kind: SurfaceKind, p: SurfaceParams) -> Self {
        Self {
            kind,
            p,
            switch_k1: (2.0 - p.g2) * p.mu.powf(p.g2 - 1.0),
            switch_k2: (p.g2 - 1.0) * p.mu.powf(p.g2 - 2.0),
        }
    }

    /// The surface kind.
    pub fn kind(&self) -> SurfaceKind {
        self.kind
    }

    /// The parameters.
    pub fn params(&self) -> &SurfaceParams {
        &self.p
    }

    /// `beta(e)` (eq. 13): `sig(e)^g2` for `|e| > mu`, `k1 e + k2 sign(e) e²` inside.
    #[inline]
    pub fn beta(&self, e: f64) -> f64 {
        if e.abs() > self.p.mu {
            sig(e, self.p.g2)
        } else {
            self.switch_k1 * e + self.switch_k2 * sign(e) * e * e
        }
    }

    /// `beta'(e)`: `g2 |e|^(g2-1)` for `|e| > mu`, `k1 + 2 k2 |e|` inside.
    #[inline]
    pub fn beta_prime(&self, e: f64) -> f64 {
        if e.abs() > self.p.mu {
            self.p.g2 * e.abs().powf(self.p.g2 - 1.0)
        } else {
            self.switch_k1 + 2.0 * self.switch_k2 * e.abs()
        }
    }

    /// `lambda(e)`: everything after `e'` in `s` (one joint).
    #[inline]
    pub fn lambda(&self, e: f64) -> f64 {
        let p = &self.p;
        match self.kind {
            SurfaceKind::Nftsm => p.a1 * sig(e, p.g1) + p.a2 * self.beta(e),
            SurfaceKind::Ntsm => p.a2 * self.beta(e),
            SurfaceKind::Ftsm => p.a1 * e + p.a2 * self.beta(e),
        }
    }

    /// `d/dt lambda(e) = lambda'(e) e'` (one joint), for model-based checks only.
    #[inline]
    pub fn lambda_dot(&self, e: f64, ed: f64) -> f64 {
        let p = &self.p;
        let fast = match self.kind {
            SurfaceKind::Nftsm => p.a1 * p.g1 * e.abs().powf(p.g1 - 1.0),
            SurfaceKind::Ntsm => 0.0,
            SurfaceKind::Ftsm => p.a1,
        };
        (fast + p.a2 * self.beta_prime(e)) * ed
    }

    /// `s = e' + lambda(e)`, per joint (eq. 12, 45, 46).
    #[inline]
    pub fn sliding_surface<const N: usize>(&self, e: &Joints<N>, ed: &Joints<N>) -> Joints<N> {
        Joints::<N>::from_fn(|i, _| ed[i] + self.lambda(e[i]))
    }

    /// The exponents and weights of the ideal (unswitched) reaching law
    /// `e' = -(a1 e^g1 + a2 e^g2)` on the surface, as `(a1, g1, a2, g2)`: used by
    /// Theorem 2's sliding time (MODEL §9). NTSM has no fast term (`a1 = 0`); FTSM's
    /// fast term is linear (`g1 = 1`).
    pub fn reaching_law(&self) -> (f64, f64, f64, f64) {
        let p = &self.p;
        match self.kind {
            SurfaceKind::Nftsm => (p.a1, p.g1, p.a2, p.g2),
            SurfaceKind::Ntsm => (0.0, 1.0, p.a2, p.g2),
            SurfaceKind::Ftsm => (p.a1, 1.0, p.a2, p.g2),
        }
    }
}
