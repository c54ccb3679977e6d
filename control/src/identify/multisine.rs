//! The paper's multisine excitation `d(t) = alpha * sum a_i sin(2 pi b_i t + phi_i)`.

use std::f64::consts::PI;

/// The paper's amplitudes, m/s (0.14, 1, 0.27, 0.14, 0.125 cm/s).
pub const PAPER_AMPLITUDES: [f64; 5] = [0.0014, 0.01, 0.0027, 0.0014, 0.00125];
/// Amplitudes designed for the paper's lines from a first model of the default plant, m/s
/// (0.075, 0.125, 1, 0.5, 1.25 cm/s): the predicted standard deviation of the worst parameter
/// (p1) halves at the same bound on the tilt, by moving power from 0.43 and 0.64 Hz, where each
/// cm/s tilts the body most, to 0.7 Hz and to 3.4 and 5.1 Hz, where it tilts it little
/// (docs/identification.md, "A better experiment").
pub const DESIGNED_AMPLITUDES: [f64; 5] = [0.00075, 0.00125, 0.01, 0.005, 0.0125];
/// The paper's frequencies, Hz. All are multiples of 0.01 Hz: the signal repeats every 100 s.
pub const PAPER_FREQUENCIES: [f64; 5] = [0.43, 0.64, 0.7, 3.4, 5.1];
/// The period of the paper's lines, s.
pub const PERIOD: f64 = 100.0;
/// The frequency resolution of one period, Hz.
pub const RESOLUTION: f64 = 1.0 / PERIOD;

/// How the lines' phases are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phases {
    /// All zero, as the paper's formula.
    Zero,
    /// Schroeder phases, which keep the peak of the sum low.
    Schroeder,
}

/// A multisine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Multisine {
    /// Overall scale alpha.
    pub alpha: f64,
    /// Amplitudes, m/s.
    pub amplitudes: [f64; 5],
    /// Frequencies, Hz.
    pub frequencies: [f64; 5],
    /// Phases, rad.
    pub phases: [f64; 5],
}

impl Multisine {
    /// The paper's lines with `amplitudes` (m/s, before `alpha`) instead of the paper's.
    pub fn with_amplitudes(mut self, amplitudes: [f64; 5]) -> Self {
        self.amplitudes = amplitudes;
        self
    }

    /// The paper's lines, scaled by `alpha`, shifted by `offset_bins` resolution bins (so two
    /// planes excited at once use lines that do not collide).
    pub fn paper(alpha: f64, offset_bins: u32, phases: Phases) -> Self {
        let frequencies = PAPER_FREQUENCIES.map(|f| f + f64::from(offset_bins) * RESOLUTION);
        let phases = match phases {
            Phases::Zero => [0.0; 5],
            Phases::Schroeder => {
                let mut p = [0.0; 5];
                for (k, phase) in p.iter_mut().enumerate() {
                    let k = k as f64 + 1.0;
                    *phase = -PI * k * (k - 1.0) / 5.0;
                }
                p
            }
        };
        Self {
            alpha,
            amplitudes: PAPER_AMPLITUDES,
            frequencies,
            phases,
        }
    }

    /// The same lines with alpha zeroed unless `on` (a plane that is not excited).
    pub fn scaled_if(mut self, on: bool) -> Self {
        if !on {
            self.alpha = 0.0;
        }
        self
    }

    /// The value at time `t` s after the excitation started.
    pub fn value(&self, t: f64) -> f64 {
        let mut d = 0.0;
        for i in 0..5 {
            d += self.amplitudes[i] * (2.0 * PI * self.frequencies[i] * t + self.phases[i]).sin();
        }
        self.alpha * d
    }

    /// The DFT bins (of a record one period long) its lines fall on.
    pub fn bins(&self) -> [usize; 5] {
        self.frequencies.map(|f| (f / RESOLUTION).round() as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_repeats_every_period_and_shifted_lines_do_not_collide() {
        let d = Multisine::paper(1.0, 0, Phases::Zero);
        for t in [0.1, 3.7, 42.0] {
            assert!((d.value(t) - d.value(t + PERIOD)).abs() < 1e-12);
        }
        let shifted = Multisine::paper(1.0, 1, Phases::Zero);
        for b in d.bins() {
            assert!(!shifted.bins().contains(&b));
        }
        assert_eq!(d.bins(), [43, 64, 70, 340, 510]);
    }
}
