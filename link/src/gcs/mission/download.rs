//! Download: MISSION_REQUEST_LIST, MISSION_COUNT, then a MISSION_ITEM_INT per request until
//! the station's MISSION_ACK.

use std::time::{Duration, Instant};

use super::{MISSION, MissionEvent, MissionServer, Transfer, ack};
use crate::common::{MISSION_COUNT_DATA, MavMessage, MavMissionResult, MavMissionType};

impl MissionServer {
    pub(super) fn on_request_list(
        &mut self,
        from: (u8, u8),
        mission_type: MavMissionType,
        now: Instant,
        out: &mut Vec<MavMessage>,
    ) {
        let count = |count| {
            MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count,
                target_system: from.0,
                target_component: from.1,
                mission_type,
                opaque_id: 0,
            })
        };
        if mission_type != MISSION {
            out.push(count(0));
            return;
        }
        if matches!(self.transfer, Transfer::Upload { .. }) {
            out.push(ack(from, MavMissionResult::MAV_MISSION_DENIED, MISSION));
            return;
        }
        out.push(count(u16::try_from(self.items.len()).unwrap_or(u16::MAX)));
        self.transfer = if self.items.is_empty() {
            Transfer::Idle
        } else {
            Transfer::Download {
                partner: from,
                deadline: now + self.download_timeout(),
            }
        };
    }

    pub(super) fn download_timeout(&self) -> Duration {
        self.config.item_timeout * (u32::from(self.config.retries) + 1)
    }

    pub(super) fn on_request(
        &mut self,
        from: (u8, u8),
        seq: u16,
        mission_type: MavMissionType,
        now: Instant,
        out: &mut Vec<MavMessage>,
    ) {
        if matches!(self.transfer, Transfer::Upload { .. }) {
            return;
        }
        match self
            .items
            .get(usize::from(seq))
            .filter(|_| mission_type == MISSION)
        {
            Some(item) => {
                let mut item = *item;
                item.current = seq == self.current;
                out.push(item.to_message(from));
                self.transfer = Transfer::Download {
                    partner: from,
                    deadline: now + self.download_timeout(),
                };
            }
            None => out.push(ack(
                from,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                mission_type,
            )),
        }
    }

    pub(super) fn on_ack(&mut self, from: (u8, u8)) -> Option<MissionEvent> {
        match self.transfer {
            Transfer::Download { partner, .. } if partner == from => {
                self.transfer = Transfer::Idle;
                None
            }
            // The station cancelled its upload.
            Transfer::Upload { partner, .. } if partner == from => {
                self.transfer = Transfer::Idle;
                Some(MissionEvent::UploadAborted)
            }
            _ => None,
        }
    }
}
