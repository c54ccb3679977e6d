//! The initial estimate: an equation-error fit of the discrete plant on the excited DFT lines
//! of one period of the periodic multisine, mapped back to `p1..p8` through a matrix logarithm.
//!
//! At an excited line the signals are strong and the noise, spread over every bin, is weak, so
//! the fit is nearly unbiased where a time-domain equation error (quantised trackball speeds in
//! the regressors) is useless. With one sample of input delay the discrete plant on
//! `s = [tilt, pos', tilt']` is `s(k+1) = Ad s(k) + Bd u(k-1)`, so on each line
//! `z S = Ad S + Bd V` with `V` the DFT of `u(k-1)`: four real unknowns per row and two real
//! equations per line.

use std::f64::consts::PI;

use nalgebra::{Complex, DMatrix, DVector, Matrix4};

use super::experiment::PlaneRecord;
use super::spectrum::PeriodSpectrum;

/// DFT of a real sequence at a bin (for a record of `n` samples), the plain sum (the tests'
/// reference for [`super::spectrum`]).
#[cfg(test)]
pub(crate) fn dft(values: impl Iterator<Item = f64>, bin: usize, n: usize) -> Complex<f64> {
    let w = -2.0 * PI * bin as f64 / n as f64;
    let mut acc = Complex::new(0.0, 0.0);
    for (k, v) in values.enumerate() {
        let (s, c) = (w * k as f64).sin_cos();
        acc += Complex::new(c * v, s * v);
    }
    acc
}

/// The matrix logarithm by the Gregory series `2 sum Y^(2n+1) / (2n+1)`, `Y = (M - I)(M + I)^-1`
/// (it converges when no eigenvalue of `M` is on the negative real axis).
fn logm(m: &Matrix4<f64>) -> Option<Matrix4<f64>> {
    let ident = Matrix4::identity();
    let y = (m - ident) * (m + ident).try_inverse()?;
    let y2 = y * y;
    let mut term = y;
    let mut sum = y;
    for n in 1..400 {
        term *= y2;
        let add = term / (2 * n + 1) as f64;
        sum += add;
        if add.norm() < 1e-16 * sum.norm().max(1e-300) {
            return Some(sum * 2.0);
        }
    }
    None
}

/// `p1..p8` from the excited lines of one period of a record, or `None` when the fit is
/// singular or the discrete model has no real logarithm.
pub fn frequency_domain_estimate(
    record: &PlaneRecord,
    start: usize,
    n: usize,
    bins: &[usize],
    ts: f64,
) -> Option<[f64; 8]> {
    estimate_from_spectrum(&PeriodSpectrum::of(record, start, n), bins, ts)
}

/// [`frequency_domain_estimate`] from the period's spectrum.
pub fn estimate_from_spectrum(
    spectrum: &PeriodSpectrum,
    bins: &[usize],
    ts: f64,
) -> Option<[f64; 8]> {
    let n = spectrum.n;
    if bins.iter().any(|&b| b > n / 2) {
        return None;
    }
    let spectra: Vec<([Complex<f64>; 3], Complex<f64>)> = bins
        .iter()
        .map(|&b| (spectrum.y(b), spectrum.u_delayed(b)))
        .collect();
    let mut ad = Matrix4::<f64>::identity();
    for row in 0..3 {
        // z S_row = sum_j a_j S_j + b z^-1 U, split into real and imaginary equations.
        let mut a = DMatrix::<f64>::zeros(2 * spectra.len(), 4);
        let mut rhs = DVector::<f64>::zeros(2 * spectra.len());
        for (i, (s, u)) in spectra.iter().enumerate() {
            let w = 2.0 * PI * bins[i] as f64 / n as f64;
            let z = Complex::new(w.cos(), w.sin());
            let lhs = z * s[row];
            // `u` is already the DFT of the delayed command u(k-1).
            let regressors = [s[0], s[1], s[2], *u];
            for (j, r) in regressors.iter().enumerate() {
                a[(2 * i, j)] = r.re;
                a[(2 * i + 1, j)] = r.im;
            }
            rhs[2 * i] = lhs.re;
            rhs[2 * i + 1] = lhs.im;
        }
        if !rhs.iter().all(|v| v.is_finite()) {
            return None;
        }
        let solution = super::bounded_svd(a)?.solve(&rhs, 1e-12).ok()?;
        for j in 0..4 {
            ad[(row, j)] = solution[j];
        }
    }
    let continuous = logm(&ad)? / ts;
    if !continuous.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Rows: [tilt, pos', tilt'] columns [tilt, pos', tilt', u].
    let c = continuous;
    Some([
        c[(1, 0)],
        c[(1, 1)],
        c[(1, 3)],
        c[(2, 0)],
        c[(2, 1)],
        c[(2, 3)],
        c[(1, 2)],
        c[(2, 2)],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_that_overflow_the_dft_give_no_estimate_and_return() {
        // Finite samples whose DFT overflows: the SVD of the infinite regressors would never
        // return (nalgebra's unbounded sweeps); the estimate refuses instead.
        let n = 400;
        let record = PlaneRecord {
            d: (0..n)
                .map(|k| if k % 2 == 0 { 1e308 } else { -1e308 })
                .collect(),
            x: (0..n)
                .map(|k| {
                    let v = if k % 3 == 0 { 1e308 } else { -1e308 };
                    [0.0, v, v, v]
                })
                .collect(),
            u: vec![1e308; n],
            ..PlaneRecord::default()
        };
        assert!(frequency_domain_estimate(&record, 0, 200, &[1, 2, 3, 4, 5], 0.005).is_none());
    }
}
