//! What the mission thread and the run loop say to each other. The mission sends one
//! [`Call`] and waits for its one [`Answer`]; the run loop answers at a tick. In lockstep
//! (SITL) the loop waits for the mission's next call whenever the mission is running, so vehicle
//! time stands still while script code runs and a seeded run is reproducible.

use std::path::PathBuf;
use std::sync::Arc;

use missions::{Excitation, MissionEnd, PathSpec, VehicleState};

use crate::identify::experiment::Experiment;
use crate::runtime::IdentifyOutcome;
use crate::{Mode, P};

/// A mission's request.
#[derive(Debug, Clone)]
pub enum Call {
    /// Arm (one tick).
    Arm,
    /// Disarm (one tick).
    Disarm,
    /// Switch mode (one tick).
    SetMode(Mode),
    /// Set a parameter (one tick).
    SetParam(P, f64),
    /// Resume at the first tick at or after this vehicle time, s.
    Until(f64),
    /// One tick, unless vehicle time has reached this deadline, s.
    NextTick(f64),
    /// Excite in IDENTIFY and wait for the recording.
    Excite(Excitation),
    /// Identify a recording (the robot balances meanwhile).
    Identify(Arc<Experiment>),
    /// Install the accepted models (at once).
    UseModel(Arc<[IdentifyOutcome]>),
    /// Follow a path in TRACK until it ends.
    Follow(PathSpec),
    /// A parameter's value (at once).
    Param(P),
    /// Write the parameters with the models to a file (at once).
    SaveModel(PathBuf, Arc<[IdentifyOutcome]>),
    /// A message for the ground station and the log (at once).
    Log(String),
    /// The script ended (no answer).
    Ended(MissionEnd),
}

/// The run's answer to a call.
#[derive(Debug, Clone)]
pub enum Reply {
    /// Done.
    Done,
    /// Refused, with the reason.
    Refused(String),
    /// The mission is aborted, with the reason.
    Aborted(String),
    /// `NextTick`: whether a tick passed (false: the deadline had come).
    Ticked(bool),
    /// `Excite`: the recording, and how many samples and seconds it holds.
    Recorded(Arc<Experiment>),
    /// `Identify`: each plane's identification.
    Identified(Arc<[IdentifyOutcome]>),
    /// `Param`: the value.
    Value(f64),
    /// `SaveModel`: what was saved.
    Saved(String),
}

/// An answer with the vehicle as it stands.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The reply.
    pub reply: Reply,
    /// The vehicle now.
    pub state: VehicleState,
    /// Whether a model of x, y is installed.
    pub models: [bool; 2],
}
