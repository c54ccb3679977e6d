//! What a ground station's command asks of us: commands for the core (whose outcomes become
//! the COMMAND_ACK), something the link answers itself (message intervals, requested messages,
//! the parameter file), or nothing we do (UNSUPPORTED).

// GET_MESSAGE_INTERVAL and REQUEST_AUTOPILOT_CAPABILITIES are superseded by REQUEST_MESSAGE,
// but pymavlink and older ground stations still send them.
#![allow(deprecated)]

use link::common::{MavCmd, MavResult};
use link::gcs::CommandRequest;

use crate::Mode;
use crate::mode::{Command, Outcome};
use crate::mpc::waypoints::WaypointPath;

/// What to do for a command.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Plan {
    /// Send these to the core; ACCEPTED if every one is, else the first refusal.
    Core(Vec<Command>),
    /// Set a message's interval, µs (MAVLink's -1 off, 0 default).
    SetInterval(u32, i64),
    /// Answer MESSAGE_INTERVAL for a message.
    GetInterval(u32),
    /// Send a message once (AVAILABLE_MODES: with this index, 0 for all).
    RequestMessage(u32, u8),
    /// Save the parameters to the parameter file.
    SaveParams,
    /// Load the parameter file.
    LoadParams,
    /// Answer at once with this result and, for a refusal, why.
    Answer(MavResult, Option<String>),
}

/// What the ground-station link knows that a command may need.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    /// The uploaded mission as a path from here, if there is one (or why it cannot be flown).
    pub mission: Option<&'a Result<WaypointPath, String>>,
}

fn unsupported() -> Plan {
    Plan::Answer(MavResult::MAV_RESULT_UNSUPPORTED, None)
}

fn denied(why: impl Into<String>) -> Plan {
    Plan::Answer(MavResult::MAV_RESULT_DENIED, Some(why.into()))
}

fn whole(v: f32) -> Option<u32> {
    (v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f32).then_some(v as u32)
}

/// The plan for a command.
pub fn plan(request: &CommandRequest, context: Context) -> Plan {
    let [p1, p2, ..] = request.params;
    match request.command {
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => match p1 {
            1.0 => Plan::Core(vec![Command::Arm]),
            0.0 => Plan::Core(vec![Command::Disarm]),
            _ => denied("arm: param1 must be 0 or 1"),
        },
        MavCmd::MAV_CMD_DO_SET_MODE => {
            // base_mode must say "custom mode"; custom_mode is our mode number.
            if (p1 as u32) & 1 == 0 {
                return denied("set a custom mode (base_mode bit 1)");
            }
            let Some(mode) = whole(p2).and_then(Mode::from_number) else {
                return denied(format!("no mode {p2}"));
            };
            match (mode, context.mission) {
                // TRACK with a mission uploaded follows it (MISSION_START does the same).
                (Mode::Track, Some(Ok(path))) => {
                    Plan::Core(vec![Command::SetMode(Mode::Track), Command::FlyPath(*path)])
                }
                _ => Plan::Core(vec![Command::SetMode(mode)]),
            }
        }
        MavCmd::MAV_CMD_MISSION_START => match context.mission {
            Some(Ok(path)) => Plan::Core(vec![Command::FlyPath(*path)]),
            Some(Err(why)) => denied(format!("mission: {why}")),
            None => denied("no mission uploaded"),
        },
        MavCmd::MAV_CMD_DO_FLIGHTTERMINATION => {
            if p1 > 0.5 {
                Plan::Core(vec![Command::Terminate])
            } else {
                Plan::Answer(MavResult::MAV_RESULT_ACCEPTED, None)
            }
        }
        MavCmd::MAV_CMD_PREFLIGHT_STORAGE => match p1 {
            0.0 => Plan::LoadParams,
            1.0 => Plan::SaveParams,
            _ => unsupported(),
        },
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => match whole(p1) {
            Some(id) => Plan::SetInterval(id, p2 as i64),
            None => denied("message id must be a whole number"),
        },
        MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => match whole(p1) {
            Some(id) => Plan::GetInterval(id),
            None => denied("message id must be a whole number"),
        },
        MavCmd::MAV_CMD_REQUEST_MESSAGE => match whole(p1) {
            Some(id) => Plan::RequestMessage(id, whole(p2).unwrap_or(0).min(255) as u8),
            None => denied("message id must be a whole number"),
        },
        MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
            if p1 >= 1.0 {
                Plan::RequestMessage(148, 0)
            } else {
                Plan::Answer(MavResult::MAV_RESULT_ACCEPTED, None)
            }
        }
        _ => unsupported(),
    }
}

/// The COMMAND_ACK result of the outcomes of a plan's core commands, and the refusal's reason.
pub fn result_of(outcomes: &[Outcome]) -> (MavResult, Option<&'static str>) {
    for outcome in outcomes {
        match outcome {
            Outcome::Accepted => {}
            Outcome::Denied(why) => return (MavResult::MAV_RESULT_DENIED, Some(why)),
            Outcome::NotNow(why) => return (MavResult::MAV_RESULT_TEMPORARILY_REJECTED, Some(why)),
        }
    }
    (MavResult::MAV_RESULT_ACCEPTED, None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::gcs::CommandPosition;

    fn long(command: MavCmd, p1: f32, p2: f32) -> CommandRequest {
        CommandRequest {
            command,
            params: [p1, p2, 0.0, 0.0],
            position: CommandPosition::Long {
                param5: 0.0,
                param6: 0.0,
            },
            param7: 0.0,
            frame: None,
            sender_system: 255,
            sender_component: 190,
            confirmation: 0,
        }
    }

    const NONE: Context = Context { mission: None };

    #[test]
    fn arming_and_modes_go_to_the_core() {
        assert_eq!(
            plan(&long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0), NONE),
            Plan::Core(vec![Command::Arm])
        );
        assert_eq!(
            plan(&long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 3.0), NONE),
            Plan::Core(vec![Command::SetMode(Mode::Lqr)])
        );
        assert!(matches!(
            plan(&long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 42.0), NONE),
            Plan::Answer(MavResult::MAV_RESULT_DENIED, Some(_))
        ));
    }

    #[test]
    fn a_mission_start_without_a_mission_is_denied() {
        assert!(matches!(
            plan(&long(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0), NONE),
            Plan::Answer(MavResult::MAV_RESULT_DENIED, Some(_))
        ));
        let path = Ok(WaypointPath::new([0.0; 2], &[[1.0, 0.0]], 0.1, 0.0, 0.0).unwrap());
        let with = Context {
            mission: Some(&path),
        };
        assert!(matches!(
            plan(&long(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0), with),
            Plan::Core(c) if matches!(c[0], Command::FlyPath(_))
        ));
    }

    #[test]
    fn the_first_refusal_decides_the_ack() {
        assert_eq!(
            result_of(&[Outcome::Accepted, Outcome::NotNow("arm first")]),
            (
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                Some("arm first")
            )
        );
        assert_eq!(
            result_of(&[Outcome::Accepted]).0,
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            plan(&long(MavCmd::MAV_CMD_DO_SET_HOME, 0.0, 0.0), NONE),
            Plan::Answer(MavResult::MAV_RESULT_UNSUPPORTED, None)
        );
    }
}
