//! The reader and writer together: dialect round trips, truncated extensions, signing.

use super::*;
use crate::common::{
    COMMAND_ACK_DATA, HEARTBEAT_DATA, MISSION_COUNT_DATA, MavCmd, MavMessage, MavModeFlag,
    MavResult, MavType,
};

fn key(byte: u8) -> SigningKey {
    SigningKey::from_bytes([byte; 32])
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        base_mode: MavModeFlag::empty(),
        mavlink_version: 3,
        ..Default::default()
    })
}

fn ack() -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        result: MavResult::MAV_RESULT_ACCEPTED,
        progress: 0,
        result_param2: -7,
        target_system: 255,
        target_component: 190,
    })
}

fn read_all(reader: &mut FrameReader<MavMessage>, bytes: &[u8]) -> Vec<Received<MavMessage>> {
    reader.push(bytes);
    std::iter::from_fn(|| reader.next_message()).collect()
}

#[test]
fn unsigned_frames_of_the_common_dialect_round_trip() {
    let mut writer = FrameWriter::new(1, 1);
    let mut reader = FrameReader::<MavMessage>::new();
    let got = read_all(&mut reader, writer.encode(&ack()));
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].signature, SignatureCheck::Unsigned);
    assert_eq!(got[0].message, ack());
}

#[test]
fn truncated_extension_fields_parse_as_zero() {
    // MAVLink 2 drops trailing zero bytes: this MISSION_COUNT loses its extensions
    // (mission_type, opaque_id) and the COMMAND_ACK keeps its nonzero result_param2.
    let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 3,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let mut writer = FrameWriter::new(1, 1);
    let frame = writer.encode(&count).to_vec();
    assert_eq!(
        usize::from(frame[1]),
        4,
        "payload truncated to count and targets"
    );
    let mut reader = FrameReader::<MavMessage>::new();
    let mut bytes = frame;
    bytes.extend_from_slice(writer.encode(&ack()));
    let got = read_all(&mut reader, &bytes);
    assert_eq!(got.len(), 2, "{:?}", reader.stats());
    assert_eq!(got[0].message, count);
    assert_eq!(got[1].message, ack());
}

#[test]
fn signed_frames_verify_and_replays_and_tampering_do_not() {
    let mut writer = FrameWriter::new(1, 1);
    writer.set_signing(Some(key(7)), 3);
    let first = writer.encode(&ack()).to_vec();
    assert_eq!(first[2], FLAG_SIGNED);
    assert_eq!(first[first.len() - SIGNATURE_LEN], 3, "link id");
    let second = writer.encode(&ack()).to_vec();
    let mut reader = FrameReader::<MavMessage>::new();
    reader.set_signing(Some(key(7)));

    let got = read_all(&mut reader, &first);
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].signature, SignatureCheck::Valid);
    assert!(got[0].accepted_with_key());
    // The same frame again is a replay.
    assert!(read_all(&mut reader, &first).is_empty());
    assert_eq!(reader.stats().bad_signature, 1);
    // A flipped signature bit, and a changed timestamp, do not verify.
    let mut tampered = second.clone();
    *tampered.last_mut().unwrap() ^= 1;
    assert!(read_all(&mut reader, &tampered).is_empty());
    let mut tampered = second.clone();
    let at = tampered.len() - 12;
    tampered[at] = tampered[at].wrapping_add(1);
    assert!(read_all(&mut reader, &tampered).is_empty());
    assert_eq!(reader.stats().bad_signature, 3);
    // The untouched frame still does.
    assert_eq!(read_all(&mut reader, &second).len(), 1);
    assert_eq!(reader.stats().frames, 2);
}

#[test]
fn a_tampered_payload_with_a_fixed_crc_fails_the_signature() {
    let mut writer = FrameWriter::new(1, 1);
    writer.set_signing(Some(key(7)), 0);
    let mut frame = writer.encode(&ack()).to_vec();
    frame[HEADER_LEN + 3] ^= 0x40; // result_param2
    let crc_at = HEADER_LEN + usize::from(frame[1]);
    let crc = calculate_crc(&frame[1..crc_at], MavMessage::extra_crc(77));
    frame[crc_at..crc_at + 2].copy_from_slice(&crc.to_le_bytes());
    let mut reader = FrameReader::<MavMessage>::new();
    reader.set_signing(Some(key(7)));
    assert!(read_all(&mut reader, &frame).is_empty());
    assert_eq!(reader.stats().bad_signature, 1);
    assert_eq!(reader.stats().bad_crc, 0);
}

#[test]
fn a_wrong_key_fails_and_without_a_key_signed_frames_are_unchecked() {
    let mut writer = FrameWriter::new(1, 1);
    writer.set_signing(Some(key(7)), 0);
    let frame = writer.encode(&heartbeat()).to_vec();
    let mut reader = FrameReader::<MavMessage>::new();
    reader.set_signing(Some(key(8)));
    assert!(read_all(&mut reader, &frame).is_empty());
    assert_eq!(reader.stats().bad_signature, 1);
    let mut open = FrameReader::<MavMessage>::new();
    let got = read_all(&mut open, &frame);
    assert_eq!(got[0].signature, SignatureCheck::Unchecked);
    assert!(got[0].is_signed());
}

#[test]
fn with_a_key_only_unsigned_heartbeats_pass() {
    let mut writer = FrameWriter::new(1, 1);
    let mut bytes = writer.encode(&heartbeat()).to_vec();
    bytes.extend_from_slice(writer.encode(&ack()));
    let mut reader = FrameReader::<MavMessage>::new();
    reader.set_signing(Some(key(7)));
    let got = read_all(&mut reader, &bytes);
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].signature, SignatureCheck::Unsigned);
    assert_eq!(got[0].message, heartbeat());
    assert_eq!(reader.stats().unsigned_dropped, 1);
}

#[test]
fn a_new_stream_more_than_a_minute_old_is_refused() {
    let mut writer = FrameWriter::new(1, 1);
    writer.set_signing(Some(key(7)), 0);
    let frame = writer.encode(&ack()).to_vec();
    let now = signing::timestamp_now();
    let mut late = Verifier::new(key(7), now + 61 * 100_000);
    assert_eq!(late.check(&frame), SignatureCheck::Invalid);
    let mut in_time = Verifier::new(key(7), now + 59 * 100_000);
    assert_eq!(in_time.check(&frame), SignatureCheck::Valid);
}

fn from_hex(hex: &str) -> Vec<u8> {
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect()
}

/// Signed by pymavlink 2.4.50 (key 32 x 0x07, link id 5, timestamp 0x0123456789ab):
/// COMMAND_ACK(400, ACCEPTED, 0, -7, 1, 1) from 255/190.
const PYMAVLINK_SIGNED: &str =
    "fd0a010000ffbe4d000090010000f9ffffff010194bb05ab89674523016f6cd42851d9";
/// Signed by our writer (key 32 x 0x07, link id 9) and accepted by pymavlink 2.4.50, which
/// refuses it with its last byte changed: COMMAND_ACK(400, DENIED, 0, 42, 255, 190) from 1/1.
const OURS_SIGNED: &str = "fd0a01000001014d0000900102002a000000ffbe0dd109e32ad2125122d392d07fdd10";

#[test]
fn frames_signed_by_pymavlink_verify_and_ours_keep_verifying() {
    let frame = from_hex(PYMAVLINK_SIGNED);
    let mut verifier = Verifier::new(key(7), 0);
    assert_eq!(verifier.check(&frame), SignatureCheck::Valid);
    let mut reader = FrameReader::<MavMessage>::new();
    let got = read_all(&mut reader, &frame);
    let MavMessage::COMMAND_ACK(ack) = &got[0].message else {
        panic!("{:?}", got[0].message);
    };
    assert_eq!(ack.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
    assert_eq!(ack.result_param2, -7);
    assert_eq!(got[0].header.system_id, 255);

    let mut ours = from_hex(OURS_SIGNED);
    let mut verifier = Verifier::new(key(7), 0);
    assert_eq!(verifier.check(&ours), SignatureCheck::Valid);
    *ours.last_mut().unwrap() = 0x11;
    let mut verifier = Verifier::new(key(7), 0);
    assert_eq!(verifier.check(&ours), SignatureCheck::Invalid);
}

#[test]
fn a_false_start_does_not_hold_back_a_whole_frame_behind_it() {
    // GIVEN a 0xFD in noise declaring a 255-byte payload, then a whole frame
    let mut writer = FrameWriter::new(1, 158);
    let mut bytes = vec![0xfd, 0xff, 0x00, 0x00, 0x07];
    bytes.extend_from_slice(writer.encode(&heartbeat()));
    // WHEN read
    let mut reader = FrameReader::<MavMessage>::new();
    let got = read_all(&mut reader, &bytes);
    // THEN the frame is taken at once, not after 255 more bytes, and the false start counted
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].message, heartbeat());
    let stats = reader.stats();
    assert_eq!(
        (stats.frames, stats.bad_crc, stats.skipped_bytes),
        (1, 1, 4)
    );
    // AND a frame that has not all come yet is still waited for
    let mut reader = FrameReader::<MavMessage>::new();
    let whole = writer.encode(&heartbeat()).to_vec();
    assert!(read_all(&mut reader, &whole[..whole.len() - 1]).is_empty());
    assert_eq!(read_all(&mut reader, &whole[whole.len() - 1..]).len(), 1);
    assert_eq!(reader.stats().bad_frames(), 0);
}

#[test]
fn a_tap_sees_each_frame_written_and_each_frame_accepted_but_not_the_noise_between() {
    use crate::wire_tap::{WireClock, WireTap};
    use std::sync::Arc;
    use std::sync::atomic::AtomicU64;
    let (tx, rx) = crossbeam_channel::bounded(16);
    let clock = WireClock::default();
    let dropped = Arc::new(AtomicU64::new(0));
    let mut writer = FrameWriter::new(1, 1);
    writer.set_tap(Some(WireTap::new(
        tx.clone(),
        0,
        clock.clone(),
        dropped.clone(),
    )));
    let mut reader = FrameReader::<MavMessage>::new();
    reader.set_tap(Some(WireTap::new(tx, 1, clock.clone(), dropped)));
    clock.set(5);
    let first = writer.encode(&heartbeat()).to_vec();
    clock.set(7);
    let second = writer.encode(&ack()).to_vec();
    let mut stream = vec![0xFD, 3, 0, 9];
    stream.extend_from_slice(&first);
    stream.extend_from_slice(&[1, 2, 3]);
    stream.extend_from_slice(&second);
    let mut corrupt = second.clone();
    corrupt[12] ^= 0x40;
    stream.extend_from_slice(&corrupt);
    clock.set(9);
    assert_eq!(read_all(&mut reader, &stream).len(), 2);
    assert_eq!(
        reader.last_frame(),
        Some(&second[..]),
        "the last frame returned"
    );
    let tapped: Vec<_> = rx
        .try_iter()
        .map(|f| (f.channel, f.time_us, f.bytes().to_vec()))
        .collect();
    assert_eq!(
        tapped,
        vec![
            (0, 5, first.clone()),
            (0, 7, second.clone()),
            (1, 9, first),
            (1, 9, second)
        ]
    );
}
