//! The shipped plant: a planar 2-link arm with point masses at the link tips (MODEL §1,
//! paper eq. 39-41).

use std::cell::Cell;

use nalgebra::{Matrix2, SymmetricEigen};

use super::{Arm, Joints};

/// Physical parameters of [`TwoLinkArm`]. Defaults are the paper's (MODEL §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkParams {
    /// Tip mass of link 1, `m1` (kg). Paper: 0.5.
    pub m1_kg: f64,
    /// Tip mass of link 2, `m2` (kg). Paper: 1.0.
    pub m2_kg: f64,
    /// Length of link 1, `l1` (m). Paper: 1.0.
    pub l1_m: f64,
    /// Length of link 2, `l2` (m). Paper: 0.8.
    pub l2_m: f64,
    /// Gravitational acceleration `g0` (m/s²). Paper: 9.81.
    pub g0_m_s2: f64,
    /// Viscous friction `fd1, fd2` (N m s/rad). Paper: (3, 4).
    pub viscous_nms_per_rad: [f64; 2],
    /// Coulomb friction `k1, k2` (N m), acting on the sign of velocity. Paper: (5, 4).
    pub coulomb_nm: [f64; 2],
    /// Gain of the disturbance `tau_d = gain sin(t) [q1 q1', q2 q2']`. Paper: 0.3.
    pub disturbance_gain: f64,
}

impl Default for TwoLinkParams {
    fn default() -> Self {
        Self {
            m1_kg: 0.5,
            m2_kg: 1.0,
            l1_m: 1.0,
            l2_m: 0.8,
            g0_m_s2: 9.81,
            viscous_nms_per_rad: [3.0, 4.0],
            coulomb_nm: [5.0, 4.0],
            disturbance_gain: 0.3,
        }
    }
}

/// The planar 2-link arm of MODEL §1, joint angles measured from the horizontal.
#[derive(Debug, Clone)]
pub struct TwoLinkArm {
    p: TwoLinkParams,
    /// Memo of `(t, sin t)` for the disturbance: RK4 evaluates the same stage time
    /// twice (k2, k3) and a sub-step's end is the next one's start, so half of the
    /// `sin` calls are repeats. Returns the very same bits as recomputing.
    sin_t: Cell<(f64, f64)>,
    /// `(m1+m2) l1² + m2 l2²`: the constant part of `M11`.
    a: f64,
    /// `m2 l1 l2`: the coefficient of `cos q2` and `sin q2`.
    b: f64,
    /// `m2 l2²`: `M22`.
    d: f64,
}

impl TwoLinkArm {
    /// Builds the arm from its parameters (validated by the scenario loader).
    pub fn new(p: TwoLinkParams) -> Self {
        let a = (p.m1_kg + p.m2_kg) * p.l1_m * p.l1_m + p.m2_kg * p.l2_m * p.l2_m;
        let b = p.m2_kg * p.l1_m * p.l2_m;
        let d = p.m2_kg * p.l2_m * p.l2_m;
        Self { p, sin_t: Cell::new((f64::NAN, f64::NAN)), a, b, d }
    }

    /// The parameters this arm was built from.
    pub fn params(&self) -> &TwoLinkParams {
        &self.p
    }

    /// Potential energy `(m1+m2) g0 l1 sin q1 + m2 g0 l2 sin(q1+q2)` (J), whose
    /// gradient is `g(q)`; with the kinetic energy it is conserved when torque,
    /// friction and disturbance are zero.
    pub fn potential_energy(&self, q: &Joints<2>) -> f64 {
        let p = &self.p;
        (p.m1_kg + p.m2_kg) * p.g0_m_s2 * p.l1_m * q[0].sin()
            + p.m2_kg * p.g0_m_s2 * p.l2_m * (q[0] + q[1]).sin()
    }

    #[inline]
    fn inertia_from_cos(&self, c2: f64) -> Matrix2<f64> {
        let m12 = self.d + self.b * c2;
        Matrix2::new(self.a + 2.0 * self.b * c2, m12, m12, self.d)
    }
}

/// Two arms are equal when their parameters are (the memo is not part of the model).
impl PartialEq for TwoLinkArm {
    fn eq(&self, other: &Self) -> bool {
        self.p == other.p
    }
}

impl Default for TwoLinkArm {
    fn default() -> Self {
        Self::new(TwoLinkParams::default())
    }
}

impl Arm<2> for TwoLinkArm {
    fn inertia(&self, q: &Joints<2>) -> Matrix2<f64> {
        self.inertia_from_cos(q[1].cos())
    }

    fn inertia_derivative(&self, q: &Joints<2>, qd: &Joints<2>) -> Matrix2<f64> {
        // d/dt cos q2 = -sin q2 q2', so M11' = -2h q2', M12' = -h q2', M22' = 0.
        let h = self.b * q[1].sin();
        Matrix2::new(-2.0 * h * qd[1], -h * qd[1], -h * qd[1], 0.0)
    }

    fn coriolis(&self, q: &Joints<2>, qd: &Joints<2>) -> Matrix2<f64> {
        let h = self.b * q[1].sin();
        Matrix2::new(-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0)
    }

    fn gravity(&self, q: &Joints<2>) -> Joints<2> {
        let p = &self.p;
        let c1 = q[0].cos();
        let c12 = (q[0] + q[1]).cos();
        Joints::<2>::new(
            (p.m1_kg + p.m2_kg) * p.g0_m_s2 * p.l1_m * c1 + p.m2_kg * p.g0_m_s2 * p.l2_m * c12,
            p.m2_kg * p.g0_m_s2 * p.l2_m * c12,
        )
    }

    #[inline]
    fn friction(&self, qd: &Joints<2>) -> Joints<2> {
        let p = &self.p;
        Joints::<2>::new(
            p.viscous_nms_per_rad[0] * qd[0] + p.coulomb_nm[0] * crate::sig::sign(qd[0]),
            p.viscous_nms_per_rad[1] * qd[1] + p.coulomb_nm[1] * crate::sig::sign(qd[1]),
        )
    }

    #[inline]
    fn disturbance(&self, t: f64, q: &Joints<2>, qd: &Joints<2>) -> Joints<2> {
        let (t_memo, sin_memo) = self.sin_t.get();
        let sin_t = if t_memo == t {
            sin_memo
        } else {
            let v = t.sin();
            self.sin_t.set((t, v));
            v
        };
        let s = self.p.disturbance_gain * sin_t;
        Joints::<2>::new(s * q[0] * qd[0], s * q[1] * qd[1])
    }

    /// `M` depends on `q2` through `c = cos q2` only: `tr M = A + D + 2Bc` is largest
    /// and `det M = AD - D² - B²c²` smallest at `c = 1`, so both the largest
    /// `λmax` and the smallest `λmin` over all configurations occur at `q2 = 0`.
    fn inertia_eigenvalue_bounds(&self) -> (f64, f64) {
        let eig = SymmetricEigen::new(self.inertia_from_cos(1.0)).eigenvalues;
        (eig.min(), eig.max())
    }

    /// The same equation as the trait's default, with the trigonometry shared and the
    /// 2×2 system solved in closed form (it runs 40 times a tick).
    #[inline]
    fn acceleration(&self, t: f64, q: &Joints<2>, qd: &Joints<2>, tau_applied: &Joints<2>) -> Joints<2> {
        let p = &self.p;
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let c12 = c1 * c2 - s1 * s2;
        let h = self.b * s2;
        let m11 = self.a + 2.0 * self.b * c2;
        let m12 = self.d + self.b * c2;
        let m22 = self.d;
        let coriolis = Joints::<2>::new(-h * qd[1] * qd[0] - h * (qd[0] + qd[1]) * qd[1], h * qd[0] * qd[0]);
        let g2 = p.m2_kg * p.g0_m_s2 * p.l2_m * c12;
        let gravity = Joints::<2>::new((p.m1_kg + p.m2_kg) * p.g0_m_s2 * p.l1_m * c1 + g2, g2);
        let rhs = tau_applied - coriolis - self.friction(qd) - gravity - self.disturbance(t, q, qd);
        let det = m11 * m22 - m12 * m12;
        Joints::<2>::new((m22 * rhs[0] - m12 * rhs[1]) / det, (m11 * rhs[1] - m12 * rhs[0]) / det)
    }
}
