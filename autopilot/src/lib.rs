//! The ballbot autopilot: a deterministic control core (signal conditioning, modes and
//! failsafes wiring `ballbot-control`'s controllers, identification and MPC), the parameters and
//! their conversion to the algorithms' settings, and the runtime that runs the core against a
//! board, in SITL or on the robot.

// Index loops over planes and matrix entries read like the maths they implement.
#![allow(clippy::needless_range_loop)]

pub mod campaign;
pub mod conditioning;
pub mod core;
pub mod design;
pub mod flight;
pub mod flightlog;
pub mod gcs;
pub mod hub;
pub mod identify;
pub mod mission;
pub mod mode;
pub mod mpc;
pub mod offline;
pub mod params;
pub mod replay;
pub mod report;
pub mod robot;
pub mod runtime;
pub mod saved_model;
pub mod settings;
pub mod sitl;
pub mod stats;
pub mod watch;

pub use crate::core::{Core, Telemetry, TickOutput};
pub use ballbot_control::controllers as control;
pub use ballbot_control::{lqr, model};
pub use design::{LqrDesign, ModelSource, design_lqr};
pub use mode::{Command, Event, FailsafeAction, FailsafeKind, Mode, Outcome};
pub use model::PlanarModel;
pub use params::{P, ParamError, Params};
pub use settings::FromParams;
