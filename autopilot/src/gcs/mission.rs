//! Missions from a ground station: the uploaded items (MAV_FRAME_LOCAL_NED: x north is our x,
//! y east is our y, metres) become a waypoint path for TRACK, and while TRACK follows it the
//! waypoints reached are reported (MISSION_CURRENT, MISSION_ITEM_REACHED).
//!
//! Items we follow: NAV_WAYPOINT (param1 the hold time, s; param2 the acceptance radius, m,
//! 0 for `MIS_ACC_RAD`), NAV_LOITER_UNLIM as the last item (hold there; the path holds at its
//! last point anyway) and DO_CHANGE_SPEED (param2 m/s, before the first waypoint or repeating
//! the same speed). One speed and one hold time per mission (a waypoint path has one of each).

use link::common::{MavCmd, MavFrame, MavMissionResult};
use link::gcs::MissionItem;

use crate::mpc::waypoints::{MAX_WAYPOINTS, WaypointPath};

/// A mission as TRACK will follow it.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionPath {
    /// The waypoints, m (local frame).
    pub points: Vec<[f64; 2]>,
    /// The item number of each waypoint.
    pub seqs: Vec<u16>,
    /// The acceptance radius of each, m (`None`: `MIS_ACC_RAD`).
    pub radii: Vec<Option<f64>>,
    /// The speed, m/s (`None`: `MIS_SPEED`).
    pub speed: Option<f64>,
    /// The hold time at each waypoint, s.
    pub dwell: f64,
}

impl MissionPath {
    /// The path from `here` (local frame), at `default_speed` unless the mission set one.
    ///
    /// # Errors
    /// The path's own check, as text.
    pub fn path(&self, here: [f64; 2], default_speed: f64) -> Result<WaypointPath, String> {
        WaypointPath::new(
            here,
            &self.points,
            self.speed.unwrap_or(default_speed),
            self.dwell,
            0.0,
        )
        .map_err(|e| e.to_string())
    }
}

impl MissionPath {
    /// The rest of the mission from item `seq` on (the whole of it if `seq` is no waypoint's:
    /// a DO_CHANGE_SPEED, say, or past the end).
    pub fn from_item(&self, seq: u16) -> MissionPath {
        let first = self.seqs.iter().position(|s| *s >= seq).unwrap_or(0);
        MissionPath {
            points: self.points[first..].to_vec(),
            seqs: self.seqs[first..].to_vec(),
            radii: self.radii[first..].to_vec(),
            speed: self.speed,
            dwell: self.dwell,
        }
    }
}

/// Why a mission was refused: the MISSION_ACK result and a sentence for a STATUSTEXT.
pub type Refusal = (MavMissionResult, String);

fn metres(scaled: i32) -> f64 {
    f64::from(scaled) * 1e-4
}

/// The path of a mission's items.
///
/// # Errors
/// The MISSION_ACK result and why.
pub fn mission_path(items: &[MissionItem]) -> Result<MissionPath, Refusal> {
    let mut path = MissionPath {
        points: Vec::new(),
        seqs: Vec::new(),
        radii: Vec::new(),
        speed: None,
        dwell: 0.0,
    };
    let mut dwell: Option<f64> = None;
    for (i, item) in items.iter().enumerate() {
        let n = i + 1;
        match item.command {
            MavCmd::MAV_CMD_NAV_WAYPOINT | MavCmd::MAV_CMD_NAV_LOITER_UNLIM => {
                if item.frame != MavFrame::MAV_FRAME_LOCAL_NED {
                    return Err((
                        MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
                        format!("item {n}: waypoints must be in MAV_FRAME_LOCAL_NED"),
                    ));
                }
                let loiter = item.command == MavCmd::MAV_CMD_NAV_LOITER_UNLIM;
                if loiter && i + 1 != items.len() {
                    return Err((
                        MavMissionResult::MAV_MISSION_UNSUPPORTED,
                        format!("item {n}: LOITER_UNLIM only as the last item"),
                    ));
                }
                if path.points.len() == MAX_WAYPOINTS {
                    return Err((
                        MavMissionResult::MAV_MISSION_NO_SPACE,
                        format!("at most {MAX_WAYPOINTS} waypoints"),
                    ));
                }
                if !loiter {
                    let hold = f64::from(item.params[0]);
                    if !(hold.is_finite() && (0.0..=3600.0).contains(&hold)) {
                        return Err((
                            MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                            format!("item {n}: hold time {hold} s"),
                        ));
                    }
                    if dwell.is_some_and(|d| d != hold) {
                        return Err((
                            MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                            format!("item {n}: one hold time per mission"),
                        ));
                    }
                    dwell = Some(hold);
                }
                let radius = f64::from(item.params[1]);
                if !(radius.is_finite() && radius >= 0.0) {
                    return Err((
                        MavMissionResult::MAV_MISSION_INVALID_PARAM2,
                        format!("item {n}: acceptance radius {radius} m"),
                    ));
                }
                path.points.push([metres(item.x), metres(item.y)]);
                path.seqs.push(item.seq);
                path.radii.push((radius > 0.0 && !loiter).then_some(radius));
            }
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                let speed = f64::from(item.params[1]);
                if speed == -1.0 {
                    continue;
                }
                if !(speed > 0.0 && speed <= 2.0) {
                    return Err((
                        MavMissionResult::MAV_MISSION_INVALID_PARAM2,
                        format!("item {n}: speed {speed} m/s (0 to 2)"),
                    ));
                }
                if path.speed.is_some_and(|s| s != speed)
                    || (path.speed.is_none() && !path.points.is_empty())
                {
                    return Err((
                        MavMissionResult::MAV_MISSION_UNSUPPORTED,
                        format!("item {n}: one speed per mission, set first"),
                    ));
                }
                path.speed = Some(speed);
            }
            other => {
                return Err((
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    format!("item {n}: {other:?} is not followed"),
                ));
            }
        }
    }
    path.dwell = dwell.unwrap_or(0.0);
    // A path's own check: points within reach of each other.
    if !path.points.is_empty() {
        let first = path.points[0];
        if let Err(e) = path.path(first, 0.1) {
            return Err((MavMissionResult::MAV_MISSION_INVALID, e));
        }
    }
    Ok(path)
}

/// Reports the waypoints of a mission TRACK follows as they are reached.
#[derive(Debug, Clone)]
pub struct Progress {
    mission: MissionPath,
    default_radius: f64,
    reported: usize,
}

impl Progress {
    /// Following `mission`, waypoints within `default_radius` m unless an item says otherwise.
    pub fn new(mission: MissionPath, default_radius: f64) -> Self {
        Self {
            mission,
            default_radius,
            reported: 0,
        }
    }

    /// The item now being flown to (the last one once all are reached).
    pub fn current_seq(&self) -> u16 {
        let i = self.reported.min(self.mission.seqs.len().saturating_sub(1));
        self.mission.seqs.get(i).copied().unwrap_or(0)
    }

    /// Whether every waypoint was reached.
    pub fn complete(&self) -> bool {
        self.reported >= self.mission.points.len()
    }

    /// Given the ball at `position` and the reference past `reference_reached` waypoints, the
    /// item numbers reached since the last call, with the distance at which each was passed.
    pub fn update(&mut self, position: [f64; 2], reference_reached: usize) -> Vec<(u16, f64)> {
        let mut reached = Vec::new();
        while self.reported < self.mission.points.len() && reference_reached > self.reported {
            let i = self.reported;
            let p = self.mission.points[i];
            let distance = (position[0] - p[0]).hypot(position[1] - p[1]);
            let radius = self.mission.radii[i].unwrap_or(self.default_radius);
            // Reached within the radius once the reference is there; or passed, if the
            // reference has already gone on to the next one.
            if distance <= radius || reference_reached > i + 1 {
                reached.push((self.mission.seqs[i], distance));
                self.reported += 1;
            } else {
                break;
            }
        }
        reached
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn waypoint(seq: u16, x: f64, y: f64, hold: f32) -> MissionItem {
        MissionItem {
            seq,
            frame: MavFrame::MAV_FRAME_LOCAL_NED,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            current: seq == 0,
            autocontinue: true,
            params: [hold, 0.0, 0.0, 0.0],
            x: (x * 1e4) as i32,
            y: (y * 1e4) as i32,
            z: 0.0,
        }
    }

    #[test]
    fn a_local_square_becomes_a_path() {
        let items: Vec<_> = [(0.3, 0.0), (0.3, 0.3), (0.0, 0.3), (0.0, 0.0)]
            .iter()
            .enumerate()
            .map(|(i, (x, y))| waypoint(i as u16, *x, *y, 1.0))
            .collect();
        let mission = mission_path(&items).unwrap();
        assert_eq!(mission.points.len(), 4);
        assert_eq!(mission.points[1], [0.3, 0.3]);
        assert_eq!(mission.dwell, 1.0);
        assert_eq!(mission.seqs, [0, 1, 2, 3]);
        let path = mission.path([0.0; 2], 0.1).unwrap();
        assert_eq!(path.points().len(), 4);
    }

    #[test]
    fn what_we_cannot_follow_is_refused_with_the_right_result() {
        let mut global = waypoint(0, 1.0, 1.0, 0.0);
        global.frame = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT;
        assert_eq!(
            mission_path(&[global]).unwrap_err().0,
            MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME
        );
        let mut land = waypoint(0, 1.0, 1.0, 0.0);
        land.command = MavCmd::MAV_CMD_NAV_LAND;
        assert_eq!(
            mission_path(&[land]).unwrap_err().0,
            MavMissionResult::MAV_MISSION_UNSUPPORTED
        );
        let many: Vec<_> = (0..=MAX_WAYPOINTS as u16)
            .map(|i| waypoint(i, 0.01 * f64::from(i), 0.0, 0.0))
            .collect();
        assert_eq!(
            mission_path(&many).unwrap_err().0,
            MavMissionResult::MAV_MISSION_NO_SPACE
        );
        let holds = [waypoint(0, 1.0, 0.0, 1.0), waypoint(1, 1.0, 1.0, 2.0)];
        assert_eq!(
            mission_path(&holds).unwrap_err().0,
            MavMissionResult::MAV_MISSION_INVALID_PARAM1
        );
    }

    #[test]
    fn the_rest_of_a_mission_starts_at_an_item() {
        let items = [waypoint(0, 1.0, 0.0, 0.0), waypoint(1, 1.0, 1.0, 0.0)];
        let mission = mission_path(&items).unwrap();
        assert_eq!(mission.from_item(1).points, [[1.0, 1.0]]);
        assert_eq!(mission.from_item(1).seqs, [1]);
        assert_eq!(mission.from_item(0), mission);
        assert_eq!(mission.from_item(9), mission);
    }

    #[test]
    fn waypoints_are_reported_once_reached_in_order() {
        let items = [waypoint(0, 1.0, 0.0, 0.0), waypoint(1, 1.0, 1.0, 0.0)];
        let mut progress = Progress::new(mission_path(&items).unwrap(), 0.05);
        assert!(progress.update([0.5, 0.0], 0).is_empty());
        // The reference is there, the ball not yet.
        assert!(progress.update([0.9, 0.0], 1).is_empty());
        assert_eq!(progress.update([0.98, 0.0], 1).len(), 1);
        assert_eq!(progress.current_seq(), 1);
        assert_eq!(progress.update([1.0, 0.97], 2)[0].0, 1);
        assert!(progress.complete());
    }
}
