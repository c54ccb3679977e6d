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
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

use crossbeam_channel::Receiver;
use link::common::{MavMessage, MavResult, MavSeverity, MissionState, PING_DATA};
use link::gcs::{
    CommandDedup, CommandRequest, Identity, MissionConfig, MissionEvent, MissionServer, ParamEvent,
    ParamServer, PeerMonitor, StreamTable, UnknownCommand,
};
use link::{FrameReader, FrameWriter, SigningKey, Transport};

use super::commands::{Context, Plan, plan, result_of};
use super::mission::{MissionPath, Progress, mission_path};
use super::params::ParamMirror;
use super::vehicle::{self, COMPONENT_ID, LinkCounters, SYSTEM_ID, Vehicle, status_text};
use crate::hub::{HubClient, RunEvent, Sample};
use crate::mode::{Command, Event, Outcome};
use crate::mpc::waypoints::WaypointPath;
use crate::{Mode, P, Params};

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
    mission_refusal: Arc<std::sync::Mutex<Option<String>>>,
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
        let refusal = Arc::new(std::sync::Mutex::new(None));
        let reason = refusal.clone();
        let validator = Box::new(move |items: &[link::gcs::MissionItem]| {
            mission_path(items).map(|_| ()).map_err(|(result, why)| {
                if let Ok(mut slot) = reason.lock() {
                    *slot = Some(why);
                }
                result
            })
        });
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
            mission_refusal: refusal,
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
        let stats = self.reader.stats();
        self.report.frames = stats.frames;
        self.report.bad_frames = stats.bad_frames();
        self.report.skipped_bytes = stats.skipped_bytes;
        self.report.unsigned_dropped = stats.unsigned_dropped;
        self.report.bad_signature = stats.bad_signature;
        self.report.samples_dropped = self.client.dropped();
        self.report
    }

    fn counters(&self) -> LinkCounters {
        let stats = self.reader.stats();
        LinkCounters {
            bad_frames: stats.bad_frames(),
            unsigned_dropped: stats.unsigned_dropped,
            samples_dropped: self.client.dropped(),
        }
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

    fn param_set(&mut self, index: usize, value: f64) {
        let Some(p) = ParamMirror::param(index) else {
            return;
        };
        // A limit that a float32 cannot hold exactly arrives rounded: take it as the limit.
        let spec = p.spec();
        let value = [spec.min, spec.max]
            .into_iter()
            .find(|limit| *limit as f32 == value as f32)
            .unwrap_or(value);
        if let Err(why) = self.mirror.check(p, value) {
            self.refuse_param(p, &why);
            return;
        }
        match self.client.commander.send(Command::SetParam(p, value)) {
            Ok(reply) => self.pending.push(Pending {
                waiting: Waiting::ParamSet(p, value),
                replies: vec![reply],
                outcomes: vec![None],
                deadline: Instant::now() + ANSWER_WITHIN,
            }),
            Err(e) => self.refuse_param(p, &format!("{}: {e}", p.spec().name)),
        }
    }

    fn refuse_param(&mut self, p: P, why: &str) {
        if let Some(value) = self
            .params
            .value_message(&self.mirror, ParamMirror::index(p))
        {
            self.out.push(value);
        }
        self.text(MavSeverity::MAV_SEVERITY_WARNING, why);
    }

    fn mission_event(&mut self, event: MissionEvent) {
        match event {
            MissionEvent::Accepted(n) => {
                self.mission_path = mission_path(self.mission.items()).ok();
                self.progress = None;
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("mission of {n} items accepted"),
                );
            }
            MissionEvent::Rejected(result) => {
                let why = self
                    .mission_refusal
                    .lock()
                    .ok()
                    .and_then(|mut slot| slot.take())
                    .unwrap_or_else(|| format!("{result:?}"));
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("mission refused: {why}"),
                );
            }
            MissionEvent::UploadAborted => {
                self.text(MavSeverity::MAV_SEVERITY_WARNING, "mission upload given up")
            }
            MissionEvent::Cleared => {
                self.mission_path = None;
                self.progress = None;
            }
            MissionEvent::CurrentSet(_) => {
                let state = self.mission_state();
                self.out.push(self.mission.mission_current(state));
            }
            MissionEvent::InvalidCurrent(seq) => self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("the mission has no item {seq}"),
            ),
        }
    }

    fn mission_state(&self) -> MissionState {
        match (&self.mission_path, &self.progress) {
            (None, _) => MissionState::MISSION_STATE_NO_MISSION,
            (Some(_), None) => MissionState::MISSION_STATE_NOT_STARTED,
            (Some(_), Some(p)) if p.complete() => MissionState::MISSION_STATE_COMPLETE,
            (Some(_), Some(_)) => MissionState::MISSION_STATE_ACTIVE,
        }
    }

    fn here(&self) -> [f64; 2] {
        self.vehicle.last.map_or([0.0; 2], |s| {
            [s.telemetry.states[0][0], s.telemetry.states[1][0]]
        })
    }

    fn command(&mut self, request: CommandRequest, now: Instant) {
        let speed = self.mirror.values().get(P::MIS_SPEED);
        let mission = self
            .mission_path
            .as_ref()
            .map(|m| m.path(self.here(), speed));
        let plan = plan(
            &request,
            Context {
                mission: mission.as_ref(),
            },
        );
        let starts_mission =
            matches!(&plan, Plan::Core(c) if c.iter().any(|c| matches!(c, Command::FlyPath(_))));
        let result = match plan {
            Plan::Core(commands) => {
                let mut replies = Vec::with_capacity(commands.len());
                for command in commands {
                    match self.client.commander.send(command) {
                        Ok(reply) => replies.push(reply),
                        Err(e) => {
                            return self.ack(
                                &request,
                                MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                                Some(&e.to_string()),
                                now,
                            );
                        }
                    }
                }
                if starts_mission {
                    self.progress = self
                        .mission_path
                        .clone()
                        .map(|m| Progress::new(m, self.mirror.values().get(P::MIS_ACC_RAD)));
                }
                let n = replies.len();
                self.pending.push(Pending {
                    waiting: Waiting::Command(request),
                    replies,
                    outcomes: vec![None; n],
                    deadline: now + ANSWER_WITHIN,
                });
                return;
            }
            Plan::SetInterval(id, us) => match self.streams.set_interval(id, us) {
                Ok(()) => (MavResult::MAV_RESULT_ACCEPTED, None),
                Err(e) => (MavResult::MAV_RESULT_DENIED, Some(e.to_string())),
            },
            Plan::GetInterval(id) => match self.streams.message_interval(id) {
                Some(m) => {
                    self.out.push(m);
                    (MavResult::MAV_RESULT_ACCEPTED, None)
                }
                None => (
                    MavResult::MAV_RESULT_DENIED,
                    Some(format!("message {id} is not streamed")),
                ),
            },
            Plan::RequestMessage(id, index) => {
                if self.one_message(id, index) {
                    (MavResult::MAV_RESULT_ACCEPTED, None)
                } else {
                    (
                        MavResult::MAV_RESULT_DENIED,
                        Some(format!("message {id} cannot be requested")),
                    )
                }
            }
            Plan::SaveParams => self.save_params(),
            Plan::LoadParams => self.load_params(&request, now),
            Plan::Answer(result, why) => (result, why),
        };
        if matches!(result.0, MavResult::MAV_RESULT_IN_PROGRESS) {
            return;
        }
        self.ack(&request, result.0, result.1.as_deref(), now);
    }

    fn ack(
        &mut self,
        request: &CommandRequest,
        result: MavResult,
        why: Option<&str>,
        now: Instant,
    ) {
        if let Some(why) = why {
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("{:?}: {why}", request.command).trim_start_matches("MAV_CMD_"),
            );
        }
        let ack = request.ack(result);
        self.dedup.record(request, ack.clone(), now);
        self.out.push(ack);
    }

    /// Sends message `id` once; whether we have it.
    fn one_message(&mut self, id: u32, index: u8) -> bool {
        match id {
            AUTOPILOT_VERSION => self.out.push(vehicle::autopilot_version()),
            AVAILABLE_MODES if index == 0 => {
                for i in 1..=vehicle::MODES.len() as u8 {
                    self.out.extend(vehicle::available_mode(i));
                }
            }
            AVAILABLE_MODES => match vehicle::available_mode(index) {
                Some(m) => self.out.push(m),
                None => return false,
            },
            AVAILABLE_MODES_MONITOR => self.out.push(MavMessage::AVAILABLE_MODES_MONITOR(
                link::common::AVAILABLE_MODES_MONITOR_DATA { seq: 0 },
            )),
            // PARAM_VALUE, MISSION_CURRENT and the streams.
            _ => match self.build(id) {
                Some(m) => self.out.push(m),
                None => return false,
            },
        }
        true
    }

    /// A streamed message built now.
    fn build(&self, id: u32) -> Option<MavMessage> {
        match id {
            0 => Some(self.vehicle.heartbeat()),
            1 => Some(self.vehicle.sys_status(&self.counters())),
            2 => Some(self.vehicle.system_time(unix_us())),
            30 => self.vehicle.attitude(),
            32 => self.vehicle.local_position(),
            42 => Some(self.mission.mission_current(self.mission_state())),
            436 => Some(self.vehicle.current_mode()),
            _ => None,
        }
    }

    fn save_params(&mut self) -> (MavResult, Option<String>) {
        let Some(path) = &self.param_file else {
            return (
                MavResult::MAV_RESULT_DENIED,
                Some("no parameter file: start with --params FILE".into()),
            );
        };
        match self.mirror.values().save(path) {
            Ok(()) => {
                let text = format!("parameters saved to {}", path.display());
                self.text(MavSeverity::MAV_SEVERITY_INFO, &text);
                (MavResult::MAV_RESULT_ACCEPTED, None)
            }
            Err(e) => (MavResult::MAV_RESULT_FAILED, Some(e.to_string())),
        }
    }

    fn load_params(
        &mut self,
        request: &CommandRequest,
        now: Instant,
    ) -> (MavResult, Option<String>) {
        let Some(path) = self.param_file.clone() else {
            return (
                MavResult::MAV_RESULT_DENIED,
                Some("no parameter file: start with --params FILE".into()),
            );
        };
        let loaded = match Params::load(&path) {
            Ok(p) => p,
            Err(e) => return (MavResult::MAV_RESULT_FAILED, Some(e.to_string())),
        };
        let mut replies = Vec::new();
        for &p in crate::params::ALL {
            let value = loaded.get(p);
            if value != self.mirror.values().get(p) {
                match self.client.commander.send(Command::SetParam(p, value)) {
                    Ok(reply) => replies.push(reply),
                    Err(e) => {
                        return (
                            MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                            Some(e.to_string()),
                        );
                    }
                }
            }
        }
        let n = replies.len();
        self.pending.push(Pending {
            waiting: Waiting::Command(request.clone()),
            replies,
            outcomes: vec![None; n],
            deadline: now + ANSWER_WITHIN,
        });
        (MavResult::MAV_RESULT_IN_PROGRESS, None)
    }

    fn goto(&mut self, target: &link::common::SET_POSITION_TARGET_LOCAL_NED_DATA) {
        use link::common::{MavFrame, PositionTargetTypemask};
        let ignore = PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE;
        if target.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED
            || target.type_mask.intersects(ignore)
        {
            return self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "goto: a LOCAL_NED position target only",
            );
        }
        if self.vehicle.mode() != Mode::Track {
            return self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "goto: switch to TRACK first",
            );
        }
        let speed = self.mirror.values().get(P::MIS_SPEED);
        let point = [f64::from(target.x), f64::from(target.y)];
        match WaypointPath::new(self.here(), &[point], speed, 0.0, 0.0) {
            Ok(path) => {
                self.progress = None;
                // A refusal comes back as an event (and a STATUSTEXT).
                let _ = self.client.commander.notify(Command::FlyPath(path));
            }
            Err(e) => self.text(MavSeverity::MAV_SEVERITY_WARNING, &format!("goto: {e}")),
        }
    }

    fn setup_signing(&mut self, secret: [u8; 32]) {
        if !self.secure {
            return self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "SETUP_SIGNING refused: not a secure link",
            );
        }
        // An all-zero key turns signing off.
        let key = (secret != [0; 32]).then(|| SigningKey::from_bytes(secret));
        let on = key.is_some();
        self.key = key.clone();
        self.reader.set_signing(key.clone());
        self.writer.set_signing(key, self.link_id);
        self.text(
            MavSeverity::MAV_SEVERITY_INFO,
            if on { "signing on" } else { "signing off" },
        );
    }

    /// Takes the hub's samples; whether the run has ended.
    fn take_samples(&mut self) -> bool {
        loop {
            let sample = match self.client.samples.try_recv() {
                Ok(sample) => sample,
                Err(crossbeam_channel::TryRecvError::Empty) => return false,
                Err(crossbeam_channel::TryRecvError::Disconnected) => return true,
            };
            match sample {
                Sample::Tick(tick) => {
                    self.vehicle.update(&tick);
                    self.follow_mission();
                }
                Sample::Event(RunEvent::Core { event, .. }) => self.core_event(event),
                Sample::Event(RunEvent::Identified(outcomes)) => {
                    for outcome in outcomes.iter() {
                        let text = match &outcome.result {
                            Ok(id) => format!(
                                "{}: {} fits {:.0}/{:.0}/{:.0} %",
                                outcome.plane,
                                if id.accepted {
                                    "model accepted,"
                                } else {
                                    "model refused,"
                                },
                                id.fit_percent.tilt,
                                id.fit_percent.pos_rate,
                                id.fit_percent.tilt_rate
                            ),
                            Err(e) => format!("{}: no model: {e}", outcome.plane),
                        };
                        self.text(MavSeverity::MAV_SEVERITY_INFO, &text);
                        if let Ok(id) = &outcome.result
                            && !id.accepted
                        {
                            let why = id.reason.clone();
                            self.text(MavSeverity::MAV_SEVERITY_WARNING, &why);
                        }
                    }
                }
                Sample::Event(RunEvent::IdentificationFailed(why)) => {
                    self.text(MavSeverity::MAV_SEVERITY_ERROR, &why)
                }
                Sample::Event(RunEvent::Ended(_)) => return true,
            }
        }
    }

    fn core_event(&mut self, event: Event) {
        match event {
            Event::ModeChanged { to, .. } => {
                // Ground stations wait for the armed flag and the mode in the heartbeat.
                self.out.push(self.vehicle.heartbeat_as(to));
                self.out.push(self.vehicle.current_mode_as(to));
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("mode {}", to.name()),
                );
                if to != Mode::Track {
                    self.progress = None;
                }
            }
            Event::Failsafe(kind, action) => {
                let severity = if action == crate::FailsafeAction::Report {
                    MavSeverity::MAV_SEVERITY_WARNING
                } else {
                    MavSeverity::MAV_SEVERITY_CRITICAL
                };
                self.text(
                    severity,
                    &format!("failsafe {}: {}", kind.name(), action.name()),
                );
            }
            Event::Refused(command, why) => self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("{} refused: {why}", command.name()),
            ),
            Event::Accepted(Command::SetParam(p, value))
                if self.mirror.values().get(p) != value =>
            {
                self.mirror.accepted(p, value);
                // Set by someone else: say so. Our own set is echoed once, with its reply.
                let ours = self
                    .pending
                    .iter()
                    .any(|w| matches!(w.waiting, Waiting::ParamSet(q, _) if q == p));
                if !ours
                    && let Some(m) = self
                        .params
                        .value_message(&self.mirror, ParamMirror::index(p))
                {
                    self.out.push(m);
                }
            }
            _ => {}
        }
    }

    fn follow_mission(&mut self) {
        let Some(progress) = &mut self.progress else {
            return;
        };
        let Some(tick) = self.vehicle.last else {
            return;
        };
        if tick.telemetry.mode != Mode::Track {
            return;
        }
        let here = [tick.telemetry.states[0][0], tick.telemetry.states[1][0]];
        let reached = progress.update(here, usize::from(tick.telemetry.waypoints_reached));
        if reached.is_empty() {
            return;
        }
        for (seq, _distance) in reached {
            self.out.push(MissionServer::item_reached(seq));
        }
        let seq = progress.current_seq();
        self.mission.set_current(seq);
        let state = self.mission_state();
        self.out.push(self.mission.mission_current(state));
    }

    fn answer_pending(&mut self, now: Instant) {
        let mut i = 0;
        while i < self.pending.len() {
            let pending = &mut self.pending[i];
            for (reply, slot) in pending.replies.iter().zip(pending.outcomes.iter_mut()) {
                if slot.is_none()
                    && let Ok(outcome) = reply.try_recv()
                {
                    *slot = Some(outcome);
                }
            }
            let done = pending.outcomes.iter().all(Option::is_some);
            if !done && now < pending.deadline {
                i += 1;
                continue;
            }
            let pending = self.pending.remove(i);
            let outcomes: Vec<Outcome> = pending
                .outcomes
                .iter()
                .map(|o| o.unwrap_or(Outcome::NotNow("the control loop did not answer")))
                .collect();
            let (result, why) = result_of(&outcomes);
            match pending.waiting {
                // A refusal's reason went out already, as the core's event.
                Waiting::Command(request) => self.ack(&request, result, None, now),
                Waiting::ParamSet(p, value) => match why {
                    Some(why) => self.refuse_param(p, &format!("{}: {why}", p.spec().name)),
                    None => {
                        // The echo: once, whether or not the event came first.
                        self.mirror.accepted(p, value);
                        if let Some(m) = self
                            .params
                            .value_message(&self.mirror, ParamMirror::index(p))
                        {
                            self.out.push(m);
                        }
                    }
                },
            }
        }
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
