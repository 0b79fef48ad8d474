//! Physical and mathematical invariants of MODEL.md, over random inputs.
//!
//! - `M(q)` symmetric positive definite (property 1): a sign slip in `M12` or a
//!   wrong `cos` argument breaks it for some `q2`.
//! - `M' - 2C` skew-symmetric (property 2): any wrong Coriolis entry breaks it.
//! - The fast `TwoLinkArm::acceleration` equals the term-by-term reference.
//! - `beta`, `beta'` continuous at `|e| = mu` (eq. 13-14): wrong `k1`/`k2` break it.
//! - The fuzzy basis is a partition of unity and finite for inputs up to 1e6: the
//!   naive product gives 0/0 there.
//! - Theorem 2's closed form equals the quadrature to 1e-9 relative: a garbled
//!   `p`, `z` or `2F1` breaks it.
//! - Without torque, friction and disturbance RK4 conserves energy to 1e-6 over 1 s:
//!   a wrong RK4 weight, stage time or dynamics term breaks it.

use nalgebra::Vector2;
use proptest::prelude::*;
use teleop_common::control::fuzzy::fuzzy_basis;
use teleop_common::control::{SlidingSurface, SurfaceKind, SurfaceParams};
use teleop_common::plant::{Arm, ArmState, TwoLinkArm, TwoLinkParams, rk4_zoh};
use teleop_common::theorem::SlidingLaw;

fn angle() -> impl Strategy<Value = f64> {
    -10.0..10.0f64
}
fn rate() -> impl Strategy<Value = f64> {
    -20.0..20.0f64
}

proptest! {
    #[test]
    fn inertia_is_symmetric_positive_definite(q1 in angle(), q2 in angle()) {
        let arm = TwoLinkArm::default();
        let m = arm.inertia(&Vector2::new(q1, q2));
        prop_assert_eq!(m[(0, 1)], m[(1, 0)]);
        prop_assert!(m[(0, 0)] > 0.0);
        prop_assert!(m.determinant() > 0.0);
        let (lo, hi) = arm.inertia_eigenvalue_bounds();
        let eig = m.symmetric_eigen().eigenvalues;
        prop_assert!(eig.min() >= lo - 1e-12 && eig.max() <= hi + 1e-12);
    }

    #[test]
    fn inertia_derivative_minus_twice_coriolis_is_skew(q1 in angle(), q2 in angle(), v1 in rate(), v2 in rate()) {
        let arm = TwoLinkArm::default();
        let (q, qd) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
        let n = arm.inertia_derivative(&q, &qd) - 2.0 * arm.coriolis(&q, &qd);
        let sym = n + n.transpose();
        prop_assert!(sym.abs().max() < 1e-12, "M' - 2C + (M' - 2C)^T = {}", sym);
        // And x^T (M' - 2C) x = 0 for any x.
        prop_assert!(qd.dot(&(n * qd)).abs() < 1e-9);
    }

    #[test]
    fn inertia_derivative_matches_finite_difference(q2 in angle(), v2 in rate()) {
        let arm = TwoLinkArm::default();
        let h = 1e-6;
        let m = |x: f64| arm.inertia(&Vector2::new(0.0, x));
        let fd = (m(q2 + h * v2) - m(q2 - h * v2)) / (2.0 * h);
        let md = arm.inertia_derivative(&Vector2::new(0.0, q2), &Vector2::new(0.0, v2));
        prop_assert!((fd - md).abs().max() < 1e-6 * (1.0 + v2.abs()));
    }

    #[test]
    fn fast_acceleration_equals_reference(q1 in angle(), q2 in angle(), v1 in rate(), v2 in rate(),
                                          t in 0.0..100.0f64, tau1 in -50.0..50.0f64, tau2 in -50.0..50.0f64) {
        struct Reference(TwoLinkArm);
        impl Arm<2> for Reference {
            fn inertia(&self, q: &Vector2<f64>) -> nalgebra::Matrix2<f64> { self.0.inertia(q) }
            fn inertia_derivative(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> nalgebra::Matrix2<f64> { self.0.inertia_derivative(q, qd) }
            fn coriolis(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> nalgebra::Matrix2<f64> { self.0.coriolis(q, qd) }
            fn gravity(&self, q: &Vector2<f64>) -> Vector2<f64> { self.0.gravity(q) }
            fn friction(&self, qd: &Vector2<f64>) -> Vector2<f64> { self.0.friction(qd) }
            fn disturbance(&self, t: f64, q: &Vector2<f64>, qd: &Vector2<f64>) -> Vector2<f64> { self.0.disturbance(t, q, qd) }
            fn inertia_eigenvalue_bounds(&self) -> (f64, f64) { self.0.inertia_eigenvalue_bounds() }
        }
        let arm = TwoLinkArm::default();
        let (q, qd, tau) = (Vector2::new(q1, q2), Vector2::new(v1, v2), Vector2::new(tau1, tau2));
        let fast = arm.acceleration(t, &q, &qd, &tau);
        let slow = Reference(arm).acceleration(t, &q, &qd, &tau);
        prop_assert!((fast - slow).abs().max() <= 1e-9 * (1.0 + slow.abs().max()), "{} vs {}", fast, slow);
    }

    #[test]
    fn beta_and_its_derivative_are_continuous_at_mu(mu in 1e-6..1e-1f64, g2 in 0.05..0.95f64, sign in prop::bool::ANY) {
        let p = SurfaceParams { mu, g2, ..SurfaceParams::default() };
        let s = SlidingSurface::new(SurfaceKind::Nftsm, p);
        let x = if sign { mu } else { -mu };
        let eps = mu * 1e-9;
        let (inside, outside) = (x * (1.0 - 1e-9), x * (1.0 + 1e-9));
        let scale_b = s.beta(x).abs();
        prop_assert!((s.beta(inside) - s.beta(outside)).abs() <= 1e-7 * scale_b, "beta jumps at mu");
        let scale_d = s.beta_prime(x).abs();
        prop_assert!((s.beta_prime(inside) - s.beta_prime(outside)).abs() <= 1e-6 * scale_d, "beta' jumps at mu");
        // beta' is the derivative of beta on both sides of the switch.
        for e in [inside - 10.0 * eps, outside + 10.0 * eps] {
            let fd = (s.beta(e + eps) - s.beta(e - eps)) / (2.0 * eps);
            prop_assert!((fd - s.beta_prime(e)).abs() <= 1e-4 * scale_d);
        }
    }

    #[test]
    fn fuzzy_basis_is_a_finite_partition_of_unity(z in prop::collection::vec(-1e6..1e6f64, 10)) {
        let b = fuzzy_basis(z.iter().copied());
        prop_assert!(b.iter().all(|v| v.is_finite() && *v >= 0.0));
        prop_assert!((b.sum() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sliding_time_closed_form_equals_quadrature(log_e0 in -8.0..3.0f64, g1 in 1.2..6.0f64, g2 in 0.1..0.95f64,
                                                 a1 in 0.1..50.0f64, a2 in 0.1..50.0f64) {
        let law = SlidingLaw { a1, g1, a2, g2 };
        let e0 = 10f64.powf(log_e0);
        let closed = law.sliding_time(e0);
        let quad = law.sliding_time_quadrature(e0);
        prop_assert!(((closed - quad) / quad).abs() < 1e-9, "e0 = {e0}: closed {closed} vs quadrature {quad}");
    }
}

#[test]
fn sliding_time_of_the_paper_matches_quadrature_over_a_range() {
    let law = SlidingLaw { a1: 10.0, g1: 4.0, a2: 5.0, g2: 5.0 / 7.0 };
    for i in 0..=200 {
        let e0 = 1e-6 * 10f64.powf(f64::from(i) * 0.04); // 1e-6 .. 100 rad
        let (closed, quad) = (law.sliding_time(e0), law.sliding_time_quadrature(e0));
        assert!(((closed - quad) / quad).abs() < 1e-9, "e0 = {e0}: {closed} vs {quad}");
    }
}

#[test]
fn rk4_conserves_energy_without_torque_friction_or_disturbance() {
    let arm = TwoLinkArm::new(TwoLinkParams {
        viscous_nms_per_rad: [0.0, 0.0],
        coulomb_nm: [0.0, 0.0],
        disturbance_gain: 0.0,
        ..TwoLinkParams::default()
    });
    let energy = |s: &ArmState<2>| arm.kinetic_energy(&s.q, &s.qd) + arm.potential_energy(&s.q);
    for (q0, qd0) in [([0.3, 0.5], [0.0, 0.0]), ([-1.0, 2.0], [1.5, -2.0]), ([0.0, 0.0], [3.0, 3.0])] {
        let mut s = ArmState { q: Vector2::from(q0), qd: Vector2::from(qd0) };
        let e0 = energy(&s);
        let dt = 1e-3;
        for k in 0..1000 {
            s = rk4_zoh(&arm, &s, f64::from(k) * dt, dt, 10, &Vector2::zeros(), |_, _, _| Vector2::zeros());
        }
        let drift = ((energy(&s) - e0) / e0.abs().max(1.0)).abs();
        assert!(drift < 1e-6, "energy drifted by {drift:e} from {q0:?}, {qd0:?}");
    }
}
