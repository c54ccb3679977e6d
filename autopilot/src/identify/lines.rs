//! What one period of a record says at the excited lines: the DFTs of `d` and of the measured
//! outputs there, and the noise's 3x3 covariance at each line, estimated from the neighbouring
//! bins that no line excites (in periodic steady state they hold the noise alone, and a
//! stationary noise's DFT is nearly uncorrelated from bin to bin and smooth across bins).
//!
//! This is what a frequency-domain fit and the parameters' uncertainty need, and its cost is one
//! pass over the period per bin, whatever the model.

use std::f64::consts::PI;

use nalgebra::Matrix3;

use super::experiment::PlaneRecord;
use super::frequency_response::C64;

/// Bins on each side of a line whose DFTs estimate the noise at the line.
pub const NEIGHBOURS: usize = 10;

/// One period's DFTs at the excited lines.
#[derive(Debug, Clone, PartialEq)]
pub struct LineData {
    /// Samples in the period.
    pub n: usize,
    /// The excited bins.
    pub bins: Vec<usize>,
    /// `D_k`, the excitation's DFT at each line.
    pub d: Vec<C64>,
    /// `Y_k`, the measured outputs' (tilt, pos', tilt').
    pub y: Vec<[C64; 3]>,
    /// `E[N_k N_k^H]`, the noise's covariance at each line (unnormalised DFT).
    pub noise: Vec<Matrix3<C64>>,
}

/// DFTs of several sequences at several bins, with one table of the unit circle.
struct Dft {
    n: usize,
    table: Vec<C64>,
}

impl Dft {
    fn new(n: usize) -> Self {
        let table = (0..n)
            .map(|m| {
                let (s, c) = (-2.0 * PI * m as f64 / n as f64).sin_cos();
                C64::new(c, s)
            })
            .collect();
        Self { n, table }
    }

    /// `sum_t v_t e^{-j 2 pi bin t / n}` of each of `N` sequences given sample by sample.
    fn at<const N: usize>(&self, bin: usize, samples: impl Iterator<Item = [f64; N]>) -> [C64; N] {
        let mut acc = [C64::new(0.0, 0.0); N];
        let step = bin % self.n;
        let mut m = 0;
        for v in samples.take(self.n) {
            let w = self.table[m];
            for (a, x) in acc.iter_mut().zip(v) {
                *a += w * x;
            }
            m += step;
            if m >= self.n {
                m -= self.n;
            }
        }
        acc
    }
}

impl LineData {
    /// The lines `bins` of the period of `n` samples starting at `start`. `None` when a line
    /// has no noise bins beside it or the noise covariance is singular.
    pub fn of(record: &PlaneRecord, start: usize, n: usize, bins: &[usize]) -> Option<Self> {
        let dft = Dft::new(n);
        let outputs = |at: usize| record.x[at..at + n].iter().map(|x| [x[1], x[2], x[3]]);
        let mut d = Vec::with_capacity(bins.len());
        let mut y = Vec::with_capacity(bins.len());
        let mut noise = Vec::with_capacity(bins.len());
        for &bin in bins {
            let [dk] = dft.at(bin, record.d[start..start + n].iter().map(|v| [*v]));
            d.push(dk);
            y.push(dft.at(bin, outputs(start)));
            let mut cov = Matrix3::<C64>::zeros();
            let mut count = 0;
            let lo = bin.saturating_sub(NEIGHBOURS).max(1);
            let hi = (bin + NEIGHBOURS).min(n / 2 - 1);
            for other in (lo..=hi).filter(|b| !bins.contains(b)) {
                let v = nalgebra::Vector3::from(dft.at(other, outputs(start)));
                cov += v * v.adjoint();
                count += 1;
            }
            if count < 3 {
                return None;
            }
            cov /= C64::new(count as f64, 0.0);
            // A covariance must be positive definite to weight with (noise-free data is not).
            cov.cholesky()?;
            noise.push(cov);
        }
        Some(Self {
            n,
            bins: bins.to_vec(),
            d,
            y,
            noise,
        })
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

    #[test]
    fn the_tabled_dft_is_the_plain_one() {
        let n = 1000;
        let v: Vec<f64> = (0..n).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
        let table = Dft::new(n);
        for bin in [1, 43, 499] {
            let [a] = table.at(bin, v.iter().map(|x| [*x]));
            let b = dft(v.iter().copied(), bin, n);
            assert!((a - b).norm() < 1e-9 * b.norm().max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn the_noise_beside_a_line_is_its_variance_and_the_line_is_left_out() {
        // White noise of variance s2 on every channel plus a strong line at bin 50.
        let n = 4000;
        let s2: f64 = 0.04;
        let mut state = 12345u64;
        let mut noise = || {
            // splitmix64, uniform in [-0.5, 0.5) scaled to variance s2.
            state = state.wrapping_add(0x9E3779B97F4A7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
            z ^= z >> 31;
            ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * (12.0 * s2).sqrt()
        };
        let line = |k: usize| 5.0 * (2.0 * PI * 50.0 * k as f64 / n as f64).sin();
        let record = PlaneRecord {
            d: (0..n).map(line).collect(),
            x: (0..n)
                .map(|k| [0.0, line(k) + noise(), noise(), noise()])
                .collect(),
            ..PlaneRecord::default()
        };
        let data = LineData::of(&record, 0, n, &[50, 51]).unwrap();
        // E|N_k|^2 = n s2 for an unnormalised DFT.
        for c in 0..3 {
            let v = data.noise[0][(c, c)].re / (n as f64 * s2);
            assert!((0.5..1.6).contains(&v), "channel {c}: {v}");
        }
        assert!((data.y[0][0] - data.d[0]).norm() < 0.05 * data.d[0].norm());
    }
}
