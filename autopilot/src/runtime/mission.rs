//! The run loop's end of a mission: it takes the mission's calls at a tick, carries them out
//! (commands through the core with everyone else's, waits in vehicle time, identification on
//! the worker), answers each, and aborts the mission when the ground station or a failsafe
//! takes over.
//!
//! In lockstep (SITL) the loop waits for the mission's next call whenever the mission is
//! running, so script code runs while vehicle time stands still. On the robot the loop never
//! waits: a call is taken at the first tick after it came.
//!
//! Timing: a wait resumes the mission before the commands of the tick whose time has come are
//! gathered, so the commands the mission sends next go out in that same tick (a `wait(1.8)`
//! after an `arm()` at 0.2 s switches at 2.0 s). A command's answer comes after the tick that
//! carried it, and the mission's next commands go out in the tick after.

use std::sync::Arc;

use crossbeam_channel::{Receiver, Sender};
use hal::Plane;
use missions::MissionEnd;

use crate::hub::{Hub, RunEvent, Sample};
use crate::mission::commands::{self, Then, Translated, safe_mode};
use crate::mission::models::{save_model, use_model};
use crate::mission::protocol::{Answer, Call, Reply};
use crate::mission::state::vehicle_state;
use crate::mode::{Command, Event, Mode, Outcome};
use crate::{Core, Telemetry, TickOutput};

use super::IdentifyConfig;
use super::identification::{Identifier, Results, WorkerResult};
use super::journal::JournalFeed;
use super::takeover::{failsafe_takes_over, takeover};

/// How long a run goes on after a mission that failed or was aborted (SITL, no `--duration`),
/// s: long enough to see where the robot settles.
pub const AFTER_FAILURE: f64 = 5.0;

/// What the loop owes the mission.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pending {
    /// The mission is running: its next call is due.
    Running,
    /// Its commands go out this tick; then `Then`.
    Commands(Then),
    /// Resume at this vehicle time.
    Until(f64),
    /// Answer after the next tick.
    NextTick,
    /// Waiting for IDENTIFY's recording.
    Recording,
    /// Waiting for the path to end.
    PathEnd,
    /// The identification worker runs for the mission.
    Identifying,
    /// The script has ended.
    Ended,
}

/// What the run shares with the port: built once, at the start of the run.
pub struct Env<'a> {
    /// The identification's recording and worker.
    pub identifier: Identifier,
    /// The run's identifications, for its report.
    pub results: Results,
    /// The hub, for the mission's log lines and identification events.
    pub hub: Option<&'a Hub>,
    /// How identifications run.
    pub identify: &'a IdentifyConfig,
}

/// How long the run's end waits for a mission's script to take its abort and end.
pub const FINISH_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

/// The loop's end of a mission.
#[derive(Debug)]
pub struct MissionPort {
    calls: Receiver<Call>,
    answers: Sender<Answer>,
    lockstep: bool,
    pending: Pending,
    aborted: Option<String>,
    end: Option<(f64, MissionEnd)>,
    /// The mission's commands of this tick.
    commands: Vec<Command>,
    last: Option<Telemetry>,
    /// The run ends with the mission (SITL); on the robot it goes on balancing.
    ends_run: bool,
    /// The mission's journal, whose new steps go to the hub (the log's `/mission`).
    feed: JournalFeed,
}

impl MissionPort {
    /// The loop's end of the channels to a mission thread; `lockstep`: wait for the mission
    /// while it runs, and end the run with it (SITL). Otherwise (the robot) the run goes on
    /// after the mission until it is interrupted.
    pub fn new(calls: Receiver<Call>, answers: Sender<Answer>, lockstep: bool) -> Self {
        Self {
            calls,
            answers,
            lockstep,
            pending: Pending::Running,
            aborted: None,
            end: None,
            commands: Vec::with_capacity(8),
            last: None,
            ends_run: lockstep,
            feed: JournalFeed::default(),
        }
    }

    /// Publishes the steps `journal` records, and the mission's end, to the hub.
    pub fn with_journal(mut self, journal: missions::Journal) -> Self {
        self.feed = JournalFeed::new(journal);
        self
    }

    /// How the mission ended and when, once it has.
    pub fn end(&self) -> Option<&(f64, MissionEnd)> {
        self.end.as_ref()
    }

    /// Why the mission was aborted, if it was.
    pub fn aborted(&self) -> Option<&str> {
        self.aborted.as_deref()
    }

    /// Whether the run is over at `t` because the mission is (SITL): the frame after a
    /// completed mission's last instant, or [`AFTER_FAILURE`] after a failure or an abort.
    pub fn run_over(&self, t: f64) -> bool {
        if !self.ends_run {
            return false;
        }
        match &self.end {
            Some((at, MissionEnd::Completed)) => t > at + 1e-9,
            Some((at, _)) => t > at + AFTER_FAILURE + 1e-9,
            None => false,
        }
    }

    /// Whether the mission waits for IDENTIFY's recording (the run then hands it over
    /// instead of identifying it itself).
    pub fn awaits_recording(&self) -> bool {
        self.pending == Pending::Recording || self.pending == Pending::Commands(Then::Recording)
    }

    /// The mission's commands for the tick at `t` (s since the first frame): resumes what is
    /// due, then (in lockstep, while the mission runs) takes its calls until one needs the
    /// tick. Commands the run itself needs (the safe mode after a failed mission) go to
    /// `queued`.
    pub fn before_tick(
        &mut self,
        t: f64,
        time_us: u64,
        core: &mut Core,
        env: &mut Env,
        queued: &mut Vec<Command>,
    ) -> &[Command] {
        self.commands.clear();
        if let Pending::Until(at) = self.pending
            && t >= at - 1e-9
        {
            self.pending = Pending::Running;
            self.answer(Reply::Done, t, core);
        }
        while self.pending == Pending::Running {
            let call = if self.lockstep {
                match self.calls.recv() {
                    Ok(call) => call,
                    Err(_) => {
                        self.ended(t, Self::vanished(), core, queued);
                        break;
                    }
                }
            } else {
                match self.calls.try_recv() {
                    Ok(call) => call,
                    Err(crossbeam_channel::TryRecvError::Empty) => break,
                    Err(crossbeam_channel::TryRecvError::Disconnected) => {
                        self.ended(t, Self::vanished(), core, queued);
                        break;
                    }
                }
            };
            self.take(call, t, time_us, core, env, queued);
        }
        self.feed.publish(env.hub, self.end.as_ref(), time_us);
        &self.commands
    }

    fn vanished() -> MissionEnd {
        MissionEnd::Failed {
            message: "the mission thread stopped without an end".to_string(),
            line: 0,
            column: 0,
        }
    }

    fn take(
        &mut self,
        call: Call,
        t: f64,
        time_us: u64,
        core: &mut Core,
        env: &mut Env,
        queued: &mut Vec<Command>,
    ) {
        if let Call::Ended(end) = call {
            self.ended(t, end, core, queued);
            return;
        }
        if let Some(why) = self.aborted.clone() {
            self.answer(Reply::Aborted(why), t, core);
            return;
        }
        match commands::translate(&call, core, self.last.as_ref(), time_us, &mut self.commands) {
            Translated::Commands(then) => {
                self.pending = Pending::Commands(then);
                return;
            }
            Translated::Refused(why) => {
                self.answer(Reply::Refused(why), t, core);
                return;
            }
            Translated::NotACommand => {}
        }
        match call {
            Call::Until(at) if t >= at - 1e-9 => self.answer(Reply::Done, t, core),
            Call::Until(at) => self.pending = Pending::Until(at),
            Call::NextTick(deadline) if t >= deadline - 1e-9 => {
                self.answer(Reply::Ticked(false), t, core)
            }
            Call::NextTick(_) => self.pending = Pending::NextTick,
            Call::Identify(experiment) => {
                env.identifier
                    .start_for_mission(experiment, core.params(), env.identify);
                self.pending = Pending::Identifying;
                if self.lockstep {
                    self.identification_done(t, core, env);
                }
            }
            Call::UseModel(outcomes) => {
                let reply = match use_model(core, &outcomes) {
                    Ok(()) => Reply::Done,
                    Err(why) => Reply::Refused(why),
                };
                self.answer(reply, t, core);
            }
            Call::Param(p) => {
                let value = core.params().get(p);
                self.answer(Reply::Value(value), t, core);
            }
            Call::SaveModel(path, outcomes) => {
                let reply = match save_model(&path, core.params(), &outcomes) {
                    Ok(saved) => Reply::Saved(saved),
                    Err(why) => Reply::Refused(why),
                };
                self.answer(reply, t, core);
            }
            Call::Log(text) => {
                tracing::info!(t, "mission: {text}");
                if let Some(hub) = env.hub {
                    hub.publish(&Sample::Event(RunEvent::MissionLog(text.into())));
                }
                self.answer(Reply::Done, t, core);
            }
            Call::Arm
            | Call::Disarm
            | Call::SetMode(_)
            | Call::SetParam(..)
            | Call::Excite(_)
            | Call::Follow(_)
            | Call::Ended(_) => unreachable!("handled above"),
        }
    }

    fn ended(&mut self, t: f64, end: MissionEnd, core: &Core, queued: &mut Vec<Command>) {
        self.pending = Pending::Ended;
        match &end {
            MissionEnd::Completed => tracing::info!(t, "the mission completed"),
            MissionEnd::Aborted(why) => tracing::warn!(t, "the mission was aborted: {why}"),
            MissionEnd::Failed { .. } => {
                tracing::error!(t, "the mission {end}");
                if let Some(mode) = safe_mode(core) {
                    queued.push(Command::SetMode(mode));
                }
            }
        }
        self.end = Some((t, end));
    }

    /// After the tick at `t`: answers what the tick finished, and aborts the mission when
    /// someone else took over. `outcomes` are those of the mission's commands of this tick;
    /// `others` the commands (and outcomes) of the hub's clients.
    pub fn after_tick(
        &mut self,
        t: f64,
        out: &TickOutput,
        core: &mut Core,
        outcomes: &[Outcome],
        others: &[(Command, Outcome)],
        env: &mut Env,
    ) {
        self.last = Some(out.telemetry);
        if self.pending == Pending::Ended {
            return;
        }
        if self.aborted.is_none()
            && let Some(why) = takeover(
                out,
                &self.commands,
                outcomes,
                others,
                self.awaits_recording(),
            )
        {
            tracing::warn!(t, "mission aborted: {why}");
            if let Some(hub) = env.hub {
                let text = format!("mission aborted: {why}");
                hub.publish(&Sample::Event(RunEvent::MissionLog(text.into())));
            }
            self.aborted = Some(why);
        }
        if let Some(why) = self.aborted.clone() {
            if self.pending == Pending::Identifying {
                // The run collects the worker's result for its report.
                env.identifier.hand_back();
            }
            if !matches!(self.pending, Pending::Running | Pending::Ended) {
                self.pending = Pending::Running;
                self.answer(Reply::Aborted(why), t, core);
            }
            return;
        }
        match self.pending {
            Pending::Commands(then) => {
                let refused = self
                    .commands
                    .iter()
                    .zip(outcomes)
                    .find_map(|(c, o)| match o {
                        Outcome::Accepted => None,
                        Outcome::Denied(why) | Outcome::NotNow(why) => {
                            Some(format!("{} refused: {why}", c.name()))
                        }
                    });
                if let Some(why) = refused {
                    self.pending = Pending::Running;
                    self.answer(Reply::Refused(why), t, core);
                    return;
                }
                match then {
                    Then::Answer => {
                        self.pending = Pending::Running;
                        self.answer(Reply::Done, t, core);
                    }
                    Then::Recording => {
                        self.pending = Pending::Recording;
                        self.recording_done(t, out, core, env);
                    }
                    Then::PathEnd => {
                        self.pending = Pending::PathEnd;
                        self.path_done(t, out, core);
                    }
                }
            }
            Pending::NextTick => {
                self.pending = Pending::Running;
                self.answer(Reply::Ticked(true), t, core);
            }
            Pending::Recording => self.recording_done(t, out, core, env),
            Pending::PathEnd => self.path_done(t, out, core),
            Pending::Identifying => {
                if !self.lockstep {
                    self.identification_done(t, core, env);
                }
            }
            Pending::Running | Pending::Until(_) | Pending::Ended => {}
        }
    }

    fn recording_done(&mut self, t: f64, out: &TickOutput, core: &Core, env: &mut Env) {
        if !out.events.iter().any(|e| *e == Event::IdentifyDone) {
            return;
        }
        self.pending = Pending::Running;
        let reply = match env.identifier.take_recording() {
            Some(experiment) => {
                if let Some(path) = &env.identify.experiment_path
                    && let Err(e) = crate::identify::ExperimentFile::save(&experiment, path)
                {
                    tracing::error!(error = %e, "cannot save the experiment");
                }
                Reply::Recorded(Arc::new(experiment))
            }
            None => Reply::Refused("IDENTIFY ended without a recording".to_string()),
        };
        self.answer(reply, t, core);
    }

    fn path_done(&mut self, t: f64, out: &TickOutput, core: &Core) {
        let now = out.telemetry.time_us as f64 * 1e-6;
        if core.mode() == Mode::Track && now >= core.reference().end() - 1e-9 {
            self.pending = Pending::Running;
            self.answer(Reply::Done, t, core);
        }
    }

    fn identification_done(&mut self, t: f64, core: &mut Core, env: &mut Env) {
        let Some(result) = env.identifier.finished(self.lockstep) else {
            return;
        };
        if let Some(hub) = env.hub {
            hub.publish(&Sample::Event(result.event()));
        }
        let reply = match &result {
            WorkerResult::Done(outcomes) => Reply::Identified(outcomes.clone()),
            WorkerResult::Panicked(why) => Reply::Refused(why.to_string()),
        };
        env.results.add(result);
        self.pending = Pending::Running;
        self.answer(reply, t, core);
    }

    /// Frames stopped coming: a failsafe that fired then aborts the mission too.
    pub fn frames_lost(&mut self, t: f64, events: &crate::mode::Events, core: &Core) {
        if self.aborted.is_some() || self.pending == Pending::Ended {
            return;
        }
        let Some(why) = events.iter().find_map(failsafe_takes_over) else {
            return;
        };
        tracing::warn!(t, "mission aborted: {why}");
        self.aborted = Some(why.clone());
        if !matches!(self.pending, Pending::Running) {
            self.pending = Pending::Running;
            self.answer(Reply::Aborted(why), t, core);
        }
    }

    /// Answers the mission's call with the vehicle at `t`.
    fn answer(&mut self, reply: Reply, t: f64, core: &Core) {
        let state = vehicle_state(t, core, self.last.as_ref());
        let models = Plane::BOTH.map(|p| core.lqr(p).is_some());
        // A mission thread that has gone has nothing to hear.
        let _ = self.answers.send(Answer {
            reply,
            state,
            models,
        });
    }

    /// The run ends: the waiting call (if any) is answered with an abort, and so is every call
    /// after it until the script ends (a script still computing is not waited on past
    /// [`FINISH_WAIT`]); its last steps and its end go to the hub, before the run's own end.
    pub fn finish(&mut self, t: f64, core: &Core, why: &str, hub: Option<&Hub>) {
        if !matches!(self.pending, Pending::Running | Pending::Ended) {
            self.pending = Pending::Running;
            self.answer(Reply::Aborted(why.to_string()), t, core);
        }
        self.aborted.get_or_insert_with(|| why.to_string());
        let deadline = std::time::Instant::now() + FINISH_WAIT;
        while self.end.is_none() {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.calls.recv_timeout(left) {
                Ok(Call::Ended(end)) => self.end = Some((t, end)),
                Ok(_) => self.answer(Reply::Aborted(why.to_string()), t, core),
                Err(_) => break,
            }
        }
        let time_us = self.last.map_or(0, |telemetry| telemetry.time_us);
        self.feed.publish(hub, self.end.as_ref(), time_us);
    }
}
