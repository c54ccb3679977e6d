//! Keeps the yaw rate near zero: a damping loop on the third planar command.

/// The yaw damper.
#[derive(Debug, Clone, Copy, Default)]
pub struct YawDamper;

impl YawDamper {
    /// The yaw command for a yaw rate: turning the wheels one way turns the body the other.
    pub fn update(&self, gain: f64, yaw_rate: f64) -> f64 {
        gain * yaw_rate
    }
}
