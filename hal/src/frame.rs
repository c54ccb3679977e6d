//! What crosses the board boundary: sensor frames in, motor commands out.

/// A plane of the planar models, named by the ball position it moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Plane {
    /// The xz-plane: ball position x, tilt about the y axis.
    X = 0,
    /// The yz-plane: ball position y, tilt about the x axis.
    Y = 1,
}

impl Plane {
    /// Both planes, x first.
    pub const BOTH: [Plane; 2] = [Plane::X, Plane::Y];

    /// 0 for x, 1 for y.
    pub fn index(self) -> usize {
        self as usize
    }

    /// "x" or "y".
    pub fn name(self) -> &'static str {
        match self {
            Plane::X => "x",
            Plane::Y => "y",
        }
    }
}

impl std::str::FromStr for Plane {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "x" | "X" => Ok(Plane::X),
            "y" | "Y" => Ok(Plane::Y),
            other => Err(format!("unknown plane `{other}` (expected x or y)")),
        }
    }
}

/// Status flags of a sensor frame (the dialect's `BALLBOT_SENSOR_STATUS`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SensorStatus(pub u16);

impl SensorStatus {
    /// The IMU sample is valid.
    pub const IMU_OK: u16 = 1;
    /// The trackball counts are valid.
    pub const TRACKBALL_OK: u16 = 2;
    /// The stepper drivers are powered.
    pub const MOTORS_ENABLED: u16 = 4;
    /// Simulation: held upright by the hand.
    pub const HELD: u16 = 8;
    /// Simulation: fallen over.
    pub const FALLEN: u16 = 16;
    /// The microcontroller stopped the motors for want of commands.
    pub const MOTOR_TIMEOUT: u16 = 32;

    /// Whether a flag is set.
    pub fn has(self, flag: u16) -> bool {
        self.0 & flag != 0
    }
}

/// One IMU sample with the trackball counts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SensorFrame {
    /// Time of the sample on the microcontroller's clock, us.
    pub time_us: u64,
    /// Tilt per plane, rad.
    pub tilt: [f64; 2],
    /// Tilt rate per plane, rad/s.
    pub tilt_rate: [f64; 2],
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
    /// Cumulative trackball counts per plane (wrapping).
    pub trackball: [i32; 2],
    /// Flags.
    pub status: SensorStatus,
}

/// Step rates for the three motors.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotorCommand {
    /// The `time_us` of the sensor frame this answers.
    pub time_us: u64,
    /// Steps per second, motors 1..3 in the paper's order.
    pub step_rate: [f64; 3],
    /// Power the drivers.
    pub enable: bool,
}

impl MotorCommand {
    /// Motors off.
    pub fn stop(time_us: u64) -> Self {
        Self {
            time_us,
            step_rate: [0.0; 3],
            enable: false,
        }
    }
}
