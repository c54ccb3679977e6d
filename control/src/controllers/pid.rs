//! The paper's discrete PID (its equation for the inner loop):
//! `e_y(k) = e_y(k-1) + e(k) Ts`, `e'(k) = (e(k) - e(k-1)) / Ts`,
//! `u(k) = K_P e(k) + K_I e_y(k) + K_D e'(k)`.

/// Gains and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
    /// Derivative gain.
    pub kd: f64,
    /// Limit on `|K_I e_y|`.
    pub integral_limit: f64,
}

/// What the PID did last.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PidStatus {
    /// The error.
    pub error: f64,
    /// The error's integral `e_y`.
    pub integral: f64,
    /// The output.
    pub output: f64,
}

/// The paper's discrete PID.
#[derive(Debug, Clone, Default)]
pub struct Pid {
    integral: f64,
    last_error: Option<f64>,
    status: PidStatus,
}

impl Pid {
    /// Forgets the integral and the last error.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// One step on error `e` over `dt`.
    pub fn update(&mut self, gains: &PidGains, e: f64, dt: f64) -> f64 {
        let integral = self.integral + e * dt;
        // Keep the integrator only while finite and inside its limit (anti-windup).
        if integral.is_finite() {
            let limit = if gains.ki > 0.0 {
                gains.integral_limit / gains.ki
            } else {
                f64::INFINITY
            };
            self.integral = integral.clamp(-limit, limit);
        }
        let derivative = match self.last_error {
            Some(last) if dt > 0.0 => (e - last) / dt,
            _ => 0.0,
        };
        self.last_error = Some(e);
        let output = gains.kp * e + gains.ki * self.integral + gains.kd * derivative;
        self.status = PidStatus {
            error: e,
            integral: self.integral,
            output,
        };
        output
    }

    /// The integral state `e_y`.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// For logging.
    pub fn status(&self) -> PidStatus {
        self.status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_is_the_papers_equation() {
        let gains = PidGains {
            kp: 2.0,
            ki: 10.0,
            kd: 0.5,
            integral_limit: 1e9,
        };
        let mut pid = Pid::default();
        let u1 = pid.update(&gains, 1.0, 0.1);
        assert!((u1 - (2.0 + 10.0 * 0.1)).abs() < 1e-12);
        let u2 = pid.update(&gains, 3.0, 0.1);
        assert!((u2 - (2.0 * 3.0 + 10.0 * 0.4 + 0.5 * 20.0)).abs() < 1e-12);
    }

    #[test]
    fn a_non_finite_error_never_enters_the_integrator() {
        let gains = PidGains {
            kp: 1.0,
            ki: 1.0,
            kd: 0.0,
            integral_limit: 10.0,
        };
        let mut pid = Pid::default();
        pid.update(&gains, 1.0, 0.1);
        pid.update(&gains, f64::NAN, 0.1);
        assert!(pid.integral().is_finite());
        for _ in 0..1000 {
            pid.update(&gains, 100.0, 0.1);
        }
        assert!(pid.integral() <= 10.0);
    }
}
