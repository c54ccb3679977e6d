//! The emulated microcontroller: the simulated plant behind the HAL dialect on a transport, so
//! the autopilot can run against it as a separate process, as it would against the real board.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use link::{FrameReader, FrameStats, FrameWriter, Transport};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::dialect::MavMessage;
use crate::wire::{self, BOARD_COMPONENT, SYSTEM_ID};
use crate::{FrameFaults, LatencyHistogram, MotorCommand, Plane, Plant};

/// How the emulator keeps time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// A frame every period of the wall clock, whatever the autopilot does (like the real board).
    RealTime,
    /// The next frame only once the last one is answered (or `stall` has passed without an
    /// answer, when the frame is sent again), so the run is as fast as the autopilot.
    Lockstep {
        /// How long to wait for an answer before sending the frame again.
        stall: Duration,
    },
}

/// What an emulator run did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EmulatorReport {
    /// Frames sent.
    pub frames_sent: u64,
    /// Motor commands received.
    pub commands: u64,
    /// Frames sent but not answered before the next one was due (real-time pacing).
    pub unanswered: u64,
    /// From sending a frame to receiving its answer (real-time pacing; the first answer only).
    pub answer_latency: LatencyHistogram,
    /// Frames whose sending failed (a full pty buffer with nobody reading, say).
    pub send_failures: u64,
    /// Noise bytes sent before the frames ([`Emulator::set_noise`]).
    pub noise_bytes: u64,
    /// The reader's counters.
    pub link: FrameStats,
    /// Whether the body had fallen when the run ended.
    pub fallen: bool,
    /// Largest true |tilt| of either plane from 2 s after the hand let go, deg.
    pub settled_max_tilt_deg: f64,
}

/// The microcontroller, emulated.
pub struct Emulator {
    plant: Plant,
    transport: Box<dyn Transport>,
    reader: FrameReader<MavMessage>,
    writer: FrameWriter,
    pacing: Pacing,
    report: EmulatorReport,
    released_at_us: Option<u64>,
    faults: FrameFaults,
    noise: Option<(usize, ChaCha8Rng)>,
    frame_bytes: Vec<u8>,
}

fn peer_absent(err: &io::Error) -> bool {
    // A pty whose other end nobody holds open reads as EIO on Linux.
    err.raw_os_error() == Some(5)
        || matches!(
            err.kind(),
            io::ErrorKind::ConnectionRefused | io::ErrorKind::BrokenPipe
        )
}

impl Emulator {
    /// An emulator of `plant` on `transport`.
    pub fn new(plant: Plant, transport: Box<dyn Transport>, pacing: Pacing) -> Self {
        Self {
            plant,
            transport,
            reader: FrameReader::new(),
            writer: FrameWriter::new(SYSTEM_ID, BOARD_COMPONENT),
            pacing,
            report: EmulatorReport::default(),
            released_at_us: None,
            faults: FrameFaults::none(),
            noise: None,
            frame_bytes: Vec::with_capacity(1024),
        }
    }

    /// Sends up to `bytes` of seeded noise before each frame (a noisy serial line): random
    /// bytes, often with a false frame start declaring a long payload. In
    /// [`EmulatorReport::noise_bytes`].
    pub fn set_noise(&mut self, bytes: usize, seed: u64) {
        self.noise = (bytes > 0).then(|| (bytes, ChaCha8Rng::seed_from_u64(seed)));
    }

    /// Puts faults into the frames it sends (a clock that goes back, counts that jump), at
    /// times of the plant's clock.
    pub fn set_faults(&mut self, faults: FrameFaults) {
        self.faults = faults;
    }

    /// The plant (for truth after a run).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Sends the plant's frame; whether it went out.
    fn send_frame(&mut self) -> bool {
        self.watch_tilt();
        let mut frame = self.plant.frame();
        self.faults.apply(&mut frame);
        self.frame_bytes.clear();
        if let Some((max, rng)) = &mut self.noise {
            let n = rng.random_range(0..=*max);
            let start = self.frame_bytes.len();
            self.frame_bytes.resize(start + n, 0);
            rng.fill_bytes(&mut self.frame_bytes[start..]);
            if n >= 3 && rng.random_bool(0.5) {
                // A false start declaring more bytes than the noise holds.
                self.frame_bytes[start..start + 3].copy_from_slice(&[0xfd, 0xff, 0]);
            }
            self.report.noise_bytes += n as u64;
        }
        self.frame_bytes
            .extend_from_slice(self.writer.encode(&wire::sensor_message(&frame)));
        match self.transport.send(&self.frame_bytes) {
            Ok(()) => {
                self.report.frames_sent += 1;
                true
            }
            Err(_) => {
                self.report.send_failures += 1;
                false
            }
        }
    }

    fn watch_tilt(&mut self) {
        let now = self.plant.time_us();
        if self.plant.held() {
            self.released_at_us = None;
            return;
        }
        let released = *self.released_at_us.get_or_insert(now);
        if now >= released + 2_000_000 && !self.plant.fallen() {
            let tilt = [Plane::X, Plane::Y].map(|p| self.plant.tilt(p).abs().to_degrees());
            self.report.settled_max_tilt_deg =
                self.report.settled_max_tilt_deg.max(tilt[0].max(tilt[1]));
        }
    }

    /// Receives for at most `wait`; returns the newest motor command that arrived, if any.
    fn receive(&mut self, wait: Duration) -> io::Result<Option<MotorCommand>> {
        let mut newest = None;
        let n = match self.transport.recv(self.reader.space(), wait) {
            Ok(n) => n,
            Err(err) if peer_absent(&err) => {
                std::thread::sleep(wait.min(Duration::from_millis(5)));
                0
            }
            Err(err) => return Err(err),
        };
        self.reader.fill(n);
        while let Some(received) = self.reader.next_message() {
            if let MavMessage::BALLBOT_MOTOR(data) = received.message {
                self.report.commands += 1;
                newest = Some(wire::motor_command(&data));
            }
        }
        Ok(newest)
    }

    /// Runs until `stop` is set or `max_frames` frames have been sent.
    ///
    /// # Errors
    /// An I/O error of the transport other than an absent peer.
    pub fn run(
        &mut self,
        stop: &Arc<AtomicBool>,
        max_frames: Option<u64>,
    ) -> io::Result<EmulatorReport> {
        let period = Duration::from_secs_f64(self.plant.params().frame_period());
        let start = Instant::now();
        let mut next_due = start;
        let mut delivered = self.send_frame();
        let mut sent_at = Instant::now();
        let mut answered = false;
        while !stop.load(Ordering::Relaxed) {
            if max_frames.is_some_and(|m| self.report.frames_sent + self.report.send_failures >= m)
            {
                break;
            }
            match self.pacing {
                Pacing::Lockstep { stall } => {
                    if let Some(command) = self.receive(Duration::from_millis(2))? {
                        self.plant.command(&command);
                        self.plant.step();
                        self.send_frame();
                        sent_at = Instant::now();
                    } else if sent_at.elapsed() >= stall {
                        // Nobody answered: say it again (a new autopilot may just have come).
                        self.send_frame();
                        sent_at = Instant::now();
                    }
                }
                Pacing::RealTime => {
                    next_due += period;
                    loop {
                        let now = Instant::now();
                        // Once more without waiting when the time is up: an answer already in
                        // the buffer is in time, however late this thread woke.
                        let wait = next_due.saturating_duration_since(now);
                        if let Some(command) = self.receive(wait)? {
                            self.plant.command(&command);
                            if !answered {
                                let us = sent_at.elapsed().as_secs_f64() * 1e6;
                                self.report.answer_latency.record(us);
                            }
                            answered = true;
                        }
                        if wait.is_zero() || Instant::now() >= next_due {
                            break;
                        }
                    }
                    if delivered && !answered {
                        self.report.unanswered += 1;
                    }
                    answered = false;
                    self.plant.step();
                    delivered = self.send_frame();
                    sent_at = Instant::now();
                }
            }
        }
        // A command already on the wire when told to stop still lands: an autopilot's last one
        // disables the motors, and whoever stops the emulator after the autopilot has gone
        // should find it applied (a bounded drain: a live autopilot keeps sending).
        for _ in 0..64 {
            match self.receive(Duration::ZERO)? {
                Some(command) => self.plant.command(&command),
                None => break,
            }
        }
        self.report.link = self.reader.stats();
        self.report.fallen = self.plant.fallen();
        Ok(self.report)
    }
}
