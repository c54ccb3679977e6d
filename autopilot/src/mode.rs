//! Modes, commands into the core, and the events it reports.

use hal::Plane;

use crate::params::P;

/// Flight modes; the number is the HEARTBEAT's `custom_mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Disarmed, motors off.
    Idle = 0,
    /// The paper's hand-tuned double loop.
    Balance = 1,
    /// Balance with the multisine excitation, for identification.
    Identify = 2,
    /// LQR from an accepted model.
    Lqr = 3,
    /// Path following (MPC on the LQR loop).
    Track = 4,
    /// Fallen or emergency: motors off, latched until disarm.
    Fallen = 5,
}

impl Mode {
    /// Every mode.
    pub const ALL: [Mode; 6] = [
        Mode::Idle,
        Mode::Balance,
        Mode::Identify,
        Mode::Lqr,
        Mode::Track,
        Mode::Fallen,
    ];

    /// Upper-case name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Idle => "IDLE",
            Mode::Balance => "BALANCE",
            Mode::Identify => "IDENTIFY",
            Mode::Lqr => "LQR",
            Mode::Track => "TRACK",
            Mode::Fallen => "FALLEN",
        }
    }

    /// The mode of a `custom_mode` number.
    pub fn from_number(n: u32) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| *m as u32 == n)
    }
}

/// A command into the core.
#[derive(Debug, Clone, Copy, PartialEq)]
// A waypoint path is stored inline (fixed capacity, about 0.5 KB) rather than boxed: the core
// copies the commanded reference, and a box would allocate in the control tick.
#[allow(clippy::large_enum_variant)]
pub enum Command {
    /// Arm into BALANCE.
    Arm,
    /// Disarm: motors off.
    Disarm,
    /// Switch mode (armed).
    SetMode(Mode),
    /// Set a parameter.
    SetParam(P, f64),
    /// Set the position the LQR holds in a plane, m (`Telemetry::hold_position`).
    SetPositionRef(Plane, f64),
    /// Set TRACK's reference path (relative to where TRACK started).
    SetReference(crate::mpc::reference::Reference),
    /// Follow a waypoint path given in the local frame (absolute positions, the ones the
    /// telemetry reports), from where the ball is now, starting now: a mission or a goto.
    /// Enters TRACK first if needed (which needs an accepted model).
    FlyPath(crate::mpc::waypoints::WaypointPath),
    /// A ground station's heartbeat arrived (for the `FS_GCS_TO` failsafe).
    GcsHeartbeat,
    /// Flight termination: motors off now, latched (mode FALLEN until disarmed).
    Terminate,
}

impl Command {
    /// A short name for messages.
    pub fn name(&self) -> &'static str {
        match self {
            Command::Arm => "arm",
            Command::Disarm => "disarm",
            Command::SetMode(_) => "set mode",
            Command::SetParam(..) => "set parameter",
            Command::SetPositionRef(..) => "set position",
            Command::SetReference(_) => "set reference",
            Command::FlyPath(_) => "fly path",
            Command::GcsHeartbeat => "ground-station heartbeat",
            Command::Terminate => "terminate",
        }
    }
}

/// What became of one command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Carried out.
    Accepted,
    /// Refused for good in this state (a wrong value, a mode that cannot be entered from here).
    Denied(&'static str),
    /// Refused now; the same command may succeed later (arm first, wait for a model).
    NotNow(&'static str),
}

impl Outcome {
    /// The reason of a refusal.
    pub fn reason(self) -> Option<&'static str> {
        match self {
            Outcome::Accepted => None,
            Outcome::Denied(why) | Outcome::NotNow(why) => Some(why),
        }
    }
}

/// Kinds of failsafe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FailsafeKind {
    /// The tilt passed `FS_TILT_DEG`, or the board reported a fall.
    TiltLimit,
    /// Sensor frames stopped for `FS_HAL_TO_MS`.
    HalTimeout,
    /// A non-finite number in a sensor frame.
    NonFiniteInput,
    /// A controller produced a non-finite number.
    NonFiniteOutput,
    /// No ground-station heartbeat for `FS_GCS_TO`.
    GcsLost,
    /// A ground station commanded flight termination.
    Terminated,
    /// The board's clock went back (a board that rebooted).
    ClockBack,
    /// The board's clock jumped forward by more than `FS_CLK_JUMP` frames.
    ClockJump,
    /// A trackball reading moved the ball faster than `TRK_MAX_SPEED` within one frame.
    TrackballJump,
}

impl FailsafeKind {
    /// snake_case name for reports.
    pub fn name(self) -> &'static str {
        match self {
            FailsafeKind::TiltLimit => "tilt_limit",
            FailsafeKind::HalTimeout => "hal_timeout",
            FailsafeKind::NonFiniteInput => "non_finite_input",
            FailsafeKind::NonFiniteOutput => "non_finite_output",
            FailsafeKind::GcsLost => "gcs_lost",
            FailsafeKind::Terminated => "terminated",
            FailsafeKind::ClockBack => "clock_back",
            FailsafeKind::ClockJump => "clock_jump",
            FailsafeKind::TrackballJump => "trackball_jump",
        }
    }
}

/// What a failsafe did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FailsafeAction {
    /// Motors off and mode FALLEN until disarmed.
    MotorsOff,
    /// Motors stopped and disarmed.
    Disarm,
    /// A zero command sent in place of the bad one.
    ZeroCommand,
    /// Reported only; the mode goes on.
    Report,
    /// Hold position (LQR, or BALANCE without a model).
    Hold,
}

impl FailsafeAction {
    /// snake_case name for reports.
    pub fn name(self) -> &'static str {
        match self {
            FailsafeAction::MotorsOff => "motors_off",
            FailsafeAction::Disarm => "disarm",
            FailsafeAction::ZeroCommand => "zero_command",
            FailsafeAction::Report => "report",
            FailsafeAction::Hold => "hold",
        }
    }
}

/// Something the core reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The mode changed.
    ModeChanged {
        /// Before.
        from: Mode,
        /// After.
        to: Mode,
    },
    /// A command was carried out.
    Accepted(Command),
    /// A command was refused, with the reason.
    Refused(Command, &'static str),
    /// A failsafe fired.
    Failsafe(FailsafeKind, FailsafeAction),
    /// A parameter that the LQR design depends on changed: redesign before the next tick.
    RedesignNeeded,
    /// IDENTIFY finished its recording and went back to BALANCE: identify now.
    IdentifyDone,
    /// A reference faster than the MPC's speed bound allows is followed slowed down, along the
    /// same path.
    ReferenceSlowed(Slowed),
}

/// How a reference faster than the speed bound is followed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slowed {
    /// The fastest either axis of the reference asked for, m/s.
    pub asked_mps: f64,
    /// What a path was slowed to (`MPC_REF_SPEED` times `MPC_SPEED_MAX`), or for one followed
    /// as given (`MPC_REF_SPEED = 0`) the bound the MPC holds it to, m/s.
    pub allowed_mps: f64,
    /// The largest acceleration of either axis it asked for (circles and figure-eights), m/s^2.
    pub asked_mps2: f64,
    /// What a curve's acceleration is limited to (`MPC_REF_ACC`; 0: no limit), m/s^2.
    pub allowed_mps2: f64,
    /// Every time of the path is this many times longer (1: followed as given).
    pub factor: f64,
}

impl Slowed {
    /// One line for an operator, short enough for one STATUSTEXT (50 characters).
    pub fn text(&self) -> String {
        // At most 50 characters whatever the numbers: each at most 5.
        let short = |v: f64| {
            if v < 9.9995 {
                format!("{v:.3}")
            } else if v < 99.995 {
                format!("{v:.2}")
            } else if v < 999.95 {
                format!("{v:.1}")
            } else {
                format!("{v:.0e}")
            }
        };
        if self.factor <= 1.0 {
            format!(
                "path asks {} m/s: MPC holds it to {}",
                short(self.asked_mps),
                short(self.allowed_mps)
            )
        } else if self.allowed_mps > 0.0
            && self.asked_mps / self.allowed_mps >= self.factor * (1.0 - 1e-12)
        {
            format!(
                "path slowed {:.2}x: asks {} m/s, allows {}",
                self.factor,
                short(self.asked_mps),
                short(self.allowed_mps)
            )
        } else {
            format!(
                "path slowed {:.2}x: asks {} m/s^2, allows {}",
                self.factor,
                short(self.asked_mps2),
                short(self.allowed_mps2)
            )
        }
    }
}

/// The events of one tick, in a fixed-size list (the tick does not allocate). Room for the
/// accepted and refused commands of a tick (at most `hub::REQUESTS_PER_TICK` from clients and a
/// few scheduled) and its mode changes and failsafes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Events {
    items: [Option<Event>; 16],
    len: usize,
    dropped: usize,
}

impl Events {
    /// Adds an event; past sixteen in a tick they are counted and dropped.
    pub fn push(&mut self, event: Event) {
        if self.len < self.items.len() {
            self.items[self.len] = Some(event);
            self.len += 1;
        } else {
            self.dropped += 1;
        }
    }

    /// The events.
    pub fn iter(&self) -> impl Iterator<Item = &Event> {
        self.items[..self.len].iter().flatten()
    }

    /// Events dropped for want of room.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}
