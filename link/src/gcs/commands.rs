//! The command protocol: COMMAND_LONG and COMMAND_INT decoded into one request, COMMAND_ACK
//! built for its sender, and a de-duplicator so that a retried command runs once.

use std::time::{Duration, Instant};

use mavlink_core::MavHeader;

use super::{Identity, sender};
use crate::common::{COMMAND_ACK_DATA, MavCmd, MavFrame, MavMessage, MavResult};

/// Parameters 5 and 6: floats in COMMAND_LONG, scaled integers in COMMAND_INT (degrees × 1e7
/// for global frames, metres × 1e4 for local ones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandPosition {
    /// From COMMAND_LONG.
    Long {
        /// Parameter 5.
        param5: f32,
        /// Parameter 6.
        param6: f32,
    },
    /// From COMMAND_INT.
    Int {
        /// Parameter 5 (x).
        x: i32,
        /// Parameter 6 (y).
        y: i32,
    },
}

/// A command addressed to us, from either message.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandRequest {
    /// The command.
    pub command: MavCmd,
    /// Parameters 1 to 4.
    pub params: [f32; 4],
    /// Parameters 5 and 6.
    pub position: CommandPosition,
    /// Parameter 7 (z in COMMAND_INT).
    pub param7: f32,
    /// The frame of a COMMAND_INT; `None` for COMMAND_LONG.
    pub frame: Option<MavFrame>,
    /// The sender's system id.
    pub sender_system: u8,
    /// The sender's component id.
    pub sender_component: u8,
    /// 0 for the first transmission of a COMMAND_LONG, counting up on each retry (0 for INT).
    pub confirmation: u8,
}

impl CommandRequest {
    /// The command in a COMMAND_LONG or COMMAND_INT addressed to `identity` (or broadcast);
    /// `None` for any other message.
    pub fn decode(identity: Identity, header: &MavHeader, message: &MavMessage) -> Option<Self> {
        let (sender_system, sender_component) = sender(header);
        match message {
            MavMessage::COMMAND_LONG(m)
                if identity.is_target(m.target_system, m.target_component) =>
            {
                Some(Self {
                    command: m.command,
                    params: [m.param1, m.param2, m.param3, m.param4],
                    position: CommandPosition::Long {
                        param5: m.param5,
                        param6: m.param6,
                    },
                    param7: m.param7,
                    frame: None,
                    sender_system,
                    sender_component,
                    confirmation: m.confirmation,
                })
            }
            MavMessage::COMMAND_INT(m)
                if identity.is_target(m.target_system, m.target_component) =>
            {
                Some(Self {
                    command: m.command,
                    params: [m.param1, m.param2, m.param3, m.param4],
                    position: CommandPosition::Int { x: m.x, y: m.y },
                    param7: m.z,
                    frame: Some(m.frame),
                    sender_system,
                    sender_component,
                    confirmation: 0,
                })
            }
            _ => None,
        }
    }

    /// Whether it came as COMMAND_INT.
    pub fn is_int(&self) -> bool {
        matches!(self.position, CommandPosition::Int { .. })
    }

    /// Parameters 5 and 6 as numbers (the raw integers of a COMMAND_INT, unscaled).
    pub fn param5_6(&self) -> (f64, f64) {
        match self.position {
            CommandPosition::Long { param5, param6 } => (f64::from(param5), f64::from(param6)),
            CommandPosition::Int { x, y } => (f64::from(x), f64::from(y)),
        }
    }

    /// A COMMAND_ACK with `result` for the sender.
    pub fn ack(&self, result: MavResult) -> MavMessage {
        self.ack_with(result, 0, 0)
    }

    /// A COMMAND_ACK with `result`, `progress` (percent, for IN_PROGRESS) and `result_param2`.
    pub fn ack_with(&self, result: MavResult, progress: u8, result_param2: i32) -> MavMessage {
        MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: self.command,
            result,
            progress,
            result_param2,
            target_system: self.sender_system,
            target_component: self.sender_component,
        })
    }

    /// Sender, command, frame and every parameter's bits: what makes two requests the same.
    fn key(&self) -> [u32; 11] {
        let (p5, p6) = match self.position {
            CommandPosition::Long { param5, param6 } => (param5.to_bits(), param6.to_bits()),
            CommandPosition::Int { x, y } => (x as u32, y as u32),
        };
        [
            u32::from(self.sender_system) << 8 | u32::from(self.sender_component),
            self.command as u32,
            self.frame.map_or(u32::MAX, |f| f as u32),
            self.params[0].to_bits(),
            self.params[1].to_bits(),
            self.params[2].to_bits(),
            self.params[3].to_bits(),
            p5,
            p6,
            self.param7.to_bits(),
            u32::from(self.is_int()),
        ]
    }
}

/// Remembers the last command each sender had carried out and its ACK: the same sender sending
/// the same command with the same parameters again within the window, with no other command in
/// between (a retry whose ACK was lost, its confirmation no lower than before, or the same frame
/// twice), gets the cached ACK instead of running it twice. Only carried-out commands are
/// remembered: a refused one is tried afresh when it comes again.
#[derive(Debug)]
pub struct CommandDedup {
    window: Duration,
    recent: Vec<Recent>,
}

#[derive(Debug)]
struct Recent {
    key: [u32; 11],
    confirmation: u8,
    ack: MavMessage,
    at: Instant,
}

/// Most commands remembered at once.
const CAPACITY: usize = 16;

impl Default for CommandDedup {
    fn default() -> Self {
        Self::new(Duration::from_secs(2))
    }
}

impl CommandDedup {
    /// A de-duplicator remembering commands for `window`.
    pub fn new(window: Duration) -> Self {
        Self {
            window,
            recent: Vec::new(),
        }
    }

    /// The cached ACK if `request` is a retry of a command answered within the window.
    pub fn retry_ack(&mut self, request: &CommandRequest, now: Instant) -> Option<MavMessage> {
        self.forget_old(now);
        let key = request.key();
        let recent = self.recent.iter_mut().find(|r| r.key == key)?;
        if request.confirmation < recent.confirmation {
            return None;
        }
        recent.confirmation = request.confirmation;
        Some(recent.ack.clone())
    }

    /// Remembers the ACK sent for `request`, which was carried out; it replaces whatever its
    /// sender sent before. A refused command is forgotten with the rest of its sender's.
    pub fn record(&mut self, request: &CommandRequest, ack: MavMessage, now: Instant) {
        self.forget_old(now);
        let key = request.key();
        let sender = key[0];
        self.recent.retain(|r| r.key[0] != sender);
        let carried_out = matches!(
            &ack,
            MavMessage::COMMAND_ACK(a)
                if matches!(a.result, MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS)
        );
        if !carried_out {
            return;
        }
        if self.recent.len() == CAPACITY {
            self.recent.remove(0);
        }
        self.recent.push(Recent {
            key,
            confirmation: request.confirmation,
            ack,
            at: now,
        });
    }

    fn forget_old(&mut self, now: Instant) {
        let window = self.window;
        self.recent
            .retain(|r| now.saturating_duration_since(r.at) <= window);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::{COMMAND_INT_DATA, COMMAND_LONG_DATA};
    use crate::gcs::test_util::{ME, gcs};

    fn long(confirmation: u8, param1: f32) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1,
            param5: 47.5,
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 1,
            target_component: 1,
            confirmation,
            ..Default::default()
        })
    }

    #[test]
    fn long_and_int_decode_into_one_request() {
        let req = CommandRequest::decode(ME, &gcs(), &long(0, 1.0)).unwrap();
        assert_eq!(req.params[0], 1.0);
        assert_eq!(req.param5_6(), (47.5, 0.0));
        assert!(!req.is_int());
        let int = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            x: 475_000_000,
            y: 85_000_000,
            z: 10.0,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: 0,
            target_component: 0,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            ..Default::default()
        });
        let req = CommandRequest::decode(ME, &gcs(), &int).unwrap();
        assert!(req.is_int());
        assert_eq!(
            req.position,
            CommandPosition::Int {
                x: 475_000_000,
                y: 85_000_000
            }
        );
        assert_eq!(req.param7, 10.0);
        assert_eq!(req.frame, Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT));
        assert_eq!((req.sender_system, req.sender_component), (255, 190));
    }

    #[test]
    fn commands_for_others_are_not_decoded() {
        let MavMessage::COMMAND_LONG(mut m) = long(0, 1.0) else {
            unreachable!()
        };
        m.target_system = 2;
        assert!(CommandRequest::decode(ME, &gcs(), &MavMessage::COMMAND_LONG(m)).is_none());
    }

    #[test]
    fn the_ack_goes_to_the_sender() {
        let req = CommandRequest::decode(ME, &gcs(), &long(0, 1.0)).unwrap();
        let MavMessage::COMMAND_ACK(ack) = req.ack_with(MavResult::MAV_RESULT_IN_PROGRESS, 40, 3)
        else {
            unreachable!()
        };
        assert_eq!(ack.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        assert_eq!((ack.progress, ack.result_param2), (40, 3));
        assert_eq!((ack.target_system, ack.target_component), (255, 190));
    }

    #[test]
    fn a_retry_within_the_window_gets_the_cached_ack() {
        let t0 = Instant::now();
        let mut dedup = CommandDedup::default();
        let first = CommandRequest::decode(ME, &gcs(), &long(0, 1.0)).unwrap();
        assert!(dedup.retry_ack(&first, t0).is_none());
        let ack = first.ack(MavResult::MAV_RESULT_ACCEPTED);
        dedup.record(&first, ack.clone(), t0);

        let retry = CommandRequest::decode(ME, &gcs(), &long(1, 1.0)).unwrap();
        let t1 = t0 + Duration::from_millis(500);
        assert_eq!(dedup.retry_ack(&retry, t1), Some(ack));
        // Other parameters, a lower confirmation, or too late: a new command.
        let other = CommandRequest::decode(ME, &gcs(), &long(1, 0.0)).unwrap();
        assert!(dedup.retry_ack(&other, t1).is_none());
        assert!(
            dedup.retry_ack(&first, t1).is_none(),
            "confirmation went back to 0"
        );
        assert!(
            dedup
                .retry_ack(&retry, t0 + Duration::from_millis(2500))
                .is_none()
        );
    }

    #[test]
    fn another_sender_is_not_a_retry() {
        let t0 = Instant::now();
        let mut dedup = CommandDedup::default();
        let first = CommandRequest::decode(ME, &gcs(), &long(0, 1.0)).unwrap();
        dedup.record(&first, first.ack(MavResult::MAV_RESULT_ACCEPTED), t0);
        let header = crate::gcs::test_util::from(254, 190);
        let other = CommandRequest::decode(ME, &header, &long(0, 1.0)).unwrap();
        assert!(dedup.retry_ack(&other, t0).is_none());
    }

    #[test]
    fn another_command_in_between_or_a_refusal_is_not_cached() {
        let t0 = Instant::now();
        let mut dedup = CommandDedup::default();
        let arm = CommandRequest::decode(ME, &gcs(), &long(0, 1.0)).unwrap();
        let disarm = CommandRequest::decode(ME, &gcs(), &long(0, 0.0)).unwrap();
        dedup.record(&arm, arm.ack(MavResult::MAV_RESULT_ACCEPTED), t0);
        dedup.record(&disarm, disarm.ack(MavResult::MAV_RESULT_ACCEPTED), t0);
        assert!(
            dedup.retry_ack(&arm, t0).is_none(),
            "arm, disarm, arm: arm again"
        );
        dedup.record(
            &arm,
            arm.ack(MavResult::MAV_RESULT_TEMPORARILY_REJECTED),
            t0,
        );
        assert!(
            dedup.retry_ack(&arm, t0).is_none(),
            "a refused arm is tried again"
        );
        assert!(
            dedup.retry_ack(&disarm, t0).is_none(),
            "the arm replaced the disarm"
        );
    }
}
