//! Streaming statistics that do not allocate per sample: tick-time histogram, tilt RMS/max,
//! and the motor-command hash.

use sha2::{Digest, Sha256};

/// Tick durations in a fixed histogram of 0.1 us bins up to 10 ms.
#[derive(Debug, Clone)]
pub struct TickTimes {
    bins: Vec<u32>,
    count: u64,
    overruns: u64,
    budget_us: f64,
}

const BIN_US: f64 = 0.1;
const BINS: usize = 100_000;

impl TickTimes {
    /// Ticks longer than `budget_us` count as overruns.
    pub fn new(budget_us: f64) -> Self {
        Self {
            bins: vec![0; BINS],
            count: 0,
            overruns: 0,
            budget_us,
        }
    }

    /// Records one tick.
    pub fn record(&mut self, us: f64) {
        let bin = ((us / BIN_US) as usize).min(BINS - 1);
        self.bins[bin] += 1;
        self.count += 1;
        if us > self.budget_us {
            self.overruns += 1;
        }
    }

    /// The `q` quantile (0..1), us.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = ((self.count as f64) * q).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, n) in self.bins.iter().enumerate() {
            seen += u64::from(*n);
            if seen >= target {
                return (i as f64 + 0.5) * BIN_US;
            }
        }
        BINS as f64 * BIN_US
    }

    /// Ticks over budget.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }
}

/// Max and RMS of a signal.
#[derive(Debug, Clone, Copy, Default)]
pub struct Magnitude {
    max_abs: f64,
    sum_sq: f64,
    n: u64,
}

impl Magnitude {
    /// Adds a sample.
    pub fn add(&mut self, v: f64) {
        self.max_abs = self.max_abs.max(v.abs());
        self.sum_sq += v * v;
        self.n += 1;
    }

    /// Largest magnitude.
    pub fn max_abs(&self) -> f64 {
        self.max_abs
    }

    /// Root mean square.
    pub fn rms(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.sum_sq / self.n as f64).sqrt()
        }
    }

    /// Samples seen.
    pub fn count(&self) -> u64 {
        self.n
    }
}

/// SHA-256 over every motor command as sent (time, the three rates as f32 bits, enable).
#[derive(Debug, Clone, Default)]
pub struct CommandHash {
    hasher: Sha256,
}

impl CommandHash {
    /// Adds a command.
    pub fn add(&mut self, c: &hal::MotorCommand) {
        self.hasher.update(c.time_us.to_le_bytes());
        for r in c.step_rate {
            self.hasher.update((r as f32).to_bits().to_le_bytes());
        }
        self.hasher.update([u8::from(c.enable)]);
    }

    /// The hex digest.
    pub fn hex(&self) -> String {
        self.hasher
            .clone()
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_histogram() {
        let mut t = TickTimes::new(100.0);
        for i in 1..=100 {
            t.record(i as f64);
        }
        assert!((t.quantile(0.5) - 50.0).abs() < 0.2);
        assert!((t.quantile(0.99) - 99.0).abs() < 0.2);
        assert_eq!(t.overruns(), 0);
    }
}
