//! What one period of a record says at the excited lines: the DFTs of `d` and of the measured
//! outputs there, and the noise's 3x3 covariance at each line, estimated from the neighbouring
//! bins that no line excites by the local polynomial method (Pintelon, Schoukens et al., 2010).
//!
//! In periodic steady state the bins beside a line hold the noise alone, but the first period
//! of a record is not quite in steady state: what is left of the loop's start (its slowest
//! closed-loop pole has a 2 s time constant on the default plant, against a 5 s lead-in) leaks
//! into every bin as a term that is smooth in frequency, the same in every run. Beside the
//! 0.43 Hz line it is a third of the ball speed's power (13-16 % beside 0.64 and 0.70 Hz), so
//! the plain mean of the bins' power overstates the noise there, and at the lines it biases the
//! estimate (p1 by +0.7 % on average). Here each channel's DFT over the bins beside a line is fitted by a
//! polynomial of degree [`DEGREE`] in the bin offset: the residuals give the noise's
//! covariance (with the degrees of freedom the fit leaves), the polynomial's value at the line
//! the leakage there, which is removed from the line. A stationary noise's DFT is nearly
//! uncorrelated from bin to bin and smooth in its level across bins.
//!
//! This is what a frequency-domain fit and the parameters' uncertainty need, and its cost is the
//! period's FFT ([`PeriodSpectrum`]), whatever the model.

use std::f64::consts::PI;

use nalgebra::{Matrix3, SMatrix};

use super::experiment::PlaneRecord;
use super::frequency_response::C64;
use super::spectrum::PeriodSpectrum;

/// Bins on each side of a line whose DFTs estimate the noise at the line.
pub const NEIGHBOURS: usize = 10;
/// Degree of the polynomial in the bin offset fitted to the bins beside a line (the leakage
/// of the record's transient); 2, as the local polynomial method usually takes it.
pub const DEGREE: usize = 2;

/// The noise bins beside the line `bin` of the excited `bins` of a period of `n` samples: up to
/// [`NEIGHBOURS`] on each side, neither DC nor Nyquist, no other line.
fn beside(bin: usize, bins: &[usize], n: usize) -> impl Iterator<Item = usize> + '_ {
    let lo = bin.saturating_sub(NEIGHBOURS).max(1);
    // The highest bin below Nyquist: n / 2 - 1 for an even n, (n - 1) / 2 for an odd one.
    let hi = (bin + NEIGHBOURS).min((n - 1) / 2);
    (lo..=hi).filter(move |b| !bins.contains(b))
}

/// The bins of a period's DFT that [`LineData::from_spectrum`] reads for the lines `bins`
/// (those below Nyquist): each line and the bins beside it, sorted, once each.
pub fn bins_read(bins: &[usize], n: usize) -> Vec<usize> {
    let mut read: Vec<usize> = bins
        .iter()
        .filter(|&&b| 2 * b < n)
        .flat_map(|&b| std::iter::once(b).chain(beside(b, bins, n)))
        .collect();
    read.sort_unstable();
    read.dedup();
    read
}

/// One period's DFTs at the excited lines.
#[derive(Debug, Clone, PartialEq)]
pub struct LineData {
    /// Samples in the period.
    pub n: usize,
    /// The excited bins.
    pub bins: Vec<usize>,
    /// `D_k`, the excitation's DFT at each line.
    pub d: Vec<C64>,
    /// `Y_k`, the measured outputs' (tilt, pos', tilt') with the transient's leakage at the
    /// line removed ([`LineData::transient`]).
    pub y: Vec<[C64; 3]>,
    /// The leakage removed from each line: the value at the line of the polynomial fitted to
    /// the bins beside it.
    pub transient: Vec<[C64; 3]>,
    /// `E[N_k N_k^H]`, the noise's covariance in one bin at each line (unnormalised DFT),
    /// from the residuals of the polynomial fit.
    pub noise: Vec<Matrix3<C64>>,
    /// The variance of the leakage estimate at each line, in units of [`LineData::noise`]: the
    /// line with the leakage removed has the noise `(1 + leverage) noise`.
    pub leverage: Vec<f64>,
    /// The degrees of freedom of each noise estimate: the bins used less the polynomial's
    /// coefficients. `dof * noise` is complex Wishart with `dof` degrees of freedom.
    pub dof: Vec<usize>,
}

/// The fit of a polynomial of degree [`DEGREE`] in the bin offset to the DFTs beside a line,
/// each channel on its own (complex coefficients, real regressors).
struct LocalPolynomial {
    /// Its value at the line (offset 0), per channel.
    at_line: [C64; 3],
    /// The residuals' covariance over the degrees of freedom left.
    noise: Matrix3<C64>,
    /// The variance of `at_line` in units of one bin's noise: `[(X^T X)^-1]_00`.
    leverage: f64,
    /// Bins less coefficients.
    dof: usize,
}

impl LocalPolynomial {
    /// `beside`: (offset from the line in units of [`NEIGHBOURS`] bins, the DFTs there).
    /// `None` with 3 degrees of freedom or fewer, or a singular noise covariance.
    fn fit(beside: &[(f64, [C64; 3])]) -> Option<Self> {
        const TERMS: usize = DEGREE + 1;
        let dof = beside.len().checked_sub(TERMS)?;
        if dof <= 3 {
            return None;
        }
        let row = |x: f64| -> [f64; TERMS] { std::array::from_fn(|j| x.powi(j as i32)) };
        let mut xtx = SMatrix::<f64, TERMS, TERMS>::zeros();
        let mut xty = SMatrix::<C64, TERMS, 3>::zeros();
        for (x, v) in beside {
            let r = row(*x);
            for i in 0..TERMS {
                for j in 0..TERMS {
                    xtx[(i, j)] += r[i] * r[j];
                }
                for c in 0..3 {
                    xty[(i, c)] += v[c] * r[i];
                }
            }
        }
        let inverse = xtx.try_inverse()?;
        let coefficients = inverse.map(|v| C64::new(v, 0.0)) * xty;
        let mut noise = Matrix3::<C64>::zeros();
        for (x, v) in beside {
            let r = row(*x);
            let residual = nalgebra::Vector3::from_fn(|c, _| {
                v[c] - (0..TERMS).map(|j| coefficients[(j, c)] * r[j]).sum::<C64>()
            });
            noise += residual * residual.adjoint();
        }
        noise /= C64::new(dof as f64, 0.0);
        // A covariance must be positive definite to weight with (noise-free data is not).
        noise.cholesky()?;
        Some(Self {
            at_line: std::array::from_fn(|c| coefficients[(0, c)]),
            noise,
            leverage: inverse[(0, 0)],
            dof,
        })
    }
}

impl LineData {
    /// The lines `bins` of the period of `n` samples starting at `start`. `None` when a line
    /// is at or past the Nyquist bin, has too few noise bins beside it (its noise estimate
    /// needs more than 3 degrees of freedom: [`LineData::precision_scale`]) or the noise
    /// covariance is singular.
    pub fn of(record: &PlaneRecord, start: usize, n: usize, bins: &[usize]) -> Option<Self> {
        Self::from_spectrum(&PeriodSpectrum::of(record, start, n), bins)
    }

    /// [`LineData::of`] from the period's spectrum.
    pub fn from_spectrum(spectrum: &PeriodSpectrum, bins: &[usize]) -> Option<Self> {
        let n = spectrum.n;
        let count = bins.len();
        let mut data = Self {
            n,
            bins: bins.to_vec(),
            d: Vec::with_capacity(count),
            y: Vec::with_capacity(count),
            transient: Vec::with_capacity(count),
            noise: Vec::with_capacity(count),
            leverage: Vec::with_capacity(count),
            dof: Vec::with_capacity(count),
        };
        for &bin in bins {
            // At or past Nyquist (a bin of an odd n's last half-bin is still below it).
            if 2 * bin >= n {
                return None;
            }
            let beside: Vec<(f64, [C64; 3])> = beside(bin, bins, n)
                .map(|b| {
                    let offset = (b as f64 - bin as f64) / NEIGHBOURS as f64;
                    (offset, spectrum.y(b))
                })
                .collect();
            let local = LocalPolynomial::fit(&beside)?;
            let yk = spectrum.y(bin);
            data.d.push(spectrum.d(bin));
            data.y
                .push(std::array::from_fn(|c| yk[c] - local.at_line[c]));
            data.transient.push(local.at_line);
            data.noise.push(local.noise);
            data.leverage.push(local.leverage);
            data.dof.push(local.dof);
        }
        Some(data)
    }

    /// The noise's covariance at line `i` once the leakage is removed.
    pub fn line_noise(&self, i: usize) -> Matrix3<C64> {
        self.noise[i] * C64::new(1.0 + self.leverage[i], 0.0)
    }

    /// `(dof - 3) / dof` for line `i`: an estimated 3x3 covariance `S` with `dof` degrees of
    /// freedom has `E[S^-1] = dof / (dof - 3) Phi^-1` (complex Wishart), so the inverse of the
    /// estimate overstates the precision and `precision_scale * S^-1` is unbiased for it.
    pub fn precision_scale(&self, i: usize) -> f64 {
        let m = self.dof[i] as f64;
        (m - 3.0) / m
    }

    /// The frequency of line `i`, rad per sample.
    pub fn omega(&self, i: usize) -> f64 {
        2.0 * PI * self.bins[i] as f64 / self.n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::initial::dft;

    /// splitmix64, uniform in [-0.5, 0.5) scaled to variance `s2`.
    fn white(seed: u64, s2: f64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state.wrapping_add(0x9E3779B97F4A7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
            z ^= z >> 31;
            ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * (12.0 * s2).sqrt()
        }
    }

    /// A record of `n` samples: a strong line at bin 50 in `d` and in the tilt, white noise of
    /// variance `s2` on every channel, and `transient(k)` added to every channel.
    fn record(n: usize, s2: f64, transient: impl Fn(usize) -> f64) -> PlaneRecord {
        let mut noise = white(12345, s2);
        let line = |k: usize| 5.0 * (2.0 * PI * 50.0 * k as f64 / n as f64).sin();
        PlaneRecord {
            d: (0..n).map(line).collect(),
            x: (0..n)
                .map(|k| {
                    let t = transient(k);
                    [0.0, line(k) + noise() + t, noise() + t, noise() + t]
                })
                .collect(),
            u: vec![0.0; n],
            ..PlaneRecord::default()
        }
    }

    #[test]
    fn the_noise_beside_a_line_is_its_variance_and_the_line_is_left_out() {
        let (n, s2) = (4000, 0.04);
        let data = LineData::of(&record(n, s2, |_| 0.0), 0, n, &[50, 51]).unwrap();
        // E|N_k|^2 = n s2 for an unnormalised DFT.
        for c in 0..3 {
            let v = data.noise[0][(c, c)].re / (n as f64 * s2);
            assert!((0.5..1.6).contains(&v), "channel {c}: {v}");
        }
        assert!((data.y[0][0] - data.d[0]).norm() < 0.05 * data.d[0].norm());
        // 20 bins beside bin 50 but bin 51, less the polynomial's 3 coefficients.
        assert_eq!(data.dof[0], 16);
        assert!(
            (0.05..0.2).contains(&data.leverage[0]),
            "{}",
            data.leverage[0]
        );
    }

    #[test]
    fn a_decaying_transient_is_kept_out_of_the_noise_and_removed_from_the_line() {
        // A start transient 10 e^(-k / 200) on every channel: its DFT near bin 50 is about 127,
        // ten times the noise's sqrt(n s2) = 12.6.
        let (n, s2) = (4000, 0.04);
        let transient = |k: usize| 10.0 * (-(k as f64) / 200.0).exp();
        let rec = record(n, s2, transient);
        let data = LineData::of(&rec, 0, n, &[50]).unwrap();
        let per_bin = n as f64 * s2;
        // The plain mean of the power beside the line would take the transient for noise.
        let beside: f64 = (40..=60)
            .filter(|&b| b != 50)
            .map(|b| dft(rec.x.iter().map(|x| x[2]), b, n).norm_sqr())
            .sum::<f64>()
            / 20.0;
        assert!(beside > 20.0 * per_bin, "{}", beside / per_bin);
        for c in 0..3 {
            let v = data.noise[0][(c, c)].re / per_bin;
            assert!((0.5..1.6).contains(&v), "channel {c}: {v}");
        }
        // The line with the leakage removed is the line within its noise; as measured it is not.
        let sd = ((1.0 + data.leverage[0]) * per_bin).sqrt();
        let expected = [data.d[0], C64::new(0.0, 0.0), C64::new(0.0, 0.0)];
        for c in 0..3 {
            let corrected = (data.y[0][c] - expected[c]).norm();
            let raw = (data.y[0][c] + data.transient[0][c] - expected[c]).norm();
            assert!(corrected < 3.0 * sd, "channel {c}: {corrected} vs sd {sd}");
            assert!(raw > 5.0 * sd, "channel {c}: raw {raw} vs sd {sd}");
        }
    }

    #[test]
    fn a_line_without_enough_bins_beside_it_has_no_noise_estimate() {
        let (n, s2) = (4000, 0.04);
        let rec = record(n, s2, |_| 0.0);
        // Bins 41..=59 all excited: beside 50 only 40 and 60 are left, no estimate.
        let bins: Vec<usize> = (41..=59).collect();
        assert!(LineData::of(&rec, 0, n, &bins).is_none());
        // 44..=48 not excited: 7 bins beside 50 (4 degrees of freedom), the fewest of any line.
        let bins: Vec<usize> = (41..=59).filter(|b| !(44..=48).contains(b)).collect();
        let data = LineData::of(&rec, 0, n, &bins).unwrap();
        assert_eq!(
            data.dof[data.bins.iter().position(|&b| b == 50).unwrap()],
            4
        );
    }
}
