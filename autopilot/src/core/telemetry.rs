//! What one tick reports to the log and the ground station.

use hal::SensorFrame;

use super::Core;
use crate::conditioning::PlanarStates;
use crate::mode::Mode;

/// What one tick produced, for the log and the ground station.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry {
    /// Vehicle time of the frame (the board's clock made monotone, [`super::VehicleClock`]), us.
    pub time_us: u64,
    /// Mode.
    pub mode: Mode,
    /// Armed.
    pub armed: bool,
    /// Conditioned states per plane `[pos, tilt, pos', tilt']`.
    pub states: PlanarStates,
    /// The position the LQR holds per plane, m: where LQR or TRACK was entered, or where
    /// `SetPositionRef` put it (logged as `position_ref`).
    pub hold_position: [f64; 2],
    /// Planar commands per plane, steps/s.
    pub planar: [f64; 2],
    /// Yaw command, steps/s.
    pub yaw_command: f64,
    /// The yaw rate, rad/s.
    pub yaw_rate: f64,
    /// The speed reference of the double loop per plane, m/s.
    pub speed_ref: [f64; 2],
    /// `dt` used, s.
    pub dt: f64,
    /// The excitation `d` added to the speed error per plane, m/s.
    pub excitation: [f64; 2],
    /// IDENTIFY is recording this tick.
    pub recording: bool,
    /// The inner loop's speed error (with `d`) per plane, m/s.
    pub inner_error: [f64; 2],
    /// The inner PID's integral per plane, m.
    pub inner_integral: [f64; 2],
    /// The MPC's raw input per plane (held between solves), steps/s.
    pub mpc_raw: [f64; 2],
    /// The MPC's input after the Butterworth low-pass (what is added to the LQR), steps/s.
    pub mpc_filtered: [f64; 2],
    /// Where the ball is asked to be now per plane, m: in TRACK the tracked reference's
    /// position (from TRACK's origin), else the hold position.
    pub reference: [f64; 2],
    /// In TRACK on a waypoint path: how many waypoints the reference has reached.
    pub waypoints_reached: u8,
}

impl Core {
    /// The tick's telemetry with the commands it sent.
    pub(super) fn telemetry(
        &self,
        frame: &SensorFrame,
        planar: [f64; 2],
        yaw: f64,
        dt: f64,
    ) -> Telemetry {
        let tracking = self.mode == Mode::Track;
        let (raw, filtered) = self.tracking.inputs();
        let balance = [self.balance[0].status(), self.balance[1].status()];
        Telemetry {
            time_us: frame.time_us,
            mode: self.mode,
            armed: self.armed,
            states: self.last_states,
            hold_position: self.hold,
            planar,
            yaw_command: yaw,
            yaw_rate: frame.yaw_rate,
            speed_ref: balance.map(|s| s.speed_ref),
            dt,
            excitation: self.last_d,
            recording: self.recording,
            inner_error: balance.map(|s| s.error),
            mpc_raw: if tracking { raw } else { [0.0; 2] },
            mpc_filtered: if tracking { filtered } else { [0.0; 2] },
            reference: if tracking {
                self.tracking.position_at(frame.time_us)
            } else {
                self.hold
            },
            waypoints_reached: if tracking {
                self.tracking.waypoints_reached(frame.time_us) as u8
            } else {
                0
            },
            inner_integral: balance.map(|s| s.integral),
        }
    }
}
