//! The vehicle as a ground station sees it, kept up to date from the hub's samples, and the
//! MAVLink messages that describe it (HEARTBEAT, SYS_STATUS, ATTITUDE, LOCAL_POSITION_NED,
//! CURRENT_MODE, AVAILABLE_MODES, AUTOPILOT_VERSION, SYSTEM_TIME, STATUSTEXT).
//!
//! Axes: our x is north and our y is east (MAV_FRAME_LOCAL_NED), z is down and stays 0. A tilt
//! of the y plane (the top leaning toward +y, east) is a positive roll; a tilt of the x plane
//! (the top leaning toward +x, north) is a negative pitch (nose down).

// PARAM_FLOAT is what pymavlink and MAVSDK look for, though superseded by PARAM_ENCODE_C_CAST.
#![allow(deprecated)]

use link::common::{
    ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, AVAILABLE_MODES_DATA, CURRENT_MODE_DATA, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA, MavAutopilot, MavMessage, MavModeFlag, MavModeProperty,
    MavProtocolCapability, MavSeverity, MavStandardMode, MavState, MavSysStatusSensor,
    MavSysStatusSensorExtended, MavType, STATUSTEXT_DATA, SYS_STATUS_DATA, SYSTEM_TIME_DATA,
};

use hal::SensorStatus;

use super::LinkReport;
use crate::Mode;
use crate::hub::TickSample;

/// Our MAVLink system id.
pub const SYSTEM_ID: u8 = 1;
/// Our MAVLink component id (MAVSDK looks for an autopilot at component 1).
pub const COMPONENT_ID: u8 = 1;

/// Modes in the order AVAILABLE_MODES lists them (index 1 is the first).
pub const MODES: [Mode; 6] = Mode::ALL;

/// The vehicle's latest state.
#[derive(Debug, Clone, Copy, Default)]
pub struct Vehicle {
    /// The latest tick, once one came.
    pub last: Option<TickSample>,
    /// A fall or a termination happened (cleared by disarming).
    pub critical: bool,
}

fn saturate(n: u64) -> u16 {
    n.min(u64::from(u16::MAX)) as u16
}

impl Vehicle {
    /// Takes a tick sample.
    pub fn update(&mut self, sample: &TickSample) {
        if sample.telemetry.mode == Mode::Fallen {
            self.critical = true;
        } else if !sample.telemetry.armed {
            self.critical = false;
        }
        self.last = Some(*sample);
    }

    /// The mode (IDLE until a tick came).
    pub fn mode(&self) -> Mode {
        self.last.map_or(Mode::Idle, |s| s.telemetry.mode)
    }

    /// Vehicle time, ms (the board's clock).
    pub fn time_boot_ms(&self) -> u32 {
        self.last.map_or(0, |s| (s.telemetry.time_us / 1000) as u32)
    }

    /// HEARTBEAT.
    pub fn heartbeat(&self) -> MavMessage {
        self.heartbeat_as(self.mode())
    }

    /// HEARTBEAT as of a mode change to `mode` (the next tick sample will say the same).
    pub fn heartbeat_as(&self, mode: Mode) -> MavMessage {
        let armed = mode != Mode::Idle;
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        let system_status = if self.critical || mode == Mode::Fallen {
            MavState::MAV_STATE_CRITICAL
        } else if armed {
            MavState::MAV_STATE_ACTIVE
        } else if self.last.is_none() {
            MavState::MAV_STATE_BOOT
        } else {
            MavState::MAV_STATE_STANDBY
        };
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: mode as u32,
            mavtype: MavType::MAV_TYPE_GROUND_ROVER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
            base_mode,
            system_status,
            mavlink_version: 3,
        })
    }

    /// SYS_STATUS: the IMU (gyro and accelerometer) and the trackball (optical flow), the
    /// motors; `load` is the tick's share of its budget; `errors_comm` and `drop_rate_comm` the
    /// board link's bad frames, `errors_count1` this link's bad frames, `errors_count2` its
    /// frames dropped for want of a signature, `errors_count3` the telemetry samples it was too
    /// slow to take, `errors_count4` the board's missed frames.
    pub fn sys_status(&self, link: &LinkReport) -> MavMessage {
        let imu = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL;
        let trackball = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_OPTICAL_FLOW;
        let motors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
        let control = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL;
        let present = imu | trackball | motors | control;
        let (mut enabled, mut health) = (imu | trackball, MavSysStatusSensor::empty());
        let (mut load, mut board) = (0u16, Default::default());
        if let Some(s) = &self.last {
            let status = s.sensors;
            if status.has(SensorStatus::IMU_OK) {
                health |= imu;
            }
            if status.has(SensorStatus::TRACKBALL_OK) {
                health |= trackball;
            }
            if s.telemetry.armed && s.telemetry.mode != Mode::Fallen {
                enabled |= motors | control;
                health |= motors | control;
            }
            load = (1000.0 * f64::from(s.tick_us) / f64::from(s.budget_us).max(1.0))
                .clamp(0.0, 1000.0) as u16;
            board = s.board;
        }
        let crate::hub::BoardLink {
            frames,
            bad_frames,
            timeouts,
        } = board;
        let drop_rate = (10_000 * bad_frames)
            .checked_div(frames + bad_frames)
            .map_or(0, |r| r as u16);
        MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            onboard_control_sensors_present: present,
            onboard_control_sensors_enabled: enabled,
            onboard_control_sensors_health: health,
            load,
            voltage_battery: u16::MAX,
            current_battery: -1,
            drop_rate_comm: drop_rate,
            errors_comm: saturate(bad_frames),
            errors_count1: saturate(link.bad_frames),
            errors_count2: saturate(link.unsigned_dropped),
            errors_count3: saturate(link.samples_dropped),
            errors_count4: saturate(timeouts),
            battery_remaining: -1,
            onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
            onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
            onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
        })
    }

    /// ATTITUDE from the conditioned IMU (see the module doc for the axes).
    pub fn attitude(&self) -> Option<MavMessage> {
        let s = self.last?;
        let st = &s.telemetry.states;
        Some(MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: self.time_boot_ms(),
            roll: st[1][1] as f32,
            pitch: -st[0][1] as f32,
            yaw: 0.0,
            rollspeed: st[1][3] as f32,
            pitchspeed: -st[0][3] as f32,
            yawspeed: s.telemetry.yaw_rate as f32,
        }))
    }

    /// LOCAL_POSITION_NED: the ball's position and velocity (x north, y east).
    pub fn local_position(&self) -> Option<MavMessage> {
        let s = self.last?;
        let st = &s.telemetry.states;
        Some(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: self.time_boot_ms(),
            x: st[0][0] as f32,
            y: st[1][0] as f32,
            z: 0.0,
            vx: st[0][2] as f32,
            vy: st[1][2] as f32,
            vz: 0.0,
        }))
    }

    /// CURRENT_MODE.
    pub fn current_mode(&self) -> MavMessage {
        self.current_mode_as(self.mode())
    }

    /// CURRENT_MODE as of a mode change to `mode`.
    pub fn current_mode_as(&self, mode: Mode) -> MavMessage {
        MavMessage::CURRENT_MODE(CURRENT_MODE_DATA {
            custom_mode: mode as u32,
            intended_custom_mode: mode as u32,
            standard_mode: standard_mode(mode),
        })
    }

    /// SYSTEM_TIME (the wall clock and the vehicle's).
    pub fn system_time(&self, unix_us: u64) -> MavMessage {
        MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: unix_us,
            time_boot_ms: self.time_boot_ms(),
        })
    }
}

/// The standard mode a generic ground station may show for ours.
pub fn standard_mode(mode: Mode) -> MavStandardMode {
    match mode {
        Mode::Lqr => MavStandardMode::MAV_STANDARD_MODE_POSITION_HOLD,
        _ => MavStandardMode::MAV_STANDARD_MODE_NON_STANDARD,
    }
}

/// AVAILABLE_MODES for the mode at `index` (1-based), if there is one.
pub fn available_mode(index: u8) -> Option<MavMessage> {
    let mode = *MODES.get(usize::from(index).checked_sub(1)?)?;
    let properties = match mode {
        // IDLE is reached by disarming, FALLEN by the failsafe: neither is picked from a list.
        Mode::Idle | Mode::Fallen => MavModeProperty::MAV_MODE_PROPERTY_NOT_USER_SELECTABLE,
        Mode::Identify => {
            MavModeProperty::MAV_MODE_PROPERTY_ADVANCED
                | MavModeProperty::MAV_MODE_PROPERTY_AUTO_MODE
        }
        Mode::Track => MavModeProperty::MAV_MODE_PROPERTY_AUTO_MODE,
        Mode::Balance | Mode::Lqr => MavModeProperty::empty(),
    };
    Some(MavMessage::AVAILABLE_MODES(AVAILABLE_MODES_DATA {
        custom_mode: mode as u32,
        properties,
        number_modes: MODES.len() as u8,
        mode_index: index,
        standard_mode: standard_mode(mode),
        mode_name: mode.name().into(),
    }))
}

/// AUTOPILOT_VERSION: what this autopilot speaks (no FTP).
pub fn autopilot_version() -> MavMessage {
    let mut version = [0u8; 8];
    let hash = env!("CARGO_PKG_VERSION").as_bytes();
    let n = hash.len().min(8);
    version[..n].copy_from_slice(&hash[..n]);
    let semver = |s: &str| s.parse::<u32>().unwrap_or(0);
    let mut parts = env!("CARGO_PKG_VERSION").split('.');
    let major = semver(parts.next().unwrap_or("0"));
    let minor = semver(parts.next().unwrap_or("0"));
    let patch = semver(parts.next().unwrap_or("0"));
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION,
        uid: 0,
        // The version in PX4's layout: major, minor, patch, release type (255: release).
        flight_sw_version: (major << 24) | (minor << 16) | (patch << 8) | 255,
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: version,
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}

/// A STATUSTEXT (cut at the message's 50 characters).
pub fn status_text(severity: MavSeverity, text: &str) -> MavMessage {
    let mut cut = text;
    while cut.len() > 50 {
        let mut end = 50;
        while !cut.is_char_boundary(end) {
            end -= 1;
        }
        cut = &cut[..end];
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: cut.into(),
        id: 0,
        chunk_seq: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unarmed_heartbeat_has_no_armed_flag() {
        let MavMessage::HEARTBEAT(hb) = Vehicle::default().heartbeat() else {
            unreachable!()
        };
        assert_eq!(hb.base_mode, MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED);
        assert_eq!(hb.custom_mode, 0);
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_GROUND_ROVER);
        assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_GENERIC);
    }

    #[test]
    fn every_mode_is_listed_with_its_name_and_fallen_is_not_selectable() {
        for index in 1..=MODES.len() as u8 {
            let Some(MavMessage::AVAILABLE_MODES(m)) = available_mode(index) else {
                panic!("no mode at {index}")
            };
            let mode = Mode::from_number(m.custom_mode).unwrap();
            assert_eq!(m.mode_name.to_str().unwrap(), mode.name());
            assert_eq!(m.number_modes as usize, MODES.len());
            let selectable = !m
                .properties
                .contains(MavModeProperty::MAV_MODE_PROPERTY_NOT_USER_SELECTABLE);
            assert_eq!(selectable, !matches!(mode, Mode::Fallen | Mode::Idle));
        }
        assert!(available_mode(0).is_none());
        assert!(available_mode(7).is_none());
    }

    #[test]
    fn the_capabilities_have_no_ftp() {
        let MavMessage::AUTOPILOT_VERSION(v) = autopilot_version() else {
            unreachable!()
        };
        assert!(
            !v.capabilities
                .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FTP)
        );
        assert!(
            v.capabilities
                .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2)
        );
    }

    #[test]
    fn long_status_texts_are_cut_at_fifty_bytes() {
        let MavMessage::STATUSTEXT(t) =
            status_text(MavSeverity::MAV_SEVERITY_INFO, &"é".repeat(40))
        else {
            unreachable!()
        };
        assert_eq!(t.text.to_str().unwrap().len(), 50);
    }
}
