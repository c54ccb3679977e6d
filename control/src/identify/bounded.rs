//! Decompositions with a bound on their work, for records whose values may not be finite.

/// The most sweeps an SVD or eigen-decomposition of identification takes before it gives up
/// (nalgebra's own default is no limit; its tolerances are kept: 5 eps for an SVD, eps for an
/// eigen-decomposition).
pub(super) const SVD_SWEEPS: usize = 1000;

/// The SVD of `a` within [`SVD_SWEEPS`], `None` when `a` is not finite (nalgebra's unbounded
/// SVD never returns on such data: a record whose huge values overflow) or it did not settle.
pub(super) fn bounded_svd(
    a: nalgebra::DMatrix<f64>,
) -> Option<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    a.try_svd(true, true, 5.0 * f64::EPSILON, SVD_SWEEPS)
}
