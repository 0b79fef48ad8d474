//! Element-wise helpers of MODEL.md's notation section.
//!
//! `sig(x)^a = |x|^a sign(x)` and `sign(0) = 0`. Rust's `f64::signum` returns
//! `1.0` for `+0.0`, which is why [`sign`] exists.

use nalgebra::SVector;

/// `sign(x)` with `sign(0) = 0` (MODEL notation). NaN stays NaN.
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x * 0.0
    }
}

/// `sig(x)^a = |x|^a sign(x)` for one scalar (MODEL notation).
#[inline]
pub fn sig(x: f64, a: f64) -> f64 {
    if x == 0.0 { 0.0 } else { x.abs().powf(a) * sign(x) }
}

/// [`sign`] applied per element.
#[inline]
pub fn sign_vec<const N: usize>(x: &SVector<f64, N>) -> SVector<f64, N> {
    x.map(sign)
}

/// [`sig`] applied per element.
#[inline]
pub fn sig_vec<const N: usize>(x: &SVector<f64, N>, a: f64) -> SVector<f64, N> {
    x.map(|v| sig(v, a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_of_zero_is_zero() {
        assert_eq!(sign(0.0), 0.0);
        assert_eq!(sign(-0.0), 0.0);
        assert_eq!(sign(3.0), 1.0);
        assert_eq!(sign(-1e-300), -1.0);
        assert!(sign(f64::NAN).is_nan());
    }

    #[test]
    fn sig_is_odd_and_matches_power() {
        assert_eq!(sig(0.0, 0.5), 0.0);
        assert!((sig(4.0, 0.5) - 2.0).abs() < 1e-15);
        assert!((sig(-4.0, 0.5) + 2.0).abs() < 1e-15);
    }
}
