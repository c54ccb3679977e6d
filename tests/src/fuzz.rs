//! Fuzz harnesses: each takes arbitrary bytes and passes them through one input path the way a
//! running autopilot would; none may panic, whatever the bytes. The seeded loop in
//! `tests/tests/fuzz.rs` and the `cargo fuzz` targets in `fuzz/` share them, and
//! [`Inputs`] makes the seeded loop's bytes: random bytes, valid frames of every message of
//! both dialects, those frames mutated (with and without their CRC fixed up, so the payload
//! decoders and handlers see the mutations too) and truncated.

use std::time::{Duration, Instant};

use autopilot::gcs::{Context, ParamMirror, mission_path, plan};
use autopilot::identify::ExperimentFile;
use autopilot::identify::experiment::Experiment;
use autopilot::{Core, Params};
use hal::dialect::MavMessage as HalMessage;
use hal::{PlantParams, wire};
use link::common::MavMessage;
use link::gcs::{
    CommandDedup, CommandRequest, Identity, MissionConfig, MissionServer, ParamEvent, ParamServer,
    PeerMonitor, StreamTable, UnknownCommand,
};
use link::{FrameReader, FrameWriter, SigningKey};
use mavlink_core::Message;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The link's frame reader, both dialects, without and with a signing key: every message and
/// unparsed frame is taken, and the counters only grow.
pub fn frame_reader(bytes: &[u8]) {
    let mut common = FrameReader::<MavMessage>::new();
    let mut hal = FrameReader::<HalMessage>::new();
    let mut signed = FrameReader::<MavMessage>::new();
    signed.set_signing(Some(SigningKey::from_bytes([7; 32])));
    // In pieces, as a transport delivers them.
    for chunk in bytes.chunks(61) {
        common.push(chunk);
        hal.push(chunk);
        signed.push(chunk);
        while common.next_message().is_some() {}
        while hal.next_message().is_some() {}
        while signed.next_message().is_some() {}
        while common.take_unparsed().is_some() {}
    }
    let s = common.stats();
    assert!(s.frames + s.bad_frames() <= bytes.len() as u64, "{s:?}");
}

/// The HAL wire: frames the board sends decoded as the MAVLink board decodes them, each
/// sensor frame ticked by `core` (whose motor command must be finite), each motor message
/// decoded as the emulator decodes it.
pub fn hal_wire(bytes: &[u8], core: &mut Core) {
    let mut reader = FrameReader::<HalMessage>::new();
    reader.push(bytes);
    while let Some(received) = reader.next_message() {
        match received.message {
            HalMessage::BALLBOT_SENSOR(data) => {
                let frame = wire::sensor_frame(&data);
                let out = core.tick(&frame, &[autopilot::Command::Arm]);
                assert!(
                    out.motor.step_rate.iter().all(|r| r.is_finite()),
                    "{frame:?} gave {:?}",
                    out.motor
                );
            }
            HalMessage::BALLBOT_MOTOR(data) => {
                let command = wire::motor_command(&data);
                assert!(command.step_rate.iter().all(|r| r.is_finite()));
            }
            _ => {}
        }
    }
}

/// A parameter file: refused, or every value in its range and every rule kept.
pub fn params_file(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    if let Ok(params) = Params::from_toml(&text) {
        for p in autopilot::params::ALL {
            let s = p.spec();
            let v = params.get(*p);
            assert!(
                v.is_finite() && v >= s.min && v <= s.max,
                "{} = {v}",
                s.name
            );
        }
        params.check_rules().expect("a loaded file keeps the rules");
        // And a core starts on it.
        let _ = Core::new(params);
    }
}

/// A plant file: refused, or a plant that can be built.
pub fn plant_file(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    let _ = PlantParams::from_toml(&text, "fuzz");
}

/// A mission script: compiled and checked (what `ballbot check` does), and when it passes run
/// on a vehicle that refuses every call (so it runs until its first call or its end) within a
/// small operation budget. Every failure has a message.
pub fn mission_script(bytes: &[u8]) {
    use missions::{Journal, Limits, Map, Mission, MissionEnd, NoVehicle};
    let text = String::from_utf8_lossy(bytes);
    let limits = Limits {
        operations: 10_000,
        ..Limits::default()
    };
    let problems = Mission::problems_of("fuzz.rhai", &text, limits);
    match Mission::parse("fuzz.rhai", &text, None, limits) {
        Ok(mission) => {
            assert!(problems.is_empty(), "parse passed what the check refused");
            if let MissionEnd::Failed { message, .. } =
                mission.run(Box::new(NoVehicle), Map::new(), &Journal::default())
            {
                assert!(!message.is_empty());
            }
        }
        Err(_) => assert!(!problems.is_empty(), "a refused script lists no problem"),
    }
}

/// An experiment file: refused, or identification runs on it to a result or a refusal.
pub fn experiment_file(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    if let Ok(experiment) = Experiment::from_json(&text) {
        let settings = autopilot::identify::IdentifySettings::default();
        for record in &experiment.planes {
            let _ = autopilot::identify::identify_plane(&experiment, record, &settings, None, None);
        }
    }
}

/// The ground-station services of one endpoint, as the autopilot's endpoint runs them.
pub struct Station {
    reader: FrameReader<MavMessage>,
    peers: PeerMonitor,
    params: ParamServer,
    mirror: ParamMirror,
    mission: MissionServer,
    dedup: CommandDedup,
    streams: StreamTable,
    me: Identity,
    now: Instant,
    out: Vec<MavMessage>,
    /// What the inputs reached so far.
    pub reached: Reached,
}

/// What a station's inputs reached: proof that the loop gets past the CRC into the services.
#[derive(Debug, Clone, Copy, Default)]
pub struct Reached {
    /// Messages parsed.
    pub messages: u64,
    /// PARAM_SETs of a known parameter.
    pub param_sets: u64,
    /// Of those, refused by the range or a rule.
    pub param_refusals: u64,
    /// Commands addressed to us.
    pub commands: u64,
    /// Answers the services sent.
    pub answers: u64,
}

impl Default for Station {
    fn default() -> Self {
        let me = Identity {
            system_id: autopilot::gcs::SYSTEM_ID,
            component_id: autopilot::gcs::COMPONENT_ID,
        };
        let validator =
            Box::new(|items: &[link::gcs::MissionItem]| mission_path(items).map(|_| ()));
        Self {
            reader: FrameReader::new(),
            peers: PeerMonitor::new(),
            params: ParamServer::new(me),
            mirror: ParamMirror::new(Params::default()),
            mission: MissionServer::new(
                me,
                MissionConfig {
                    capacity: 64,
                    ..MissionConfig::default()
                },
                validator,
            ),
            dedup: CommandDedup::default(),
            streams: StreamTable::new(&[(0, Some(1_000_000)), (30, Some(20_000))]),
            me,
            now: Instant::now(),
            out: Vec::new(),
            reached: Reached::default(),
        }
    }
}

impl Station {
    /// Feeds bytes as one receive: every message goes through every service (as the
    /// endpoint's loop does), then the services poll.
    pub fn receive(&mut self, bytes: &[u8]) {
        self.now += Duration::from_millis(2);
        let now = self.now;
        self.reader.push(bytes);
        while let Some(rx) = self.reader.next_message() {
            self.reached.messages += 1;
            self.peers.observe(&rx.header, &rx.message, now);
            if let Some(ParamEvent::Set(set)) =
                self.params
                    .handle(&self.mirror, &rx.header, &rx.message, &mut self.out)
                && let Some(p) = ParamMirror::param(set.index)
            {
                self.reached.param_sets += 1;
                match self.mirror.check(p, f64::from(set.value)) {
                    Ok(()) => self.mirror.accepted(p, f64::from(set.value)),
                    Err(why) => {
                        assert!(why.contains(p.spec().name), "{why}");
                        self.reached.param_refusals += 1;
                    }
                }
            }
            let _ = self
                .mission
                .handle(&rx.header, &rx.message, now, &mut self.out);
            if let MavMessage::COMMAND_LONG(m) = &rx.message
                && m.command == link::common::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
            {
                let _ = self.streams.set_interval(m.param1 as u32, m.param2 as i64);
            }
            if let Some(request) = CommandRequest::decode(self.me, &rx.header, &rx.message) {
                self.reached.commands += 1;
                if let Some(ack) = self.dedup.retry_ack(&request, now) {
                    self.out.push(ack);
                } else {
                    let path = mission_path(self.mission.items())
                        .map(|m| m.path([0.0; 2], 0.1))
                        .ok();
                    let _ = plan(
                        &request,
                        Context {
                            mission: path.as_ref(),
                        },
                    );
                    let ack = request.ack(link::common::MavResult::MAV_RESULT_ACCEPTED);
                    self.dedup.record(&request, ack, now);
                }
            }
        }
        while let Some(frame) = self.reader.take_unparsed() {
            if let Some(unknown) = UnknownCommand::decode(self.me, &frame) {
                let _ = unknown.ack(3);
            }
        }
        self.params.poll(&self.mirror, 5, &mut self.out);
        let _ = self.mission.poll(now, &mut self.out);
        let mut due = Vec::new();
        self.streams.due(now.elapsed().as_micros() as u64, &mut due);
        // What the services answer is encodable.
        let mut writer = FrameWriter::new(self.me.system_id, self.me.component_id);
        self.reached.answers += self.out.len() as u64;
        for m in self.out.drain(..) {
            let _ = writer.encode(&m);
        }
    }
}

/// One station fed `bytes` in pieces.
pub fn gcs(bytes: &[u8]) {
    let mut station = Station::default();
    for chunk in bytes.chunks(97) {
        station.receive(chunk);
    }
}

/// The MAVLink 2 CRC (X.25, CRC-16/MCRF4XX) of `bytes` with the message's extra byte.
fn crc(bytes: &[u8], extra: u8) -> u16 {
    let mut crc: u16 = 0xffff;
    for &b in bytes.iter().chain(std::iter::once(&extra)) {
        let mut tmp = b ^ (crc & 0xff) as u8;
        tmp ^= tmp << 4;
        crc = (crc >> 8) ^ (u16::from(tmp) << 8) ^ (u16::from(tmp) << 3) ^ (u16::from(tmp) >> 4);
    }
    crc
}

/// Sets the CRC of a whole unsigned MAVLink 2 frame after its payload was changed.
fn fix_crc<M: Message>(frame: &mut [u8]) {
    if frame.len() < 12 || frame[0] != 0xfd {
        return;
    }
    let len = usize::from(frame[1]);
    if frame.len() < 12 + len {
        return;
    }
    let id = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
    let c = crc(&frame[1..10 + len], M::extra_crc(id));
    frame[10 + len..12 + len].copy_from_slice(&c.to_le_bytes());
}

/// Valid frames of every message of a dialect, as a system would send them.
fn every_message<M: Message>(system: u8, component: u8) -> Vec<Vec<u8>> {
    let mut writer = FrameWriter::new(system, component);
    (0..=u32::from(u16::MAX))
        .filter_map(M::default_message_from_id)
        .map(|m| writer.encode(&m).to_vec())
        .collect()
}

/// The seeded loop's inputs.
pub struct Inputs {
    rng: ChaCha8Rng,
    common: Vec<Vec<u8>>,
    ours: Vec<Vec<u8>>,
    hal: Vec<Vec<u8>>,
}

impl Inputs {
    /// Inputs from a seed.
    pub fn new(seed: u64) -> Self {
        // Half the frames are of the messages addressed to us: the services answer these
        // rather than ignore them.
        let mut writer = FrameWriter::new(255, 190);
        let ours = addressed_to_us()
            .iter()
            .map(|m| writer.encode(m).to_vec())
            .collect();
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            common: every_message::<MavMessage>(255, 190),
            ours,
            hal: every_message::<HalMessage>(wire::SYSTEM_ID, wire::BOARD_COMPONENT),
        }
    }

    /// Random bytes, up to `max` of them.
    pub fn random(&mut self, max: usize) -> Vec<u8> {
        let n = self.rng.random_range(0..=max);
        let mut bytes = vec![0; n];
        self.rng.fill_bytes(&mut bytes);
        bytes
    }

    /// A few valid frames of the common dialect (HAL: the board's dialect), each perhaps
    /// mutated, its CRC fixed up or not, and the whole perhaps truncated.
    pub fn frames(&mut self, hal: bool) -> Vec<u8> {
        let mut out = Vec::new();
        for _ in 0..self.rng.random_range(1..=4) {
            let corpus = if hal {
                &self.hal
            } else if self.rng.random_bool(0.5) {
                &self.ours
            } else {
                &self.common
            };
            let mut frame = corpus[self.rng.random_range(0..corpus.len())].clone();
            match self.rng.random_range(0..4) {
                0 => {}
                1 => self.mutate(&mut frame),
                _ => {
                    // Only the payload, the CRC fixed: the decoders and handlers see it.
                    self.mutate_payload(&mut frame);
                    if hal {
                        fix_crc::<HalMessage>(&mut frame);
                    } else {
                        fix_crc::<MavMessage>(&mut frame);
                    }
                }
            }
            out.extend_from_slice(&frame);
        }
        if self.rng.random_bool(0.25) {
            let keep = self.rng.random_range(0..=out.len());
            out.truncate(keep);
        }
        out
    }

    /// Frames no reader may take: random bytes, or valid frames of the common dialect each with
    /// one or two bits flipped after its start byte (the CRC catches every such error), so a
    /// stream of them changes nothing but the counters. Returns the bytes and how many
    /// corrupted frames they hold.
    pub fn corrupted(&mut self) -> (Vec<u8>, u64) {
        if self.rng.random_bool(0.2) {
            return (self.random(300), 0);
        }
        let mut out = Vec::new();
        let n = self.rng.random_range(1..=4);
        for _ in 0..n {
            let corpus = if self.rng.random_bool(0.5) {
                &self.ours
            } else {
                &self.common
            };
            let mut frame = corpus[self.rng.random_range(0..corpus.len())].clone();
            // One bit, or two different ones (the same bit twice would be no error).
            let bits = 8 * (frame.len() - 1);
            let first = self.rng.random_range(0..bits);
            let mut flips = vec![first];
            if self.rng.random_bool(0.5) {
                flips.push((first + self.rng.random_range(1..bits)) % bits);
            }
            for bit in flips {
                frame[1 + bit / 8] ^= 1 << (bit % 8);
            }
            out.extend_from_slice(&frame);
        }
        (out, n)
    }

    fn mutate(&mut self, frame: &mut Vec<u8>) {
        for _ in 0..self.rng.random_range(1..=3) {
            if frame.is_empty() {
                return;
            }
            let i = self.rng.random_range(0..frame.len());
            match self.rng.random_range(0..4) {
                0 => frame[i] ^= 1 << self.rng.random_range(0..8),
                1 => frame[i] = self.rng.random(),
                2 => frame.insert(i, self.rng.random()),
                _ => {
                    frame.remove(i);
                }
            }
        }
    }

    fn mutate_payload(&mut self, frame: &mut [u8]) {
        if frame.len() < 13 {
            return;
        }
        let len = usize::from(frame[1]).min(frame.len() - 12);
        if len == 0 {
            return;
        }
        for _ in 0..self.rng.random_range(1..=6) {
            let i = 10 + self.rng.random_range(0..len);
            frame[i] = match self.rng.random_range(0..3) {
                0 => self.rng.random(),
                1 => 0xff,
                _ => 0,
            };
        }
    }

    /// Text that looks like a file of `NAME = value` lines (or is made of bytes) for the
    /// parameter and plant parsers.
    pub fn toml(&mut self, names: &[&str]) -> Vec<u8> {
        if self.rng.random_bool(0.2) {
            return self.random(200);
        }
        let values = [
            "0",
            "-1",
            "1e308",
            "-1e308",
            "nan",
            "inf",
            "-inf",
            "0.5",
            "200",
            "1e-300",
            "\"x\"",
            "true",
            "[1, 2]",
            "{ a = 1 }",
            "9223372036854775807",
            "50",
            "100",
            "1000",
            "",
        ];
        let mut text = String::new();
        for _ in 0..self.rng.random_range(0..6) {
            let name = names[self.rng.random_range(0..names.len())];
            let value = values[self.rng.random_range(0..values.len())];
            text.push_str(&format!("{name} = {value}\n"));
        }
        let mut bytes = text.into_bytes();
        if self.rng.random_bool(0.3) {
            self.mutate(&mut bytes);
        }
        bytes
    }

    /// A valid file (an experiment's JSON, a plant's TOML) mutated: bytes changed, inserted or
    /// removed, a number replaced by another, or cut short.
    pub fn mutated_text(&mut self, valid: &str) -> Vec<u8> {
        let mut bytes = valid.as_bytes().to_vec();
        if self.rng.random_bool(0.5) {
            self.mutate(&mut bytes);
        } else {
            // A number somewhere replaced by another.
            let numbers = [
                "-1",
                "0",
                "1e309",
                "-0",
                "1e-9",
                "100000",
                "4294967296",
                "null",
            ];
            let digits: Vec<usize> = bytes
                .iter()
                .enumerate()
                .filter(|(_, b)| b.is_ascii_digit())
                .map(|(i, _)| i)
                .collect();
            if let Some(&i) = digits.get(self.rng.random_range(0..digits.len().max(1))) {
                let n = numbers[self.rng.random_range(0..numbers.len())];
                bytes.splice(i..=i, n.bytes());
            }
        }
        if self.rng.random_bool(0.2) {
            let keep = self.rng.random_range(0..=bytes.len());
            bytes.truncate(keep);
        }
        bytes
    }
}

/// Messages addressed to the vehicle that reach deep into the services.
fn addressed_to_us() -> Vec<MavMessage> {
    use link::common::*;
    let long = |command, p1: f32, p2: f32| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            target_system: 1,
            target_component: 1,
            command,
            param1: p1,
            param2: p2,
            ..Default::default()
        })
    };
    let mut id = [0u8; 16];
    id[..10].copy_from_slice(b"MPC_LPF_HZ");
    vec![
        MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        }),
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: 60.0,
            target_system: 1,
            target_component: 1,
            param_id: id.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }),
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: 3,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            seq: 0,
            frame: MavFrame::MAV_FRAME_LOCAL_NED,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            target_system: 1,
            target_component: 1,
            x: 1000,
            y: 2000,
            ..Default::default()
        }),
        MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
        long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
        long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0),
        long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 30.0, 1000.0),
        long(MavCmd::MAV_CMD_REQUEST_MESSAGE, 435.0, 0.0),
        long(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0),
        long(MavCmd::MAV_CMD_DO_CHANGE_SPEED, 1.0, 0.5),
    ]
}
