//! The flight recorder: a thread that takes the hub's samples from its own bounded queue and
//! writes them into an MCAP file (zstd chunks, one JSON schema per channel). A chunk is closed
//! (written whole and flushed to the file) every vehicle second, so a killed process loses at
//! most the last second. The file holds vehicle time only and fixed header strings: two seeded
//! SITL runs give the same bytes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::RecvTimeoutError;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use serde::Serialize;

use super::LogError;
use super::channels::{
    CommandMsg, ControlMsg, ExcitationMsg, FailsafeMsg, IdentificationMsg, LogMsg, ModeMsg,
    ModelMsg, MpcMsg, ParamsMsg, ReferenceMsg, RunEndMsg, SensorsMsg, StateMsg, Topic, level,
};
use super::command;
use crate::Core;
use crate::hub::{Hub, HubClient, RunEvent, Sample, TickSample};
use crate::mode::{Command, Event, Mode};
use crate::mpc::SolveKind;
use crate::params::Params;
use hal::Plane;

/// Queue of the recorder's hub client: five seconds of ticks and their events.
pub const QUEUE: usize = 2048;

/// A chunk is closed after this much vehicle time, us.
pub const CHUNK_US: u64 = 1_000_000;

/// The MCAP header's library string (no version or date: the file must not vary by build).
pub const LIBRARY: &str = "ballbot";

/// What to record and how.
#[derive(Debug, Clone)]
pub struct RecorderSettings {
    /// The file to write.
    pub path: PathBuf,
    /// Wait for the recorder rather than drop (lockstep SITL at `--speed max`).
    pub lossless: bool,
    /// Written as the file's `run` metadata (seed, mission, plant: no wall-clock time).
    pub metadata: BTreeMap<String, String>,
}

/// What the recorder did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderReport {
    /// The file.
    pub path: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Samples the recorder's queue dropped (it was too slow).
    pub dropped: u64,
    /// Chunks written.
    pub chunks: u64,
    /// Size of the file, bytes.
    pub bytes: u64,
    /// CPU time of the recorder's thread, s.
    pub cpu_seconds: f64,
    /// Vehicle time covered, s.
    pub vehicle_seconds: f64,
}

/// A running recorder.
#[derive(Debug)]
pub struct Recorder {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    client: HubClient,
    handle: JoinHandle<Result<RecorderReport, LogError>>,
}

impl Recorder {
    /// Creates the file and starts the recorder on its own hub client; the core's parameters
    /// and installed models at the start are written first.
    ///
    /// # Errors
    /// [`LogError`] when the file cannot be created.
    pub fn start(hub: &mut Hub, settings: RecorderSettings, core: &Core) -> Result<Self, LogError> {
        let params = core.params();
        let models = [Plane::X, Plane::Y].map(|plane| {
            core.lqr(plane)
                .map(|design| (design.source.name(), design.model.p))
        });
        let writer = LogWriter::create(&settings.path, &settings.metadata)?;
        let client = if settings.lossless {
            hub.connect_lossless(QUEUE)
        } else {
            hub.connect(QUEUE)
        };
        let stop = Arc::new(AtomicBool::new(false));
        let worker = Worker {
            writer,
            params: params.clone(),
            models,
            pending_modes: Vec::new(),
            reasons: Vec::new(),
            last_time_us: 0,
            first_time_us: None,
        };
        let samples = client.clone();
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || worker.run(&samples, &flag))
            .map_err(|e| LogError::Io {
                path: settings.path.clone(),
                error: e,
            })?;
        Ok(Self {
            path: settings.path,
            stop,
            client,
            handle,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes what is still queued, finishes the file (its summary section) and reports.
    ///
    /// # Errors
    /// [`LogError`] when writing failed.
    pub fn finish(self) -> Result<RecorderReport, LogError> {
        self.stop.store(true, Ordering::Relaxed);
        let mut report = match self.handle.join() {
            Ok(result) => result?,
            Err(_) => {
                return Err(LogError::Format {
                    path: self.path,
                    what: "the recorder thread panicked".into(),
                });
            }
        };
        report.dropped = self.client.dropped();
        Ok(report)
    }
}

/// The MCAP writer with our channels.
struct LogWriter {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: [u16; Topic::ALL.len()],
    sequence: u32,
    buffer: Vec<u8>,
    last_chunk_us: Option<u64>,
    messages: u64,
    chunks: u64,
}

impl LogWriter {
    fn create(path: &Path, metadata: &BTreeMap<String, String>) -> Result<Self, LogError> {
        let io = |error| LogError::Io {
            path: path.to_path_buf(),
            error,
        };
        let mcap_error = |e: mcap::McapError| LogError::Mcap {
            path: path.to_path_buf(),
            error: e,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = File::create(path).map_err(io)?;
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile("")
            .library(LIBRARY)
            // Chunks are closed by vehicle time, not size (a size far above a second's data).
            .chunk_size(Some(64 * 1024 * 1024))
            // The chunk is built in memory and written whole: a killed process leaves whole
            // chunks and at most a torn tail, never a chunk header with a length to come.
            .disable_seeking(true)
            // One thread: the recorder is a thread of its own, and no pool varies the output.
            .compression_threads(0);
        let mut mcap = options
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mcap_error)?;
        mcap.write_metadata(&Metadata {
            name: "run".into(),
            metadata: metadata.clone(),
        })
        .map_err(mcap_error)?;
        let mut channels = [0u16; Topic::ALL.len()];
        for (slot, topic) in channels.iter_mut().zip(Topic::ALL) {
            let schema = serde_json::to_vec(&topic.schema()).unwrap_or_default();
            let schema_id = mcap
                .add_schema(&topic.schema_name(), "jsonschema", &schema)
                .map_err(mcap_error)?;
            *slot = mcap
                .add_channel(schema_id, topic.name(), "json", &BTreeMap::new())
                .map_err(mcap_error)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            mcap,
            channels,
            sequence: 0,
            buffer: Vec::with_capacity(4096),
            last_chunk_us: None,
            messages: 0,
            chunks: 0,
        })
    }

    fn error(&self, e: mcap::McapError) -> LogError {
        LogError::Mcap {
            path: self.path.clone(),
            error: e,
        }
    }

    /// Writes one message at vehicle time `time_us`.
    fn write(
        &mut self,
        topic: Topic,
        time_us: u64,
        message: &impl Serialize,
    ) -> Result<(), LogError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, message).map_err(|e| LogError::Format {
            path: self.path.clone(),
            what: format!("cannot encode a {} message: {e}", topic.name()),
        })?;
        let index = Topic::ALL.iter().position(|t| *t == topic).unwrap_or(0);
        self.sequence = self.sequence.wrapping_add(1);
        let ns = time_us.saturating_mul(1000);
        let header = MessageHeader {
            channel_id: self.channels[index],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.mcap
            .write_to_known_channel(&header, &self.buffer)
            .map_err(|e| self.error(e))?;
        self.messages += 1;
        Ok(())
    }

    /// Closes the chunk when a vehicle second has passed since the last one closed.
    fn maybe_close_chunk(&mut self, time_us: u64) -> Result<(), LogError> {
        let last = *self.last_chunk_us.get_or_insert(time_us);
        if time_us.saturating_sub(last) >= CHUNK_US {
            self.mcap.flush().map_err(|e| self.error(e))?;
            self.chunks += 1;
            self.last_chunk_us = Some(time_us);
        }
        Ok(())
    }

    fn finish(mut self) -> Result<(u64, u64, u64), LogError> {
        self.mcap.finish().map_err(|e| self.error(e))?;
        let bytes = std::fs::metadata(&self.path).map_or(0, |m| m.len());
        Ok((self.messages, self.chunks + 1, bytes))
    }
}

/// The recorder thread's state.
struct Worker {
    writer: LogWriter,
    params: Params,
    /// Models installed before the run, per plane (source, p).
    models: [Option<(&'static str, [f64; 8])>; 2],
    /// Mode changes of the tick being read (their reason may come after them).
    pending_modes: Vec<(u64, Mode, Mode)>,
    /// What changed the mode in that tick: a command or a failsafe.
    reasons: Vec<String>,
    last_time_us: u64,
    first_time_us: Option<u64>,
}

impl Worker {
    fn run(mut self, client: &HubClient, stop: &AtomicBool) -> Result<RecorderReport, LogError> {
        loop {
            let sample = match client.samples.recv_timeout(Duration::from_millis(20)) {
                Ok(sample) => sample,
                Err(RecvTimeoutError::Timeout) if !stop.load(Ordering::Relaxed) => continue,
                Err(_) => break,
            };
            let ended = matches!(sample, Sample::Event(RunEvent::Ended(_)));
            self.sample(sample)?;
            if ended {
                break;
            }
        }
        self.flush_modes()?;
        let first_us = self.first_time_us.unwrap_or(self.last_time_us);
        let vehicle_seconds = self.last_time_us.saturating_sub(first_us) as f64 * 1e-6;
        let path = self.writer.path.clone();
        let (messages, chunks, bytes) = self.writer.finish()?;
        Ok(RecorderReport {
            path,
            messages,
            dropped: 0,
            chunks,
            bytes,
            cpu_seconds: thread_cpu_seconds(),
            vehicle_seconds,
        })
    }

    fn sample(&mut self, sample: Sample) -> Result<(), LogError> {
        match sample {
            Sample::Tick(tick) => self.tick(&tick),
            Sample::Event(RunEvent::Core { t_us, event }) => self.event(t_us, event),
            Sample::Event(RunEvent::Identified(outcomes)) => {
                let t = self.last_time_us;
                for outcome in outcomes.iter() {
                    let message = IdentificationMsg::of(t, outcome);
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
                    self.writer.write(Topic::Identification, t, &message)?;
                    self.log(t, level::INFO, text)?;
                }
                Ok(())
            }
            Sample::Event(RunEvent::IdentificationFailed(why)) => {
                self.log(self.last_time_us, level::ERROR, why.to_string())
            }
            Sample::Event(RunEvent::Ended(mode)) => {
                self.flush_modes()?;
                let t = self.last_time_us;
                self.writer.write(Topic::Run, t, &RunEndMsg::new(t, mode))
            }
        }
    }

    fn tick(&mut self, tick: &TickSample) -> Result<(), LogError> {
        let t = tick.frame.time_us;
        self.last_time_us = t;
        if self.first_time_us.is_none() {
            self.first_time_us = Some(t);
            self.writer
                .write(Topic::Params, t, &ParamsMsg::all(t, &self.params))?;
            for (plane, model) in ["x", "y"].into_iter().zip(self.models) {
                if let Some((source, p)) = model {
                    let message = ModelMsg {
                        time_us: t,
                        plane,
                        source,
                        p,
                    };
                    self.writer.write(Topic::Model, t, &message)?;
                }
            }
        }
        self.flush_modes()?;
        self.writer
            .write(Topic::Sensors, t, &SensorsMsg::of(tick))?;
        self.writer
            .write(Topic::StateX, t, &StateMsg::of(tick, 0))?;
        self.writer
            .write(Topic::StateY, t, &StateMsg::of(tick, 1))?;
        self.writer
            .write(Topic::Control, t, &ControlMsg::of(tick))?;
        let telemetry = &tick.telemetry;
        if telemetry.mode == Mode::Identify {
            let message = ExcitationMsg {
                time_us: t,
                d: telemetry.excitation,
                recording: telemetry.recording,
            };
            self.writer.write(Topic::Excitation, t, &message)?;
        }
        for (plane, step) in ["x", "y"].into_iter().zip(tick.mpc) {
            if let Some(step) = step {
                let message = MpcMsg {
                    time_us: t,
                    plane,
                    status: if step.kind == SolveKind::Failed {
                        "failed"
                    } else {
                        "ok"
                    },
                    solver: format!("{:?}", step.kind),
                    u0: step.u0,
                    z0: step.z0,
                };
                self.writer.write(Topic::Mpc, t, &message)?;
            }
        }
        if telemetry.mode == Mode::Track {
            self.writer
                .write(Topic::Reference, t, &ReferenceMsg::of(tick))?;
        }
        self.writer.maybe_close_chunk(t)
    }

    fn event(&mut self, t: u64, event: Event) -> Result<(), LogError> {
        if t != self.last_time_us {
            self.flush_modes()?;
            self.last_time_us = t;
        }
        match event {
            Event::ModeChanged { from, to } => self.pending_modes.push((t, from, to)),
            Event::Accepted(command) => {
                // The commands that change a mode are its reason (a parameter set in the same
                // tick is not).
                if matches!(
                    command,
                    Command::Arm
                        | Command::Disarm
                        | Command::SetMode(_)
                        | Command::FlyPath(_)
                        | Command::Terminate
                ) {
                    self.reasons.push(format!("command: {}", command.name()));
                }
                if let Command::SetParam(p, value) = command {
                    self.params.set(p, value).ok();
                    let mut values = serde_json::Map::new();
                    values.insert(p.spec().name.to_string(), value.into());
                    let message = ParamsMsg {
                        time_us: t,
                        values,
                        initial: false,
                    };
                    self.writer.write(Topic::Params, t, &message)?;
                }
                self.command(t, &command, None)?;
            }
            Event::Refused(command, why) => {
                self.command(t, &command, Some(why))?;
                self.log(
                    t,
                    level::WARNING,
                    format!("{} refused: {why}", command.name()),
                )?;
            }
            Event::Failsafe(kind, action) => {
                self.reasons
                    .push(format!("failsafe {}: {}", kind.name(), action.name()));
                let message = FailsafeMsg {
                    time_us: t,
                    kind: kind.name(),
                    action: action.name(),
                };
                self.writer.write(Topic::Failsafe, t, &message)?;
                let severity = if action == crate::FailsafeAction::Report {
                    level::WARNING
                } else {
                    level::ERROR
                };
                self.log(
                    t,
                    severity,
                    format!("failsafe {}: {}", kind.name(), action.name()),
                )?;
            }
            Event::IdentifyDone => {
                self.reasons
                    .push("the IDENTIFY recording is complete".into());
                self.log(
                    t,
                    level::INFO,
                    "IDENTIFY recording complete: identifying".into(),
                )?;
            }
            Event::RedesignNeeded => {
                self.log(t, level::DEBUG, "LQR and MPC redesigned".into())?;
            }
        }
        Ok(())
    }

    fn command(
        &mut self,
        t: u64,
        command: &Command,
        refused: Option<&'static str>,
    ) -> Result<(), LogError> {
        let message = CommandMsg {
            time_us: t,
            name: command.name(),
            accepted: refused.is_none(),
            reason: refused.unwrap_or(""),
            command: command::to_json(command),
        };
        self.writer.write(Topic::Commands, t, &message)
    }

    /// Writes the tick's mode changes with the reason its other events gave.
    fn flush_modes(&mut self) -> Result<(), LogError> {
        let reason = self.reasons.join("; ");
        for (t, from, to) in std::mem::take(&mut self.pending_modes) {
            let message = ModeMsg {
                time_us: t,
                from: from.name(),
                to: to.name(),
                reason: reason.clone(),
            };
            self.writer.write(Topic::Mode, t, &message)?;
            let text = if reason.is_empty() {
                format!("mode {}", to.name())
            } else {
                format!("mode {} ({reason})", to.name())
            };
            self.log(t, level::INFO, text)?;
        }
        self.reasons.clear();
        Ok(())
    }

    fn log(&mut self, t: u64, level: u8, message: String) -> Result<(), LogError> {
        self.writer
            .write(Topic::Log, t, &LogMsg::new(t, level, message))
    }
}

/// CPU time this thread has used, s.
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
    if ok {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        0.0
    }
}
