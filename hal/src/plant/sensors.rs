//! The IMU and the trackball: what the microcontroller reads off the true state.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::params::PlantParams;
use super::planar::MechState;

/// Seeded sensor models.
#[derive(Debug, Clone)]
pub struct Sensors {
    rng: ChaCha8Rng,
    tilt_sigma: f64,
    rate_sigma: f64,
    tilt_bias: [f64; 2],
    rate_bias: [f64; 2],
    counts_per_metre: f64,
    count_sigma: f64,
    radius: f64,
}

/// What the sensors read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Tilt per plane, rad.
    pub tilt: [f64; 2],
    /// Tilt rate per plane, rad/s.
    pub tilt_rate: [f64; 2],
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
    /// Cumulative trackball counts per plane.
    pub trackball: [i32; 2],
}

impl Sensors {
    /// Sensors with the plant's noise figures, seeded.
    pub fn new(p: &PlantParams, seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0005_EED0_FBA1_1B07),
            tilt_sigma: p.imu.tilt_sigma_deg.to_radians(),
            rate_sigma: p.imu.rate_sigma_dps.to_radians(),
            tilt_bias: p.imu.tilt_bias_deg.map(f64::to_radians),
            rate_bias: p.imu.rate_bias_dps.map(f64::to_radians),
            counts_per_metre: p.trackball_counts_per_metre(),
            count_sigma: p.trackball.noise_counts,
            radius: p.ball.radius,
        }
    }

    fn noise(&mut self, sigma: f64) -> f64 {
        let n: f64 = StandardNormal.sample(&mut self.rng);
        sigma * n
    }

    /// Reads the planes' true states and the yaw rate.
    pub fn read(&mut self, planes: &[MechState; 2], yaw_rate: f64) -> Reading {
        let mut reading = Reading {
            tilt: [0.0; 2],
            tilt_rate: [0.0; 2],
            yaw_rate: 0.0,
            trackball: [0; 2],
        };
        for (i, s) in planes.iter().enumerate() {
            reading.tilt[i] = s[1] + self.tilt_bias[i] + self.noise(self.tilt_sigma);
            reading.tilt_rate[i] = s[3] + self.rate_bias[i] + self.noise(self.rate_sigma);
            // The ball's surface under the trackball moves r (phi - theta) relative to the body.
            let counts =
                self.radius * (s[0] - s[1]) * self.counts_per_metre + self.noise(self.count_sigma);
            reading.trackball[i] = (counts.floor() as i64) as i32;
        }
        reading.yaw_rate = yaw_rate + self.noise(self.rate_sigma);
        reading
    }
}
