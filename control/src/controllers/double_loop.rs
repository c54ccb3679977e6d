//! BALANCE: the paper's double loop. The outer state feedback makes a ball-speed reference
//! `y'_ref = K x`, `K = [k_y, k_th, k_y', k_th']`; the inner loop drives the speed error
//! `e = y'_ref - y'` to zero, with the paper's PID or, for identification, a P gain `k_p`
//! (then `u = k_p (F x + d)` with `F = [0, k_th, k_y' - 1, k_th']` when `k_y = 0`).

use super::pid::{Pid, PidGains};

/// Which inner controller runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InnerLoop {
    /// The paper's discrete PID.
    Pid(PidGains),
    /// A P gain `k_p` (the identification structure).
    P(f64),
}

/// Gains of one plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoubleLoopGains {
    /// `K = [k_y, k_th, k_y', k_th']`.
    pub k: [f64; 4],
    /// The inner loop.
    pub inner: InnerLoop,
}

/// What the double loop did last.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DoubleLoopStatus {
    /// The ball-speed reference.
    pub speed_ref: f64,
    /// The speed error (with the excitation added).
    pub error: f64,
    /// The inner loop's integral state (PID only).
    pub integral: f64,
    /// The planar command.
    pub output: f64,
}

/// The double loop of one plane.
#[derive(Debug, Clone, Default)]
pub struct DoubleLoop {
    pid: Pid,
    status: DoubleLoopStatus,
}

impl DoubleLoop {
    /// Forgets the inner loop's state.
    pub fn reset(&mut self) {
        self.pid.reset();
        self.status = DoubleLoopStatus::default();
    }

    /// One step: state `x = [pos, tilt, pos', tilt']`, excitation `d` added to the speed error.
    pub fn update(&mut self, gains: &DoubleLoopGains, x: &[f64; 4], d: f64, dt: f64) -> f64 {
        let k = &gains.k;
        let speed_ref = k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3];
        let error = speed_ref - x[2] + d;
        let output = match gains.inner {
            InnerLoop::Pid(pid) => self.pid.update(&pid, error, dt),
            InnerLoop::P(kp) => kp * error,
        };
        self.status = DoubleLoopStatus {
            speed_ref,
            error,
            integral: self.pid.integral(),
            output,
        };
        output
    }

    /// For logging.
    pub fn status(&self) -> DoubleLoopStatus {
        self.status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_p_variant_is_kp_times_f_x_plus_d() {
        let gains = DoubleLoopGains {
            k: [0.0, 1.2, 1.1, 0.005],
            inner: InnerLoop::P(300.0),
        };
        let x = [0.3, 0.02, -0.1, 0.5];
        let f = [0.0, 1.2, 0.1, 0.005];
        let d = 0.01;
        let expected = 300.0 * (f[1] * x[1] + f[2] * x[2] + f[3] * x[3] + d);
        let u = DoubleLoop::default().update(&gains, &x, d, 0.005);
        assert!((u - expected).abs() < 1e-9);
    }
}
