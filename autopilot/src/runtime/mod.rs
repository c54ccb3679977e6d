//! Runs the core against a board: the board loop (one tick per sensor frame), commands from a
//! schedule in vehicle time and from the [`Hub`]'s clients (ground stations, missions),
//! telemetry and events out to them, pacing, the hal-timeout failsafe, the identification
//! worker, and the run's statistics. Each concern is a module of its own; [`run`] composes them.

mod identification;
mod inbox;
pub mod mission;
mod models;
mod pacing;
mod publish;
mod schedule;
mod silence;
mod statistics;
mod takeover;

use std::sync::Arc;
use std::time::{Duration, Instant};

use hal::{Board, BoardError, SensorFrame};

use crate::hub::{Hub, RunEvent, Sample};
use crate::mode::{Command, Event, Mode};
use crate::stats::{Magnitude, TickTimes};
use crate::{Core, TickOutput};

pub use identification::{Identifier, IdentifyOutcome, WorkerResult};
pub use models::{ModelsError, design_plane, install_known_models, install_model, redesign};
pub use pacing::{Pacer, Speed};
pub use schedule::{Schedule, Scheduled};
pub use statistics::{FailsafeRecord, MpcCounts, RunStats};

use inbox::{Inbox, refuse_requests};
use publish::{board_link, publish_events, publish_tick};
use silence::SilenceWatch;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Stop after this much vehicle time, s.
    pub duration: f64,
    /// Pacing.
    pub speed: Speed,
    /// Commands in vehicle time.
    pub schedule: Vec<Scheduled>,
    /// Stop the run when the body falls (SITL).
    pub stop_on_fall: bool,
    /// Balance statistics start this long after arming, s.
    pub settle: f64,
    /// End the run when no frame has come for this long (`None`: keep waiting, sending stop
    /// commands, as on the robot).
    pub give_up_after: Option<Duration>,
    /// What to do with IDENTIFY runs.
    pub identify: IdentifyConfig,
    /// Write every QP the MPC solved here (JSON), for `bench/mpc_osqp.py`.
    pub export_qps: Option<std::path::PathBuf>,
    /// Set (by a Ctrl-C handler, say) to end the run at the next frame, as its duration would.
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What happens when IDENTIFY finishes a recording.
#[derive(Debug, Clone, Default)]
pub struct IdentifyConfig {
    /// SITL: the plant's true `p1..p8`, for `fit_truth_percent`.
    pub truth: Option<[f64; 8]>,
    /// The mode to switch to once a model is accepted.
    pub then: Option<Mode>,
    /// Write the recording here.
    pub experiment_path: Option<std::path::PathBuf>,
    /// Wait for the identification before the next tick (lockstep SITL: vehicle time stands
    /// still meanwhile, so the run stays reproducible). Otherwise the robot keeps balancing
    /// while the worker thread computes.
    pub wait: bool,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Vehicle time run, s.
    pub sim_seconds: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Whether the plant fell (SITL) or the core went FALLEN.
    pub fallen: bool,
    /// The mode at the end (before the disarm that ends a run).
    pub final_mode: Mode,
    /// Ended by [`RunConfig::interrupt`].
    pub interrupted: bool,
    /// Hash of every motor command sent.
    pub motor_command_hash: String,
    /// |tilt| after settling (true tilt in SITL, measured otherwise), deg.
    pub tilt_deg: Magnitude,
    /// The same outside IDENTIFY (whose excitation tilts the body on purpose) and the settling
    /// time after it, deg.
    pub tilt_unexcited_deg: Magnitude,
    /// Largest ball position excursion from where LQR started holding, per plane, m.
    pub max_abs_position: [f64; 2],
    /// Tick timing.
    pub tick: TickTimes,
    /// Failsafes.
    pub failsafes: Vec<FailsafeRecord>,
    /// Refused commands with the reason.
    pub refusals: Vec<(f64, Command, &'static str)>,
    /// References slowed to the MPC's speed bound.
    pub slowed: Vec<(f64, crate::mode::Slowed)>,
    /// Frames that did not arrive in time.
    pub frame_timeouts: u64,
    /// Identifications done during the run.
    pub identifications: Vec<IdentifyOutcome>,
    /// Identification workers that failed (panicked), with the message.
    pub identification_failures: Vec<String>,
    /// Helper threads that failed (the recorder, a ground-station link, the mission, the live
    /// view), with the vehicle time (s since the first frame) the run heard of it.
    pub thread_failures: Vec<(f64, crate::watch::ThreadFailure)>,
    /// Telemetry samples the hub's clients were too slow to take.
    pub hub_dropped: u64,
    /// How TRACK followed each reference it was given, in order.
    pub tracking: Vec<crate::mpc::metrics::TrackingReport>,
    /// MPC solves, failures and constrained solves.
    pub mpc_counts: MpcCounts,
    /// Durations of the ticks that ran an MPC solve.
    pub mpc_ticks: TickTimes,
}

fn interrupted(config: &RunConfig) -> bool {
    config
        .interrupt
        .as_ref()
        .is_some_and(|flag| flag.load(std::sync::atomic::Ordering::Relaxed))
}

/// Vehicle time of a frame, s since the first one: the core's vehicle clock
/// ([`Core::vehicle_time_us`]), which never goes back and advances by one frame period when the
/// board's clock goes back or jumps, so a jump never makes the whole schedule due at once.
fn vehicle_time(core: &Core, frame: &SensorFrame, first: &mut Option<u64>) -> f64 {
    let now = core.vehicle_time_us(frame);
    now.saturating_sub(*first.get_or_insert(now)) as f64 * 1e-6
}

/// Runs until the duration is reached, the run is interrupted or (SITL) the body falls. With a
/// hub, its clients' commands go into the core and every tick and event goes out to them.
///
/// # Errors
/// A board error other than a frame timeout (which fires the failsafe and goes on).
pub fn run(
    board: &mut dyn Board,
    core: &mut Core,
    config: &RunConfig,
    hub: Option<&Hub>,
    observe: impl FnMut(&TickOutput, &dyn Board),
) -> Result<RunSummary, BoardError> {
    run_with_mission(board, core, config, hub, None, observe)
}

/// [`run`], with a mission sequencing it: its calls are taken at the ticks (see
/// [`mission::MissionPort`]) and the run ends with it.
///
/// # Errors
/// As [`run`].
pub fn run_with_mission(
    board: &mut dyn Board,
    core: &mut Core,
    config: &RunConfig,
    hub: Option<&Hub>,
    mut mission: Option<&mut mission::MissionPort>,
    mut observe: impl FnMut(&TickOutput, &dyn Board),
) -> Result<RunSummary, BoardError> {
    let pacer = Pacer::new(config.speed);
    let mut stats = RunStats::new(config.settle, config.export_qps.is_some());
    let mut schedule = Schedule::new(&config.schedule);
    let mut identifier = identification::Identifier::default();
    let mut results = identification::Results::default();
    let mut thread_failures = Vec::new();
    let mut inbox = Inbox::new();
    let mut silence = SilenceWatch::new();
    let mut first_time: Option<u64> = None;
    let mut last_time = 0u64;
    let mut sim_seconds = 0.0;
    let tick_period = core.params().loop_period();
    let mut was_interrupted = false;
    let mut final_mode;
    loop {
        final_mode = core.mode();
        let frame = match board.read_frame() {
            Ok(frame) => frame,
            Err(BoardError::Timeout(_)) => {
                stats.frame_timeouts += 1;
                silence.silent(first_time.is_some());
                let (stop, events) = core.frames_lost(last_time);
                board.write_command(&stop)?;
                stats.sent(&stop);
                for event in events.iter() {
                    stats.event(sim_seconds, event, 0.0, tick_period);
                }
                publish_events(hub, last_time, &events);
                if let Some(port) = mission.as_deref_mut() {
                    port.frames_lost(sim_seconds, &events, core);
                }
                // Commands wait for no frame: a command carried out long after it was sent
                // (an arm when the board comes back) would surprise whoever sent it.
                refuse_requests(hub, "no sensor frames from the board: nothing was done");
                if interrupted(config) {
                    // The stop command above has already gone out.
                    was_interrupted = true;
                    final_mode = core.mode();
                    break;
                }
                if config
                    .give_up_after
                    .is_some_and(|limit| silence.for_longer_than(limit))
                {
                    break;
                }
                continue;
            }
            Err(e) => return Err(e),
        };
        silence.frame();
        last_time = frame.time_us;
        let t = vehicle_time(core, &frame, &mut first_time);
        sim_seconds = t;
        was_interrupted = interrupted(config);
        let mission_over = mission.as_ref().is_some_and(|m| m.run_over(t));
        if t > config.duration + 1e-9 || was_interrupted || mission_over {
            // The end of a run answers its last frame with a disarm: motors off now, not when
            // the board's own motor timeout notices the silence.
            final_mode = core.mode();
            if core.armed() {
                let out = core.tick(&frame, &[Command::Disarm]);
                board.write_command(&out.motor)?;
                stats.sent(&out.motor);
                // The clients see the disarm too (their last heartbeat says disarmed).
                let link = board_link(board, stats.frame_timeouts);
                publish_tick(hub, &frame, &out, 0.0, tick_period, link, core);
            }
            refuse_requests(hub, "the run has ended");
            break;
        }
        // The frame's vehicle time: what the core's references are timed in.
        let now_us = core.vehicle_time_us(&frame);
        let mission_commands: &[Command] = match mission.as_deref_mut() {
            Some(port) => {
                let mut env = mission::Env {
                    identifier: &mut identifier,
                    results: &mut results,
                    hub,
                    identify: &config.identify,
                };
                port.before_tick(t, now_us, core, &mut env, &mut inbox.queued)
            }
            None => &[],
        };
        inbox.gather(t, &mut schedule, mission_commands, hub);
        let began = Instant::now();
        let out = core.tick_with(&frame, &inbox.commands, &mut inbox.outcomes);
        let tick_us = began.elapsed().as_secs_f64() * 1e6;
        // The command goes out first; the bookkeeping below waits, the motors do not.
        board.write_command(&out.motor)?;
        stats.sent(&out.motor);
        inbox.collect_others();
        inbox.answer();
        stats.tick(t, tick_us, core, &out, board);
        identifier.record(core, &out);
        let mut redesign_needed = false;
        for event in out.events.iter() {
            stats.event(t, event, config.duration - t, tick_period);
            match event {
                Event::RedesignNeeded => redesign_needed = true,
                Event::IdentifyDone if !mission.as_ref().is_some_and(|m| m.awaits_recording()) => {
                    identifier.start(core.params(), &config.identify)
                }
                _ => {}
            }
        }
        if out.events.dropped() > 0 {
            tracing::error!(t, dropped = out.events.dropped(), "events lost in one tick");
        }
        if redesign_needed {
            // Several weights set in one tick: one redesign.
            redesign(core);
        }
        let link = board_link(board, stats.frame_timeouts);
        publish_tick(hub, &frame, &out, tick_us, tick_period, link, core);
        if let Some(hub) = hub {
            for failure in hub.watch().take() {
                let failure = Arc::new(failure);
                hub.publish(&Sample::Event(RunEvent::ThreadFailed(failure.clone())));
                thread_failures.push((t, (*failure).clone()));
            }
        }
        if let Some(port) = mission.as_deref_mut() {
            let mut env = mission::Env {
                identifier: &mut identifier,
                results: &mut results,
                hub,
                identify: &config.identify,
            };
            let outcomes = &inbox.outcomes[inbox.mission.clone()];
            port.after_tick(t, &out, core, outcomes, &inbox.others, &mut env);
        }
        if !identifier.for_mission()
            && let Some(result) = identifier.finished(config.identify.wait)
        {
            // Under a running mission the mission decides the modes.
            let mission_running = mission.as_ref().is_some_and(|m| m.end().is_none());
            if let WorkerResult::Done(outcomes) = &result
                && identification::adopt(core, outcomes)
                && let Some(mode) = config.identify.then
                && !mission_running
            {
                inbox.queued.push(Command::SetMode(mode));
            }
            if let Some(hub) = hub {
                hub.publish(&Sample::Event(result.event()));
            }
            results.add(result);
        }
        observe(&out, board);
        if config.stop_on_fall && board.plant().is_some_and(|p| p.fallen()) {
            break;
        }
        pacer.wait_for(t);
    }
    if let Some(port) = mission {
        port.finish(sim_seconds, core, "the run has ended", hub);
    }
    // The run ended before the identification did (a board faster than real time): its
    // result still belongs in the report (and `--save-model`), though nothing flew it.
    if let Some(result) = identifier.finished(true) {
        results.add(result);
    }
    if let Some(hub) = hub {
        hub.publish(&Sample::Event(RunEvent::Ended(final_mode)));
    }
    let tracking = stats.tracking();
    if let Some(path) = &config.export_qps {
        stats.write_exported(path);
    }
    let fallen = board.plant().is_some_and(|p| p.fallen()) || core.mode() == Mode::Fallen;
    Ok(RunSummary {
        sim_seconds,
        wall_seconds: pacer.elapsed().as_secs_f64(),
        fallen,
        final_mode,
        interrupted: was_interrupted,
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
        thread_failures,
        hub_dropped: hub.map_or(0, Hub::dropped),
        tracking,
        mpc_counts: stats.mpc_counts,
        mpc_ticks: stats.mpc_ticks,
    })
}
