//! The fuzzy approximator `G_hat = theta^T varsigma(Z)` (MODEL §4, paper eq. 2-3, 18).
//!
//! Five rules share one Gaussian set per rule across every input:
//! `mu_j(z) = exp(-(z - c_j)² / 2)` with centres `c = (-4, -2, 0, 2, 4)`. Rule `j`
//! fires with `w_j = prod_i mu_j(Z_i)` and the basis is `varsigma_j = w_j / sum_k w_k`.
//! The product underflows to `0/0` for inputs far from every centre, so the basis is
//! computed as a softmax of `log w_j = -sum_i (Z_i - c_j)² / 2`, the largest
//! logarithm subtracted before exponentiating: the result is a partition of unity
//! for every finite input.

use nalgebra::{SMatrix, SVector};

use crate::plant::Joints;

/// Number of fuzzy rules (MODEL §4).
pub const RULES: usize = 5;

/// Centres `c_j` of the rules' Gaussian sets (MODEL §4).
pub const CENTRES: [f64; RULES] = [-4.0, -2.0, 0.0, 2.0, 4.0];

/// The normalised fuzzy basis `varsigma(Z)` for the input vector `Z` given as a
/// sequence of numbers (MODEL §4). One pass, no allocation.
#[inline]
pub fn fuzzy_basis<I: IntoIterator<Item = f64>>(z: I) -> SVector<f64, RULES> {
    let mut log_w = SVector::<f64, RULES>::zeros();
    for zi in z {
        for (j, c) in CENTRES.iter().enumerate() {
            let d = zi - c;
            log_w[j] -= 0.5 * d * d;
        }
    }
    let max = log_w.max();
    let w = log_w.map(|l| (l - max).exp());
    w / w.sum()
}

/// The approximator's input `Z` (MODEL §4): the remote (delayed) `q, q', q''`, then
/// the local `q, q'`, flattened joint by joint within each block.
#[inline]
pub fn fuzzy_input<'a, const N: usize>(
    remote_q: &'a Joints<N>,
    remote_qd: &'a Joints<N>,
    remote_qdd: &'a Joints<N>,
    local_q: &'a Joints<N>,
    local_qd: &'a Joints<N>,
) -> impl Iterator<Item = f64> + 'a {
    [remote_q, remote_qd, remote_qdd, local_q, local_qd].into_iter().flat_map(|b| b.iter().copied())
}

/// `G_hat = theta^T varsigma` (one value per joint), `theta` being `RULES × N`.
#[inline]
pub fn fuzzy_output<const N: usize>(
    theta: &SMatrix<f64, RULES, N>,
    basis: &SVector<f64, RULES>,
) -> Joints<N> {
    theta.tr_mul(basis)
}

/// The paper's initial weights (MODEL §4): column `j` belongs to joint `j`.
pub fn paper_theta0() -> SMatrix<f64, RULES, 2> {
    SMatrix::<f64, RULES, 2>::from_columns(&[
        SVector::<f64, RULES>::from([0.01, 0.01, 0.02, 0.01, 0.02]),
        SVector::<f64, RULES>::from([0.001, 0.01, 0.02, 0.03, 0.01]),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_at_a_centre_prefers_that_rule() {
        let b = fuzzy_basis([2.0; 10]);
        assert!((b.sum() - 1.0).abs() < 1e-15);
        assert_eq!(b.imax(), 3);
    }

    #[test]
    fn naive_product_would_underflow_but_softmax_does_not() {
        let z = [1e6; 10];
        // exp(-(1e6+4)²/2) is 0 in f64: the naive ratio is 0/0.
        assert_eq!((-(1e6f64 + 4.0).powi(2) / 2.0).exp(), 0.0);
        let b = fuzzy_basis(z);
        assert!(b.iter().all(|v| v.is_finite()));
        assert!((b[4] - 1.0).abs() < 1e-15);
    }
}
