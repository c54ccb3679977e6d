//! Low-pass filters: a first-order one for signal conditioning and the 2nd-order Butterworth
//! the paper puts on the MPC input.

use std::f64::consts::PI;

/// First-order low-pass (exact discretization of `1 / (1 + s / wc)` at the sample period);
/// a cutoff of zero passes the signal through.
#[derive(Debug, Clone, Copy, Default)]
pub struct LowPass {
    state: Option<f64>,
}

impl LowPass {
    /// Filters one sample.
    pub fn update(&mut self, cutoff_hz: f64, x: f64, dt: f64) -> f64 {
        if cutoff_hz <= 0.0 || !x.is_finite() {
            self.state = Some(x);
            return x;
        }
        let alpha = 1.0 - (-2.0 * PI * cutoff_hz * dt).exp();
        let y = match self.state {
            Some(prev) if prev.is_finite() => prev + alpha * (x - prev),
            _ => x,
        };
        self.state = Some(y);
        y
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        self.state = None;
    }
}

/// 2nd-order Butterworth low-pass by the bilinear transform with pre-warping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth2 {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

impl Butterworth2 {
    /// A filter with cutoff `fc` at sample rate `fs`.
    pub fn new(fc: f64, fs: f64) -> Self {
        let k = (PI * fc / fs).tan();
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Self {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    /// Filters one sample.
    pub fn update(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [x, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }

    /// The difference equation's coefficients: `y = b0 x + b1 x_1 + b2 x_2 - a1 y_1 - a2 y_2`
    /// as `([b0, b1, b2], [a1, a2])`.
    pub fn coefficients(&self) -> ([f64; 3], [f64; 2]) {
        (self.b, self.a)
    }

    /// The same filter with the memory `[x_1, x_2, y_1, y_2]` (a cutoff changed on a running
    /// filter: its output goes on from where it was).
    pub fn with_memory(mut self, memory: [f64; 4]) -> Self {
        self.x = [memory[0], memory[1]];
        self.y = [memory[2], memory[3]];
        self
    }

    /// Its memory `[x_1, x_2, y_1, y_2]` (the last two inputs and outputs).
    pub fn memory(&self) -> [f64; 4] {
        [self.x[0], self.x[1], self.y[0], self.y[1]]
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        self.x = [0.0; 2];
        self.y = [0.0; 2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_passes_dc_and_halves_power_at_the_cutoff() {
        let mut f = Butterworth2::new(1.0, 200.0);
        let mut y = 0.0;
        for _ in 0..2000 {
            y = f.update(1.0);
        }
        assert!((y - 1.0).abs() < 1e-9);
        let mut f = Butterworth2::new(1.0, 200.0);
        let mut peak: f64 = 0.0;
        for k in 0..20000 {
            let y = f.update((2.0 * PI * 1.0 * k as f64 / 200.0).sin());
            if k > 10000 {
                peak = peak.max(y.abs());
            }
        }
        assert!(
            (peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01,
            "{peak}"
        );
    }
}
