//! A fixed-size latency histogram (50 us bins up to 20 ms, one overflow bin): no allocation, so
//! a report holding one stays `Copy`.

const BIN_US: f64 = 50.0;
const BINS: usize = 400;

/// Latencies, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyHistogram {
    counts: [u32; BINS + 1],
    total: u64,
    max_us: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            counts: [0; BINS + 1],
            total: 0,
            max_us: 0.0,
        }
    }
}

impl LatencyHistogram {
    /// Adds one latency.
    pub fn record(&mut self, us: f64) {
        let bin = ((us.max(0.0) / BIN_US) as usize).min(BINS);
        self.counts[bin] += 1;
        self.total += 1;
        self.max_us = self.max_us.max(us);
    }

    /// How many were recorded.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// The largest, us.
    pub fn max_us(&self) -> f64 {
        self.max_us
    }

    /// The upper edge of the bin holding quantile `q` (0..1), us; `None` when empty. Past the
    /// last bin it is the largest latency seen.
    pub fn quantile_us(&self, q: f64) -> Option<f64> {
        if self.total == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (bin, &count) in self.counts.iter().enumerate() {
            seen += u64::from(count);
            if seen >= rank {
                return Some(if bin == BINS {
                    self.max_us
                } else {
                    ((bin + 1) as f64 * BIN_US).min(self.max_us)
                });
            }
        }
        Some(self.max_us)
    }

    /// How many exceeded `us`, counted by bin (exact at multiples of 50 us).
    pub fn above_us(&self, us: f64) -> u64 {
        let first = ((us / BIN_US).ceil() as usize).min(BINS);
        self.counts[first..].iter().map(|&c| u64::from(c)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_bins() {
        let mut h = LatencyHistogram::default();
        assert_eq!(h.quantile_us(0.5), None);
        for us in [10.0, 120.0, 130.0, 4_900.0, 30_000.0] {
            h.record(us);
        }
        assert_eq!(h.count(), 5);
        assert_eq!(h.quantile_us(0.2), Some(50.0));
        assert_eq!(h.quantile_us(0.5), Some(150.0));
        assert_eq!(h.quantile_us(0.8), Some(4_950.0));
        assert_eq!(h.quantile_us(1.0), Some(30_000.0));
        assert_eq!(h.above_us(5_000.0), 1);
        assert_eq!(h.above_us(100.0), 4);
        assert_eq!(h.max_us(), 30_000.0);
    }
}
