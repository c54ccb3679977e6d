use std::time::{Duration, Instant};

use super::*;
use crate::common::{
    MISSION_CLEAR_ALL_DATA, MISSION_COUNT_DATA, MISSION_ITEM_DATA, MISSION_REQUEST_DATA,
    MISSION_REQUEST_LIST_DATA, MISSION_SET_CURRENT_DATA, MavCmd, MavFrame,
};
use crate::gcs::test_util::{ME, from, gcs};

const GCS: (u8, u8) = (255, 190);

fn server(capacity: u16) -> MissionServer {
    let config = MissionConfig {
        capacity,
        ..MissionConfig::default()
    };
    MissionServer::new(
        ME,
        config,
        Box::new(|items| {
            if items
                .iter()
                .any(|i| i.command == MavCmd::MAV_CMD_NAV_LOITER_TIME)
            {
                Err((
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    "not a waypoint".to_string(),
                ))
            } else {
                Ok(())
            }
        }),
    )
}

fn item(seq: u16, command: MavCmd) -> MissionItem {
    MissionItem {
        seq,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        command,
        current: seq == 0,
        autocontinue: true,
        params: [0.0, 2.0, 0.0, f32::from(seq)],
        x: 473_977_420 + i32::from(seq),
        y: 85_455_940,
        z: 10.0,
    }
}

fn waypoints(n: u16) -> Vec<MissionItem> {
    (0..n)
        .map(|s| item(s, MavCmd::MAV_CMD_NAV_WAYPOINT))
        .collect()
}

fn count(n: u16, mission_type: MavMissionType) -> MavMessage {
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: n,
        target_system: 1,
        target_component: 1,
        mission_type,
        opaque_id: 0,
    })
}

fn requested(m: &MavMessage) -> u16 {
    match m {
        MavMessage::MISSION_REQUEST_INT(r) => {
            assert_eq!((r.target_system, r.target_component), GCS);
            r.seq
        }
        other => panic!("not a request: {other:?}"),
    }
}

fn ack_result(m: &MavMessage) -> MavMissionResult {
    match m {
        MavMessage::MISSION_ACK(a) => {
            assert_eq!((a.target_system, a.target_component), GCS);
            a.mavtype
        }
        other => panic!("not an ack: {other:?}"),
    }
}

/// Uploads `items` answering every request; returns the last event and the last message.
fn upload(server: &mut MissionServer, items: &[MissionItem], now: Instant) -> Option<MissionEvent> {
    let mut out = Vec::new();
    let n = u16::try_from(items.len()).unwrap();
    let mut event = server.handle(&gcs(), &count(n, MISSION), now, &mut out);
    while let Some(MavMessage::MISSION_REQUEST_INT(r)) = out.pop() {
        let m = items[usize::from(r.seq)].to_message((1, 1));
        event = server.handle(&gcs(), &m, now, &mut out);
    }
    event
}

fn request_list() -> MavMessage {
    MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
        mission_type: MISSION,
    })
}

#[test]
fn an_upload_is_requested_item_by_item_validated_and_stored() {
    let (mut server, now) = (server(10), Instant::now());
    let mut out = Vec::new();
    assert_eq!(
        server.handle(&gcs(), &count(3, MISSION), now, &mut out),
        None
    );
    assert_eq!(requested(&out[0]), 0);
    for seq in 0..3 {
        out.clear();
        let event = server.handle(
            &gcs(),
            &item(seq, MavCmd::MAV_CMD_NAV_WAYPOINT).to_message((1, 1)),
            now,
            &mut out,
        );
        if seq < 2 {
            assert_eq!(requested(&out[0]), seq + 1);
            assert!(server.busy());
        } else {
            assert_eq!(event, Some(MissionEvent::Accepted(3)));
            assert_eq!(ack_result(&out[0]), MavMissionResult::MAV_MISSION_ACCEPTED);
        }
    }
    assert_eq!(server.items(), &waypoints(3)[..]);
    assert!(!server.busy());
}

#[test]
fn a_download_returns_the_uploaded_mission_unchanged() {
    let (mut server, now) = (server(10), Instant::now());
    upload(&mut server, &waypoints(4), now);
    let mut out = Vec::new();
    server.handle(&gcs(), &request_list(), now, &mut out);
    let MavMessage::MISSION_COUNT(c) = &out[0] else {
        panic!("{:?}", out[0])
    };
    assert_eq!(
        (c.count, c.target_system, c.target_component),
        (4, 255, 190)
    );
    let mut downloaded = Vec::new();
    for seq in 0..4 {
        out.clear();
        // QGroundControl asks with MISSION_REQUEST_INT, older tools with MISSION_REQUEST.
        let ask = if seq % 2 == 0 {
            request_int(seq)
        } else {
            MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
                seq,
                target_system: 1,
                target_component: 1,
                mission_type: MISSION,
            })
        };
        server.handle(&gcs(), &ask, now, &mut out);
        let MavMessage::MISSION_ITEM_INT(m) = &out[0] else {
            panic!("{:?}", out[0])
        };
        assert_eq!((m.target_system, m.target_component), GCS);
        downloaded.push(MissionItem::from_int(m));
    }
    assert!(server.busy());
    let done = ack(GCS, MavMissionResult::MAV_MISSION_ACCEPTED, MISSION);
    let MavMessage::MISSION_ACK(mut done) = done else {
        unreachable!()
    };
    (done.target_system, done.target_component) = (1, 1);
    server.handle(&gcs(), &MavMessage::MISSION_ACK(done), now, &mut out);
    assert!(!server.busy());
    assert_eq!(downloaded, waypoints(4));
}

fn request_int(seq: u16) -> MavMessage {
    MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: 1,
        target_component: 1,
        mission_type: MISSION,
    })
}

#[test]
fn a_request_beyond_the_mission_is_an_invalid_sequence() {
    let (mut server, now) = (server(10), Instant::now());
    upload(&mut server, &waypoints(2), now);
    let mut out = Vec::new();
    server.handle(&gcs(), &request_int(2), now, &mut out);
    assert_eq!(
        ack_result(&out[0]),
        MavMissionResult::MAV_MISSION_INVALID_SEQUENCE
    );
}

#[test]
fn clear_all_empties_the_mission() {
    let (mut server, now) = (server(10), Instant::now());
    upload(&mut server, &waypoints(2), now);
    let mut out = Vec::new();
    let clear = |mission_type| {
        MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
            target_system: 1,
            target_component: 1,
            mission_type,
        })
    };
    let fence = clear(MavMissionType::MAV_MISSION_TYPE_FENCE);
    assert_eq!(server.handle(&gcs(), &fence, now, &mut out), None);
    assert_eq!(
        server.items().len(),
        2,
        "clearing the fence keeps the mission"
    );
    let event = server.handle(&gcs(), &clear(MISSION), now, &mut out);
    assert_eq!(event, Some(MissionEvent::Cleared));
    assert!(
        out.iter()
            .all(|m| ack_result(m) == MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    assert!(server.items().is_empty());
    let MavMessage::MISSION_CURRENT(c) = server.mission_current(MissionState::MISSION_STATE_ACTIVE)
    else {
        unreachable!()
    };
    assert_eq!(
        (c.total, c.mission_state),
        (0, MissionState::MISSION_STATE_NO_MISSION)
    );
}

#[test]
fn a_lost_request_is_sent_again_after_the_timeout() {
    let (mut server, t0) = (server(10), Instant::now());
    let mut out = Vec::new();
    server.handle(&gcs(), &count(2, MISSION), t0, &mut out);
    out.clear();
    let timeout = MissionConfig::default().item_timeout;
    assert_eq!(server.poll(t0 + timeout / 2, &mut out), None);
    assert!(out.is_empty());
    server.poll(t0 + timeout, &mut out);
    assert_eq!(requested(&out[0]), 0, "the lost request again");
    // The station answers the second request and the upload goes on.
    out.clear();
    let t1 = t0 + timeout + Duration::from_millis(10);
    server.handle(&gcs(), &waypoints(2)[0].to_message((1, 1)), t1, &mut out);
    assert_eq!(requested(&out[0]), 1);
}

#[test]
fn an_out_of_sequence_item_requests_the_expected_one() {
    let (mut server, now) = (server(10), Instant::now());
    let mut out = Vec::new();
    server.handle(&gcs(), &count(3, MISSION), now, &mut out);
    out.clear();
    server.handle(&gcs(), &waypoints(3)[1].to_message((1, 1)), now, &mut out);
    assert_eq!(requested(&out[0]), 0);
}

#[test]
fn a_silent_station_makes_the_upload_give_up() {
    let (mut server, t0) = (server(10), Instant::now());
    upload(&mut server, &waypoints(1), t0);
    let mut out = Vec::new();
    server.handle(&gcs(), &count(2, MISSION), t0, &mut out);
    let config = MissionConfig::default();
    let mut t = t0;
    for _ in 0..config.retries {
        t += config.item_timeout;
        out.clear();
        assert_eq!(server.poll(t, &mut out), None);
        assert_eq!(requested(&out[0]), 0);
    }
    out.clear();
    t += config.item_timeout;
    assert_eq!(server.poll(t, &mut out), Some(MissionEvent::UploadAborted));
    assert_eq!(
        ack_result(&out[0]),
        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED
    );
    assert!(!server.busy());
    assert_eq!(server.items(), &waypoints(1)[..], "the old mission stays");
}

#[test]
fn too_many_items_are_refused_at_once() {
    let (mut server, now) = (server(3), Instant::now());
    let mut out = Vec::new();
    let event = server.handle(&gcs(), &count(4, MISSION), now, &mut out);
    assert_eq!(
        event,
        Some(MissionEvent::Rejected(
            MavMissionResult::MAV_MISSION_NO_SPACE
        ))
    );
    assert_eq!(out.len(), 1);
    assert_eq!(ack_result(&out[0]), MavMissionResult::MAV_MISSION_NO_SPACE);
    assert!(!server.busy());
}

#[test]
fn the_validator_refuses_an_unsupported_item() {
    let (mut server, now) = (server(10), Instant::now());
    upload(&mut server, &waypoints(2), now);
    let mut items = waypoints(3);
    items[2].command = MavCmd::MAV_CMD_NAV_LOITER_TIME;
    let event = upload(&mut server, &items, now);
    let unsupported = MavMissionResult::MAV_MISSION_UNSUPPORTED;
    assert_eq!(event, Some(MissionEvent::Rejected(unsupported)));
    assert_eq!(server.items(), &waypoints(2)[..]);
}

#[test]
fn other_mission_types_are_empty_and_not_uploadable() {
    let (mut server, now) = (server(10), Instant::now());
    let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
    let mut out = Vec::new();
    let event = server.handle(&gcs(), &count(2, fence), now, &mut out);
    assert_eq!(
        event,
        Some(MissionEvent::Rejected(
            MavMissionResult::MAV_MISSION_UNSUPPORTED
        ))
    );
    let MavMessage::MISSION_ACK(a) = &out[0] else {
        unreachable!()
    };
    assert_eq!(a.mission_type, fence);
    out.clear();
    let list = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_RALLY,
    });
    server.handle(&gcs(), &list, now, &mut out);
    let MavMessage::MISSION_COUNT(c) = &out[0] else {
        unreachable!()
    };
    assert_eq!(
        (c.count, c.mission_type),
        (0, MavMissionType::MAV_MISSION_TYPE_RALLY)
    );
    assert!(!server.busy());
}

#[test]
fn legacy_mission_items_are_accepted() {
    let (mut server, now) = (server(10), Instant::now());
    let mut out = Vec::new();
    server.handle(&gcs(), &count(1, MISSION), now, &mut out);
    let legacy = MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
        x: 47.5,
        y: 8.5,
        z: 10.0,
        seq: 0,
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        ..Default::default()
    });
    let event = server.handle(&gcs(), &legacy, now, &mut out);
    assert_eq!(event, Some(MissionEvent::Accepted(1)));
    assert_eq!(
        (server.items()[0].x, server.items()[0].y),
        (475_000_000, 85_000_000)
    );
}

#[test]
fn a_lost_final_ack_is_sent_again_when_the_last_item_comes_again() {
    let (mut server, now) = (server(10), Instant::now());
    let items = waypoints(2);
    upload(&mut server, &items, now);
    let mut out = Vec::new();
    assert_eq!(
        server.handle(&gcs(), &items[1].to_message((1, 1)), now, &mut out),
        None
    );
    assert_eq!(ack_result(&out[0]), MavMissionResult::MAV_MISSION_ACCEPTED);
}

#[test]
fn a_second_station_is_denied_during_an_upload() {
    let (mut server, now) = (server(10), Instant::now());
    let mut out = Vec::new();
    server.handle(&gcs(), &count(2, MISSION), now, &mut out);
    out.clear();
    let event = server.handle(&from(254, 190), &count(2, MISSION), now, &mut out);
    assert_eq!(
        event,
        Some(MissionEvent::Rejected(MavMissionResult::MAV_MISSION_DENIED))
    );
    let MavMessage::MISSION_ACK(a) = &out[0] else {
        unreachable!()
    };
    assert_eq!(a.target_system, 254);
    assert!(server.busy());
}

#[test]
fn set_current_and_progress_messages() {
    let (mut server, now) = (server(10), Instant::now());
    upload(&mut server, &waypoints(3), now);
    let set = |seq| {
        MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
            seq,
            target_system: 1,
            target_component: 1,
        })
    };
    let mut out = Vec::new();
    assert_eq!(
        server.handle(&gcs(), &set(2), now, &mut out),
        Some(MissionEvent::CurrentSet(2))
    );
    assert_eq!(
        server.handle(&gcs(), &set(3), now, &mut out),
        Some(MissionEvent::InvalidCurrent(3))
    );
    assert_eq!(server.current(), 2);
    let MavMessage::MISSION_CURRENT(c) = server.mission_current(MissionState::MISSION_STATE_ACTIVE)
    else {
        unreachable!()
    };
    assert_eq!(
        (c.seq, c.total, c.mission_state),
        (2, 3, MissionState::MISSION_STATE_ACTIVE)
    );
    let MavMessage::MISSION_ITEM_REACHED(r) = MissionServer::item_reached(1) else {
        unreachable!()
    };
    assert_eq!(r.seq, 1);
}
