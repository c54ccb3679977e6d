//! Missions: rhai scripts that sequence a run (arming, excitation, identification, paths),
//! sandboxed and run in vehicle time against a [`Vehicle`] the autopilot implements.
//!
//! - [`Mission`]: a compiled, checked mission file; [`Mission::run`] runs it to its
//!   [`MissionEnd`].
//! - [`Vehicle`]: what the vehicle functions call; every call that waits returns within one
//!   tick when the mission is aborted.
//! - [`Limits`]: the sandbox's bounds. [`Journal`]: what the mission did, for the report.
//!
//! The functions a script calls are documented with an example each in `missions/API.md`.

mod api;
mod args;
mod budget;
mod check;
mod journal;
mod limits;
mod run;
mod sandbox;
mod vehicle;

pub use api::{FUNCTIONS, state_map};
pub use check::Problem;
pub use journal::{Journal, Step};
pub use limits::Limits;
pub use rhai::{Dynamic, Map};
pub use run::{Mission, MissionEnd, MissionError};
pub use vehicle::{
    Excitation, Fits, Identified, NoVehicle, PathSpec, PlaneModel, PlaneState, Recording, Vehicle,
    VehicleError, VehicleState,
};
