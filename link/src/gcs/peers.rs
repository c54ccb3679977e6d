//! The ground stations we hear: the last HEARTBEAT of each, for link-loss failsafes.

use std::time::{Duration, Instant};

use mavlink_core::MavHeader;

use super::sender;
use crate::common::{MavMessage, MavType};

/// A ground station (or another system) heard from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer {
    /// Its system id.
    pub system_id: u8,
    /// Its component id.
    pub component_id: u8,
    /// When its last heartbeat came.
    pub last_heartbeat: Instant,
}

/// Records the heartbeats of ground stations: those of type MAV_TYPE_GCS.
#[derive(Debug, Default)]
pub struct PeerMonitor {
    peers: Vec<Peer>,
}

impl PeerMonitor {
    /// A monitor that has heard nobody yet.
    pub fn new() -> Self {
        Self { peers: Vec::new() }
    }

    /// Notes a received message; returns whether it was a counted heartbeat.
    pub fn observe(&mut self, header: &MavHeader, message: &MavMessage, now: Instant) -> bool {
        let MavMessage::HEARTBEAT(heartbeat) = message else {
            return false;
        };
        let (system_id, component_id) = sender(header);
        // Only ground stations count: a radio, a companion or another vehicle beating must not
        // keep a ground-station-loss failsafe quiet.
        if heartbeat.mavtype != MavType::MAV_TYPE_GCS {
            return false;
        }
        match self
            .peers
            .iter_mut()
            .find(|p| (p.system_id, p.component_id) == (system_id, component_id))
        {
            Some(peer) => peer.last_heartbeat = now,
            None => self.peers.push(Peer {
                system_id,
                component_id,
                last_heartbeat: now,
            }),
        }
        true
    }

    /// Whether any ground station was ever heard.
    pub fn ever_seen(&self) -> bool {
        !self.peers.is_empty()
    }

    /// Time since the last heartbeat of any ground station, `None` if none was ever heard.
    pub fn since_last(&self, now: Instant) -> Option<Duration> {
        self.peers
            .iter()
            .map(|p| now.saturating_duration_since(p.last_heartbeat))
            .min()
    }

    /// Every station heard, with its last heartbeat.
    pub fn peers(&self) -> &[Peer] {
        &self.peers
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::{HEARTBEAT_DATA, MavModeFlag};
    use crate::gcs::test_util::{from, gcs};

    fn heartbeat(mavtype: MavType) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            mavtype,
            base_mode: MavModeFlag::empty(),
            ..Default::default()
        })
    }

    #[test]
    fn ground_station_heartbeats_are_timed() {
        let t0 = Instant::now();
        let mut peers = PeerMonitor::new();
        assert!(!peers.ever_seen());
        assert_eq!(peers.since_last(t0), None);
        assert!(peers.observe(&gcs(), &heartbeat(MavType::MAV_TYPE_GCS), t0));
        let t1 = t0 + Duration::from_millis(300);
        // A companion computer of another system does not count.
        assert!(!peers.observe(
            &from(2, 191),
            &heartbeat(MavType::MAV_TYPE_ONBOARD_CONTROLLER),
            t1
        ));
        assert!(peers.observe(&from(254, 190), &heartbeat(MavType::MAV_TYPE_GCS), t1));
        assert_eq!(
            peers.since_last(t1 + Duration::from_secs(1)),
            Some(Duration::from_secs(1))
        );
        assert_eq!(peers.peers().len(), 2);
        assert!(peers.observe(&gcs(), &heartbeat(MavType::MAV_TYPE_GCS), t1));
        assert_eq!(peers.peers().len(), 2);
    }

    #[test]
    fn our_own_components_are_not_ground_stations() {
        let mut peers = PeerMonitor::new();
        let now = Instant::now();
        assert!(!peers.observe(&from(1, 100), &heartbeat(MavType::MAV_TYPE_CAMERA), now));
        assert!(peers.observe(&from(1, 190), &heartbeat(MavType::MAV_TYPE_GCS), now));
    }
}
