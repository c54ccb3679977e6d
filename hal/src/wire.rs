//! Conversions between the board's types and the HAL dialect's messages.

use crate::dialect::{
    BALLBOT_MOTOR_DATA, BALLBOT_SENSOR_DATA, BallbotSensorStatus, HEARTBEAT_DATA, MavAutopilot,
    MavMessage, MavModeFlag, MavState, MavType,
};
use crate::{MotorCommand, SensorFrame, SensorStatus};

/// System id of the robot on the HAL link (the autopilot and the microcontroller are two
/// components of one system).
pub const SYSTEM_ID: u8 = 1;
/// Component id of the autopilot.
pub const AUTOPILOT_COMPONENT: u8 = 1;
/// Component id of the microcontroller (`MAV_COMP_ID_PERIPHERAL`).
pub const BOARD_COMPONENT: u8 = 158;

/// A sensor frame as a message.
pub fn sensor_message(frame: &SensorFrame) -> MavMessage {
    MavMessage::BALLBOT_SENSOR(BALLBOT_SENSOR_DATA {
        time_usec: frame.time_us,
        tilt_x: frame.tilt[0] as f32,
        tilt_y: frame.tilt[1] as f32,
        tilt_rate_x: frame.tilt_rate[0] as f32,
        tilt_rate_y: frame.tilt_rate[1] as f32,
        yaw_rate: frame.yaw_rate as f32,
        trackball_x: frame.trackball[0],
        trackball_y: frame.trackball[1],
        status: BallbotSensorStatus::from_bits_truncate(frame.status.0),
    })
}

/// A sensor message as a frame.
pub fn sensor_frame(data: &BALLBOT_SENSOR_DATA) -> SensorFrame {
    SensorFrame {
        time_us: data.time_usec,
        tilt: [f64::from(data.tilt_x), f64::from(data.tilt_y)],
        tilt_rate: [f64::from(data.tilt_rate_x), f64::from(data.tilt_rate_y)],
        yaw_rate: f64::from(data.yaw_rate),
        trackball: [data.trackball_x, data.trackball_y],
        status: SensorStatus(data.status.bits()),
    }
}

/// A motor command as a message.
pub fn motor_message(command: &MotorCommand) -> MavMessage {
    MavMessage::BALLBOT_MOTOR(BALLBOT_MOTOR_DATA {
        time_usec: command.time_us,
        step_rate: command.step_rate.map(|r| r as f32),
        enable: u8::from(command.enable),
    })
}

/// A motor message as a command. A non-finite step rate disables the motors.
pub fn motor_command(data: &BALLBOT_MOTOR_DATA) -> MotorCommand {
    let step_rate = data.step_rate.map(f64::from);
    let finite = step_rate.iter().all(|r| r.is_finite());
    MotorCommand {
        time_us: data.time_usec,
        step_rate: if finite { step_rate } else { [0.0; 3] },
        enable: data.enable != 0 && finite,
    }
}

/// The heartbeat the autopilot announces itself with on the HAL link.
pub fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GROUND_ROVER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}
