//! Fuzzed frames into the ground-station port of a running SITL, and noise on the HAL link of a
//! run against the emulated board: the control loop does not notice (the same motor commands
//! bit for bit as a clean run with the same seed, the tick within its budget) and every bad
//! frame is counted.
//!
//! GIVEN two seeded SITL runs holding in LQR with a TCP ground-station endpoint, WHEN a client
//! streams corrupted frames (every message of the common dialect with a bit or two flipped,
//! random bytes) into one of them for the whole run, THEN the runs' motor commands are the same
//! and the endpoint counted at least one bad frame for each corrupted one.

use std::io::Write;
use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use autopilot::Mode;
use autopilot::gcs::{GcsOptions, GroundStations, LinkReport};
use autopilot::hub::Hub;
use autopilot::runtime::{RunSummary, Speed, run};
use hal::{Board, MavlinkBoard, Pacing, SimBoard};
use tests::fuzz::Inputs;
use tests::{hold_in, lqr_core, plant_at, truth_model};

/// What the blaster sent: bytes, corrupted frames.
#[derive(Debug, Default, Clone, Copy)]
struct Sent {
    bytes: u64,
    frames: u64,
}

/// Vehicle seconds of each run, 20 unless `FUZZ_SITL_SECONDS` says otherwise (at ten times real
/// time: 2 s of blasting, about two million frames here; 100 s gives about ten million).
fn seconds() -> f64 {
    std::env::var("FUZZ_SITL_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0)
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// Streams corrupted frames to `port` until `stop` (or 120 s, a deadline for a run that hangs).
fn blast(port: u16, stop: Arc<AtomicBool>) -> Sent {
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut stream = loop {
        match TcpStream::connect(("127.0.0.1", port)) {
            Ok(s) => break s,
            Err(e) => {
                assert!(Instant::now() < deadline, "cannot connect: {e}");
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    };
    stream
        .set_write_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let mut inputs = Inputs::new(0xb1a5);
    let mut sent = Sent::default();
    while !stop.load(Ordering::Relaxed) && Instant::now() < deadline {
        let (bytes, frames) = inputs.corrupted();
        // A write cut short by the timeout would cut a frame: count only whole writes.
        match stream.write_all(&bytes) {
            Ok(()) => {
                sent.bytes += bytes.len() as u64;
                sent.frames += frames;
            }
            Err(_) => break,
        }
    }
    sent
}

fn sitl(fuzzed: bool) -> (RunSummary, LinkReport, Sent) {
    let plant = plant_at([2.0, -1.0], 31);
    let mut core = lqr_core(truth_model(&plant));
    let mut board = SimBoard::new(plant);
    let port = free_port();
    let options = GcsOptions {
        endpoints: vec![format!("tcpin:127.0.0.1:{port}").parse().unwrap()],
        ..GcsOptions::default()
    };
    let mut hub = Hub::default();
    let stations = GroundStations::start(&options, &mut hub, core.params(), |_, _| None)
        .expect("the endpoint");
    let stop = Arc::new(AtomicBool::new(false));
    let blaster = fuzzed.then(|| {
        let stop = stop.clone();
        std::thread::spawn(move || blast(port, stop))
    });
    let mut config = hold_in(Mode::Lqr, seconds());
    config.speed = Speed::Factor(10.0);
    let summary = run(&mut board, &mut core, &config, Some(&hub), |_, _| {}).expect("the run");
    stop.store(true, Ordering::Relaxed);
    let sent = blaster.map_or(Sent::default(), |b| b.join().expect("the blaster"));
    // Let the endpoint read what is still in flight before it stops.
    std::thread::sleep(Duration::from_millis(200));
    let link = stations.finish().remove(0);
    (summary, link, sent)
}

#[test]
fn corrupted_frames_into_a_running_sitls_ground_station_port_change_nothing_and_are_counted() {
    let (clean, clean_link, _) = sitl(false);
    let (fuzzed, link, sent) = sitl(true);
    eprintln!(
        "sent {} corrupted frames ({} bytes); the link counted {} bad frames, {} skipped bytes; \
         tick p99 {:.1} us clean, {:.1} us fuzzed; max tilt {:.3} / {:.3} deg",
        sent.frames,
        sent.bytes,
        link.bad_frames,
        link.skipped_bytes,
        clean.tick.quantile(0.99),
        fuzzed.tick.quantile(0.99),
        clean.tilt_deg.max_abs(),
        fuzzed.tilt_deg.max_abs(),
    );
    assert!(sent.frames > 1_000, "{sent:?}");
    // The control loop did not notice: the same motor commands, bit for bit.
    assert_eq!(fuzzed.motor_command_hash, clean.motor_command_hash);
    assert!(!fuzzed.fallen && fuzzed.vehicle_seconds >= seconds() - 0.01);
    // Within the 5 ms period (the tick's own time, not the blaster's: both share two cores).
    assert!(fuzzed.tick.quantile(0.99) < 5000.0);
    // Every corrupted frame was counted. Random bytes can make a frame with a valid CRC and a
    // known message id now and then (a few in tens of megabytes), as on any MAVLink link: those
    // are frames (and the motor commands above show they changed nothing).
    assert!(link.bad_frames >= sent.frames, "{link:?} for {sent:?}");
    assert!(
        link.frames - clean_link.frames <= sent.bytes / 10_000_000 + 5,
        "{link:?} for {sent:?}"
    );
}

/// A lockstep run over a pty against the emulator, which sends up to `noise` bytes of noise
/// before each frame: the run's summary, the autopilot's link counters, the noise sent.
fn over_noisy_pty(noise: usize) -> (RunSummary, link::FrameStats, u64) {
    let plant = plant_at([2.0, -1.0], 32);
    let mut core = lqr_core(truth_model(&plant));
    let (board_end, autopilot_end) = tests::pty_pair();
    let emulator = tests::EmulatorThread::with_setup(
        plant,
        board_end,
        Pacing::Lockstep {
            stall: Duration::from_millis(50),
        },
        move |e| e.set_noise(noise, 0x0153),
    );
    let mut board = MavlinkBoard::new(Box::new(autopilot_end), Duration::from_millis(500));
    let summary = run(
        &mut board,
        &mut core,
        &hold_in(Mode::Lqr, 10.0),
        None,
        |_, _| {},
    )
    .expect("the run");
    let stats = board.link_stats().expect("a link");
    let (report, _) = emulator.finish();
    (summary, stats, report.noise_bytes)
}

#[test]
fn noise_on_the_hal_link_of_a_lockstep_run_changes_nothing_and_is_counted() {
    // GIVEN the emulated board in lockstep, WHEN it sends up to 200 bytes of noise (half of
    // them starting like a frame that declares 255 bytes) before every frame
    let (clean, clean_stats, _) = over_noisy_pty(0);
    let (noisy, stats, noise) = over_noisy_pty(200);
    eprintln!(
        "{noise} noise bytes over {} frames: {} skipped, {} bad CRC, {} bad payload, {} \
         unsupported; tick p99 {:.1} us clean, {:.1} us noisy",
        stats.frames,
        stats.skipped_bytes,
        stats.bad_crc,
        stats.bad_payload,
        stats.unsupported,
        clean.tick.quantile(0.99),
        noisy.tick.quantile(0.99)
    );
    // THEN the same motor commands, no frame missed (a false start never holds one back until
    // the board's stall), the noise counted
    assert_eq!(noisy.motor_command_hash, clean.motor_command_hash);
    assert_eq!(noisy.frame_timeouts, 0);
    assert_eq!(stats.frames, clean_stats.frames);
    assert!(noise > 100_000, "{noise}");
    assert!(stats.skipped_bytes + stats.bad_crc > 0);
}
