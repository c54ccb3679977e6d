//! Every tunable, declared once: name (at most 16 characters, the MAVLink limit), unit, range,
//! default and one line of description. The parameter protocol, the TOML file and
//! `ballbot params` all read this one table.

use std::fmt::Write as _;
use std::path::Path;

pub mod rules;

pub use rules::{RULES, Rule};

/// Why a parameter was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamError {
    /// No parameter has this name.
    #[error("unknown parameter `{0}` (`ballbot params` lists them)")]
    Unknown(String),
    /// The value is outside the declared range or not finite.
    #[error("parameter {name} = {value} is out of range: allowed {min} to {max} {unit}")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Smallest allowed.
        min: f64,
        /// Largest allowed.
        max: f64,
        /// Its unit.
        unit: &'static str,
    },
    /// Each value in range, but together they break a rule between parameters.
    #[error("parameters {values} break a rule: {rule} ({why})", rule = .rule.text, why = .rule.why)]
    Combination {
        /// The rule.
        rule: &'static Rule,
        /// `NAME = value` of each parameter of the rule.
        values: String,
    },
    /// The file could not be read or written.
    #[error("parameter file {path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// One declared parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Name, at most 16 characters.
    pub name: &'static str,
    /// Unit, as text.
    pub unit: &'static str,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// Default value.
    pub default: f64,
    /// One line of description.
    pub description: &'static str,
}

macro_rules! declare_params {
    ($( $id:ident = $name:literal, $unit:literal, [$min:expr, $max:expr], $default:expr, $desc:literal; )*) => {
        /// The parameters, by name.
        #[allow(non_camel_case_types)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum P { $( #[doc = $desc] $id, )* }

        /// The declarations, in the order of [`P`].
        pub const SPECS: &[ParamSpec] = &[
            $( ParamSpec { name: $name, unit: $unit, min: $min, max: $max, default: $default, description: $desc }, )*
        ];

        /// Every parameter, in the order of [`SPECS`].
        pub const ALL: &[P] = &[ $( P::$id, )* ];
    };
}

declare_params! {
    // Signal conditioning.
    BALL_RADIUS = "BALL_RADIUS", "m", [0.01, 1.0], 0.1085, "Radius of the ball.";
    WHEEL_LAT_DEG = "WHEEL_LAT_DEG", "deg", [5.0, 85.0], 45.0, "Latitude at which the omniwheels touch the ball (the paper's alpha): the motor distribution matrix. Set only while disarmed.";
    TRK_CPI = "TRK_CPI", "counts/in", [10.0, 50000.0], 400.0, "Trackball resolution.";
    TRK_MAX_SPEED = "TRK_MAX_SPEED", "m/s", [0.1, 100.0], 5.0, "Trackball motion faster than this within one frame is a glitch (a counter that jumped or was reset): flagged, taken as no motion.";
    CAL_TILT_X = "CAL_TILT_X", "deg", [-10.0, 10.0], 0.0, "Tilt x offset subtracted from the IMU (level calibration).";
    CAL_TILT_Y = "CAL_TILT_Y", "deg", [-10.0, 10.0], 0.0, "Tilt y offset subtracted from the IMU (level calibration).";
    CAL_GYRO = "CAL_GYRO", "bool", [0.0, 1.0], 1.0, "Remove the gyro bias measured while held still before arming.";
    LPF_TILT_HZ = "LPF_TILT_HZ", "Hz", [0.0, 100.0], 0.0, "Low-pass cutoff on the tilts (0: off).";
    LPF_RATE_HZ = "LPF_RATE_HZ", "Hz", [0.0, 100.0], 0.0, "Low-pass cutoff on the tilt rates (0: off).";
    LPF_SPEED_HZ = "LPF_SPEED_HZ", "Hz", [0.0, 100.0], 0.0, "Low-pass cutoff on the ball speeds (0: off).";
    LOOP_HZ = "LOOP_HZ", "Hz", [50.0, 1000.0], 200.0, "Expected sensor frame rate (one control tick per frame).";
    // BALANCE: outer state feedback y'_ref = K x, inner discrete PID on y'_ref - y'.
    BAL_K_Y = "BAL_K_Y", "1/s", [-100.0, 100.0], 0.0, "Outer gain k_y on the ball position.";
    BAL_K_TH = "BAL_K_TH", "m/s/rad", [-100.0, 100.0], 2.0, "Outer gain k_th on the tilt.";
    BAL_K_YD = "BAL_K_YD", "1", [-100.0, 100.0], 1.1, "Outer gain k_y' on the ball speed.";
    BAL_K_THD = "BAL_K_THD", "m/s/(rad/s)", [-100.0, 100.0], 0.05, "Outer gain k_th' on the tilt rate.";
    BAL_KP = "BAL_KP", "steps/s/(m/s)", [0.0, 1.0e6], 4000.0, "Inner PID proportional gain K_P.";
    BAL_KI = "BAL_KI", "steps/s/m", [0.0, 1.0e7], 40000.0, "Inner PID integral gain K_I.";
    BAL_KD = "BAL_KD", "steps/s/(m/s^2)", [0.0, 1.0e5], 0.0, "Inner PID derivative gain K_D.";
    BAL_I_MAX = "BAL_I_MAX", "steps/s", [0.0, 1.0e5], 8000.0, "Limit on the PID integral term.";
    BAL_U_MAX = "BAL_U_MAX", "steps/s", [100.0, 1.0e5], 8000.0, "Limit on each planar command.";
    ID_KP = "ID_KP", "steps/s/(m/s)", [0.0, 1.0e6], 4000.0, "P gain k_p replacing the PID when BAL_INNER = 1.";
    BAL_INNER = "BAL_INNER", "enum", [0.0, 1.0], 0.0, "Inner loop of BALANCE: 0 PID, 1 P only (k_p = ID_KP).";
    YAW_K = "YAW_K", "steps/s/(rad/s)", [0.0, 1.0e5], 600.0, "Yaw damping gain on the yaw rate.";
    // IDENTIFY: the multisine added to the speed error of the excited planes.
    ID_ALPHA = "ID_ALPHA", "1", [0.0, 100.0], 4.0, "Multisine scale alpha (1: the paper's amplitudes in cm/s).";
    ID_PLANES = "ID_PLANES", "enum", [1.0, 3.0], 2.0, "Planes IDENTIFY excites: 1 x, 2 y, 3 both (x on lines shifted by 0.01 Hz).";
    ID_PERIODS = "ID_PERIODS", "periods", [2.0, 20.0], 2.0, "Excitation periods recorded (100 s each): the first estimates, the second validates.";
    ID_LEAD_S = "ID_LEAD_S", "s", [0.0, 60.0], 5.0, "Excitation before recording starts (lets the loop settle into the periodic response).";
    ID_PHASES = "ID_PHASES", "enum", [0.0, 1.0], 0.0, "Multisine phases: 0 zero (the paper), 1 Schroeder.";
    ID_DESIGN = "ID_DESIGN", "enum", [0.0, 1.0], 0.0, "Multisine amplitudes on the paper's lines: 0 the paper's, 1 designed for the default plant (less tilt per information).";
    ID_METHOD = "ID_METHOD", "enum", [0.0, 1.0], 1.0, "How p1..p8 are fitted: 0 the simulation error over every sample, 1 the excited lines weighted by their noise.";
    ID_FIT_MIN = "ID_FIT_MIN", "%", [0.0, 100.0], 40.0, "A model is accepted only if every validation fit reaches this (the paper accepted 68 / 46 / 43 %).";
    // LQR, designed on the ZOH-discretized model.
    LQR_Q_Y = "LQR_Q_Y", "1/m^2", [0.0, 1.0e9], 20.0, "LQR state weight on the position.";
    LQR_Q_TH = "LQR_Q_TH", "1/rad^2", [0.0, 1.0e9], 100.0, "LQR state weight on the tilt.";
    LQR_Q_YD = "LQR_Q_YD", "s^2/m^2", [0.0, 1.0e9], 10.0, "LQR state weight on the ball speed.";
    LQR_Q_THD = "LQR_Q_THD", "s^2/rad^2", [0.0, 1.0e9], 50.0, "LQR state weight on the tilt rate.";
    LQR_R = "LQR_R", "(steps/s)^-2", [1.0e-12, 1.0e6], 1.0e-4, "LQR input weight.";
    LQR_DELAY = "LQR_DELAY", "bool", [0.0, 1.0], 1.0, "Design the LQR on the model with one sample of input delay.";
    // A model given by hand (the paper's p1..p8 per plane).
    MDL_USE = "MDL_USE", "bool", [0.0, 1.0], 0.0, "Use the MDL_* parameters as the accepted model.";
    MDL_X_P1 = "MDL_X_P1", "m/s^2/rad", [-1.0e6, 1.0e6], 0.0, "x plane model p1.";
    MDL_X_P2 = "MDL_X_P2", "1/s", [-1.0e6, 1.0e6], 0.0, "x plane model p2.";
    MDL_X_P3 = "MDL_X_P3", "m/s^2/(steps/s)", [-1.0e6, 1.0e6], 0.0, "x plane model p3.";
    MDL_X_P4 = "MDL_X_P4", "1/s^2", [-1.0e6, 1.0e6], 0.0, "x plane model p4.";
    MDL_X_P5 = "MDL_X_P5", "rad/m/s", [-1.0e6, 1.0e6], 0.0, "x plane model p5.";
    MDL_X_P6 = "MDL_X_P6", "rad/s^2/(steps/s)", [-1.0e6, 1.0e6], 0.0, "x plane model p6.";
    MDL_X_P7 = "MDL_X_P7", "m/s/rad", [-1.0e6, 1.0e6], 0.0, "x plane model p7.";
    MDL_X_P8 = "MDL_X_P8", "1/s", [-1.0e6, 1.0e6], 0.0, "x plane model p8.";
    MDL_Y_P1 = "MDL_Y_P1", "m/s^2/rad", [-1.0e6, 1.0e6], 0.0, "y plane model p1.";
    MDL_Y_P2 = "MDL_Y_P2", "1/s", [-1.0e6, 1.0e6], 0.0, "y plane model p2.";
    MDL_Y_P3 = "MDL_Y_P3", "m/s^2/(steps/s)", [-1.0e6, 1.0e6], 0.0, "y plane model p3.";
    MDL_Y_P4 = "MDL_Y_P4", "1/s^2", [-1.0e6, 1.0e6], 0.0, "y plane model p4.";
    MDL_Y_P5 = "MDL_Y_P5", "rad/m/s", [-1.0e6, 1.0e6], 0.0, "y plane model p5.";
    MDL_Y_P6 = "MDL_Y_P6", "rad/s^2/(steps/s)", [-1.0e6, 1.0e6], 0.0, "y plane model p6.";
    MDL_Y_P7 = "MDL_Y_P7", "m/s/rad", [-1.0e6, 1.0e6], 0.0, "y plane model p7.";
    MDL_Y_P8 = "MDL_Y_P8", "1/s", [-1.0e6, 1.0e6], 0.0, "y plane model p8.";
    // TRACK: the dual-mode MPC on the LQR loop.
    MPC_N = "MPC_N", "steps", [5.0, 200.0], 40.0, "MPC horizon (40 steps of 0.1 s: 4 s).";
    MPC_DT = "MPC_DT", "s", [0.01, 1.0], 0.1, "MPC period (a whole number of control ticks).";
    MPC_NC = "MPC_NC", "steps", [1.0, 200.0], 10.0, "Steps of the horizon on which the state bounds hold.";
    MPC_Q_Y = "MPC_Q_Y", "1/m^2", [0.0, 1.0e12], 1.0e7, "MPC weight on the position error (the paper's 1e3 per cm^2).";
    MPC_R = "MPC_R", "(steps/s)^-2", [1.0e-9, 1.0e9], 0.01, "MPC weight on its input (the paper's 0.3 weighs the input itself: see MPC_R_REF).";
    MPC_TILT_MAX = "MPC_TILT_MAX", "deg", [0.1, 20.0], 3.0, "MPC bound on |tilt| (softened).";
    MPC_SPEED_MAX = "MPC_SPEED_MAX", "m/s", [0.01, 2.0], 0.15, "MPC bound on the ball speed of each axis (softened).";
    MPC_RATE_MAX = "MPC_RATE_MAX", "deg/s", [1.0, 500.0], 25.0, "MPC bound on |tilt rate| (softened).";
    MPC_U_MAX = "MPC_U_MAX", "steps/s", [1.0, 1.0e5], 1000.0, "MPC bound on |u_mpc - c_ff|, the input's departure from the one that holds the reference (|u_mpc| with MPC_R_REF = 0).";
    MPC_SOFT = "MPC_SOFT", "1", [1.0, 1.0e12], 1.0e8, "Penalty on violating a softened MPC bound.";
    MPC_AS_ITER = "MPC_AS_ITER", "steps", [1.0, 10000.0], 140.0, "Active-set budget per MPC solve (constraints added or dropped; ~1 ms here) before clarabel takes over.";
    MPC_LPF_HZ = "MPC_LPF_HZ", "Hz", [0.05, 50.0], 1.0, "Butterworth cutoff on the MPC input.";
    MPC_LPF_PRED = "MPC_LPF_PRED", "bool", [0.0, 1.0], 1.0, "The MPC's predictor models the Butterworth on its input (0: it does not, the paper's).";
    MPC_EST = "MPC_EST", "enum", [0.0, 2.0], 2.0, "State estimate in TRACK: 0 none, the MPC and LQR act on the measured state (the paper's); 1 the MPC predicts from a Kalman filter's estimate; 2 the LQR acts on it too.";
    MPC_BACKOFF = "MPC_BACKOFF", "1", [0.0, 0.5], 0.05, "Fraction of each MPC state bound the prediction keeps clear of, for what it does not see (the ball's jitter from sensor noise; 0: the paper's bounds).";
    EST_TILT_SD = "EST_TILT_SD", "deg", [1.0e-4, 10.0], 0.05, "State estimator: noise of the measured tilt (standard deviation).";
    EST_RATE_SD = "EST_RATE_SD", "deg/s", [1.0e-4, 100.0], 0.2, "State estimator: noise of the measured tilt rate.";
    EST_ACC_SD = "EST_ACC_SD", "m/s^2", [1.0e-6, 100.0], 0.05, "State estimator: the ball's acceleration the model does not explain.";
    EST_ALPHA_SD = "EST_ALPHA_SD", "rad/s^2", [1.0e-6, 1000.0], 0.5, "State estimator: the tilt's angular acceleration the model does not explain.";
    MPC_REF_SPEED = "MPC_REF_SPEED", "1", [0.0, 1.0], 0.9, "A reference asking either axis for more than this fraction of MPC_SPEED_MAX is slowed along its path to it (0: followed as given, the paper's; the MPC's bounds then hold it back).";
    MPC_REF_ACC = "MPC_REF_ACC", "m/s^2", [0.0, 10.0], 0.1, "A circle or figure-eight asking either axis for more acceleration than this is slowed to it (its centripetal acceleration leans the body and takes the ball off the path); 0: no limit.";
    MPC_R_REF = "MPC_R_REF", "bool", [0.0, 1.0], 1.0, "MPC_R weighs the MPC input's departure from the one that holds the reference (0: the input itself, the paper's).";
    // Arming and failsafes.
    ARM_TILT_DEG = "ARM_TILT_DEG", "deg", [0.5, 20.0], 5.0, "Arming needs both tilts below this.";
    FS_TILT_DEG = "FS_TILT_DEG", "deg", [1.0, 45.0], 20.0, "Tilt past this: motors off, mode FALLEN (latched until disarm).";
    FS_HAL_TO_MS = "FS_HAL_TO_MS", "ms", [5.0, 2000.0], 50.0, "Sensor frames missing this long: motors stopped, disarmed (10 frames: a loaded companion computer stalls for tens of ms).";
    FS_NAN_TICKS = "FS_NAN_TICKS", "ticks", [1.0, 10000.0], 20.0, "Consecutive non-finite inputs before disarming.";
    FS_GCS_TO = "FS_GCS_TO", "s", [0.0, 600.0], 0.0, "Ground-station heartbeat missing this long (once one was seen) while armed: FS_GCS_ACT (0: off).";
    FS_GCS_ACT = "FS_GCS_ACT", "enum", [0.0, 2.0], 1.0, "Ground-station loss action: 0 report only, 1 hold (LQR if a model is accepted, else BALANCE), 2 disarm.";
    FS_CLK_JUMP = "FS_CLK_JUMP", "frames", [2.0, 10000.0], 10.0, "A board clock that steps forward by more than this many frame periods, or goes back, is a clock fault (vehicle time then advances by one period).";
    FS_CLK_ACT = "FS_CLK_ACT", "enum", [0.0, 2.0], 1.0, "Board clock fault action while armed: 0 report only, 1 hold (LQR if a model is accepted, else BALANCE), 2 disarm.";
    // Missions and gotos from a ground station.
    MIS_SPEED = "MIS_SPEED", "m/s", [0.01, 2.0], 0.1, "Speed of mission legs and gotos (until a DO_CHANGE_SPEED).";
    MIS_ACC = "MIS_ACC", "m/s^2", [0.01, 5.0], 0.25, "Acceleration of waypoint legs (missions, gotos, paths): each starts and ends at rest, speeding up and slowing down at it (0.25: about 1.5 deg of lean).";
    MIS_ACC_RAD = "MIS_ACC_RAD", "m", [0.005, 5.0], 0.05, "A waypoint counts as reached within this distance (NAV_WAYPOINT param2 overrides it).";
    MIS_OPS = "MIS_OPS", "ops", [1000.0, 1.0e9], 1.0e6, "Mission scripts: operations between two vehicle calls that wait (vehicle time stands still meanwhile).";
    MIS_CALL_DEPTH = "MIS_CALL_DEPTH", "calls", [4.0, 256.0], 32.0, "Mission scripts: nested function calls.";
    MIS_EXPR_DEPTH = "MIS_EXPR_DEPTH", "levels", [8.0, 512.0], 64.0, "Mission scripts: nested expressions.";
    MIS_STR_LEN = "MIS_STR_LEN", "chars", [64.0, 1.0e6], 4096.0, "Mission scripts: characters in a string.";
    MIS_ARRAY_LEN = "MIS_ARRAY_LEN", "items", [16.0, 1.0e6], 10000.0, "Mission scripts: items in an array.";
    MIS_MAP_LEN = "MIS_MAP_LEN", "entries", [16.0, 1.0e6], 1000.0, "Mission scripts: entries in a map.";
}

impl P {
    /// The declaration.
    pub fn spec(self) -> &'static ParamSpec {
        &SPECS[self as usize]
    }

    /// Whether the LQR and MPC designs depend on it (changing it redesigns them): the LQR's,
    /// the MPC's and its state estimator's, but not `MPC_REF_SPEED` (read when a reference
    /// arrives).
    pub fn shapes_design(self) -> bool {
        let name = self.spec().name;
        (name.starts_with("LQR_") || name.starts_with("MPC_") || name.starts_with("EST_"))
            && self != P::MPC_REF_SPEED
    }

    /// The parameter of a name.
    pub fn from_name(name: &str) -> Option<P> {
        ALL.iter().copied().find(|p| p.spec().name == name)
    }
}

/// The current values of every parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    values: Vec<f64>,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            values: SPECS.iter().map(|s| s.default).collect(),
        }
    }
}

/// `ID_PLANES`'s value for the planes x, y it excites (1 x, 2 y, 3 both).
pub fn id_planes_code(planes: [bool; 2]) -> f64 {
    f64::from(u8::from(planes[0]) + 2 * u8::from(planes[1]))
}

/// The planes x, y an `ID_PLANES` value excites.
pub fn id_planes_of(code: f64) -> [bool; 2] {
    let code = code.round() as u32;
    [code & 1 != 0, code & 2 != 0]
}

impl Params {
    /// The value of a parameter.
    pub fn get(&self, p: P) -> f64 {
        self.values[p as usize]
    }

    /// The control period, s (one tick per sensor frame at LOOP_HZ).
    pub fn loop_period(&self) -> f64 {
        1.0 / self.get(P::LOOP_HZ)
    }

    /// Sets a parameter after checking its range.
    ///
    /// # Errors
    /// [`ParamError::OutOfRange`] with the allowed range.
    pub fn set(&mut self, p: P, value: f64) -> Result<(), ParamError> {
        let spec = p.spec();
        if !(value.is_finite() && value >= spec.min && value <= spec.max) {
            return Err(ParamError::OutOfRange {
                name: spec.name,
                value,
                min: spec.min,
                max: spec.max,
                unit: spec.unit,
            });
        }
        self.values[p as usize] = value;
        Ok(())
    }

    /// Sets a parameter after checking its range and every rule that involves it
    /// ([`RULES`]); a refused value leaves the old one in place. This is the check for a
    /// change while running (a ground station's PARAM_SET, a mission's `set_param`). It does
    /// not allocate unless it refuses.
    ///
    /// # Errors
    /// [`ParamError::OutOfRange`], or [`ParamError::Combination`] naming the rule and the
    /// values of its parameters.
    pub fn set_checked(&mut self, p: P, value: f64) -> Result<(), ParamError> {
        let old = self.get(p);
        self.set(p, value)?;
        if let Some(rule) = rules::broken_by(self, p) {
            let values = rule.values(self);
            self.values[p as usize] = old;
            return Err(ParamError::Combination { rule, values });
        }
        Ok(())
    }

    /// The first rule between parameters that these values break.
    ///
    /// # Errors
    /// [`ParamError::Combination`].
    pub fn check_rules(&self) -> Result<(), ParamError> {
        match rules::first_broken(self) {
            Some(rule) => Err(ParamError::Combination {
                rule,
                values: rule.values(self),
            }),
            None => Ok(()),
        }
    }

    /// Sets a parameter by name.
    ///
    /// # Errors
    /// [`ParamError::Unknown`] or [`ParamError::OutOfRange`].
    pub fn set_by_name(&mut self, name: &str, value: f64) -> Result<P, ParamError> {
        let p = P::from_name(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        self.set(p, value)?;
        Ok(p)
    }

    /// Reads a TOML file of `NAME = value` lines over the defaults.
    ///
    /// # Errors
    /// [`ParamError`] naming the file and the bad parameter.
    pub fn load(path: &Path) -> Result<Self, ParamError> {
        let text = std::fs::read_to_string(path).map_err(|e| ParamError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text).map_err(|e| match e {
            ParamError::File { message, .. } => ParamError::File {
                path: path.display().to_string(),
                message,
            },
            other => ParamError::File {
                path: path.display().to_string(),
                message: other.to_string(),
            },
        })
    }

    /// Parses `NAME = value` TOML over the defaults; the whole file is then judged by the
    /// rules between parameters (so the order of its lines does not matter).
    ///
    /// # Errors
    /// [`ParamError`] for a parse error, an unknown name, an out-of-range value or a broken
    /// rule between parameters.
    pub fn from_toml(text: &str) -> Result<Self, ParamError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ParamError::File {
            path: String::new(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let mut params = Params::default();
        for (name, value) in &table {
            let number = match value {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                toml::Value::Boolean(b) => f64::from(u8::from(*b)),
                other => {
                    return Err(ParamError::File {
                        path: String::new(),
                        message: format!("{name} must be a number, not {}", other.type_str()),
                    });
                }
            };
            params.set_by_name(name, number)?;
        }
        params.check_rules()?;
        Ok(params)
    }

    /// The TOML text of every parameter (with its unit and description as comments).
    pub fn to_toml(&self) -> String {
        let mut out = String::from("# ballbot parameters (ballbot params lists them)\n");
        for p in ALL {
            let spec = p.spec();
            let _ = writeln!(
                out,
                "{} = {:?}  # {} [{}]",
                spec.name,
                self.get(*p),
                spec.description,
                spec.unit
            );
        }
        out
    }

    /// Writes [`Params::to_toml`] to a file.
    ///
    /// # Errors
    /// [`ParamError::File`].
    pub fn save(&self, path: &Path) -> Result<(), ParamError> {
        std::fs::write(path, self.to_toml()).map_err(|e| ParamError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// A table of every parameter for the terminal.
    pub fn table(&self) -> String {
        let mut out = format!(
            "{:<16} {:>12} {:>12} {:>12}  {:<18} {}\n",
            "NAME", "VALUE", "MIN", "MAX", "UNIT", "DESCRIPTION"
        );
        for p in ALL {
            let s = p.spec();
            let _ = writeln!(
                out,
                "{:<16} {:>12} {:>12} {:>12}  {:<18} {}",
                s.name,
                format!("{}", self.get(*p)),
                format!("{}", s.min),
                format!("{}", s.max),
                s.unit,
                s.description
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_fit_mavlink_and_defaults_fit_their_ranges() {
        for spec in SPECS {
            assert!(spec.name.len() <= 16, "{} is too long", spec.name);
            assert!(
                spec.min <= spec.default && spec.default <= spec.max,
                "{}",
                spec.name
            );
        }
        let mut names: Vec<_> = SPECS.iter().map(|s| s.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), SPECS.len(), "duplicate names");
    }

    #[test]
    fn files_round_trip() {
        let mut params = Params::default();
        params.set(P::BAL_KP, 1234.5).unwrap();
        let back = Params::from_toml(&params.to_toml()).unwrap();
        assert_eq!(back, params);
    }

    #[test]
    fn unknown_names_and_out_of_range_values_are_refused_with_the_range() {
        let err = Params::from_toml("BAL_KPP = 3").unwrap_err().to_string();
        assert!(err.contains("BAL_KPP"), "{err}");
        let err = Params::from_toml("FS_TILT_DEG = 90")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("FS_TILT_DEG") && err.contains("1 to 45"),
            "{err}"
        );
        let err = Params::from_toml("LQR_R = \"big\"")
            .unwrap_err()
            .to_string();
        assert!(err.contains("LQR_R"), "{err}");
    }
}
