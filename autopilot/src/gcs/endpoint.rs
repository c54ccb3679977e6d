//! One ground-station link: a thread that speaks MAVLink 2 (common dialect) on one transport,
//! runs `link`'s protocol services, turns what a ground station asks into core commands
//! through the hub, and turns the hub's samples and events into telemetry.
//!
//! Telemetry streams are scheduled on vehicle time (the board's clock, so a stream asked at
//! 50 Hz gives 50 messages per vehicle second); HEARTBEAT is on the wall clock, so a ground
//! station still sees the vehicle when the board has gone silent.

// PING is superseded by TIMESYNC, but MAVSDK still pings to measure the link.
#![allow(deprecated)]

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

use crossbeam_channel::Receiver;
use link::common::{MavMessage, MavResult, MavSeverity, PING_DATA};
use link::gcs::{
    CommandDedup, CommandRequest, Identity, MissionConfig, MissionServer, ParamEvent, ParamServer,
    PeerMonitor, StreamTable, UnknownCommand,
};
use link::{FrameReader, FrameWriter, SigningKey, Transport};

use super::mission::{MissionPath, Progress, mission_path};
use super::params::ParamMirror;
mod answers;
mod events;

use super::vehicle::{COMPONENT_ID, SYSTEM_ID, Vehicle, status_text};
use crate::hub::HubClient;
use crate::mode::{Command, Outcome};
use crate::{P, Params};

/// Message ids we stream, with their default intervals (µs).
const STREAMS: [(u32, Option<u32>); 7] = [
    (0, Some(1_000_000)),   // HEARTBEAT (wall clock)
    (1, Some(1_000_000)),   // SYS_STATUS
    (2, Some(1_000_000)),   // SYSTEM_TIME
    (30, Some(50_000)),     // ATTITUDE, 20 Hz
    (32, Some(100_000)),    // LOCAL_POSITION_NED, 10 Hz
    (42, Some(1_000_000)),  // MISSION_CURRENT
    (436, Some(1_000_000)), // CURRENT_MODE
];

/// Messages REQUEST_MESSAGE can ask for besides the streamed ones.
const AUTOPILOT_VERSION: u32 = 148;
const AVAILABLE_MODES: u32 = 435;
const AVAILABLE_MODES_MONITOR: u32 = 437;

/// How long a command waits for the control loop's answer.
const ANSWER_WITHIN: Duration = Duration::from_secs(2);
/// Parameters sent per loop turn while a list is requested.
const PARAMS_PER_TURN: usize = 5;

/// What one link did, for the report.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkReport {
    /// The address.
    pub address: String,
    /// Frames received whole.
    pub frames: u64,
    /// Frames lost to corruption (bad CRC, unknown message, unsupported flags).
    pub bad_frames: u64,
    /// Bytes skipped looking for frames.
    pub skipped_bytes: u64,
    /// Frames dropped for want of a valid signature (signing on).
    pub unsigned_dropped: u64,
    /// Of those, frames whose signature was wrong or replayed.
    pub bad_signature: u64,
    /// Telemetry samples this link was too slow to take.
    pub samples_dropped: u64,
    /// Messages sent.
    pub sent: u64,
    /// Sends that failed (nobody listening, a full buffer).
    pub send_errors: u64,
    /// Commands answered.
    pub commands: u64,
}

/// How to run one link.
pub struct EndpointConfig {
    /// The opened transport.
    pub transport: Box<dyn Transport>,
    /// Its address, for messages.
    pub address: String,
    /// Signing key (then unsigned frames other than HEARTBEAT and RADIO_STATUS are dropped).
    pub key: Option<SigningKey>,
    /// Our link id in signatures.
    pub link_id: u8,
    /// Whether SETUP_SIGNING is accepted here (a local link, not a radio).
    pub secure: bool,
    /// The parameter file PREFLIGHT_STORAGE saves to and loads from.
    pub param_file: Option<PathBuf>,
    /// Where a copy of the link's traffic goes (the flight log), if anywhere.
    pub taps: Option<link::LinkTaps>,
}

enum Waiting {
    Command(CommandRequest),
    ParamSet(P, f64),
}

struct Pending {
    waiting: Waiting,
    replies: Vec<Receiver<Outcome>>,
    outcomes: Vec<Option<Outcome>>,
    deadline: Instant,
}

/// The state of one link.
pub struct Endpoint {
    transport: Box<dyn Transport>,
    address: String,
    reader: FrameReader<MavMessage>,
    writer: FrameWriter,
    me: Identity,
    out: Vec<MavMessage>,
    client: HubClient,
    vehicle: Vehicle,
    mirror: ParamMirror,
    params: ParamServer,
    mission: MissionServer,
    mission_path: Option<MissionPath>,
    progress: Option<Progress>,
    streams: StreamTable,
    due: Vec<u32>,
    dedup: CommandDedup,
    pending: Vec<Pending>,
    peers: PeerMonitor,
    last_heartbeat: Option<Instant>,
    secure: bool,
    key: Option<SigningKey>,
    link_id: u8,
    param_file: Option<PathBuf>,
    report: LinkReport,
    last_send_warning: Option<Instant>,
    last_sent: [Option<Instant>; STREAMS.len()],
    recv_buf: Vec<u8>,
    /// The clock the traffic's copy is stamped with: the vehicle time of the last tick seen.
    wire_clock: Option<link::WireClock>,
}

fn unix_us() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

impl Endpoint {
    /// A link over `config`'s transport, for `client`, starting from `params`.
    pub fn new(config: EndpointConfig, client: HubClient, params: Params) -> Self {
        let me = Identity {
            system_id: SYSTEM_ID,
            component_id: COMPONENT_ID,
        };
        let mut reader = FrameReader::new();
        let mut writer = FrameWriter::new(SYSTEM_ID, COMPONENT_ID);
        if let Some(key) = &config.key {
            reader.set_signing(Some(key.clone()));
            writer.set_signing(Some(key.clone()), config.link_id);
        }
        let wire_clock = config.taps.map(|taps| {
            let clock = taps.clock().clone();
            reader.set_tap(Some(taps.received));
            writer.set_tap(Some(taps.sent));
            clock
        });
        let validator =
            Box::new(|items: &[link::gcs::MissionItem]| mission_path(items).map(|_| ()));
        let mission_config = MissionConfig {
            capacity: 64,
            ..MissionConfig::default()
        };
        Self {
            transport: config.transport,
            address: config.address.clone(),
            reader,
            writer,
            me,
            out: Vec::with_capacity(64),
            client,
            vehicle: Vehicle::default(),
            mirror: ParamMirror::new(params),
            params: ParamServer::new(me),
            mission: MissionServer::new(me, mission_config, validator),
            mission_path: None,
            progress: None,
            streams: StreamTable::new(&STREAMS),
            due: Vec::with_capacity(STREAMS.len()),
            dedup: CommandDedup::default(),
            pending: Vec::new(),
            peers: PeerMonitor::new(),
            last_heartbeat: None,
            secure: config.secure,
            key: config.key.clone(),
            link_id: config.link_id,
            param_file: config.param_file,
            report: LinkReport {
                address: config.address,
                ..LinkReport::default()
            },
            last_send_warning: None,
            last_sent: [None; STREAMS.len()],
            recv_buf: vec![0; 4096],
            wire_clock,
        }
    }

    /// Serves until the run ends (or `stop` is set); what the link counted.
    pub fn serve(mut self, stop: &AtomicBool) -> LinkReport {
        loop {
            self.receive(Duration::from_millis(2));
            let ended = self.take_samples();
            self.answer_pending(Instant::now());
            self.send_due(Instant::now());
            self.flush();
            if ended || stop.load(Ordering::Relaxed) {
                // What is still waiting is answered, and a last heartbeat says where the
                // vehicle ended.
                let end = Instant::now() + ANSWER_WITHIN;
                self.answer_pending(end);
                self.out.push(self.vehicle.heartbeat());
                self.flush();
                break;
            }
        }
        self.refresh_counters();
        self.report
    }

    /// Brings the report's counters up to date (SYS_STATUS reads them too).
    fn refresh_counters(&mut self) {
        let stats = self.reader.stats();
        self.report.frames = stats.frames;
        self.report.bad_frames = stats.bad_frames();
        self.report.skipped_bytes = stats.skipped_bytes;
        self.report.unsigned_dropped = stats.unsigned_dropped;
        self.report.bad_signature = stats.bad_signature;
        self.report.samples_dropped = self.client.dropped();
    }

    fn text(&mut self, severity: MavSeverity, text: &str) {
        self.out.push(status_text(severity, text));
    }

    fn receive(&mut self, wait: Duration) {
        let n = match self.transport.recv(&mut self.recv_buf, wait) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => 0,
            Err(e) => {
                tracing::warn!(link = %self.address, error = %e, "ground-station link receive failed");
                std::thread::sleep(wait);
                0
            }
        };
        let now = Instant::now();
        // The reader's buffer holds a few frames: feed it a piece at a time and parse each, so
        // a large read (a TCP burst) loses nothing.
        let mut fed = 0;
        loop {
            let piece = (n - fed).min(self.reader.space().len().max(1));
            self.reader.push(&self.recv_buf[fed..fed + piece]);
            fed += piece;
            while let Some(received) = self.reader.next_message() {
                let trusted =
                    self.key.is_none() || received.signature == link::SignatureCheck::Valid;
                self.handle(&received.header, &received.message, now, trusted);
            }
            if fed >= n {
                break;
            }
        }
        while let Some(frame) = self.reader.take_unparsed() {
            // A command id the dialect does not know: answer it all the same.
            if let Some(unknown) = UnknownCommand::decode(self.me, &frame) {
                self.report.commands += 1;
                self.flush();
                let ack = unknown.ack(MavResult::MAV_RESULT_UNSUPPORTED as u8);
                let bytes = self.writer.encode(&ack);
                match self.transport.send(bytes) {
                    Ok(()) => self.report.sent += 1,
                    Err(_) => self.report.send_errors += 1,
                }
            }
        }
        self.refresh_counters();
    }

    /// Handles one message; `trusted`: with signing on, only a signed heartbeat keeps the
    /// ground-station-loss failsafe quiet (an unsigned one is accepted, but only to be seen).
    fn handle(
        &mut self,
        header: &link::mavlink_core::MavHeader,
        message: &MavMessage,
        now: Instant,
        trusted: bool,
    ) {
        if self.peers.observe(header, message, now) && trusted {
            let _ = self.client.commander.notify(Command::GcsHeartbeat);
        }
        match self
            .params
            .handle(&self.mirror, header, message, &mut self.out)
        {
            Some(ParamEvent::Set(set)) => self.param_set(set.index, f64::from(set.value)),
            Some(ParamEvent::UnknownName(name)) => self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("no parameter {name}"),
            ),
            Some(ParamEvent::UnknownIndex(i)) => self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("no parameter at index {i}"),
            ),
            None => {}
        }
        if let Some(event) = self.mission.handle(header, message, now, &mut self.out) {
            self.mission_event(event);
        }
        if let Some(request) = CommandRequest::decode(self.me, header, message) {
            self.report.commands += 1;
            let in_flight = self.pending.iter().any(|p| match &p.waiting {
                Waiting::Command(waiting) => waiting == &request,
                Waiting::ParamSet(..) => false,
            });
            if in_flight {
                // A retry of a command the control loop has not answered yet: its ACK comes.
            } else if let Some(ack) = self.dedup.retry_ack(&request, now) {
                self.out.push(ack);
            } else {
                self.command(request, now);
            }
        }
        match message {
            MavMessage::PING(ping) if ping.target_system == 0 => {
                self.out.push(MavMessage::PING(PING_DATA {
                    time_usec: ping.time_usec,
                    seq: ping.seq,
                    target_system: u8::try_from(header.system_id).unwrap_or(0),
                    target_component: header.component_id,
                }));
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(target)
                if self
                    .me
                    .is_target(target.target_system, target.target_component) =>
            {
                self.goto(target)
            }
            MavMessage::SETUP_SIGNING(setup)
                if self
                    .me
                    .is_target(setup.target_system, setup.target_component) =>
            {
                self.setup_signing(setup.secret_key)
            }
            _ => {}
        }
    }

    fn here(&self) -> [f64; 2] {
        self.vehicle.last.map_or([0.0; 2], |s| {
            [s.telemetry.states[0][0], s.telemetry.states[1][0]]
        })
    }

    fn send_due(&mut self, now: Instant) {
        let heartbeat_every = self
            .streams
            .interval(0)
            .filter(|us| *us > 0)
            .map(|us| Duration::from_micros(us as u64));
        if let Some(every) = heartbeat_every
            && self
                .last_heartbeat
                .is_none_or(|at| now.duration_since(at) >= every)
        {
            self.out.push(self.vehicle.heartbeat());
            self.last_heartbeat = Some(now);
        }
        self.params
            .poll(&self.mirror, PARAMS_PER_TURN, &mut self.out);
        if let Some(event) = self.mission.poll(now, &mut self.out) {
            self.mission_event(event);
        }
        let Some(tick) = self.vehicle.last else {
            return;
        };
        self.due.clear();
        self.streams.due(tick.telemetry.time_us, &mut self.due);
        for k in 0..self.due.len() {
            let id = self.due[k];
            if id == 0 || (id == 42 && self.mission_path.is_none()) {
                continue;
            }
            // Faster than real time (SITL at --speed max) a stream is capped at twice its rate
            // in wall time, so a ground station is not flooded.
            let slot = STREAMS.iter().position(|(s, _)| *s == id).unwrap_or(0);
            let interval = self.streams.interval(id).unwrap_or(0).max(0) as u64;
            let min_gap = Duration::from_micros(interval / 2);
            if self.last_sent[slot].is_some_and(|at| now.duration_since(at) < min_gap) {
                continue;
            }
            if let Some(m) = self.build(id) {
                self.out.push(m);
                self.last_sent[slot] = Some(now);
            }
        }
    }

    fn flush(&mut self) {
        for message in self.out.drain(..) {
            let bytes = self.writer.encode(&message);
            match self.transport.send(bytes) {
                Ok(()) => self.report.sent += 1,
                Err(e) => {
                    self.report.send_errors += 1;
                    let quiet = e.kind() == std::io::ErrorKind::ConnectionRefused;
                    if !quiet
                        && self
                            .last_send_warning
                            .is_none_or(|at| at.elapsed() >= Duration::from_secs(5))
                    {
                        tracing::warn!(link = %self.address, error = %e, "cannot send to the ground station");
                        self.last_send_warning = Some(Instant::now());
                    }
                }
            }
        }
    }
}
