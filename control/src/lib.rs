//! The ballbot's algorithms, usable without the autopilot: the paper's 8-parameter planar
//! model ([`model`]), discrete LQR design ([`lqr`], [`design`]), the controllers
//! ([`controllers`]: the double loop, PID, state feedback, filters), indirect closed-loop
//! grey-box identification ([`identify`]) and the dual-mode MPC with its QP solvers ([`mpc`]).
//!
//! Plain settings structs in, results out: no parameter table, no environment, no I/O, no
//! threads, no clock but the wall time an identification reports it took. The autopilot converts
//! its parameters to these settings at its boundary.

// Index loops over planes and matrix entries read like the maths they implement.
#![allow(clippy::needless_range_loop)]

pub mod controllers;
pub mod design;
pub mod identify;
pub mod lqr;
pub mod model;
pub mod mpc;

pub mod testing;

pub use design::{LqrDesign, LqrWeights, ModelSource, design_lqr};
pub use model::PlanarModel;
