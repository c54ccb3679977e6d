//! The vehicle as a mission sees it: the answer to each call carries the last tick's state.

use missions::{PlaneState, VehicleState};

use crate::{Core, Telemetry};

/// The vehicle at `t` (s since the first frame): the mode, whether armed, and each plane's
/// state from the last tick's telemetry (none before the first tick).
pub fn vehicle_state(t: f64, core: &Core, last: Option<&Telemetry>) -> VehicleState {
    let plane = |i: usize| match last {
        Some(tm) => PlaneState {
            tilt: tm.states[i][1].to_degrees(),
            rate: tm.states[i][3].to_degrees(),
            position: tm.states[i][0],
            velocity: tm.states[i][2],
            reference: tm.reference[i],
        },
        None => PlaneState::default(),
    };
    VehicleState {
        time: t,
        mode: core.mode().name().to_string(),
        armed: core.armed(),
        planes: [plane(0), plane(1)],
    }
}
