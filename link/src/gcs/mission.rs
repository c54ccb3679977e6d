//! The mission protocol for MAV_MISSION_TYPE_MISSION: upload, download, clear and set-current,
//! with per-item timeouts and retries. Fences and rally points are not kept: a download of
//! them is empty, an upload is refused as unsupported, and clearing them succeeds.
//!
//! Time is passed in, never read, so that the timeouts can be tested.
//!
//! The legacy MISSION_ITEM, MISSION_REQUEST and MISSION_SET_CURRENT are deprecated in the
//! dialect but still sent by older tools, so they are accepted here on purpose.
#![allow(deprecated)]

use std::time::{Duration, Instant};

use mavlink_core::MavHeader;

use super::{Identity, sender};
use crate::common::{
    MISSION_ACK_DATA, MISSION_CURRENT_DATA, MISSION_ITEM_REACHED_DATA, MISSION_REQUEST_INT_DATA,
    MavMessage, MavMissionResult, MavMissionType, MissionState,
};

mod download;
mod item;
#[cfg(test)]
mod tests;
mod upload;

pub use item::MissionItem;

/// Checks a complete uploaded mission; its error is the MISSION_ACK result (e.g.
/// MAV_MISSION_UNSUPPORTED for a command we do not follow, MAV_MISSION_UNSUPPORTED_FRAME) and
/// why, for the owner to tell the user ([`MissionServer::refusal`]).
pub type MissionValidator =
    Box<dyn FnMut(&[MissionItem]) -> Result<(), (MavMissionResult, String)> + Send>;

/// Limits and timing of the mission server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissionConfig {
    /// Most items a mission may have; a larger MISSION_COUNT is refused with NO_SPACE.
    pub capacity: u16,
    /// How long an upload waits for a requested item before requesting it again.
    pub item_timeout: Duration,
    /// How many times an item is requested again before the upload is given up.
    pub retries: u8,
}

impl Default for MissionConfig {
    /// 500 items, and each item requested up to 6 times, 1.5 s apart (ground stations wait
    /// about as long for an answer before they resend).
    fn default() -> Self {
        Self {
            capacity: 500,
            item_timeout: Duration::from_millis(1500),
            retries: 5,
        }
    }
}

/// What a handled message or a poll means for the owner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MissionEvent {
    /// A new mission of this many items was uploaded, validated and stored.
    Accepted(u16),
    /// An upload was refused with this result; the stored mission is unchanged.
    Rejected(MavMissionResult),
    /// An upload was given up because the ground station stopped answering, or cancelled it.
    UploadAborted,
    /// The mission was cleared.
    Cleared,
    /// MISSION_SET_CURRENT chose this item; the owner answers with
    /// [`MissionServer::mission_current`].
    CurrentSet(u16),
    /// MISSION_SET_CURRENT named an item the mission does not have; nothing was answered.
    InvalidCurrent(u16),
}

#[derive(Debug)]
enum Transfer {
    Idle,
    Upload {
        partner: (u8, u8),
        count: u16,
        items: Vec<MissionItem>,
        deadline: Instant,
        retries_left: u8,
    },
    Download {
        partner: (u8, u8),
        deadline: Instant,
    },
}

/// Stores the mission and runs transfers with one ground station at a time.
pub struct MissionServer {
    identity: Identity,
    config: MissionConfig,
    validator: MissionValidator,
    /// Why the validator refused the last upload.
    refusal: Option<String>,
    items: Vec<MissionItem>,
    current: u16,
    transfer: Transfer,
    /// The final ACK of the last upload, sent again if the station resends its last item.
    last_ack: Option<((u8, u8), MavMessage)>,
}

fn ack(partner: (u8, u8), result: MavMissionResult, mission_type: MavMissionType) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: partner.0,
        target_component: partner.1,
        mavtype: result,
        mission_type,
        opaque_id: 0,
    })
}

fn request(partner: (u8, u8), seq: u16) -> MavMessage {
    MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: partner.0,
        target_component: partner.1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    })
}

const MISSION: MavMissionType = MavMissionType::MAV_MISSION_TYPE_MISSION;

impl MissionServer {
    /// An empty mission served as `identity`; uploads are checked by `validator`.
    pub fn new(identity: Identity, config: MissionConfig, validator: MissionValidator) -> Self {
        Self {
            identity,
            config,
            validator,
            refusal: None,
            items: Vec::new(),
            current: 0,
            transfer: Transfer::Idle,
            last_ack: None,
        }
    }

    /// Why the validator refused the last upload (after [`MissionEvent::Rejected`]).
    pub fn refusal(&self) -> Option<&str> {
        self.refusal.as_deref()
    }

    /// The stored mission.
    pub fn items(&self) -> &[MissionItem] {
        &self.items
    }

    /// The current item's index.
    pub fn current(&self) -> u16 {
        self.current
    }

    /// Makes item `seq` current (as the owner progresses); false if there is no such item.
    pub fn set_current(&mut self, seq: u16) -> bool {
        let ok = usize::from(seq) < self.items.len();
        if ok {
            self.current = seq;
        }
        ok
    }

    /// Whether an upload or download is under way.
    pub fn busy(&self) -> bool {
        !matches!(self.transfer, Transfer::Idle)
    }

    /// MISSION_CURRENT for the stored mission in the owner's `state`.
    pub fn mission_current(&self, state: MissionState) -> MavMessage {
        let total = u16::try_from(self.items.len()).unwrap_or(u16::MAX);
        let state = if total == 0 {
            MissionState::MISSION_STATE_NO_MISSION
        } else {
            state
        };
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: self.current,
            total,
            mission_state: state,
            ..Default::default()
        })
    }

    /// MISSION_ITEM_REACHED for item `seq`.
    pub fn item_reached(seq: u16) -> MavMessage {
        MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq })
    }

    /// Handles one received message at `now` (messages of other protocols, or addressed to
    /// others, are ignored), pushing the answers to `out`.
    pub fn handle(
        &mut self,
        header: &MavHeader,
        message: &MavMessage,
        now: Instant,
        out: &mut Vec<MavMessage>,
    ) -> Option<MissionEvent> {
        let from = sender(header);
        let for_us = |ts, tc| self.identity.is_target(ts, tc);
        match message {
            MavMessage::MISSION_COUNT(m) if for_us(m.target_system, m.target_component) => {
                self.on_count(from, m.count, m.mission_type, now, out)
            }
            MavMessage::MISSION_ITEM_INT(m) if for_us(m.target_system, m.target_component) => {
                self.on_item(from, MissionItem::from_int(m), m.mission_type, now, out)
            }
            MavMessage::MISSION_ITEM(m) if for_us(m.target_system, m.target_component) => {
                self.on_item(from, MissionItem::from_float(m), m.mission_type, now, out)
            }
            MavMessage::MISSION_REQUEST_LIST(m) if for_us(m.target_system, m.target_component) => {
                self.on_request_list(from, m.mission_type, now, out);
                None
            }
            MavMessage::MISSION_REQUEST_INT(m) if for_us(m.target_system, m.target_component) => {
                self.on_request(from, m.seq, m.mission_type, now, out);
                None
            }
            MavMessage::MISSION_REQUEST(m) if for_us(m.target_system, m.target_component) => {
                self.on_request(from, m.seq, m.mission_type, now, out);
                None
            }
            MavMessage::MISSION_ACK(m) if for_us(m.target_system, m.target_component) => {
                self.on_ack(from)
            }
            MavMessage::MISSION_CLEAR_ALL(m) if for_us(m.target_system, m.target_component) => {
                out.push(ack(
                    from,
                    MavMissionResult::MAV_MISSION_ACCEPTED,
                    m.mission_type,
                ));
                match m.mission_type {
                    MavMissionType::MAV_MISSION_TYPE_MISSION
                    | MavMissionType::MAV_MISSION_TYPE_ALL => {
                        self.items.clear();
                        self.current = 0;
                        self.transfer = Transfer::Idle;
                        Some(MissionEvent::Cleared)
                    }
                    _ => None,
                }
            }
            MavMessage::MISSION_SET_CURRENT(m) if for_us(m.target_system, m.target_component) => {
                Some(if self.set_current(m.seq) {
                    MissionEvent::CurrentSet(m.seq)
                } else {
                    MissionEvent::InvalidCurrent(m.seq)
                })
            }
            _ => None,
        }
    }

    /// Requests a lost item again, or gives an upload up; ends a download the station left.
    pub fn poll(&mut self, now: Instant, out: &mut Vec<MavMessage>) -> Option<MissionEvent> {
        match &mut self.transfer {
            Transfer::Upload {
                partner,
                items,
                deadline,
                retries_left,
                ..
            } if now >= *deadline => {
                let partner = *partner;
                if *retries_left == 0 {
                    out.push(ack(
                        partner,
                        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                        MISSION,
                    ));
                    self.transfer = Transfer::Idle;
                    return Some(MissionEvent::UploadAborted);
                }
                *retries_left -= 1;
                *deadline = now + self.config.item_timeout;
                let seq = u16::try_from(items.len()).expect("at most capacity items");
                out.push(request(partner, seq));
                None
            }
            Transfer::Download { deadline, .. } if now >= *deadline => {
                self.transfer = Transfer::Idle;
                None
            }
            _ => None,
        }
    }

    fn partner(&self) -> Option<(u8, u8)> {
        match self.transfer {
            Transfer::Idle => None,
            Transfer::Upload { partner, .. } | Transfer::Download { partner, .. } => Some(partner),
        }
    }
}
