//! Commands the dialect does not know. `mavlink` keeps a command id as a closed enum, so a
//! COMMAND_LONG or COMMAND_INT with another id fails to parse; the frame reader keeps such
//! frames ([`crate::Unparsed`]) and this answers them MAV_RESULT_UNSUPPORTED, as PX4 does,
//! with a COMMAND_ACK encoded from its bytes (the typed one cannot carry an unknown id).

use mavlink_core::error::ParserError;
use mavlink_core::{MavlinkVersion, Message};

use super::{Identity, sender};
use crate::Unparsed;

const COMMAND_INT: u32 = 75;
const COMMAND_LONG: u32 = 76;
const COMMAND_ACK: u32 = 77;
const COMMAND_ACK_CRC_EXTRA: u8 = 143;

/// A command whose id the dialect does not know.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownCommand {
    /// The command id.
    pub command: u16,
    /// The sender's system id.
    pub sender_system: u8,
    /// The sender's component id.
    pub sender_component: u8,
}

impl UnknownCommand {
    /// The command of an unparsed COMMAND_LONG or COMMAND_INT addressed to `identity`.
    pub fn decode(identity: Identity, frame: &Unparsed) -> Option<Self> {
        // COMMAND_LONG: param1..7 (28 bytes), command u16, target system, target component.
        // COMMAND_INT: param1..4, x, y, z (28 bytes), command u16, target system, component.
        if !matches!(frame.message_id, COMMAND_LONG | COMMAND_INT) {
            return None;
        }
        let command = u16::from_le_bytes([frame.byte(28), frame.byte(29)]);
        if !identity.is_target(frame.byte(30), frame.byte(31)) {
            return None;
        }
        let (sender_system, sender_component) = sender(&frame.header);
        Some(Self {
            command,
            sender_system,
            sender_component,
        })
    }

    /// Its COMMAND_ACK with `result` (a MAV_RESULT number), to encode with a `FrameWriter`.
    pub fn ack(&self, result: u8) -> RawCommandAck {
        RawCommandAck {
            command: self.command,
            result,
            target_system: self.sender_system,
            target_component: self.sender_component,
        }
    }
}

/// A COMMAND_ACK for any command id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawCommandAck {
    /// The command id.
    pub command: u16,
    /// MAV_RESULT.
    pub result: u8,
    /// The command's sender.
    pub target_system: u8,
    /// The command's sender's component.
    pub target_component: u8,
}

impl Message for RawCommandAck {
    fn message_id(&self) -> u32 {
        COMMAND_ACK
    }

    fn message_name(&self) -> &'static str {
        "COMMAND_ACK"
    }

    fn target_system_id(&self) -> Option<u8> {
        Some(self.target_system)
    }

    fn target_component_id(&self) -> Option<u8> {
        Some(self.target_component)
    }

    fn target_system_id_mut(&mut self) -> Option<&mut u8> {
        Some(&mut self.target_system)
    }

    fn target_component_id_mut(&mut self) -> Option<&mut u8> {
        Some(&mut self.target_component)
    }

    fn ser(&self, version: MavlinkVersion, bytes: &mut [u8]) -> usize {
        // command u16, result u8, progress u8, result_param2 i32, target system, component.
        let mut payload = [0u8; 10];
        payload[..2].copy_from_slice(&self.command.to_le_bytes());
        payload[2] = self.result;
        payload[8] = self.target_system;
        payload[9] = self.target_component;
        let mut len = payload.len();
        if version == MavlinkVersion::V2 {
            // MAVLink 2 drops trailing zero bytes (keeping one).
            while len > 1 && payload[len - 1] == 0 {
                len -= 1;
            }
        }
        bytes[..len].copy_from_slice(&payload[..len]);
        len
    }

    fn parse(_version: MavlinkVersion, msgid: u32, _payload: &[u8]) -> Result<Self, ParserError> {
        Err(ParserError::UnknownMessage { id: msgid })
    }

    fn message_id_from_name(name: &str) -> Option<u32> {
        (name == "COMMAND_ACK").then_some(COMMAND_ACK)
    }

    fn default_message_from_id(_id: u32) -> Option<Self> {
        None
    }

    fn extra_crc(id: u32) -> u8 {
        if id == COMMAND_ACK {
            COMMAND_ACK_CRC_EXTRA
        } else {
            0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::{COMMAND_LONG_DATA, MavCmd, MavMessage};
    use crate::gcs::test_util::ME;
    use crate::{FrameReader, FrameWriter};

    #[test]
    fn an_unknown_command_is_kept_and_answered_with_a_parsable_ack() {
        // Encode a COMMAND_LONG, then patch its command id to one the dialect lacks.
        let mut writer = FrameWriter::new(255, 190);
        let known = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            target_system: 1,
            target_component: 1,
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            param1: 1.0,
            ..Default::default()
        });
        let mut bytes = writer.encode(&known).to_vec();
        let payload_len = usize::from(bytes[1]);
        bytes[10 + 28..10 + 30].copy_from_slice(&31337u16.to_le_bytes());
        let crc =
            mavlink_core::calculate_crc(&bytes[1..10 + payload_len], MavMessage::extra_crc(76));
        bytes[10 + payload_len..12 + payload_len].copy_from_slice(&crc.to_le_bytes());

        let mut reader = FrameReader::<MavMessage>::new();
        reader.push(&bytes);
        assert!(reader.next_message().is_none());
        assert_eq!(reader.stats().bad_payload, 1);
        let frame = reader.take_unparsed().expect("kept");
        assert_eq!(frame.header.system_id, 255);
        let unknown = UnknownCommand::decode(ME, &frame).expect("a command for us");
        assert_eq!(unknown.command, 31337);
        assert!(reader.take_unparsed().is_none());

        // The ACK parses as a COMMAND_ACK whose command id does not parse: check the bytes.
        let mut ours = FrameWriter::new(1, 1);
        let ack = ours.encode(&unknown.ack(3)).to_vec();
        assert_eq!(u32::from_le_bytes([ack[7], ack[8], ack[9], 0]), 77);
        let len = usize::from(ack[1]);
        let crc = mavlink_core::calculate_crc(&ack[1..10 + len], 143);
        assert_eq!(&ack[10 + len..12 + len], &crc.to_le_bytes());
        assert_eq!(u16::from_le_bytes([ack[10], ack[11]]), 31337);
        assert_eq!(ack[12], 3);
        assert_eq!(ack[18], 255);
        assert_eq!(ack[19], 190);
    }
}
