//! The HAL link under abuse: 10,000 sensor frames one way and their motor commands the other,
//! over a real pty pair and over UDP, with one frame in ten corrupted and random bytes between
//! frames. Nothing panics, the parsers resynchronise, and the counters report the bad frames.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use hal::dialect::MavMessage;
use hal::{MotorCommand, SensorFrame, wire};
use link::{Address, FrameReader, FrameWriter, Transport, UdpMode, UdpTransport};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FRAMES: u64 = 10_000;
const END: u64 = u64::MAX;

/// Junk, then the frame (corrupted when asked: one byte after the start marker flipped).
fn dirty(rng: &mut ChaCha8Rng, frame: &[u8], corrupt: bool) -> Vec<u8> {
    let junk_len = rng.random_range(0..12);
    let mut out: Vec<u8> = (0..junk_len).map(|_| rng.random()).collect();
    let start = out.len();
    out.extend_from_slice(frame);
    if corrupt {
        let at = start + rng.random_range(1..frame.len());
        out[at] ^= 1 << rng.random_range(0..8);
    }
    out
}

struct Outcome {
    board_got: u64,
    board_bad: u64,
    autopilot_got: u64,
    autopilot_bad: u64,
    times_ok: bool,
}

/// The board side sends frames (at most `window` ahead of the replies it has seen); the
/// autopilot side answers every good frame.
fn exchange(mut board: Box<dyn Transport>, mut autopilot: Box<dyn Transport>) -> Outcome {
    // How many frames the autopilot side has taken in, so the board side stays a window ahead
    // (a stream has no flow control here and UDP drops what overflows a socket buffer).
    let processed = Arc::new(AtomicU64::new(0));
    let taken = processed.clone();
    let autopilot_thread = std::thread::spawn(move || {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut reader = FrameReader::<MavMessage>::new();
        let mut writer = FrameWriter::new(1, 1);
        let mut got = 0u64;
        let mut replies = 0u64;
        let mut expected_time = 0u64;
        let mut times_ok = true;
        // A UDP board learns our address from what we send first.
        autopilot.send(writer.encode(&wire::heartbeat())).unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut buf = [0u8; 4096];
        'outer: while Instant::now() < deadline {
            let n = autopilot.recv(&mut buf, Duration::from_millis(5)).unwrap();
            reader.push(&buf[..n]);
            while let Some(received) = reader.next_message() {
                let MavMessage::BALLBOT_SENSOR(data) = received.message else {
                    continue;
                };
                let frame = wire::sensor_frame(&data);
                let command = MotorCommand {
                    time_us: frame.time_us,
                    step_rate: [1.0, 2.0, 3.0],
                    enable: true,
                };
                if frame.time_us == END {
                    autopilot
                        .send(writer.encode(&wire::motor_message(&command)))
                        .unwrap();
                    break 'outer;
                }
                got += 1;
                taken.store(got, Ordering::Release);
                // Frames arrive in order; the missing ones are exactly the corrupted ones.
                while expected_time % 10 == 9 {
                    expected_time += 1;
                }
                times_ok &= frame.time_us == expected_time;
                expected_time += 1;
                replies += 1;
                let bytes = writer.encode(&wire::motor_message(&command)).to_vec();
                autopilot
                    .send(&dirty(&mut rng, &bytes, replies.is_multiple_of(10)))
                    .unwrap();
            }
        }
        // Hand the transport back so its end stays open until the board side is done.
        (got, reader.stats().bad_frames(), times_ok, autopilot)
    });

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut reader = FrameReader::<MavMessage>::new();
    let mut writer = FrameWriter::new(1, 158);
    let mut sent = 0u64;
    let mut got = 0u64;
    let mut end_seen = false;
    let mut buf = [0u8; 4096];
    let deadline = Instant::now() + Duration::from_secs(60);
    // Wait for the heartbeat (UDP needs it; on a pty it is simply read and ignored).
    while reader.stats().frames == 0 && Instant::now() < deadline {
        let n = board.recv(&mut buf, Duration::from_millis(5)).unwrap();
        reader.push(&buf[..n]);
        while reader.next_message().is_some() {}
    }
    while !end_seen && Instant::now() < deadline {
        let good_sent = sent - sent / 10;
        let in_flight = good_sent.saturating_sub(processed.load(Ordering::Acquire));
        if sent < FRAMES && in_flight < 32 {
            let frame = SensorFrame {
                time_us: sent,
                tilt: [0.01, -0.02],
                ..SensorFrame::default()
            };
            let bytes = writer.encode(&wire::sensor_message(&frame)).to_vec();
            board
                .send(&dirty(&mut rng, &bytes, sent % 10 == 9))
                .unwrap();
            sent += 1;
            if sent == FRAMES {
                let end = SensorFrame {
                    time_us: END,
                    ..SensorFrame::default()
                };
                board
                    .send(writer.encode(&wire::sensor_message(&end)))
                    .unwrap();
            }
        }
        let n = board.recv(&mut buf, Duration::from_micros(200)).unwrap();
        reader.push(&buf[..n]);
        while let Some(received) = reader.next_message() {
            if let MavMessage::BALLBOT_MOTOR(data) = received.message {
                if data.time_usec == END {
                    end_seen = true;
                } else {
                    got += 1;
                }
            }
        }
    }
    let (autopilot_got, autopilot_bad, times_ok, _autopilot) = autopilot_thread.join().unwrap();
    Outcome {
        board_got: got,
        board_bad: reader.stats().bad_frames(),
        autopilot_got,
        autopilot_bad,
        times_ok,
    }
}

fn check(outcome: Outcome) {
    assert_eq!(outcome.autopilot_got, 9_000, "good sensor frames");
    assert!(
        outcome.times_ok,
        "the good frames are exactly the uncorrupted ones, in order"
    );
    assert!(
        outcome.autopilot_bad >= 1_000,
        "bad sensor frames counted: {}",
        outcome.autopilot_bad
    );
    assert_eq!(
        outcome.board_got, 8_100,
        "good motor commands (every tenth reply corrupted)"
    );
    assert!(
        outcome.board_bad >= 900,
        "bad motor frames counted: {}",
        outcome.board_bad
    );
}

#[test]
fn a_pty_link_survives_corruption_and_counts_it() {
    let (board, autopilot) = tests::pty_pair();
    check(exchange(Box::new(board), Box::new(autopilot)));
}

#[test]
fn a_udp_link_survives_corruption_and_counts_it() {
    let board = UdpTransport::open(&Address::Udp {
        mode: UdpMode::In,
        host: "127.0.0.1".into(),
        port: 0,
    })
    .unwrap();
    let port = board.local_addr().unwrap().port();
    let autopilot = UdpTransport::open(&Address::Udp {
        mode: UdpMode::Out,
        host: "127.0.0.1".into(),
        port,
    })
    .unwrap();
    check(exchange(Box::new(board), Box::new(autopilot)));
}

#[test]
fn a_missing_serial_device_is_named() {
    let err = link::open(&"serial:/dev/nonexistent:921600".parse().unwrap())
        .err()
        .expect("no such device")
        .to_string();
    assert!(err.contains("/dev/nonexistent"), "{err}");
}

#[test]
fn the_real_time_emulator_measures_answers_and_ignores_frames_nobody_could_receive() {
    use hal::{Board, MavlinkBoard, Pacing};
    let (board_end, autopilot_end) = tests::pty_pair();
    let emulator =
        tests::EmulatorThread::start(tests::plant_at([0.0; 2], 3), board_end, Pacing::RealTime);
    let mut board = MavlinkBoard::new(Box::new(autopilot_end), Duration::from_millis(500));
    for _ in 0..200 {
        board.read_frame().unwrap();
        board.write_command(&MotorCommand::default()).unwrap();
    }
    // The autopilot goes away; the board keeps its clock for a second more (200 frames).
    drop(board);
    std::thread::sleep(Duration::from_secs(1));
    let (report, _) = emulator.finish();
    let answered = report.answer_latency.count();
    assert!(
        (150..=201).contains(&answered),
        "{answered} answers: {report:?}"
    );
    assert!(report.send_failures > 100, "{report:?}");
    // Frames sent after the end closed are not waiting for an answer. (Bounds this loose
    // because real time on a loaded machine may delay some answers past the next frame.)
    assert!(report.unanswered < 60, "{} unanswered", report.unanswered);
    assert!(report.answer_latency.quantile_us(0.5).unwrap() < 5_000.0);
}
