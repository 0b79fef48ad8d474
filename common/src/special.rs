//! The Gauss hypergeometric function `2F1(a, b; c; z)` for real `z < 1`, as needed
//! by Theorem 2's closed-form sliding time (MODEL §9), where `z <= 0`.
//!
//! Evaluation regions:
//! - `-1/2 <= z < 1`: the defining series `sum (a)_k (b)_k / ((c)_k k!) z^k`;
//! - `-R <= z < -1/2`: Pfaff's transformation (DLMF 15.8.1)
//!   `2F1(a,b;c;z) = (1-z)^(-a) 2F1(a, c-b; c; z/(z-1))`, whose argument lies in
//!   `[1/3, R/(R+1)]`;
//! - `z < -R`: the `1/z` continuation (DLMF 15.8.2), which needs `b - a` not an
//!   integer; when it is, Pfaff is used there too, which converges ever more
//!   slowly as `z → -∞` (its argument tends to 1): a series that has not converged
//!   within its term budget returns NaN rather than a wrong number. Theorem 2 meets
//!   that case only for FTSM (`2F1(1, 1; 2; z)`), which it evaluates in closed form.
//!
//! `R = 10` keeps every series argument at most `10/11` in magnitude.

/// Beyond `-R` the `1/z` continuation is used.
const PFAFF_LIMIT: f64 = 10.0;
/// Relative size of the last term at which a series stops.
const SERIES_EPS: f64 = 1e-17;
/// A generous bound on series terms (for |z| <= 10/11, about 450 terms reach 1e-17).
const MAX_TERMS: usize = 100_000;

/// `2F1(a, b; c; z)` for real `z < 1` and `c` not a non-positive integer.
/// Returns NaN outside that domain.
pub fn hyp2f1(a: f64, b: f64, c: f64, z: f64) -> f64 {
    if z.is_nan() || z >= 1.0 || (c <= 0.0 && c.fract() == 0.0) {
        return f64::NAN;
    }
    if z >= -0.5 {
        series(a, b, c, z)
    } else if z >= -PFAFF_LIMIT || (b - a).fract() == 0.0 {
        (1.0 - z).powf(-a) * series(a, c - b, c, z / (z - 1.0))
    } else {
        inverse_z(a, b, c, z)
    }
}

fn series(a: f64, b: f64, c: f64, z: f64) -> f64 {
    let mut term = 1.0;
    let mut sum = 1.0;
    for k in 0..MAX_TERMS {
        let kf = k as f64;
        term *= (a + kf) * (b + kf) / ((c + kf) * (kf + 1.0)) * z;
        sum += term;
        if term.abs() <= SERIES_EPS * sum.abs() {
            return sum;
        }
    }
    f64::NAN
}

/// DLMF 15.8.2 for `z < 0`:
/// `Γ(c)Γ(b-a)/(Γ(b)Γ(c-a)) (-z)^-a F(a, a-c+1; a-b+1; 1/z)
///  + Γ(c)Γ(a-b)/(Γ(a)Γ(c-b)) (-z)^-b F(b, b-c+1; b-a+1; 1/z)`.
fn inverse_z(a: f64, b: f64, c: f64, z: f64) -> f64 {
    let g = libm::tgamma;
    let rg = |x: f64| {
        // 1/Γ is 0 at the poles of Γ.
        if x <= 0.0 && x.fract() == 0.0 { 0.0 } else { 1.0 / g(x) }
    };
    let w = 1.0 / z;
    let t1 = g(c) * g(b - a) * rg(b) * rg(c - a) * (-z).powf(-a) * series(a, a - c + 1.0, a - b + 1.0, w);
    let t2 = g(c) * g(a - b) * rg(a) * rg(c - b) * (-z).powf(-b) * series(b, b - c + 1.0, b - a + 1.0, w);
    t1 + t2
}

#[cfg(test)]
mod tests {
    //! Known closed forms of `2F1` across every evaluation region; a wrong
    //! transformation or a sign slip in one region breaks the matching case.
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        ((a - b) / b).abs() <= tol
    }

    #[test]
    fn log_identity_in_every_region() {
        // 2F1(1, 1; 2; z) = -ln(1 - z)/z.
        // b - a = 0 is the integer case: Pfaff serves beyond R until its budget ends.
        for z in [-0.3, 0.4, -0.9, -5.0, -9.99, -10.5, -1e3] {
            let want = -(1.0f64 - z).ln() / z;
            assert!(close(hyp2f1(1.0, 1.0, 2.0, z), want, 1e-13), "z = {z}");
        }
        assert!(hyp2f1(1.0, 1.0, 2.0, -1e8).is_nan(), "an unconverged series must not pass for a value");
    }

    #[test]
    fn arctan_identity_in_every_region() {
        // 2F1(1/2, 1; 3/2; -x²) = arctan(x)/x; here b - a = 1/2, so z < -R uses 1/z.
        for x in [0.1f64, 0.7, 1.5, 3.0, 3.2, 40.0, 1e4] {
            let want = x.atan() / x;
            assert!(close(hyp2f1(0.5, 1.0, 1.5, -x * x), want, 1e-13), "x = {x}");
        }
    }

    #[test]
    fn binomial_identity() {
        // 2F1(a, b; b; z) = (1 - z)^(-a).
        for z in [-0.2, -3.0, -50.0] {
            assert!(close(hyp2f1(0.3, 0.77, 0.77, z), (1.0f64 - z).powf(-0.3), 1e-13), "z = {z}");
        }
    }

    #[test]
    fn outside_the_domain_is_nan() {
        assert!(hyp2f1(1.0, 1.0, 2.0, 1.0).is_nan());
        assert!(hyp2f1(1.0, 1.0, -2.0, 0.1).is_nan());
    }
}
