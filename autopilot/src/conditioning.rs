//! Signal conditioning: the gyro bias measured while the body is held still, the level offsets,
//! optional low-pass filters, and the ball's speed and position from the trackball and the tilt.
//!
//! The trackball rides on the ball and counts its surface's motion relative to the body,
//! `r (phi - theta)`; the ball's position is `r phi`, so `pos = counts / cpm + r theta` and
//! `pos' = d(counts) / cpm / dt + r theta'`.
//!
//! A change of the counts that would move the ball surface faster than `max_speed` within one
//! frame is no motion the ball made (a counter that glitched, or a board that rebooted and
//! counts from zero): it is flagged ([`Conditioner::jumped`]) and taken as no motion, so the
//! controllers never see it as a step of the position.

use hal::{Plane, SensorFrame};

use crate::control::LowPass;

/// What the conditioner needs to know.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditioningSettings {
    /// Ball radius, m.
    pub ball_radius: f64,
    /// Trackball counts per metre.
    pub counts_per_metre: f64,
    /// The fastest the ball surface can move under the trackball, m/s: a faster change of the
    /// counts within one frame is a glitch.
    pub max_speed: f64,
    /// Level offsets per plane, rad.
    pub tilt_offset: [f64; 2],
    /// Remove the gyro bias measured before arming.
    pub gyro_calibration: bool,
    /// Low-pass cutoffs, Hz (0: off).
    pub lpf_tilt_hz: f64,
    /// On the tilt rates.
    pub lpf_rate_hz: f64,
    /// On the ball speeds.
    pub lpf_speed_hz: f64,
}

/// The conditioned planar states `[pos, tilt, pos', tilt']` of both planes.
pub type PlanarStates = [[f64; 4]; 2];

/// The conditioner.
#[derive(Debug, Clone, Default)]
pub struct Conditioner {
    bias_estimate: [f64; 2],
    bias_samples: u32,
    bias: [f64; 2],
    counts: [i64; 2],
    last_raw: Option<[i32; 2]>,
    jumped: [bool; 2],
    jumps: u64,
    origin: [f64; 2],
    filters: [[LowPass; 3]; 2],
    states: PlanarStates,
}

/// Time constant of the running gyro-bias average while held, s.
const BIAS_TIME_CONSTANT: f64 = 1.0;

impl Conditioner {
    /// Conditions one frame. While `calibrating` (disarmed) the gyro bias is learnt.
    pub fn update(
        &mut self,
        s: &ConditioningSettings,
        frame: &SensorFrame,
        dt: f64,
        calibrating: bool,
    ) -> PlanarStates {
        let mut delta = [0i64; 2];
        self.jumped = [false; 2];
        if let Some(last) = self.last_raw {
            let limit = s.max_speed * dt * s.counts_per_metre;
            for i in 0..2 {
                delta[i] = i64::from(frame.trackball[i].wrapping_sub(last[i]));
                if delta[i].unsigned_abs() as f64 > limit.max(1.0) {
                    self.jumped[i] = true;
                    self.jumps += 1;
                    delta[i] = 0;
                }
            }
        }
        self.last_raw = Some(frame.trackball);
        if calibrating {
            // A running mean over the last second or so of samples, started as a plain mean.
            self.bias_samples = self.bias_samples.saturating_add(1);
            let weight = (1.0 / f64::from(self.bias_samples)).max(dt / BIAS_TIME_CONSTANT);
            for i in 0..2 {
                self.bias_estimate[i] += weight * (frame.tilt_rate[i] - self.bias_estimate[i]);
            }
        }
        for plane in Plane::BOTH {
            let i = plane.index();
            self.counts[i] += delta[i];
            let tilt = frame.tilt[i] - s.tilt_offset[i];
            let rate = frame.tilt_rate[i]
                - if s.gyro_calibration {
                    self.bias[i]
                } else {
                    0.0
                };
            let surface_speed = delta[i] as f64 / s.counts_per_metre / dt;
            let [f_tilt, f_rate, f_speed] = &mut self.filters[i];
            let tilt_f = f_tilt.update(s.lpf_tilt_hz, tilt, dt);
            let rate_f = f_rate.update(s.lpf_rate_hz, rate, dt);
            let speed = f_speed.update(s.lpf_speed_hz, surface_speed + s.ball_radius * rate, dt);
            let pos = self.counts[i] as f64 / s.counts_per_metre + s.ball_radius * tilt;
            self.states[i] = [pos - self.origin[i], tilt_f, speed, rate_f];
        }
        self.states
    }

    /// Arming: freezes the gyro bias and makes the current position the origin.
    pub fn arm(&mut self) {
        self.bias = self.bias_estimate;
        for i in 0..2 {
            self.origin[i] += self.states[i][0];
            self.states[i][0] = 0.0;
        }
    }

    /// Disarming: the gyro bias is learnt afresh.
    pub fn disarm(&mut self) {
        self.bias_samples = 0;
    }

    /// Which planes' trackball reading jumped in the last frame (taken as no motion).
    pub fn jumped(&self) -> [bool; 2] {
        self.jumped
    }

    /// Trackball readings that jumped, both planes, since the start.
    pub fn jumps(&self) -> u64 {
        self.jumps
    }

    /// The last conditioned states.
    pub fn states(&self) -> &PlanarStates {
        &self.states
    }
}
