//! The DFT of one excitation period of a record at the bins identification reads: of `d`, of
//! each measured output (tilt, pos', tilt') and of the delayed command `u(k-1)`, two real
//! sequences in each complex transform. The lines and the bins beside them ([`super::lines`])
//! and the initial estimate ([`super::initial`]) read their bins from it.
//!
//! They want about a hundred bins of a period of 20,000 samples, all below a tenth of the
//! Nyquist frequency. With `n = m l` the DFT decimated in time, `X_k = sum_r W_n^{k r}
//! X^(r)_{k mod l}` over the `m` sequences `x^(r)_q = x_{m q + r}`, gives them from `m`
//! transforms of `l` points (cheap to plan, in cache) and `2 m` complex products per bin,
//! where the whole period's transform is costly to plan in a fresh process. A length with no
//! divisor in `[MIN_BLOCK, MAX_BLOCK]` takes the whole transform.

use std::cell::RefCell;
use std::sync::{Arc, Mutex, OnceLock};

use rustfft::{Fft, FftPlanner};

use super::experiment::PlaneRecord;
use super::frequency_response::C64;

/// The shortest and longest block of the decimated transform.
const MIN_BLOCK: usize = 64;
const MAX_BLOCK: usize = 1024;

/// Detects the CPU's features once, before any transform is planned (rustfft dispatches on
/// them): in a virtual machine each CPUID instruction traps to the hypervisor, which the first
/// identification of a process would pay otherwise (`docs/identification.md`). A program calls
/// this at start.
pub fn detect_cpu_features() {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    let _ = std::arch::is_x86_feature_detected!("avx");
}

/// The forward transform of `len` points, planned once per process: planning one costs about
/// as much as running it a few times, and the identification of each plane, and the line
/// checks after it, want the same lengths (numpy's FFT keeps its plans too).
fn plan(len: usize) -> Arc<dyn Fft<f64>> {
    static PLANNER: OnceLock<Mutex<FftPlanner<f64>>> = OnceLock::new();
    let planner = PLANNER.get_or_init(|| Mutex::new(FftPlanner::new()));
    // A planner poisoned by a panic elsewhere still plans correctly.
    let mut planner = planner
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    planner.plan_fft_forward(len)
}

/// The DFT of real sequences of `n` samples at a set of bins (each at most `n / 2`), two
/// sequences per complex transform.
pub struct BinDft {
    n: usize,
    bins: Vec<usize>,
    plan: Plan,
    /// The period's samples of the pair being transformed, kept for the next pair (a fresh
    /// buffer of a period is fresh pages of memory each time).
    buffer: RefCell<Vec<C64>>,
}

enum Plan {
    /// The whole period's transform.
    Whole(Arc<dyn Fft<f64>>),
    /// `m` transforms of `l` points, `step[i] = W_n^{bins[i]}`.
    Decimated {
        m: usize,
        l: usize,
        fft: Arc<dyn Fft<f64>>,
        step: Vec<C64>,
    },
}

impl BinDft {
    /// Every bin `0..=n/2`.
    pub fn all(n: usize) -> Self {
        Self {
            n,
            bins: (0..=n / 2).collect(),
            plan: Plan::Whole(plan(n)),
            buffer: RefCell::new(Vec::new()),
        }
    }

    /// The bins `bins` (each at most `n / 2`; in the order given).
    ///
    /// # Panics
    /// When a bin is past `n / 2` (a caller's error: those bins mirror the ones below).
    pub fn at(n: usize, bins: &[usize]) -> Self {
        assert!(
            bins.iter().all(|&b| b <= n / 2),
            "a bin past n / 2 = {} in {bins:?}",
            n / 2
        );
        // The block of least cost: the transforms cost about `n log2 l` and the products
        // `2 bins n / l`, one product about ten of a transform's operations per point (so 90
        // bins take the longest block, 5 bins one of about 80 points).
        let cost = |l: usize| (l as f64).log2() + 20.0 * bins.len() as f64 / l as f64;
        let block = (MIN_BLOCK..=MAX_BLOCK.min(n))
            .filter(|&l| n.is_multiple_of(l))
            .min_by(|&a, &b| cost(a).total_cmp(&cost(b)));
        let plan = match block {
            // The whole transform when the bins are many (the products would cost more).
            Some(l) if bins.len() * (n / l) <= 2 * n => Plan::Decimated {
                m: n / l,
                l,
                fft: plan(l),
                step: bins
                    .iter()
                    .map(|&k| {
                        let w = -2.0 * std::f64::consts::PI * k as f64 / n as f64;
                        C64::new(w.cos(), w.sin())
                    })
                    .collect(),
            },
            _ => Plan::Whole(plan(n)),
        };
        Self {
            n,
            bins: bins.to_vec(),
            plan,
            buffer: RefCell::new(Vec::new()),
        }
    }

    /// The DFTs at the bins of `a` and `b` (the first `n` values of each; zeros past their
    /// end) from one complex transform of `z = a + j b`: `A_k = (Z_k + conj Z_{n-k}) / 2`,
    /// `B_k = (Z_k - conj Z_{n-k}) / 2j`.
    pub fn pair(
        &self,
        a: impl Iterator<Item = f64>,
        b: impl Iterator<Item = f64>,
    ) -> (Vec<C64>, Vec<C64>) {
        let n = self.n;
        let zero = C64::new(0.0, 0.0);
        let mut z = self.buffer.borrow_mut();
        // Every place is written below (zeros past the sequences' end), so the buffer is not
        // cleared first.
        z.resize(n, zero);
        // Z_k and Z_{n-k} at each bin.
        let (plus, minus): (Vec<C64>, Vec<C64>) = match &self.plan {
            Plan::Whole(fft) => {
                let mut values = a.zip(b).map(|(a, b)| C64::new(a, b)).fuse();
                for v in z.iter_mut() {
                    *v = values.next().unwrap_or(zero);
                }
                fft.process(&mut z);
                self.bins.iter().map(|&k| (z[k], z[(n - k) % n])).unzip()
            }
            Plan::Decimated { m, l, fft, step } => {
                let (m, l) = (*m, *l);
                // The m sequences x_{m q + r} side by side, block r at r l: filled in one
                // pass over the samples in their order, then transformed all at once.
                let mut values = a.zip(b).map(|(a, b)| C64::new(a, b)).fuse();
                for q in 0..l {
                    for r in 0..m {
                        z[r * l + q] = values.next().unwrap_or(zero);
                    }
                }
                let mut scratch = vec![zero; fft.get_inplace_scratch_len()];
                fft.process_with_scratch(&mut z, &mut scratch);
                let mut plus = vec![zero; self.bins.len()];
                let mut minus = vec![zero; self.bins.len()];
                for (i, &k) in self.bins.iter().enumerate() {
                    let (at_k, at_minus_k) = (k % l, (l - k % l) % l);
                    // W_n^{k r}, advanced one r at a time.
                    let mut w = C64::new(1.0, 0.0);
                    for block in z.chunks_exact(l) {
                        plus[i] += w * block[at_k];
                        // W_n^{(n-k) r} = conj W_n^{k r}, (n - k) mod l = (l - k mod l) mod l.
                        minus[i] += w.conj() * block[at_minus_k];
                        w *= step[i];
                    }
                }
                (plus, minus)
            }
        };
        plus.iter()
            .zip(&minus)
            .map(|(&zk, &zm)| {
                let zm = zm.conj();
                ((zk + zm) * 0.5, (zk - zm) * C64::new(0.0, -0.5))
            })
            .unzip()
    }
}

/// The unnormalised DFT `sum_t v_t e^{-j 2 pi k t / n}` of one period at a set of bins.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodSpectrum {
    /// Samples in the period.
    pub n: usize,
    /// The bins computed, in the order of the values.
    bins: Vec<usize>,
    /// `D_k`.
    d: Vec<C64>,
    /// `Y_k` of tilt, pos', tilt'.
    y: Vec<[C64; 3]>,
    /// The DFT of `u(k-1)` (the plant's input, one sample of delay; `u(start-1)` is taken as
    /// `u(start)` at the record's first sample), at its own bins.
    u_delayed: Vec<C64>,
    /// The bins of `u_delayed`.
    u_bins: Vec<usize>,
}

impl PeriodSpectrum {
    /// Every bin of the period of `n` samples starting at `start`; the record must hold them.
    pub fn of(record: &PlaneRecord, start: usize, n: usize) -> Self {
        Self::with(&BinDft::all(n), record, start)
    }

    /// The bins of `dft` of the period of its length starting at `start`.
    pub fn with(dft: &BinDft, record: &PlaneRecord, start: usize) -> Self {
        Self::with_u_at(dft, dft, record, start)
    }

    /// [`PeriodSpectrum::with`], `u(k-1)` at the bins of `u_dft` only (of the same length: the
    /// initial estimate reads it at the lines alone, where the lines fit reads the outputs
    /// beside them too).
    ///
    /// # Panics
    /// When the two transforms' lengths differ (a caller's error).
    pub fn with_u_at(dft: &BinDft, u_dft: &BinDft, record: &PlaneRecord, start: usize) -> Self {
        let n = dft.n;
        assert_eq!(u_dft.n, n, "the transforms of one period differ in length");
        let x = &record.x[start..start + n];
        let (d, tilt) = dft.pair(
            record.d[start..start + n].iter().copied(),
            x.iter().map(|s| s[1]),
        );
        let (speed, rate) = dft.pair(x.iter().map(|s| s[2]), x.iter().map(|s| s[3]));
        let (u_delayed, _) = u_dft.pair(
            (start..start + n).map(|k| record.u[k.saturating_sub(1)]),
            std::iter::repeat(0.0),
        );
        let y = (0..tilt.len())
            .map(|k| [tilt[k], speed[k], rate[k]])
            .collect();
        Self {
            n,
            bins: dft.bins.clone(),
            d,
            y,
            u_delayed,
            u_bins: u_dft.bins.clone(),
        }
    }

    /// Where `bin` is among `bins` (a hundred at most are read, a few hundred times).
    fn slot_in(bins: &[usize], bin: usize) -> usize {
        bins.iter()
            .position(|&b| b == bin)
            .unwrap_or_else(|| panic!("bin {bin} of the period's DFT was not computed"))
    }

    fn slot(&self, bin: usize) -> usize {
        Self::slot_in(&self.bins, bin)
    }

    /// `D_k`.
    ///
    /// # Panics
    /// When the bin was not computed (a caller's error).
    pub fn d(&self, bin: usize) -> C64 {
        self.d[self.slot(bin)]
    }

    /// `Y_k` of tilt, pos', tilt' (panics as [`PeriodSpectrum::d`]).
    pub fn y(&self, bin: usize) -> [C64; 3] {
        self.y[self.slot(bin)]
    }

    /// The DFT of `u(k-1)` (panics as [`PeriodSpectrum::d`]).
    pub fn u_delayed(&self, bin: usize) -> C64 {
        self.u_delayed[Self::slot_in(&self.u_bins, bin)]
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
        // Three bins take a decimated transform of short blocks: the same values to rounding.
        let picked = PeriodSpectrum::with(&BinDft::at(n, &[500, 43, 1]), &record, start);
        for bin in [1, 43, 500] {
            for c in 0..3 {
                assert!(close(picked.y(bin)[c], s.y(bin)[c]), "y{c} at {bin}");
            }
            assert!(close(picked.u_delayed(bin), s.u_delayed(bin)), "u at {bin}");
        }
        // u(k-1) at its own bins (the initial estimate's lines) beside the outputs' bins.
        let u_at_43 = PeriodSpectrum::with_u_at(
            &BinDft::at(n, &[500, 43, 1]),
            &BinDft::at(n, &[43]),
            &record,
            start,
        );
        assert!(close(u_at_43.u_delayed(43), s.u_delayed(43)));
        assert!(close(u_at_43.y(500)[2], s.y(500)[2]));
        for bin in [0, 1, 43, 250, 499, 500] {
            let d = dft(record.d[start..start + n].iter().copied(), bin, n);
            assert!(close(s.d(bin), d), "d at {bin}: {} vs {d}", s.d(bin));
            for c in 0..3 {
                let y = dft(record.x[start..start + n].iter().map(|x| x[c + 1]), bin, n);
                assert!(close(s.y(bin)[c], y), "y{c} at {bin}");
            }
            let u = dft(record.u[start - 1..start - 1 + n].iter().copied(), bin, n);
            assert!(close(s.u_delayed(bin), u), "u at {bin}");
        }
    }

    #[test]
    fn an_odd_length_pairs_too() {
        let n = 999;
        let a: Vec<f64> = (0..n).map(|k| ((k * 17) % 7) as f64).collect();
        let b: Vec<f64> = (0..n).map(|k| ((k * 5) % 13) as f64 - 6.0).collect();
        let (fa, fb) = BinDft::all(n).pair(a.iter().copied(), b.iter().copied());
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

    #[test]
    fn the_decimated_transform_gives_the_plain_dft_at_every_bin_asked() {
        // 6000 and 4096: decimated (blocks of 150 and 128 for these 11 bins); 4099 is prime: the
        // whole transform.
        for n in [6000, 4096, 4099] {
            let a: Vec<f64> = (0..n).map(|k| ((k * 37) % 101) as f64 - 50.0).collect();
            let b: Vec<f64> = (0..n).map(|k| ((k * 11) % 17) as f64).collect();
            let bins = [0, 1, 2, 43, 64, 510, 999, 1000, 1001, n / 2 - 1, n / 2];
            let transform = BinDft::at(n, &bins);
            assert_eq!(
                matches!(transform.plan, Plan::Decimated { .. }),
                n != 4099,
                "n = {n}"
            );
            let (fa, fb) = transform.pair(a.iter().copied(), b.iter().copied());
            for (i, &bin) in bins.iter().enumerate() {
                let (da, db) = (
                    dft(a.iter().copied(), bin, n),
                    dft(b.iter().copied(), bin, n),
                );
                let tol = 1e-9 * (da.norm() + db.norm()).max(1.0);
                assert!(
                    (fa[i] - da).norm() < tol,
                    "n {n} bin {bin}: {} vs {da}",
                    fa[i]
                );
                assert!(
                    (fb[i] - db).norm() < tol,
                    "n {n} bin {bin}: {} vs {db}",
                    fb[i]
                );
            }
        }
    }

    #[test]
    #[should_panic(expected = "bin 44 of the period's DFT was not computed")]
    fn a_bin_not_computed_is_a_loud_error() {
        let n = 1000;
        let record = PlaneRecord {
            d: vec![0.0; n + 1],
            x: vec![[0.0; 4]; n + 1],
            u: vec![0.0; n + 1],
            ..PlaneRecord::default()
        };
        let _ = PeriodSpectrum::with(&BinDft::at(n, &[43]), &record, 0).y(44);
    }
}
