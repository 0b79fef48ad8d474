//! Theorem 2: the predicted convergence time `T = T1 + T2` (MODEL §9, paper eq. 8,
//! 30, 31).
//!
//! `T1` is the reaching time to the surface, from the Lyapunov function
//! `U = 1/2 s_m^T M_m s_m + 1/2 s_s^T M_s s_s` at the start; `T2` is the sliding time
//! on the ideal surface `e' = -(a1 e^g1 + a2 e^g2)` from an error `e0` to zero. The
//! bound assumes free motion and continuous time; the measured time of a discrete,
//! delayed, disturbed run is reported beside it and is a different thing.

use crate::special::hyp2f1;

/// One side's data for the reaching time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachingSide {
    /// `lmin(K1)`, the smallest entry of `K1`'s diagonal.
    pub k1_min: f64,
    /// `lmin(K2)`.
    pub k2_min: f64,
    /// Upper bound of `M`'s eigenvalues over all configurations (`mm2` or `ms2`).
    pub inertia_max: f64,
}

/// The pieces of `T1` (eq. 30), kept for the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachingTime {
    /// `alpha = min(lmin(K1m) 2/mm2, lmin(K1s) 2/ms2)`.
    pub alpha: f64,
    /// `beta = min(lmin(K2m) (2/mm2)^delta, lmin(K2s) (2/ms2)^delta)`.
    pub beta: f64,
    /// `delta = (1 + rho)/2`.
    pub delta: f64,
    /// `T1` (s).
    pub t1_s: f64,
}

/// `T1 = ln((alpha U0^(1-delta) + beta) / beta) / (alpha (1 - delta))` (eq. 30).
pub fn reaching_time(u0: f64, rho: f64, master: ReachingSide, slave: ReachingSide) -> ReachingTime {
    let delta = (1.0 + rho) / 2.0;
    let alpha = (master.k1_min * 2.0 / master.inertia_max).min(slave.k1_min * 2.0 / slave.inertia_max);
    let beta = (master.k2_min * (2.0 / master.inertia_max).powf(delta))
        .min(slave.k2_min * (2.0 / slave.inertia_max).powf(delta));
    let t1_s = ((alpha * u0.powf(1.0 - delta) + beta) / beta).ln() / (alpha * (1.0 - delta));
    ReachingTime { alpha, beta, delta, t1_s }
}

/// The ideal reaching law on the surface, `e' = -(a1 e^g1 + a2 e^g2)` for `e > 0`.
/// NTSM is `a1 = 0`; FTSM is `g1 = 1` (see `SlidingSurface::reaching_law`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingLaw {
    /// `a1 >= 0`.
    pub a1: f64,
    /// `g1 >= 1`.
    pub g1: f64,
    /// `a2 > 0`.
    pub a2: f64,
    /// `0 < g2 < 1`.
    pub g2: f64,
}

impl SlidingLaw {
    /// `T2(e0)` in closed form (MODEL §9):
    /// `E^(1-g2) / (a2 (1-g2)) 2F1(1, p; 1+p; -(a1/a2) E^(g1-g2))`, `p = (1-g2)/(g1-g2)`,
    /// `E = |e0|`. With `u = e^(1-g2)` the integral becomes
    /// `1/(a2 (1-g2)) ∫_0^U du / (1 + (a1/a2) u^(1/p))`, which is Euler's integral of
    /// that `2F1`.
    pub fn sliding_time(&self, e0: f64) -> f64 {
        let e = e0.abs();
        if e == 0.0 {
            return 0.0;
        }
        let lead = e.powf(1.0 - self.g2) / (self.a2 * (1.0 - self.g2));
        if self.a1 == 0.0 {
            return lead;
        }
        let p = (1.0 - self.g2) / (self.g1 - self.g2);
        let z = -(self.a1 / self.a2) * e.powf(self.g1 - self.g2);
        if self.g1 == 1.0 {
            // FTSM: p = 1 and 2F1(1, 1; 2; z) = ln(1 - z) / (-z).
            return lead * (-z).ln_1p() / (-z);
        }
        lead * hyp2f1(1.0, p, 1.0 + p, z)
    }

    /// `T2(e0) = ∫_0^|e0| de / (a1 e^g1 + a2 e^g2)` by double-exponential quadrature,
    /// after the substitution `u = e^(1-g2)` that removes the integrable singularity
    /// at `e = 0`. The independent check of [`Self::sliding_time`].
    pub fn sliding_time_quadrature(&self, e0: f64) -> f64 {
        let e = e0.abs();
        if e == 0.0 {
            return 0.0;
        }
        let one_minus_g2 = 1.0 - self.g2;
        let k = (self.g1 - self.g2) / one_minus_g2;
        let upper = e.powf(one_minus_g2);
        let f = |u: f64| 1.0 / (one_minus_g2 * (self.a1 * u.powf(k) + self.a2));
        // Scale the target to the answer's size: 1e-14 relative.
        let scale = upper / (one_minus_g2 * self.a2);
        let integrate =
            |a: f64, b: f64| quadrature::double_exponential::integrate(f, a, b, 1e-14 * scale).integral;
        // The integrand is flat up to the knee a1 u^k = a2 and falls like u^-k after
        // it: integrate [0, knee], then the tail in doubling pieces, each smooth on
        // its own scale.
        let knee = if self.a1 > 0.0 { (self.a2 / self.a1).powf(1.0 / k) } else { f64::INFINITY };
        if !(knee > 0.0 && knee < upper) {
            return integrate(0.0, upper);
        }
        let mut total = integrate(0.0, knee);
        let mut a = knee;
        while a < upper {
            let b = (2.0 * a).min(upper);
            total += integrate(a, b);
            a = b;
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> SlidingLaw {
        SlidingLaw { a1: 10.0, g1: 4.0, a2: 5.0, g2: 5.0 / 7.0 }
    }

    #[test]
    fn ntsm_closed_form_is_elementary() {
        let law = SlidingLaw { a1: 0.0, ..paper() };
        let want = 0.3f64.powf(2.0 / 7.0) / (5.0 * 2.0 / 7.0);
        assert!((law.sliding_time(-0.3) - want).abs() < 1e-15);
        assert!((law.sliding_time_quadrature(0.3) - want).abs() / want < 1e-10);
    }

    #[test]
    fn ftsm_uses_the_log_case() {
        let law = SlidingLaw { g1: 1.0, ..paper() };
        for e0 in [1e-3, 0.1, 2.0, 50.0] {
            let (a, b) = (law.sliding_time(e0), law.sliding_time_quadrature(e0));
            assert!(((a - b) / b).abs() < 1e-9, "e0 = {e0}: {a} vs {b}");
        }
    }

    #[test]
    fn reaching_time_grows_with_u0() {
        let side = ReachingSide { k1_min: 0.8, k2_min: 0.4, inertia_max: 5.0 };
        let r1 = reaching_time(0.1, 9.0 / 11.0, side, side);
        let r2 = reaching_time(10.0, 9.0 / 11.0, side, side);
        assert!(r1.t1_s > 0.0 && r2.t1_s > r1.t1_s);
        assert_eq!(reaching_time(0.0, 9.0 / 11.0, side, side).t1_s, 0.0);
        assert!((r1.delta - 10.0 / 11.0).abs() < 1e-15);
    }
}

/// Theorem 2's prediction for a two-sided run before it starts (MODEL §9).
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// `U0 = 1/2 s_m^T M_m s_m + 1/2 s_s^T M_s s_s` at `t = 0` (J-like units).
    pub u0: f64,
    /// `T1` and its pieces.
    pub reaching: ReachingTime,
    /// `T2` per joint at the initial errors, `[m…, s…]`, closed form (s).
    pub sliding_time_initial_s: Vec<f64>,
    /// The same by quadrature, the check of the closed form (s).
    pub sliding_time_initial_quadrature_s: Vec<f64>,
    /// `T = T1 + max T2` (s).
    pub predicted_total_s: f64,
    /// The sliding law used for `T2`.
    pub law: SlidingLaw,
}

/// Theorem 2 for one side alone, or `None` for a baseline: MODEL §9 applied
/// to that side's own `U_i = 1/2 s_i^T M_i s_i`. Each side's share of the
/// paper's `dU/dt` bound involves only its own gains, inertia and surface, so
/// `dU_i/dt <= -alpha_i U_i - beta_i U_i^delta_i` on its own, and eq. 30 with
/// `alpha_i = lmin(K1i) 2/mi2`, `beta_i = lmin(K2i) (2/mi2)^delta_i` bounds its
/// reaching time; `T2` is its own surface's, at its own initial errors. This is
/// what applies when the two sides run different laws (a mixed pair), where the
/// joint prediction of [`predict`] does not.
pub fn predict_side<A, P, R, const N: usize>(side: &crate::tick::Side<A, P, R, N>) -> Option<Prediction>
where
    A: crate::plant::Arm<N>,
    P: crate::plant::Plant<N>,
    R: crate::safety::SafeState<N>,
{
    let crate::control::Controller::Smc(c) = side.controller() else {
        return None;
    };
    let (a1, g1, a2, g2) = c.surface().reaching_law();
    let law = SlidingLaw { a1, g1, a2, g2 };
    let (st, history, arm) = (side.state(), side.remote_history(), side.arm());
    let e = history.q - st.q;
    let s = c.surface().sliding_surface(&e, &(history.qd - st.qd));
    let u0 = 0.5 * s.dot(&(arm.inertia(&st.q) * s));
    let me = ReachingSide {
        k1_min: c.gains().k1.min(),
        k2_min: c.gains().k2.min(),
        inertia_max: arm.inertia_eigenvalue_bounds().1,
    };
    Some(Prediction::of(u0, reaching_time(u0, c.gains().rho, me, me), law, e.iter().copied()))
}

impl Prediction {
    /// `T = T1 + max T2(e0)` from `U0`, the reaching time and the initial
    /// errors `e0` (closed form and, as its check, quadrature).
    fn of(u0: f64, reaching: ReachingTime, law: SlidingLaw, e0: impl Iterator<Item = f64>) -> Self {
        let e0: Vec<f64> = e0.collect();
        let closed: Vec<f64> = e0.iter().map(|&e| law.sliding_time(e)).collect();
        let quad: Vec<f64> = e0.iter().map(|&e| law.sliding_time_quadrature(e)).collect();
        let t2_max = closed.iter().copied().fold(0.0, f64::max);
        Self {
            u0,
            reaching,
            sliding_time_initial_s: closed,
            sliding_time_initial_quadrature_s: quad,
            predicted_total_s: reaching.t1_s + t2_max,
            law,
        }
    }
}

/// Theorem 2's prediction from the two sides at tick 0, or `None` when it does not
/// apply: a baseline controller, or sides whose surfaces or `rho` differ (the theorem
/// assumes one law on both sides).
///
/// The initial errors use MODEL §2's history (remote initial position, zero
/// velocity), so `e0 = q_remote(0) - q(0)`, `e0' = -q'(0)` and `s0 = e0' + lambda(e0)`.
pub fn predict<A, PM, RM, PS, RS, const N: usize>(
    master: &crate::tick::Side<A, PM, RM, N>,
    slave: &crate::tick::Side<A, PS, RS, N>,
) -> Option<Prediction>
where
    A: crate::plant::Arm<N>,
    PM: crate::plant::Plant<N>,
    RM: crate::safety::SafeState<N>,
    PS: crate::plant::Plant<N>,
    RS: crate::safety::SafeState<N>,
{
    use crate::control::Controller;
    let (Controller::Smc(cm), Controller::Smc(cs)) = (master.controller(), slave.controller()) else {
        return None;
    };
    if cm.surface() != cs.surface() || cm.gains().rho != cs.gains().rho {
        return None;
    }
    let (a1, g1, a2, g2) = cm.surface().reaching_law();
    let law = SlidingLaw { a1, g1, a2, g2 };
    let mut u0 = 0.0;
    let mut e0 = Vec::with_capacity(2 * N);
    let mut sides = Vec::with_capacity(2);
    // Each side's state, history and arm (the two sides' outside worlds differ
    // in type; the theorem needs neither).
    let views = [
        (master.state(), master.remote_history(), master.arm(), cm),
        (slave.state(), slave.remote_history(), slave.arm(), cs),
    ];
    for (st, history, arm, c) in views {
        let e = history.q - st.q;
        let ed = history.qd - st.qd;
        let s = c.surface().sliding_surface(&e, &ed);
        u0 += 0.5 * s.dot(&(arm.inertia(&st.q) * s));
        e0.extend(e.iter().copied());
        sides.push(ReachingSide {
            k1_min: c.gains().k1.min(),
            k2_min: c.gains().k2.min(),
            inertia_max: arm.inertia_eigenvalue_bounds().1,
        });
    }
    let reaching = reaching_time(u0, cm.gains().rho, sides[0], sides[1]);
    Some(Prediction::of(u0, reaching, law, e0.into_iter()))
}
