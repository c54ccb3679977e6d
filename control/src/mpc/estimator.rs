//! The state the MPC predicts from: a steady-state Kalman filter on the identified model, run at
//! the control rate on the measured position, tilt and tilt rate and the commands sent.
//!
//! The measured ball speed is the trackball's count difference over one frame: at 400 counts per
//! inch and 200 Hz one count is 12.7 mm/s, so the speed the LQR sees is quantised that coarsely
//! (about 4 mm/s of noise). Through the LQR's gains it reaches the predictor's first state and
//! misses the 0.1 s prediction by about 1 mm (docs/tracking.md). The filter takes the speed from
//! the position (resolved to 0.06 mm) and the model instead. The MPC predicts from the estimate
//! when its settings ask for one ([`super::MpcSettings::estimator`]); a caller may give the
//! estimate to its LQR too ([`super::DualModeMpc::estimate`]).

use nalgebra::{SMatrix, SVector};

use crate::model::{M4, PlanarModel, V4};

/// Measurements: position, tilt, tilt rate.
type Measured = SVector<f64, 3>;
type Gain = SMatrix<f64, 4, 3>;

/// Doublings before the covariance's recursion counts as not converging.
const DOUBLINGS: usize = 80;

/// The noise the filter is designed for (standard deviations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorNoise {
    /// Of the measured position, m.
    pub position: f64,
    /// Of the measured tilt, rad.
    pub tilt: f64,
    /// Of the measured tilt rate, rad/s.
    pub tilt_rate: f64,
    /// Of what the model does not explain, on the ball's acceleration (m/s^2) and the tilt's
    /// angular acceleration (rad/s^2).
    pub acceleration: [f64; 2],
}

/// Why no filter could be designed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    /// The covariance recursion did not settle (or hit a singular matrix).
    #[error("the state estimator's Riccati recursion did not converge")]
    NoConvergence,
}

/// One plane's filter.
#[derive(Debug, Clone, PartialEq)]
pub struct StateEstimator {
    a: M4,
    b: V4,
    /// The steady-state Kalman gain (on the predicted state).
    gain: Gain,
    /// The state predicted for the next tick, once started.
    predicted: Option<V4>,
    /// The last estimate.
    estimate: V4,
}

impl StateEstimator {
    /// The filter of `model` at period `ts`.
    ///
    /// # Errors
    /// [`EstimatorError`] when its Riccati recursion does not converge.
    pub fn new(
        model: &PlanarModel,
        ts: f64,
        noise: &EstimatorNoise,
    ) -> Result<Self, EstimatorError> {
        let d = model.discretize(ts);
        let mut c = SMatrix::<f64, 3, 4>::zeros();
        c[(0, 0)] = 1.0;
        c[(1, 1)] = 1.0;
        c[(2, 3)] = 1.0;
        let r = SMatrix::<f64, 3, 3>::from_diagonal(&Measured::new(
            noise.position.powi(2),
            noise.tilt.powi(2),
            noise.tilt_rate.powi(2),
        ));
        let q = M4::from_diagonal(&V4::new(
            0.0,
            0.0,
            (noise.acceleration[0] * ts).powi(2),
            (noise.acceleration[1] * ts).powi(2),
        ));
        // The a-priori covariance solves P = A P A' - A P C' (C P C' + R)^-1 C P A' + Q, the
        // LQR's Riccati equation of the dual system (A', C'): solved as the LQR's is, by the
        // structure-preserving doubling algorithm (quadratic convergence; a few dozen steps
        // whatever the noise levels, so a redesign between ticks stays short).
        let r_inv = r.try_inverse().ok_or(EstimatorError::NoConvergence)?;
        let p = crate::lqr::riccati_by_doubling(
            &d.a.transpose(),
            &(c.transpose() * r_inv * c),
            &q,
            1e-13,
            DOUBLINGS,
        )
        .map_err(|_| EstimatorError::NoConvergence)?;
        let s = c * p * c.transpose() + r;
        let gain = p * c.transpose() * s.try_inverse().ok_or(EstimatorError::NoConvergence)?;
        Ok(Self {
            a: d.a,
            b: d.b,
            gain,
            predicted: None,
            estimate: V4::zeros(),
        })
    }

    /// Starts afresh: the next update takes the measured state as it is.
    pub fn reset(&mut self) {
        self.predicted = None;
    }

    /// One tick: the measured `[pos, tilt, pos', tilt']` and `previous`, the command sent last
    /// tick (it acts from now to the next tick: the loop's one sample of delay). The estimate of
    /// the state now.
    pub fn update(&mut self, measured: &[f64; 4], previous: f64) -> [f64; 4] {
        let y = Measured::new(measured[0], measured[1], measured[3]);
        let x = match self.predicted {
            Some(predicted) if predicted.iter().all(|v| v.is_finite()) => {
                let innovation = y - Measured::new(predicted[0], predicted[1], predicted[3]);
                predicted + self.gain * innovation
            }
            _ => V4::from_column_slice(measured),
        };
        self.estimate = x;
        self.predicted = Some(self.a * x + self.b * previous);
        [x[0], x[1], x[2], x[3]]
    }

    /// The last estimate (none since the last reset).
    pub fn estimate(&self) -> Option<[f64; 4]> {
        let e = &self.estimate;
        self.predicted.map(|_| [e[0], e[1], e[2], e[3]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    fn noise() -> EstimatorNoise {
        EstimatorNoise {
            position: 2e-5,
            tilt: 0.05f64.to_radians(),
            tilt_rate: 0.2f64.to_radians(),
            acceleration: [0.05, 0.5],
        }
    }

    #[test]
    fn the_gain_is_designed_at_every_noise_level_the_parameters_allow() {
        // The corners of the EST_* ranges (and the defaults): the doubling converges.
        let model = testing::ballbot();
        for acceleration in [[1e-6, 1e-6], [0.05, 0.5], [100.0, 1000.0]] {
            for (tilt, rate) in [(1e-4f64, 1e-4f64), (0.05, 0.2), (10.0, 100.0)] {
                let n = EstimatorNoise {
                    position: 2e-5,
                    tilt: tilt.to_radians(),
                    tilt_rate: rate.to_radians(),
                    acceleration,
                };
                let est = StateEstimator::new(&model, 0.005, &n);
                assert!(est.is_ok(), "{n:?}: {est:?}");
            }
        }
    }

    #[test]
    fn the_estimate_follows_the_model_and_is_quieter_than_the_measured_speed() {
        // GIVEN the default plant's linear model under a known command, measured with a speed
        // quantised to 12.7 mm/s and noisy tilts
        let model = testing::ballbot();
        let ts = 0.005;
        let d = model.discretize(ts);
        let mut est = StateEstimator::new(&model, ts, &noise()).unwrap();
        let mut x = V4::new(0.0, 0.01, 0.0, 0.0);
        let mut previous = 0.0;
        let (mut raw, mut filtered, mut n) = (0.0, 0.0, 0.0);
        let mut seed = 1u64;
        let mut noise = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        // The LQR on the delayed model, and a multisine on top so the state keeps moving.
        let design = crate::design_lqr(
            &model,
            crate::ModelSource::Truth,
            &testing::lqr_weights(),
            ts,
        )
        .unwrap();
        for step in 0..4000 {
            let quantum = 0.0127;
            let speed = (x[2] / quantum + noise()).round() * quantum;
            let measured = [x[0], x[1] + 0.001 * noise(), speed, x[3] + 0.003 * noise()];
            let e = est.update(&measured, previous);
            if step > 400 {
                raw += (measured[2] - x[2]).powi(2);
                filtered += (e[2] - x[2]).powi(2);
                n += 1.0;
            }
            let k = &design.k;
            let t = step as f64 * ts;
            let u = -(k[0] * measured[0]
                + k[1] * measured[1]
                + k[2] * measured[2]
                + k[3] * measured[3]
                + k[4] * previous)
                + 200.0 * ((2.0 * t).sin() + (7.0 * t).sin());
            x = d.a * x + d.b * previous;
            previous = u;
            assert!(x.iter().all(|v| v.abs() < 1.0), "the loop diverged: {x:?}");
        }
        // THEN its speed is closer to the truth than the measured one
        let (raw, filtered) = ((raw / n).sqrt(), (filtered / n).sqrt());
        assert!(
            filtered < 0.1 * raw,
            "estimated speed error {filtered} m/s, measured {raw} m/s"
        );
    }
}
