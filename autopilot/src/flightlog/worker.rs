//! What each of the hub's samples becomes on the log's channels, for any sink of messages: the
//! MCAP file (the recorder) or the Foxglove WebSocket server (the live view). A mode change
//! waits for the end of its tick's events, which carry its reason.

use serde::Serialize;

use super::LogError;
use super::channels::{
    CommandMsg, ControlMsg, ExcitationMsg, FailsafeMsg, IdentificationMsg, LogMsg, MissionMsg,
    ModeMsg, ModelMsg, MpcMsg, ParamsMsg, ReferenceMsg, RunEndMsg, SensorsMsg, StateMsg, Topic,
    level,
};
use super::command;
use crate::Core;
use crate::hub::{HubClient, RunEvent, Sample, TickSample};
use crate::mode::{Command, Event, Mode};
use crate::mpc::SolveKind;
use crate::params::Params;
use hal::Plane;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crossbeam_channel::RecvTimeoutError;

/// Where messages go.
pub(crate) trait Sink {
    /// One JSON message on `topic` at vehicle time `time_us`.
    fn put(&mut self, topic: Topic, time_us: u64, json: &[u8]) -> Result<(), LogError>;

    /// One frame of a link's traffic on raw channel `index` (described by `channel`); a sink
    /// without raw channels (the live view) ignores it.
    fn put_wire(
        &mut self,
        _index: u16,
        _channel: &super::recorder::WireChannel,
        _time_us: u64,
        _bytes: &[u8],
    ) -> Result<(), LogError> {
        Ok(())
    }

    /// A tick's messages are all in (the file closes a chunk every vehicle second).
    fn tick_done(&mut self, _time_us: u64) -> Result<(), LogError> {
        Ok(())
    }
}

/// What a worker did.
pub(crate) struct Done<S> {
    pub(crate) sink: S,
    pub(crate) messages: u64,
    pub(crate) vehicle_seconds: f64,
    pub(crate) cpu_seconds: f64,
    pub(crate) wire_frames: u64,
}

/// The recorder thread's state.
pub(crate) struct Worker<S> {
    writer: S,
    buffer: Vec<u8>,
    messages: u64,
    params: Params,
    /// Models installed before the run, per plane (source, p).
    models: [Option<(&'static str, [f64; 8])>; 2],
    /// Mode changes of the tick being read (their reason may come after them).
    pending_modes: Vec<(u64, Mode, Mode)>,
    /// What changed the mode in that tick: a command or a failsafe.
    reasons: Vec<String>,
    last_time_us: u64,
    first_time_us: Option<u64>,
    /// The process's tracing events.
    traces: crossbeam_channel::Receiver<super::trace::TraceRecord>,
    /// The links' frames and the raw channels they go to, when the links are tapped.
    wire: Option<(
        crossbeam_channel::Receiver<link::TappedFrame>,
        super::recorder::WireChannels,
    )>,
    /// The raw channels known so far (a copy of the shared list, refreshed on a new index).
    wire_channels: Vec<super::recorder::WireChannel>,
    wire_frames: u64,
    /// Whether wall-clock figures go into the messages.
    wall_times: bool,
}

impl<S: Sink> Worker<S> {
    /// A worker writing to `sink`, starting from the core's parameters and models.
    pub(crate) fn new(sink: S, core: &Core) -> Self {
        let models =
            [Plane::X, Plane::Y].map(|plane| core.lqr(plane).map(|d| (d.source.name(), d.model.p)));
        Self {
            writer: sink,
            buffer: Vec::with_capacity(4096),
            messages: 0,
            params: core.params().clone(),
            models,
            pending_modes: Vec::new(),
            reasons: Vec::new(),
            last_time_us: 0,
            first_time_us: None,
            traces: super::trace::listen(),
            wire: None,
            wire_channels: Vec::new(),
            wire_frames: 0,
            wall_times: false,
        }
    }

    /// Puts the tick's wall time into `/mpc` (not in a log that must repeat for a seed).
    pub(crate) fn with_wall_times(mut self, on: bool) -> Self {
        self.wall_times = on;
        self
    }

    /// Also writes the links' frames that come on `frames` to the raw `channels`.
    pub(crate) fn with_wire(
        mut self,
        frames: crossbeam_channel::Receiver<link::TappedFrame>,
        channels: super::recorder::WireChannels,
    ) -> Self {
        self.wire = Some((frames, channels));
        self
    }

    /// Writes the links' frames waiting in their queue.
    fn wire_frames(&mut self) -> Result<(), LogError> {
        let Some((frames, channels)) = &self.wire else {
            return Ok(());
        };
        while let Ok(frame) = frames.try_recv() {
            let index = usize::from(frame.channel);
            if index >= self.wire_channels.len() {
                self.wire_channels = channels
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .clone();
            }
            let Some(channel) = self.wire_channels.get(index) else {
                continue;
            };
            self.writer
                .put_wire(frame.channel, channel, frame.time_us, frame.bytes())?;
            self.wire_frames += 1;
        }
        Ok(())
    }

    /// Serializes and puts one message.
    fn put(
        &mut self,
        topic: Topic,
        time_us: u64,
        message: &impl Serialize,
    ) -> Result<(), LogError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, message).map_err(|e| LogError::Format {
            path: "(message)".into(),
            what: format!("cannot encode a {} message: {e}", topic.name()),
        })?;
        self.messages += 1;
        self.writer.put(topic, time_us, &self.buffer)
    }

    /// Takes samples until the run ends (or `stop` is set and the queue is empty).
    pub(crate) fn run(
        mut self,
        client: &HubClient,
        stop: &AtomicBool,
    ) -> Result<Done<S>, LogError> {
        loop {
            self.wire_frames()?;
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
        self.wire_frames()?;
        let first_us = self.first_time_us.unwrap_or(self.last_time_us);
        Ok(Done {
            wire_frames: self.wire_frames,
            vehicle_seconds: self.last_time_us.saturating_sub(first_us) as f64 * 1e-6,
            messages: self.messages,
            sink: self.writer,
            cpu_seconds: thread_cpu_seconds(),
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
                    let text = outcome.summary();
                    self.put(Topic::Identification, t, &message)?;
                    self.log(t, level::INFO, text)?;
                }
                Ok(())
            }
            Sample::Event(RunEvent::IdentificationFailed(why)) => {
                self.log(self.last_time_us, level::ERROR, why.to_string())
            }
            // The watch's own error trace is on `/log` already.
            Sample::Event(RunEvent::ThreadFailed(_)) => Ok(()),
            Sample::Event(RunEvent::MissionLog(text)) => {
                self.log(self.last_time_us, level::INFO, text.to_string())
            }
            Sample::Event(RunEvent::MissionStep { t_us, step }) => {
                let message = MissionMsg {
                    time_us: t_us,
                    kind: "step",
                    time: Some(step.time),
                    line: Some(step.line),
                    call: Some(&step.call),
                    outcome: &step.outcome,
                };
                self.put(Topic::Mission, t_us, &message)
            }
            Sample::Event(RunEvent::MissionEnded { t_us, end }) => {
                let message = MissionMsg {
                    time_us: t_us,
                    kind: "end",
                    time: None,
                    line: None,
                    call: None,
                    outcome: &end,
                };
                self.put(Topic::Mission, t_us, &message)?;
                self.log(t_us, level::INFO, format!("the mission {end}"))
            }
            Sample::Event(RunEvent::Ended(mode)) => {
                self.flush_modes()?;
                let t = self.last_time_us;
                self.traces(t)?;
                self.put(Topic::Run, t, &RunEndMsg::new(t, mode))
            }
        }
    }

    fn tick(&mut self, tick: &TickSample) -> Result<(), LogError> {
        let t = tick.frame.time_us;
        self.last_time_us = t;
        if self.first_time_us.is_none() {
            self.first_time_us = Some(t);
            self.put(Topic::Params, t, &ParamsMsg::all(t, &self.params))?;
            for (plane, model) in ["x", "y"].into_iter().zip(self.models) {
                if let Some((source, p)) = model {
                    let message = ModelMsg {
                        time_us: t,
                        plane,
                        source,
                        p,
                    };
                    self.put(Topic::Model, t, &message)?;
                }
            }
        }
        self.flush_modes()?;
        self.traces(t)?;
        self.put(Topic::Sensors, t, &SensorsMsg::of(tick))?;
        self.put(Topic::StateX, t, &StateMsg::of(tick, 0))?;
        self.put(Topic::StateY, t, &StateMsg::of(tick, 1))?;
        self.put(Topic::Control, t, &ControlMsg::of(tick))?;
        let telemetry = &tick.telemetry;
        if telemetry.mode == Mode::Identify {
            let message = ExcitationMsg {
                time_us: t,
                d: telemetry.excitation,
                recording: telemetry.recording,
            };
            self.put(Topic::Excitation, t, &message)?;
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
                    dt: step.dt,
                    predicted: step.predicted(),
                    tick_us: self.wall_times.then_some(tick.tick_us),
                };
                self.put(Topic::Mpc, t, &message)?;
            }
        }
        if telemetry.mode == Mode::Track {
            self.put(Topic::Reference, t, &ReferenceMsg::of(tick))?;
        }
        self.writer.tick_done(t)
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
                    self.put(Topic::Params, t, &message)?;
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
                self.put(Topic::Failsafe, t, &message)?;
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
            Event::ReferenceSlowed(slowed) => {
                self.log(t, level::WARNING, slowed.text())?;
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
        self.put(Topic::Commands, t, &message)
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
            self.put(Topic::Mode, t, &message)?;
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

    /// The tracing events that came since the last tick, at vehicle time `t`.
    fn traces(&mut self, t: u64) -> Result<(), LogError> {
        while let Ok(trace) = self.traces.try_recv() {
            let mut message = LogMsg::new(t, trace.level, trace.message);
            message.file = trace.file;
            message.line = trace.line;
            self.put(Topic::Log, t, &message)?;
        }
        Ok(())
    }

    fn log(&mut self, t: u64, level: u8, message: String) -> Result<(), LogError> {
        self.put(Topic::Log, t, &LogMsg::new(t, level, message))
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
