//! What a mission can ask of the vehicle, in the script's own terms. The autopilot implements
//! [`Vehicle`]; every call that waits, waits in vehicle time and returns an
//! [`VehicleError::Aborted`] within one tick when the ground station (or a failsafe) takes over.

use std::any::Any;
use std::path::Path;
use std::sync::Arc;

/// Why a vehicle call failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
    /// The autopilot refused the request, with its reason.
    #[error("{0}")]
    Refused(String),
    /// The mission was aborted (a ground station's mode change or disarm, a failsafe), with
    /// the reason. Every later call is aborted too.
    #[error("mission aborted: {0}")]
    Aborted(String),
}

/// One plane's state, as the script sees it (SI units, degrees for angles).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlaneState {
    /// Body tilt, deg.
    pub tilt: f64,
    /// Tilt rate, deg/s.
    pub rate: f64,
    /// Ball position in the local frame, m.
    pub position: f64,
    /// Ball velocity, m/s.
    pub velocity: f64,
    /// The position the controllers follow now, m.
    pub reference: f64,
}

/// The vehicle at one instant of vehicle time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VehicleState {
    /// Vehicle time since the run started, s.
    pub time: f64,
    /// The mode's name (`IDLE`, `BALANCE`, `IDENTIFY`, `LQR`, `TRACK`, `FALLEN`).
    pub mode: String,
    /// Whether the motors are armed.
    pub armed: bool,
    /// The x and y planes.
    pub planes: [PlaneState; 2],
}

/// What `excite` asks for: which planes, and (if given) the multisine's scale and periods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excitation {
    /// Excite x, y.
    pub planes: [bool; 2],
    /// The multisine's scale (`ID_ALPHA`), if given.
    pub alpha: Option<f64>,
    /// Periods recorded (`ID_PERIODS`), if given.
    pub periods: Option<f64>,
    /// Excitation before the recording starts, s (`ID_LEAD_S`), if given.
    pub lead: Option<f64>,
}

/// A recorded excitation, as `excite` returns it.
#[derive(Clone)]
pub struct Recording {
    /// The planes recorded ("x", "y").
    pub planes: Vec<String>,
    /// Samples per plane.
    pub samples: usize,
    /// Recorded vehicle seconds.
    pub seconds: f64,
    /// Vehicle time at which the recording ended, s.
    pub ended: f64,
    /// The vehicle's own data (the autopilot's experiment).
    pub data: Arc<dyn Any + Send + Sync>,
}

impl std::fmt::Debug for Recording {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recording")
            .field("planes", &self.planes)
            .field("samples", &self.samples)
            .field("seconds", &self.seconds)
            .finish_non_exhaustive()
    }
}

/// The validation fits of one plane, %.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Fits {
    /// Tilt.
    pub tilt: f64,
    /// Ball speed.
    pub speed: f64,
    /// Tilt rate.
    pub rate: f64,
}

/// One plane's identification.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneModel {
    /// "x" or "y".
    pub plane: String,
    /// `p1..p8`, or `None` when the identification found no model.
    pub p: Option<[f64; 8]>,
    /// The model's validation fits, %.
    pub fit: Option<Fits>,
    /// SITL: the true linearization's fits on the same data, %.
    pub fit_truth: Option<Fits>,
    /// Whether it passed the quality gate.
    pub accepted: bool,
    /// Why (or why not).
    pub reason: String,
}

/// What `identify` returns.
#[derive(Clone)]
pub struct Identified {
    /// One entry per recorded plane.
    pub planes: Vec<PlaneModel>,
    /// The vehicle's own data (the autopilot's identification outcomes).
    pub data: Arc<dyn Any + Send + Sync>,
}

impl std::fmt::Debug for Identified {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Identified")
            .field("planes", &self.planes)
            .finish_non_exhaustive()
    }
}

impl Identified {
    /// Every plane accepted.
    pub fn accepted(&self) -> bool {
        !self.planes.is_empty() && self.planes.iter().all(|p| p.accepted)
    }

    /// The reasons, one per plane (`y: ...; x: ...`).
    pub fn reason(&self) -> String {
        self.planes
            .iter()
            .map(|p| format!("{}: {}", p.plane, p.reason))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// A path for TRACK to follow. Positions are metres in the local frame (what `state()`
/// reports) unless said otherwise.
#[derive(Debug, Clone, PartialEq)]
pub enum PathSpec {
    /// The paper's smooth step along one axis from where the ball is: `distance` m over
    /// `duration` s.
    SmoothStep {
        /// "x" or "y".
        axis: String,
        /// Distance, m (signed).
        distance: f64,
        /// Transition, s.
        duration: f64,
    },
    /// Straight legs through the points at `speed`, dwelling `dwell` s at each.
    Waypoints {
        /// The points (x, y), m.
        points: Vec<[f64; 2]>,
        /// Speed, m/s (`MIS_SPEED` if absent).
        speed: Option<f64>,
        /// Dwell at each point, s.
        dwell: f64,
    },
    /// A circle from where the ball is (its leftmost point), counter-clockwise.
    Circle {
        /// Radius, m.
        radius: f64,
        /// One turn, s.
        period: f64,
    },
    /// A figure-eight from where the ball is.
    FigureEight {
        /// Half-width along x, m.
        size: f64,
        /// One figure, s.
        period: f64,
    },
    /// A path in the command line's `--track` form (`square:1:0.1`, ...), from where the
    /// ball is.
    Track(String),
}

/// What a mission can ask of the vehicle. Calls that wait do so in vehicle time.
pub trait Vehicle: Send {
    /// The vehicle as the last tick left it.
    fn state(&self) -> VehicleState;

    /// Arms into BALANCE.
    ///
    /// # Errors
    /// [`VehicleError::Refused`] with the commander's reason.
    fn arm(&mut self) -> Result<(), VehicleError>;

    /// Disarms.
    ///
    /// # Errors
    /// [`VehicleError::Refused`] when not armed.
    fn disarm(&mut self) -> Result<(), VehicleError>;

    /// Switches mode by name (`BALANCE`, `IDENTIFY`, `LQR`, `TRACK`, `IDLE`).
    ///
    /// # Errors
    /// [`VehicleError::Refused`] with the commander's reason.
    fn set_mode(&mut self, mode: &str) -> Result<(), VehicleError>;

    /// Waits this many seconds of vehicle time from the mission's last step.
    ///
    /// # Errors
    /// [`VehicleError::Aborted`].
    fn wait(&mut self, seconds: f64) -> Result<(), VehicleError>;

    /// Waits one tick; the state after it, or `None` (without waiting) once vehicle time has
    /// reached `deadline` s. `wait_until` checks its condition on each.
    ///
    /// # Errors
    /// [`VehicleError::Aborted`].
    fn next_tick(&mut self, deadline: f64) -> Result<Option<VehicleState>, VehicleError>;

    /// A parameter's value.
    ///
    /// # Errors
    /// [`VehicleError::Refused`] for an unknown name.
    fn param(&mut self, name: &str) -> Result<f64, VehicleError>;

    /// Sets a parameter (the declaration's own checks apply).
    ///
    /// # Errors
    /// [`VehicleError::Refused`] with the reason.
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), VehicleError>;

    /// Excites the planes in IDENTIFY from BALANCE and waits for the recording.
    ///
    /// # Errors
    /// [`VehicleError`].
    fn excite(&mut self, excitation: &Excitation) -> Result<Recording, VehicleError>;

    /// Identifies the model from a recording (the robot keeps balancing meanwhile).
    ///
    /// # Errors
    /// [`VehicleError`].
    fn identify(&mut self, recording: &Recording) -> Result<Identified, VehicleError>;

    /// Installs the identified model (the LQR and the MPC designed on it).
    ///
    /// # Errors
    /// [`VehicleError::Refused`] when a plane was not accepted, or the design failed.
    fn use_model(&mut self, identified: &Identified) -> Result<(), VehicleError>;

    /// Whether a model of the plane ("x" or "y") is installed.
    fn has_model(&self, plane: &str) -> bool;

    /// Follows a path in TRACK (entering it if needed) and waits until the path has ended;
    /// then TRACK holds its end.
    ///
    /// # Errors
    /// [`VehicleError`].
    fn follow(&mut self, path: &PathSpec) -> Result<(), VehicleError>;

    /// A message to the ground station (STATUSTEXT) and the log.
    fn log(&mut self, text: &str);

    /// Writes the parameters with the installed models (`MDL_USE = 1`) to a file; what it
    /// saved.
    ///
    /// # Errors
    /// [`VehicleError::Refused`] when there is no model or the file cannot be written.
    fn save_model(&mut self, file: &Path) -> Result<String, VehicleError>;

    /// Why the mission was aborted, if it was (a call that cannot fail, such as `log`, may
    /// have met the abort).
    fn aborted(&self) -> Option<String> {
        None
    }
}

/// A vehicle that refuses everything (for checking a mission without one).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoVehicle;

impl NoVehicle {
    fn refused<T>() -> Result<T, VehicleError> {
        Err(VehicleError::Refused("no vehicle".to_string()))
    }
}

impl Vehicle for NoVehicle {
    fn state(&self) -> VehicleState {
        VehicleState::default()
    }
    fn arm(&mut self) -> Result<(), VehicleError> {
        Self::refused()
    }
    fn disarm(&mut self) -> Result<(), VehicleError> {
        Self::refused()
    }
    fn set_mode(&mut self, _: &str) -> Result<(), VehicleError> {
        Self::refused()
    }
    fn wait(&mut self, _: f64) -> Result<(), VehicleError> {
        Self::refused()
    }
    fn next_tick(&mut self, _: f64) -> Result<Option<VehicleState>, VehicleError> {
        Self::refused()
    }
    fn param(&mut self, _: &str) -> Result<f64, VehicleError> {
        Self::refused()
    }
    fn set_param(&mut self, _: &str, _: f64) -> Result<(), VehicleError> {
        Self::refused()
    }
    fn excite(&mut self, _: &Excitation) -> Result<Recording, VehicleError> {
        Self::refused()
    }
    fn identify(&mut self, _: &Recording) -> Result<Identified, VehicleError> {
        Self::refused()
    }
    fn use_model(&mut self, _: &Identified) -> Result<(), VehicleError> {
        Self::refused()
    }
    fn has_model(&self, _: &str) -> bool {
        false
    }
    fn follow(&mut self, _: &PathSpec) -> Result<(), VehicleError> {
        Self::refused()
    }
    fn log(&mut self, _: &str) {}
    fn save_model(&mut self, _: &Path) -> Result<String, VehicleError> {
        Self::refused()
    }
}
