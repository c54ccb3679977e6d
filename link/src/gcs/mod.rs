//! Ground-station protocol services: parameters, commands, missions, message intervals and
//! the ground station's heartbeat, as spoken by pymavlink, MAVSDK, MAVProxy and QGroundControl
//! to PX4 (whose behaviour these follow where the protocol leaves a choice).
//!
//! No service sends bytes or reads a clock. An owner runs them in its receive loop:
//!
//! ```text
//! let mut out = Vec::new();
//! while let Some(rx) = reader.next_message() {        // a FrameReader<MavMessage>
//!     peers.observe(&rx.header, &rx.message, now);
//!     match params.handle(&store, &rx.header, &rx.message, &mut out) { ... }   // PARAM_SET → validate, apply, answer
//!     match mission.handle(&rx.header, &rx.message, now, &mut out) { ... }     // new mission, cleared, ...
//!     if let Some(cmd) = CommandRequest::decode(me, &rx.header, &rx.message) {
//!         let ack = dedup.retry_ack(&cmd, now).unwrap_or_else(|| { let a = execute(&cmd); dedup.record(&cmd, a.clone(), now); a });
//!         out.push(ack);
//!     }
//! }
//! params.poll(&store, 5, &mut out);                   // paces a parameter list
//! mission.poll(now, &mut out);                        // resends lost requests, gives up
//! streams.due(now_us, &mut ids);                      // telemetry to build and send
//! for m in out.drain(..) { transport.send(writer.encode(&m))?; }   // a FrameWriter
//! ```
//!
//! Messages addressed to another system or component are ignored; target 0 is a broadcast.

mod commands;
mod mission;
mod params;
mod peers;
mod streams;
mod unknown;

pub use commands::{CommandDedup, CommandPosition, CommandRequest};
pub use mission::{MissionConfig, MissionEvent, MissionItem, MissionServer, MissionValidator};
pub use params::{ParamEvent, ParamServer, ParamSetRequest, ParamStore};
pub use peers::{Peer, PeerMonitor};
pub use streams::{IntervalError, StreamTable};
pub use unknown::{RawCommandAck, UnknownCommand};

/// Who this end is on the MAVLink network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    /// Our system id.
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
}

impl Identity {
    /// Whether a message with these targets is for us (0 is a broadcast).
    pub fn is_target(&self, target_system: u8, target_component: u8) -> bool {
        (target_system == 0 || target_system == self.system_id)
            && (target_component == 0 || target_component == self.component_id)
    }
}

/// The sender of a received message, as 8-bit ids (MAVLink 2 frames carry 8-bit system ids).
pub(crate) fn sender(header: &mavlink_core::MavHeader) -> (u8, u8) {
    (
        u8::try_from(header.system_id).unwrap_or(u8::MAX),
        header.component_id,
    )
}

#[cfg(test)]
pub(crate) mod test_util {
    use mavlink_core::MavHeader;

    use super::Identity;

    pub const ME: Identity = Identity {
        system_id: 1,
        component_id: 1,
    };

    /// A header from a ground station 255/190.
    pub fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        }
    }

    /// A header from another system.
    pub fn from(system_id: u32, component_id: u8) -> MavHeader {
        MavHeader {
            system_id,
            component_id,
            sequence: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::ME;

    #[test]
    fn broadcasts_and_our_ids_are_targets() {
        assert!(ME.is_target(0, 0));
        assert!(ME.is_target(1, 0));
        assert!(ME.is_target(1, 1));
        assert!(!ME.is_target(2, 0));
        assert!(!ME.is_target(1, 2));
    }
}
