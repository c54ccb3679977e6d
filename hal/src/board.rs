//! The board: one sensor frame in, one motor command out.

use std::time::Duration;

/// What can go wrong talking to the board.
#[derive(Debug, thiserror::Error)]
pub enum BoardError {
    /// No sensor frame arrived in time.
    #[error("no sensor frame from the board for {0:?}")]
    Timeout(Duration),
    /// The link failed.
    #[error(transparent)]
    Link(#[from] link::LinkError),
    /// The board is gone (the simulation ended, the peer closed).
    #[error("the board has closed: {0}")]
    Closed(String),
}

/// A board the autopilot runs against. Each frame read is answered by one command written; a
/// simulated board steps its plant only once it has that command (lockstep).
pub trait Board: Send {
    /// Waits for the next sensor frame.
    ///
    /// # Errors
    /// [`BoardError::Timeout`] when none arrives within the board's timeout, or a link error.
    fn read_frame(&mut self) -> Result<crate::SensorFrame, BoardError>;

    /// Sends the motor command answering the last frame.
    ///
    /// # Errors
    /// A link error.
    fn write_command(&mut self, command: &crate::MotorCommand) -> Result<(), BoardError>;

    /// The plant behind a simulated board, for ground truth (`None` on real hardware).
    fn plant(&self) -> Option<&crate::Plant> {
        None
    }

    /// The counters of the link to a real (or emulated) board (`None` in process).
    fn link_stats(&self) -> Option<link::FrameStats> {
        None
    }

    /// Copies the link's traffic from now on (each frame of the dialect received, each frame
    /// sent), both directions stamped with the time of our board's last sensor frame (a sensor
    /// frame with its own). Returns false for a board without a wire (in process), which
    /// ignores the taps.
    fn tap_wire(&mut self, _taps: link::LinkTaps) -> bool {
        false
    }
}
