//! The vehicle interface that mission scripts see. The autopilot implements [`Vehicle`]; the
//! rhai mission runtime (a later issue) exposes it to scripts, with every blocking call waiting
//! in vehicle time.

/// Why a vehicle call failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
    /// The autopilot refused the request, with its reason.
    #[error("refused: {0}")]
    Refused(String),
    /// The mission was aborted while the call waited.
    #[error("aborted")]
    Aborted,
}

/// What a mission can ask of the vehicle.
pub trait Vehicle {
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

    /// Switches mode by name (`BALANCE`, `IDENTIFY`, `LQR`, `TRACK`).
    ///
    /// # Errors
    /// [`VehicleError::Refused`] with the commander's reason.
    fn set_mode(&mut self, mode: &str) -> Result<(), VehicleError>;

    /// Waits this many seconds of vehicle time.
    ///
    /// # Errors
    /// [`VehicleError::Aborted`].
    fn wait(&mut self, seconds: f64) -> Result<(), VehicleError>;

    /// The current mode's name.
    fn mode(&self) -> String;
}
