//! The DFT of one excitation period of a record, every bin at once: one FFT (rustfft) of `d`,
//! of each measured output (tilt, pos', tilt') and of the delayed command `u(k-1)`. The lines
//! and the bins beside them ([`super::lines`]) and the initial estimate ([`super::initial`])
//! read their bins from it; a period of 20,000 samples costs three FFTs (two real sequences
//! in each) instead of one pass over the period per bin.

use std::sync::Arc;

use rustfft::{Fft, FftPlanner};

use super::experiment::PlaneRecord;
use super::frequency_response::C64;

/// DFTs of real sequences of `n` samples, bins `0..=n/2`, two sequences per complex FFT.
pub struct RealDft {
    n: usize,
    fft: Arc<dyn Fft<f64>>,
}

impl RealDft {
    /// For sequences of `n` samples.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            fft: FftPlanner::<f64>::new().plan_fft_forward(n),
        }
    }

    /// The DFTs of `a` and `b` (the first `n` values of each) from one FFT of `a + j b`:
    /// `A_k = (Z_k + conj Z_{n-k}) / 2`, `B_k = (Z_k - conj Z_{n-k}) / 2j`.
    pub fn pair(
        &self,
        a: impl Iterator<Item = f64>,
        b: impl Iterator<Item = f64>,
    ) -> (Vec<C64>, Vec<C64>) {
        let n = self.n;
        let mut z: Vec<C64> = a.zip(b).take(n).map(|(a, b)| C64::new(a, b)).collect();
        z.resize(n, C64::new(0.0, 0.0));
        self.fft.process(&mut z);
        let half = n / 2 + 1;
        let mut first = Vec::with_capacity(half);
        let mut second = Vec::with_capacity(half);
        for k in 0..half {
            let (zk, zm) = (z[k], z[(n - k) % n].conj());
            first.push((zk + zm) * 0.5);
            second.push((zk - zm) * C64::new(0.0, -0.5));
        }
        (first, second)
    }
}

/// The unnormalised DFT `sum_t v_t e^{-j 2 pi k t / n}` of one period, bins `0..=n/2`.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodSpectrum {
    /// Samples in the period.
    pub n: usize,
    /// `D_k`.
    pub d: Vec<C64>,
    /// `Y_k` of tilt, pos', tilt'.
    pub y: Vec<[C64; 3]>,
    /// The DFT of `u(k-1)` (the plant's input, one sample of delay; `u(start-1)` is taken as
    /// `u(start)` at the record's first sample).
    pub u_delayed: Vec<C64>,
}

impl PeriodSpectrum {
    /// The period of `n` samples starting at `start`; the record must hold them.
    pub fn of(record: &PlaneRecord, start: usize, n: usize) -> Self {
        Self::with(&RealDft::new(n), record, start)
    }

    /// [`PeriodSpectrum::of`] with a planned transform of the period's length (planning one
    /// costs as much as two transforms).
    pub fn with(dft: &RealDft, record: &PlaneRecord, start: usize) -> Self {
        let n = dft.n;
        let x = &record.x[start..start + n];
        let (d, tilt) = dft.pair(
            record.d[start..start + n].iter().copied(),
            x.iter().map(|s| s[1]),
        );
        let (speed, rate) = dft.pair(x.iter().map(|s| s[2]), x.iter().map(|s| s[3]));
        let (u_delayed, _) = dft.pair(
            (start..start + n).map(|k| record.u[k.saturating_sub(1)]),
            std::iter::repeat(0.0),
        );
        let y = (0..tilt.len())
            .map(|k| [tilt[k], speed[k], rate[k]])
            .collect();
        Self { n, d, y, u_delayed }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::initial::dft;

    #[test]
    fn each_bin_is_the_plain_dft_of_its_sequence() {
        let n = 1000;
        let wave = |k: usize, a: usize| ((k * a) % 11) as f64 - 5.0;
        let record = PlaneRecord {
            d: (0..n + 3).map(|k| wave(k, 37)).collect(),
            x: (0..n + 3)
                .map(|k| [0.0, wave(k, 3), wave(k, 5), wave(k, 7)])
                .collect(),
            u: (0..n + 3).map(|k| wave(k, 13)).collect(),
            ..PlaneRecord::default()
        };
        let start = 2;
        let s = PeriodSpectrum::of(&record, start, n);
        assert_eq!(s.d.len(), n / 2 + 1);
        let close = |a: C64, b: C64| (a - b).norm() < 1e-9 * b.norm().max(1.0);
        for bin in [0, 1, 43, 250, 499, 500] {
            let d = dft(record.d[start..start + n].iter().copied(), bin, n);
            assert!(close(s.d[bin], d), "d at {bin}: {} vs {d}", s.d[bin]);
            for c in 0..3 {
                let y = dft(record.x[start..start + n].iter().map(|x| x[c + 1]), bin, n);
                assert!(close(s.y[bin][c], y), "y{c} at {bin}");
            }
            let u = dft(record.u[start - 1..start - 1 + n].iter().copied(), bin, n);
            assert!(close(s.u_delayed[bin], u), "u at {bin}");
        }
    }

    #[test]
    fn an_odd_length_pairs_too() {
        let n = 999;
        let a: Vec<f64> = (0..n).map(|k| ((k * 17) % 7) as f64).collect();
        let b: Vec<f64> = (0..n).map(|k| ((k * 5) % 13) as f64 - 6.0).collect();
        let (fa, fb) = RealDft::new(n).pair(a.iter().copied(), b.iter().copied());
        assert_eq!(fa.len(), 500);
        for bin in [0, 1, 321, 499] {
            let (da, db) = (
                dft(a.iter().copied(), bin, n),
                dft(b.iter().copied(), bin, n),
            );
            assert!((fa[bin] - da).norm() < 1e-9 * da.norm().max(1.0));
            assert!((fb[bin] - db).norm() < 1e-9 * db.norm().max(1.0));
        }
    }
}
