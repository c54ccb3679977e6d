//! The discrete-time LQR: the discrete algebraic Riccati equation solved by the structure-
//! preserving doubling algorithm, and the gain `K = (R + B'PB)^-1 B'PA` for `u = -K x`.

use nalgebra::{SMatrix, SVector};

/// Why no gain came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    /// A matrix to invert was singular (the system is not stabilizable with these weights).
    #[error("the Riccati iteration hit a singular matrix (is the model stabilizable?)")]
    Singular,
    /// The iteration did not settle.
    #[error("the Riccati iteration did not converge in {0} doublings")]
    NoConvergence(usize),
    /// A weight is negative or not finite.
    #[error("LQR weights must be finite, Q >= 0 and R > 0")]
    BadWeights,
}

/// A designed gain with its Riccati solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr<const N: usize> {
    /// `u = -K x`.
    pub k: SVector<f64, N>,
    /// The Riccati solution.
    pub p: SMatrix<f64, N, N>,
    /// Largest relative residual of the Riccati equation.
    pub residual: f64,
    /// Largest eigenvalue magnitude of `A - B K`.
    pub max_abs_eig: f64,
}

/// Solves the DARE `P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q` for one input and designs `K`.
///
/// # Errors
/// [`LqrError`] for bad weights, a singular step or no convergence.
pub fn dlqr<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    q: &SVector<f64, N>,
    r: f64,
) -> Result<Lqr<N>, LqrError> {
    if !(r.is_finite() && r > 0.0) || q.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(LqrError::BadWeights);
    }
    let qm = SMatrix::<f64, N, N>::from_diagonal(q);
    let limit = 60;
    let hk =
        riccati_by_doubling(a, &(b * b.transpose() / r), &qm, 1e-14, limit).map_err(
            |e| match e {
                Doubling::Singular => LqrError::Singular,
                Doubling::NoConvergence => LqrError::NoConvergence(limit),
            },
        )?;
    let p = hk;
    let s = r + (b.transpose() * p * b)[(0, 0)];
    let k = (b.transpose() * p * a / s).transpose();
    let residual_m = a.transpose() * p * a - a.transpose() * p * b * k.transpose() + qm - p;
    let residual = residual_m.norm() / p.norm().max(1e-300);
    let closed = a - b * k.transpose();
    let max_abs_eig = spectral_radius(&closed);
    Ok(Lqr {
        k,
        p,
        residual,
        max_abs_eig,
    })
}

/// Why [`riccati_by_doubling`] gave no solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Doubling {
    /// A matrix to invert was singular, or the iterates stopped being finite.
    Singular,
    /// The iterates did not settle within the limit.
    NoConvergence,
}

/// The stabilising solution `P` of the discrete Riccati equation `P = A' P A - A' P B (R + B' P
/// B)^-1 B' P A + Q`, given as `a = A`, `g = B R^-1 B'`, `h = Q`, by the structure-preserving
/// doubling algorithm (quadratic convergence): it stops when an iterate changes `P` by less
/// than `tolerance` relative, after at most `limit` doublings. The estimator's equation is the
/// same one of the dual system (`A'`, `C' R^-1 C`).
///
/// # Errors
/// [`Doubling`].
pub fn riccati_by_doubling<const N: usize>(
    a: &SMatrix<f64, N, N>,
    g: &SMatrix<f64, N, N>,
    h: &SMatrix<f64, N, N>,
    tolerance: f64,
    limit: usize,
) -> Result<SMatrix<f64, N, N>, Doubling> {
    let ident = SMatrix::<f64, N, N>::identity();
    let (mut ak, mut gk, mut hk) = (*a, *g, *h);
    for _ in 0..limit {
        let w_inv = (ident + gk * hk).try_inverse().ok_or(Doubling::Singular)?;
        let a_w = ak * w_inv;
        let g_next = gk + a_w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w_inv * ak;
        let change = (h_next - hk).norm() / h_next.norm().max(1e-300);
        ak = a_w * ak;
        gk = (g_next + g_next.transpose()) * 0.5;
        hk = (h_next + h_next.transpose()) * 0.5;
        if !hk.iter().all(|v| v.is_finite()) {
            return Err(Doubling::Singular);
        }
        if change < tolerance {
            return Ok(hk);
        }
    }
    Err(Doubling::NoConvergence)
}

/// Largest eigenvalue magnitude of a square matrix.
pub fn spectral_radius<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    let dynamic = nalgebra::DMatrix::from_iterator(N, N, m.iter().copied());
    dynamic
        .complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Vector1};

    #[test]
    fn the_scalar_textbook_case_gives_the_golden_ratio() {
        // a = 2, b = 1, q = 1, r = 1: p^2 - 4p - 1 = 0, p = 2 + sqrt 5, K = 2p / (1 + p).
        let lqr = dlqr(
            &Matrix1::new(2.0),
            &Vector1::new(1.0),
            &Vector1::new(1.0),
            1.0,
        )
        .unwrap();
        let p = 2.0 + 5f64.sqrt();
        assert!((lqr.p[(0, 0)] - p).abs() < 1e-12);
        assert!((lqr.k[0] - (1.0 + 5f64.sqrt()) / 2.0).abs() < 1e-12);
        assert!(lqr.max_abs_eig < 1.0);
    }

    #[test]
    fn bad_weights_are_refused() {
        let err = dlqr(
            &Matrix1::new(2.0),
            &Vector1::new(1.0),
            &Vector1::new(1.0),
            0.0,
        );
        assert_eq!(err.unwrap_err(), LqrError::BadWeights);
    }
}
