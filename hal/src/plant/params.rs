//! The physical parameters of a simulated ballbot, read from a TOML plant file.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// Why a plant file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PlantFileError {
    /// The file could not be read.
    #[error("cannot read plant file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML did not parse, or a field is missing or of the wrong type.
    #[error("plant file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (it names the field and the line).
        message: String,
    },
    /// A value is not physical.
    #[error("plant file {path}: `{field}` = {value} is not physical: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// The field, as `table.name`.
        field: String,
        /// The value found.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
}

/// The ball.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Ball {
    /// Radius r, m.
    pub radius: f64,
    /// Mass mK, kg.
    pub mass: f64,
    /// Moment of inertia ThK, kg m^2.
    pub inertia: f64,
}

/// The omniwheels, as one virtual planar wheel per plane.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Wheel {
    /// Radius rw, m.
    pub radius: f64,
    /// Virtual planar wheel inertia ThW, kg m^2.
    pub inertia: f64,
    /// Contact latitude alpha, degrees.
    pub latitude_deg: f64,
}

/// The body above the ball.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Mass mA, kg.
    pub mass: f64,
    /// Height lA of the centre of mass above the ball's centre, m.
    pub com_height: f64,
    /// Moment of inertia ThA about the centre of mass, kg m^2.
    pub inertia: f64,
}

/// Viscous friction.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// b4 on the ball's rotation, N m s.
    pub ball: f64,
    /// b5 on the body's tilt, N m s.
    pub body: f64,
}

/// The stepper motors, each a stiff velocity servo.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Steps per revolution.
    pub steps_per_rev: f64,
    /// Time constant of the wheel-speed loop, s.
    pub servo_time_constant: f64,
    /// Torque beyond which a motor slips, N m.
    pub pullout_torque: f64,
    /// Time without a command before the microcontroller stops the motors, s.
    pub timeout: f64,
}

/// The yaw axis.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Yaw {
    /// Decay time constant of a free body's yaw rate, s.
    pub time_constant: f64,
    /// Yaw rate at release, deg/s (something for the yaw damper to do).
    pub initial_rate_dps: f64,
}

/// The inertial measurement unit.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Imu {
    /// Tilt noise, deg (standard deviation).
    pub tilt_sigma_deg: f64,
    /// Rate noise, deg/s (standard deviation).
    pub rate_sigma_dps: f64,
    /// Tilt offsets x, y, deg.
    pub tilt_bias_deg: [f64; 2],
    /// Rate offsets x, y, deg/s.
    pub rate_bias_dps: [f64; 2],
}

/// The trackball riding on the ball.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Trackball {
    /// Resolution, counts per inch.
    pub counts_per_inch: f64,
    /// Reading noise, counts (standard deviation).
    pub noise_counts: f64,
}

/// The simulation itself.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sim {
    /// Integration steps per second.
    pub step_hz: u32,
    /// Sensor frames per second.
    pub frame_hz: u32,
    /// Tilt past which the body has fallen, deg.
    pub fall_tilt_deg: f64,
    /// Tilt x, y at which the simulated hand holds the body, deg.
    pub hold_tilt_deg: [f64; 2],
}

/// Everything the simulated plant needs, as in a plant file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlantParams {
    /// Gravitational acceleration g, m/s^2.
    pub gravity: f64,
    /// The ball.
    pub ball: Ball,
    /// The wheels.
    pub wheel: Wheel,
    /// The body.
    pub body: Body,
    /// Friction.
    pub friction: Friction,
    /// The motors.
    pub motor: Motor,
    /// Yaw.
    pub yaw: Yaw,
    /// The IMU.
    pub imu: Imu,
    /// The trackball.
    pub trackball: Trackball,
    /// The simulation.
    pub sim: Sim,
}

/// The default plant file, shipped as `hal/plants/default.toml`.
pub const DEFAULT_PLANT_TOML: &str = include_str!("../../plants/default.toml");

impl Default for PlantParams {
    fn default() -> Self {
        Self::from_toml(DEFAULT_PLANT_TOML, "hal/plants/default.toml")
            .expect("the shipped default plant file is valid")
    }
}

impl PlantParams {
    /// Reads and checks a plant file.
    ///
    /// # Errors
    /// [`PlantFileError`] naming the file and, for a bad value, the field.
    pub fn load(path: &Path) -> Result<Self, PlantFileError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| PlantFileError::Read {
            path: name.clone(),
            source,
        })?;
        Self::from_toml(&text, &name)
    }

    /// Parses and checks plant TOML; `name` is used in messages.
    ///
    /// # Errors
    /// [`PlantFileError::Parse`] or [`PlantFileError::Invalid`].
    pub fn from_toml(text: &str, name: &str) -> Result<Self, PlantFileError> {
        let params: PlantParams = toml::from_str(text).map_err(|err| PlantFileError::Parse {
            path: name.to_string(),
            message: err.to_string().trim_end().to_string(),
        })?;
        params.validate(name)?;
        Ok(params)
    }

    /// Checks that every value is physical.
    ///
    /// # Errors
    /// [`PlantFileError::Invalid`] naming the first bad field.
    pub fn validate(&self, name: &str) -> Result<(), PlantFileError> {
        let positive: [(&str, f64); 17] = [
            ("gravity", self.gravity),
            ("ball.radius", self.ball.radius),
            ("ball.mass", self.ball.mass),
            ("ball.inertia", self.ball.inertia),
            ("wheel.radius", self.wheel.radius),
            ("wheel.inertia", self.wheel.inertia),
            ("body.mass", self.body.mass),
            ("body.com_height", self.body.com_height),
            ("body.inertia", self.body.inertia),
            ("motor.steps_per_rev", self.motor.steps_per_rev),
            ("motor.servo_time_constant", self.motor.servo_time_constant),
            ("motor.pullout_torque", self.motor.pullout_torque),
            ("motor.timeout", self.motor.timeout),
            ("yaw.time_constant", self.yaw.time_constant),
            ("trackball.counts_per_inch", self.trackball.counts_per_inch),
            ("sim.fall_tilt_deg", self.sim.fall_tilt_deg),
            ("sim.step_hz", f64::from(self.sim.step_hz)),
        ];
        let non_negative: [(&str, f64); 5] = [
            ("friction.ball", self.friction.ball),
            ("friction.body", self.friction.body),
            ("imu.tilt_sigma_deg", self.imu.tilt_sigma_deg),
            ("imu.rate_sigma_dps", self.imu.rate_sigma_dps),
            ("trackball.noise_counts", self.trackball.noise_counts),
        ];
        let finite: [(&str, f64); 7] = [
            ("yaw.initial_rate_dps", self.yaw.initial_rate_dps),
            ("imu.tilt_bias_deg[0]", self.imu.tilt_bias_deg[0]),
            ("imu.tilt_bias_deg[1]", self.imu.tilt_bias_deg[1]),
            ("imu.rate_bias_dps[0]", self.imu.rate_bias_dps[0]),
            ("imu.rate_bias_dps[1]", self.imu.rate_bias_dps[1]),
            ("sim.hold_tilt_deg[0]", self.sim.hold_tilt_deg[0]),
            ("sim.hold_tilt_deg[1]", self.sim.hold_tilt_deg[1]),
        ];
        let invalid = |field: &str, value: f64, reason| PlantFileError::Invalid {
            path: name.to_string(),
            field: field.to_string(),
            value,
            reason,
        };
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(
                    field,
                    value,
                    "it must be a finite number above zero",
                ));
            }
        }
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(invalid(
                    field,
                    value,
                    "it must be a finite number, zero or more",
                ));
            }
        }
        for (field, value) in finite {
            if !value.is_finite() {
                return Err(invalid(field, value, "it must be a finite number"));
            }
        }
        let alpha = self.wheel.latitude_deg;
        if !(alpha > 5.0 && alpha < 85.0) {
            return Err(invalid(
                "wheel.latitude_deg",
                alpha,
                "the wheels must touch the ball between 5 and 85 deg of latitude",
            ));
        }
        if self.sim.frame_hz == 0 || !self.sim.step_hz.is_multiple_of(self.sim.frame_hz) {
            return Err(invalid(
                "sim.frame_hz",
                f64::from(self.sim.frame_hz),
                "it must be above zero and divide sim.step_hz",
            ));
        }
        if self.sim.step_hz < 500 {
            return Err(invalid(
                "sim.step_hz",
                f64::from(self.sim.step_hz),
                "RK4 needs at least 500 steps per second against the stiff motor servo",
            ));
        }
        for (i, hold) in self.sim.hold_tilt_deg.iter().enumerate() {
            if hold.abs() >= self.sim.fall_tilt_deg {
                return Err(invalid(
                    if i == 0 {
                        "sim.hold_tilt_deg[0]"
                    } else {
                        "sim.hold_tilt_deg[1]"
                    },
                    *hold,
                    "the hand must hold the body short of the fall tilt",
                ));
            }
        }
        Ok(())
    }

    /// The plant as plant-file TOML (every value, read back unchanged by [`Self::from_toml`]).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a plant's values are numbers, arrays and tables")
    }

    /// The frame period, s.
    pub fn frame_period(&self) -> f64 {
        1.0 / f64::from(self.sim.frame_hz)
    }

    /// Trackball counts per metre of ball surface motion.
    pub fn trackball_counts_per_metre(&self) -> f64 {
        self.trackball.counts_per_inch / 0.0254
    }

    /// Radians of wheel rotation per motor step.
    pub fn radians_per_step(&self) -> f64 {
        std::f64::consts::TAU / self.motor.steps_per_rev
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_plant_file_is_valid() {
        let params = PlantParams::default();
        assert!((params.ball.radius - 0.1085).abs() < 1e-12);
    }

    #[test]
    fn a_negative_mass_is_refused_naming_the_field() {
        let text = DEFAULT_PLANT_TOML.replace("mass = 4.5", "mass = -4.5");
        let err = PlantParams::from_toml(&text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("body.mass") && err.contains("-4.5"), "{err}");
    }

    #[test]
    fn a_missing_value_is_refused_naming_the_field() {
        let text = DEFAULT_PLANT_TOML.replace("com_height = 0.25", "");
        let err = PlantParams::from_toml(&text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("com_height") && err.contains("bad.toml"),
            "{err}"
        );
    }

    #[test]
    fn an_unknown_value_is_refused_naming_it() {
        let text = DEFAULT_PLANT_TOML.replace("[ball]", "[ball]\ncolour = 3");
        let err = PlantParams::from_toml(&text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("colour"), "{err}");
    }

    #[test]
    fn a_plant_written_as_toml_reads_back_bit_for_bit() {
        let mut params = PlantParams::default();
        params.body.mass = 4.5 * 1.123_456_789_012_345;
        params.friction.ball = 0.1 + 0.2;
        let back = PlantParams::from_toml(&params.to_toml(), "written.toml").unwrap();
        assert_eq!(back, params);
    }

    #[test]
    fn a_missing_file_is_named() {
        let err = PlantParams::load(Path::new("/nonexistent/plant.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("/nonexistent/plant.toml"), "{err}");
    }
}
