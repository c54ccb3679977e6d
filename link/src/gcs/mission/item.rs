//! One mission item, as MISSION_ITEM_INT carries it.

use crate::common::{
    MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA, MavCmd, MavFrame, MavMessage, MavMissionType,
};

/// One mission item. Positions are scaled integers as in MISSION_ITEM_INT: degrees × 1e7 in
/// global frames, metres × 1e4 in local ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    /// Its index in the mission.
    pub seq: u16,
    /// The coordinate frame of `x`, `y`, `z`.
    pub frame: MavFrame,
    /// The command.
    pub command: MavCmd,
    /// Whether it is the current item.
    pub current: bool,
    /// Whether to go on to the next item when this one is done.
    pub autocontinue: bool,
    /// Parameters 1 to 4.
    pub params: [f32; 4],
    /// Parameter 5: latitude or x.
    pub x: i32,
    /// Parameter 6: longitude or y.
    pub y: i32,
    /// Parameter 7: altitude or z.
    pub z: f32,
}

/// Global frames: GLOBAL, GLOBAL_RELATIVE_ALT, their deprecated _INT twins, and the terrain
/// ones. Compared by number so that the deprecated variants need not be named.
fn is_global(frame: MavFrame) -> bool {
    matches!(frame as u32, 0 | 3 | 5 | 6 | 10 | 11)
}

/// Local frames whose x and y are metres.
fn is_local(frame: MavFrame) -> bool {
    matches!(frame as u32, 1 | 4 | 7 | 8 | 9 | 12 | 20 | 21)
}

/// How MISSION_ITEM's float x, y become MISSION_ITEM_INT's integers in `frame`.
fn scale(frame: MavFrame) -> f64 {
    if is_global(frame) {
        1e7
    } else if is_local(frame) {
        1e4
    } else {
        1.0
    }
}

impl MissionItem {
    /// The item a MISSION_ITEM_INT carries.
    pub fn from_int(m: &MISSION_ITEM_INT_DATA) -> Self {
        Self {
            seq: m.seq,
            frame: m.frame,
            command: m.command,
            current: m.current != 0,
            autocontinue: m.autocontinue != 0,
            params: [m.param1, m.param2, m.param3, m.param4],
            x: m.x,
            y: m.y,
            z: m.z,
        }
    }

    /// The item a legacy MISSION_ITEM carries, its float position scaled to integers.
    pub fn from_float(m: &MISSION_ITEM_DATA) -> Self {
        let scale = scale(m.frame);
        // `as` saturates out-of-range values.
        let to_int = |v: f32| (f64::from(v) * scale).round() as i32;
        Self {
            seq: m.seq,
            frame: m.frame,
            command: m.command,
            current: m.current != 0,
            autocontinue: m.autocontinue != 0,
            params: [m.param1, m.param2, m.param3, m.param4],
            x: to_int(m.x),
            y: to_int(m.y),
            z: m.z,
        }
    }

    /// MISSION_ITEM_INT carrying this item to `target` (system, component).
    pub fn to_message(&self, target: (u8, u8)) -> MavMessage {
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            param1: self.params[0],
            param2: self.params[1],
            param3: self.params[2],
            param4: self.params[3],
            x: self.x,
            y: self.y,
            z: self.z,
            seq: self.seq,
            command: self.command,
            target_system: target.0,
            target_component: target.1,
            frame: self.frame,
            current: u8::from(self.current),
            autocontinue: u8::from(self.autocontinue),
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legacy_items_are_scaled_by_frame() {
        let float = |frame| MISSION_ITEM_DATA {
            x: 47.397_742,
            y: 1.25,
            frame,
            ..Default::default()
        };
        let global = MissionItem::from_float(&float(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT));
        // An f32 near 47 degrees resolves about 4e-6 degrees: the reason MISSION_ITEM went.
        assert!((global.x - 473_977_420).abs() <= 40, "{}", global.x);
        assert_eq!(global.y, 12_500_000);
        let local = MissionItem::from_float(&float(MavFrame::MAV_FRAME_LOCAL_NED));
        assert_eq!(local.y, 12_500);
        let mission = MissionItem::from_float(&float(MavFrame::MAV_FRAME_MISSION));
        assert_eq!(mission.x, 47);
    }

    #[test]
    fn items_round_trip_through_mission_item_int() {
        let item = MissionItem {
            seq: 3,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            current: false,
            autocontinue: true,
            params: [1.0, 2.0, 3.0, 4.0],
            x: 1,
            y: -2,
            z: 30.0,
        };
        let MavMessage::MISSION_ITEM_INT(m) = item.to_message((255, 190)) else {
            unreachable!()
        };
        assert_eq!((m.target_system, m.target_component), (255, 190));
        assert_eq!(MissionItem::from_int(&m), item);
    }
}
