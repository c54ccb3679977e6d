//! TRACK: the dual-mode MPC of `ballbot-control` ([`ballbot_control::mpc`], re-exported here)
//! with what the mode adds around it: the references and waypoint paths it follows, TRACK's
//! state, the path-spec parser and the tracking metrics.

pub use ballbot_control::mpc::*;

pub mod metrics;
pub mod reference;
pub mod track_spec;
pub mod tracking;
pub mod waypoints;
