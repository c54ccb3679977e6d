//! One run of the core against a board, as named steps: a frame's tick and the bookkeeping
//! after it, the board's silence (the hal-timeout failsafe), the end of the run, the
//! identification worker's completion, and the summary. [`super::run_with_mission`] loops over
//! them.

use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Instant;

use hal::{Board, BoardError, SensorFrame};

use crate::hub::{Hub, RunEvent, Sample};
use crate::mode::{Command, Event, Mode};
use crate::watch::ThreadFailure;
use crate::{Core, TickOutput};

use super::identification::{self, Identifier, Results, WorkerResult};
use super::inbox::{Inbox, refuse_requests};
use super::mission::{Env, MissionPort};
use super::publish::{board_link, publish_events, publish_tick};
use super::silence::SilenceWatch;
use super::{Pacer, RunConfig, RunStats, RunSummary, Schedule, redesign};

/// A run under way: the board, the core, the mission and what the run keeps between ticks.
pub(super) struct Run<'a> {
    board: &'a mut dyn Board,
    core: &'a mut Core,
    config: &'a RunConfig,
    mission: Option<&'a mut MissionPort>,
    /// The identification and the hub, shared with the mission's port.
    env: Env<'a>,
    pacer: Pacer,
    stats: RunStats,
    schedule: Schedule<'a>,
    inbox: Inbox,
    silence: SilenceWatch,
    thread_failures: Vec<(f64, ThreadFailure)>,
    /// The vehicle time of the first frame, µs.
    first_time: Option<u64>,
    /// The board's time of the last frame, µs.
    last_time: u64,
    /// Vehicle time of the last frame, s since the first.
    vehicle_seconds: f64,
    tick_period: f64,
    interrupted: bool,
    /// The mode before the last tick (the end's disarm does not count).
    final_mode: Mode,
}

impl<'a> Run<'a> {
    pub(super) fn new(
        board: &'a mut dyn Board,
        core: &'a mut Core,
        config: &'a RunConfig,
        hub: Option<&'a Hub>,
        mission: Option<&'a mut MissionPort>,
    ) -> Self {
        let tick_period = core.params().loop_period();
        let final_mode = core.mode();
        Self {
            pacer: Pacer::new(config.speed),
            stats: RunStats::new(config.settle, config.export_qps.is_some()),
            schedule: Schedule::new(&config.schedule),
            env: Env {
                identifier: Identifier::default(),
                results: Results::default(),
                hub,
                identify: &config.identify,
            },
            inbox: Inbox::new(),
            silence: SilenceWatch::new(),
            thread_failures: Vec::new(),
            first_time: None,
            last_time: 0,
            vehicle_seconds: 0.0,
            tick_period,
            interrupted: false,
            final_mode,
            board,
            core,
            config,
            mission,
        }
    }

    fn hub(&self) -> Option<&'a Hub> {
        self.env.hub
    }

    /// The board, for the run's observer.
    pub(super) fn board(&self) -> &dyn Board {
        &*self.board
    }

    /// The board's next frame.
    ///
    /// # Errors
    /// The board's, a frame timeout included.
    pub(super) fn read_frame(&mut self) -> Result<SensorFrame, BoardError> {
        self.final_mode = self.core.mode();
        self.board.read_frame()
    }

    /// No frame came in time: the hal-timeout failsafe's stop command goes out, the mission
    /// and the waiting clients hear of it; the run stops when interrupted or when it gives up
    /// after [`RunConfig::give_up_after`].
    ///
    /// # Errors
    /// The board's, when the stop command cannot go out.
    pub(super) fn frames_lost(&mut self) -> Result<ControlFlow<()>, BoardError> {
        let hub = self.hub();
        self.stats.frame_timeouts += 1;
        self.silence.silent(self.first_time.is_some());
        let (stop, events) = self.core.frames_lost(self.last_time);
        self.board.write_command(&stop)?;
        self.stats.sent(&stop);
        for event in events.iter() {
            self.stats
                .event(self.vehicle_seconds, event, 0.0, self.tick_period);
        }
        publish_events(hub, self.last_time, &events);
        if let Some(port) = self.mission.as_deref_mut() {
            port.frames_lost(self.vehicle_seconds, &events, self.core);
        }
        // Commands wait for no frame: a command carried out long after it was sent (an arm
        // when the board comes back) would surprise whoever sent it.
        refuse_requests(hub, "no sensor frames from the board: nothing was done");
        if self.interrupt_set() {
            // The stop command above has already gone out.
            self.interrupted = true;
            self.final_mode = self.core.mode();
            return Ok(ControlFlow::Break(()));
        }
        if self
            .config
            .give_up_after
            .is_some_and(|limit| self.silence.for_longer_than(limit))
        {
            return Ok(ControlFlow::Break(()));
        }
        Ok(ControlFlow::Continue(()))
    }

    /// A frame came: its vehicle time, s since the first frame.
    pub(super) fn arrived(&mut self, frame: &SensorFrame) -> f64 {
        self.silence.frame();
        self.last_time = frame.time_us;
        // The core's vehicle clock never goes back and advances by one frame period when the
        // board's clock goes back or jumps, so a jump never makes the whole schedule due at once.
        let now = self.core.vehicle_time_us(frame);
        let t = now.saturating_sub(*self.first_time.get_or_insert(now)) as f64 * 1e-6;
        self.vehicle_seconds = t;
        self.interrupted = self.interrupt_set();
        t
    }

    /// Whether the run is over at `t`: its duration reached, interrupted, or its mission over.
    pub(super) fn over(&self, t: f64) -> bool {
        let mission_over = self.mission.as_ref().is_some_and(|m| m.run_over(t));
        t > self.config.duration + 1e-9 || self.interrupted || mission_over
    }

    /// The end of a run answers its last frame with a disarm: motors off now, not when the
    /// board's own motor timeout notices the silence.
    ///
    /// # Errors
    /// The board's, when the disarm cannot go out.
    pub(super) fn end(&mut self, frame: &SensorFrame) -> Result<(), BoardError> {
        self.final_mode = self.core.mode();
        if self.core.armed() {
            let out = self.core.tick(frame, &[Command::Disarm]);
            self.board.write_command(&out.motor)?;
            self.stats.sent(&out.motor);
            // The clients see the disarm too (their last heartbeat says disarmed).
            let link = board_link(self.board, self.stats.frame_timeouts);
            publish_tick(
                self.hub(),
                frame,
                &out,
                0.0,
                self.tick_period,
                link,
                self.core,
            );
        }
        refuse_requests(self.hub(), "the run has ended");
        Ok(())
    }

    /// The tick of the frame at `t`: the commands due go through the core, the motor command
    /// goes out, then the bookkeeping.
    ///
    /// # Errors
    /// The board's, when the motor command cannot go out.
    pub(super) fn tick(&mut self, t: f64, frame: &SensorFrame) -> Result<TickOutput, BoardError> {
        // The frame's vehicle time: what the core's references are timed in.
        let now_us = self.core.vehicle_time_us(frame);
        let mission_commands: &[Command] = match self.mission.as_deref_mut() {
            Some(port) => {
                port.before_tick(t, now_us, self.core, &mut self.env, &mut self.inbox.queued)
            }
            None => &[],
        };
        self.inbox
            .gather(t, &mut self.schedule, mission_commands, self.env.hub);
        let began = Instant::now();
        let out = self
            .core
            .tick_with(frame, &self.inbox.commands, &mut self.inbox.outcomes);
        let tick_us = began.elapsed().as_secs_f64() * 1e6;
        // The command goes out first; the bookkeeping below waits, the motors do not.
        self.board.write_command(&out.motor)?;
        self.stats.sent(&out.motor);
        self.inbox.collect_others();
        self.inbox.answer();
        self.after_tick(t, frame, &out, tick_us);
        Ok(out)
    }

    /// The tick's bookkeeping: statistics, the recording, the core's events, the hub's
    /// sample, failed helper threads and the mission's answers.
    fn after_tick(&mut self, t: f64, frame: &SensorFrame, out: &TickOutput, tick_us: f64) {
        self.stats.tick(t, tick_us, self.core, out, self.board);
        self.env.identifier.record(self.core, out);
        self.events(t, out);
        let link = board_link(self.board, self.stats.frame_timeouts);
        let hub = self.hub();
        publish_tick(hub, frame, out, tick_us, self.tick_period, link, self.core);
        if let Some(hub) = hub {
            for failure in hub.watch().take() {
                let failure = Arc::new(failure);
                hub.publish(&Sample::Event(RunEvent::ThreadFailed(failure.clone())));
                self.thread_failures.push((t, (*failure).clone()));
            }
        }
        if let Some(port) = self.mission.as_deref_mut() {
            let outcomes = &self.inbox.outcomes[self.inbox.mission.clone()];
            port.after_tick(
                t,
                out,
                self.core,
                outcomes,
                &self.inbox.others,
                &mut self.env,
            );
        }
    }

    /// The core's events of the tick: counted, and acted on (a redesign, an identification).
    fn events(&mut self, t: f64, out: &TickOutput) {
        let mut redesign_needed = false;
        for event in out.events.iter() {
            self.stats
                .event(t, event, self.config.duration - t, self.tick_period);
            match event {
                Event::RedesignNeeded => redesign_needed = true,
                Event::IdentifyDone
                    if !self.mission.as_ref().is_some_and(|m| m.awaits_recording()) =>
                {
                    self.env
                        .identifier
                        .start(self.core.params(), &self.config.identify)
                }
                _ => {}
            }
        }
        if out.events.dropped() > 0 {
            tracing::error!(t, dropped = out.events.dropped(), "events lost in one tick");
        }
        if redesign_needed {
            // Several weights set in one tick: one redesign.
            redesign(self.core);
        }
    }

    /// The identification worker's result, once it has one (not one the mission takes): its
    /// accepted models go into the core, and the mode after IDENTIFY is queued unless a mission
    /// runs (the mission then decides the modes).
    pub(super) fn identification_finished(&mut self) {
        let identifier = &mut self.env.identifier;
        if identifier.for_mission() {
            return;
        }
        let Some(result) = identifier.finished(self.config.identify.wait) else {
            return;
        };
        let mission_running = self.mission.as_ref().is_some_and(|m| m.end().is_none());
        if let WorkerResult::Done(outcomes) = &result
            && identification::adopt(self.core, outcomes)
            && let Some(mode) = self.config.identify.then
            && !mission_running
        {
            self.inbox.queued.push(Command::SetMode(mode));
        }
        if let Some(hub) = self.hub() {
            hub.publish(&Sample::Event(result.event()));
        }
        self.env.results.add(result);
    }

    /// Whether the run stops because the body fell (SITL, when asked to).
    pub(super) fn fell(&self) -> bool {
        self.config.stop_on_fall && self.board.plant().is_some_and(|p| p.fallen())
    }

    /// Waits until the frame at `t` is due (pacing).
    pub(super) fn pace(&self, t: f64) {
        self.pacer.wait_for(t);
    }

    fn interrupt_set(&self) -> bool {
        self.config
            .interrupt
            .as_ref()
            .is_some_and(|flag| flag.load(std::sync::atomic::Ordering::Relaxed))
    }

    /// The run has ended: the mission is told, a late identification collected, the clients
    /// hear the end, and the summary is made.
    pub(super) fn finish(mut self) -> RunSummary {
        let hub = self.hub();
        if let Some(port) = self.mission {
            port.finish(self.vehicle_seconds, self.core, "the run has ended", hub);
        }
        // The run ended before the identification did (a board faster than real time): its
        // result still belongs in the report (and `--save-model`), though nothing flew it.
        if let Some(result) = self.env.identifier.finished(true) {
            self.env.results.add(result);
        }
        if let Some(hub) = hub {
            hub.publish(&Sample::Event(RunEvent::Ended(self.final_mode)));
        }
        let stats = &mut self.stats;
        let tracking = stats.tracking();
        if let Some(path) = &self.config.export_qps {
            stats.write_exported(path);
        }
        let fallen =
            self.board.plant().is_some_and(|p| p.fallen()) || self.core.mode() == Mode::Fallen;
        let results = self.env.results;
        let stats = self.stats;
        RunSummary {
            vehicle_seconds: self.vehicle_seconds,
            wall_seconds: self.pacer.elapsed().as_secs_f64(),
            fallen,
            final_mode: self.final_mode,
            interrupted: self.interrupted,
            motor_command_hash: stats.hash.hex(),
            tilt_deg: stats.tilt,
            tilt_unexcited_deg: stats.tilt_unexcited,
            max_abs_position: stats.max_abs_position,
            tick: stats.tick,
            failsafes: stats.failsafes,
            refusals: stats.refusals,
            slowed: stats.slowed,
            frame_timeouts: stats.frame_timeouts,
            identifications: results.identifications,
            identification_failures: results.failures,
            thread_failures: self.thread_failures,
            hub_dropped: hub.map_or(0, Hub::dropped),
            tracking,
            mpc_counts: stats.mpc_counts,
            mpc_ticks: stats.mpc_ticks,
        }
    }
}
