//! The ballbot's board: sensor frames and motor commands, the wheel kinematics, the simulated
//! plant (the paper's nonlinear model with motor and sensor models), and the HAL link to the
//! microcontroller in the MAVLink-compatible dialect `mavlink/ballbot.xml`.

// Index loops over planes and matrix entries read like the maths they implement.
#![allow(clippy::needless_range_loop)]

mod board;
pub mod dialect;
pub mod emulator;
pub mod faults;
mod frame;
pub mod kinematics;
mod latency;
mod mavlink_board;
pub mod plant;
mod sim_board;
pub mod wire;

pub use board::{Board, BoardError};
pub use emulator::{Emulator, EmulatorReport, Pacing};
pub use faults::FrameFaults;
pub use frame::{MotorCommand, Plane, SensorFrame, SensorStatus};
pub use kinematics::{Kinematics, PlanarCommand};
pub use latency::LatencyHistogram;
pub use mavlink_board::MavlinkBoard;
pub use plant::{LinearModel, Plant, PlantParams};
pub use sim_board::SimBoard;
