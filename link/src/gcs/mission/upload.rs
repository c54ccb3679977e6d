//! Upload: MISSION_COUNT, then a MISSION_REQUEST_INT per item until the last is in and
//! validated, then MISSION_ACK with the validator's result.

use std::time::Instant;

use super::{MISSION, MissionEvent, MissionItem, MissionServer, Transfer, ack, request};
use crate::common::{MavMessage, MavMissionResult, MavMissionType};

impl MissionServer {
    pub(super) fn on_count(
        &mut self,
        from: (u8, u8),
        count: u16,
        mission_type: MavMissionType,
        now: Instant,
        out: &mut Vec<MavMessage>,
    ) -> Option<MissionEvent> {
        // A refusal here is the protocol's, not the validator's.
        self.refusal = None;
        let refuse = |out: &mut Vec<MavMessage>, result| {
            out.push(ack(from, result, mission_type));
            Some(MissionEvent::Rejected(result))
        };
        if mission_type != MISSION {
            return refuse(out, MavMissionResult::MAV_MISSION_UNSUPPORTED);
        }
        if self.partner().is_some_and(|p| p != from) {
            return refuse(out, MavMissionResult::MAV_MISSION_DENIED);
        }
        if count > self.config.capacity {
            self.transfer = Transfer::Idle;
            return refuse(out, MavMissionResult::MAV_MISSION_NO_SPACE);
        }
        self.last_ack = None;
        if count == 0 {
            self.transfer = Transfer::Idle;
            return self.finish(from, Vec::new(), out);
        }
        self.transfer = Transfer::Upload {
            partner: from,
            count,
            items: Vec::with_capacity(usize::from(count)),
            deadline: now + self.config.item_timeout,
            retries_left: self.config.retries,
        };
        out.push(request(from, 0));
        None
    }

    pub(super) fn on_item(
        &mut self,
        from: (u8, u8),
        item: MissionItem,
        mission_type: MavMissionType,
        now: Instant,
        out: &mut Vec<MavMessage>,
    ) -> Option<MissionEvent> {
        if mission_type != MISSION {
            return None;
        }
        let Transfer::Upload {
            partner,
            count,
            items,
            deadline,
            retries_left,
        } = &mut self.transfer
        else {
            // Our final ACK was lost and the station resent its last item: answer again.
            if let Some((partner, ack)) = &self.last_ack
                && *partner == from
            {
                out.push(ack.clone());
            }
            return None;
        };
        if *partner != from {
            return None;
        }
        let expected = u16::try_from(items.len()).expect("at most capacity items");
        *deadline = now + self.config.item_timeout;
        *retries_left = self.config.retries;
        if item.seq != expected {
            out.push(request(from, expected));
            return None;
        }
        items.push(item);
        if items.len() < usize::from(*count) {
            out.push(request(from, expected + 1));
            return None;
        }
        let items = std::mem::take(items);
        self.transfer = Transfer::Idle;
        self.finish(from, items, out)
    }

    /// Validates a complete upload, stores it if valid, and acknowledges it.
    pub(super) fn finish(
        &mut self,
        from: (u8, u8),
        items: Vec<MissionItem>,
        out: &mut Vec<MavMessage>,
    ) -> Option<MissionEvent> {
        self.refusal = None;
        let (result, event) = match (self.validator)(&items) {
            Ok(()) => {
                let count = u16::try_from(items.len()).unwrap_or(u16::MAX);
                self.current = items
                    .iter()
                    .position(|i| i.current)
                    .and_then(|i| u16::try_from(i).ok())
                    .unwrap_or(0);
                self.items = items;
                (
                    MavMissionResult::MAV_MISSION_ACCEPTED,
                    MissionEvent::Accepted(count),
                )
            }
            Err((result, why)) => {
                self.refusal = Some(why);
                (result, MissionEvent::Rejected(result))
            }
        };
        let answer = ack(from, result, MISSION);
        out.push(answer.clone());
        self.last_ack = Some((from, answer));
        Some(event)
    }
}
