//! The controllers: plain structs with `update(...)` and `status()`, no I/O, no clock, no
//! parameter reads. The autopilot's core feeds them gains and `dt`.

mod double_loop;
mod filter;
mod pid;
mod state_feedback;
mod yaw;

pub use double_loop::{DoubleLoop, DoubleLoopGains, DoubleLoopStatus, InnerLoop};
pub use filter::{Butterworth2, LowPass};
pub use pid::{Pid, PidGains, PidStatus};
pub use state_feedback::{StateFeedback, StateFeedbackStatus};
pub use yaw::YawDamper;
