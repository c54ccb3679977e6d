//! Runs the core against a board: the HAL loop (one tick per sensor frame), commands from a
//! schedule in vehicle time and from a channel (ground stations, missions), pacing, the
//! hal-timeout failsafe, and the run's statistics.

use std::time::{Duration, Instant};

use crossbeam_channel::Receiver;
use hal::{Board, BoardError, Plane};

use crate::design::{ModelSource, design_lqr};
use crate::identify::experiment::{Experiment, PlaneRecord};
use crate::identify::{Identification, IdentifyError, IdentifySettings, identify};
use crate::mode::{Command, Event, FailsafeAction, FailsafeKind, Mode};
use crate::model::PlanarModel;
use crate::stats::{CommandHash, Magnitude, TickTimes};
use crate::{Core, TickOutput};

/// How fast a simulated run goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// As fast as the machine allows (lockstep boards only).
    Max,
    /// This many times real time.
    Factor(f64),
}

impl std::str::FromStr for Speed {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "max" {
            return Ok(Speed::Max);
        }
        match s.parse::<f64>() {
            Ok(k) if k.is_finite() && k > 0.0 => Ok(Speed::Factor(k)),
            _ => Err(format!(
                "`{s}` is not a speed: use max or a factor above zero, e.g. 1.0"
            )),
        }
    }
}

/// A command at a vehicle time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scheduled {
    /// Seconds after the first frame.
    pub t: f64,
    /// The command.
    pub command: Command,
}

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

/// One plane's identification as it went into the run.
#[derive(Debug, Clone)]
pub struct IdentifyOutcome {
    /// "x" or "y".
    pub plane: String,
    /// The result, or why there is none.
    pub result: Result<Identification, IdentifyError>,
}

type Worker = std::thread::JoinHandle<Vec<IdentifyOutcome>>;

/// A failsafe as it went into the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeRecord {
    /// Vehicle time, s.
    pub t: f64,
    /// What.
    pub kind: FailsafeKind,
    /// What was done.
    pub action: FailsafeAction,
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
    /// Frames that did not arrive in time.
    pub frame_timeouts: u64,
    /// Identifications done during the run.
    pub identifications: Vec<IdentifyOutcome>,
    /// How TRACK followed its reference (the last TRACK period).
    pub tracking: Option<crate::mpc::metrics::TrackingReport>,
    /// MPC solves, failures and constrained solves.
    pub mpc_counts: MpcCounts,
    /// Durations of the ticks that ran an MPC solve.
    pub mpc_ticks: TickTimes,
}

/// MPC solve counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MpcCounts {
    /// Solves.
    pub solves: u64,
    /// Failed solves (LQR alone until the next one).
    pub failures: u64,
    /// Solves that needed the constrained QP (the active-set method or clarabel).
    pub constrained: u64,
    /// Of those, the ones clarabel solved because the active-set method could not.
    pub clarabel: u64,
}

/// Designs the LQR and the MPC of a plane on a model and installs them.
///
/// # Errors
/// The LQR's error; an MPC that cannot be built is logged and left out (TRACK then refuses).
pub fn design_plane(
    core: &mut Core,
    plane: Plane,
    model: &PlanarModel,
    source: ModelSource,
) -> Result<(), crate::lqr::LqrError> {
    let ts = core.params().loop_period();
    let design = design_lqr(model, source, core.params(), ts)?;
    core.set_lqr(plane, Some(design));
    let settings = crate::mpc::MpcSettings::new(core.params());
    match crate::mpc::DualModeMpc::new(&design, settings, ts) {
        Ok(mpc) => core.set_mpc(plane, Some(mpc)),
        Err(e) => {
            tracing::error!(plane = plane.name(), error = %e, "cannot build the MPC");
            core.set_mpc(plane, None);
        }
    }
    Ok(())
}

fn start_recording(core: &Core) -> Experiment {
    let ex = core.excitation().expect("IDENTIFY has an excitation");
    let ts = core.params().loop_period();
    let capacity = (ex.length / ts).ceil() as usize + 1;
    let planes = Plane::BOTH
        .into_iter()
        .filter(|p| ex.planes[p.index()])
        .map(|p| PlaneRecord {
            plane: p.name().to_string(),
            controller: Some(core.loop_record()),
            multisine: Some(ex.multisine[p.index()].into()),
            d: Vec::with_capacity(capacity),
            x: Vec::with_capacity(capacity),
            u: Vec::with_capacity(capacity),
            error: Vec::with_capacity(capacity),
            integral: Vec::with_capacity(capacity),
        })
        .collect();
    Experiment {
        version: 1,
        ts,
        ball_radius: core.params().get(crate::P::BALL_RADIUS),
        period: crate::identify::multisine::PERIOD,
        planes,
    }
}

/// Appends one tick to the recording (its planes are the excited ones, x before y).
fn record(experiment: &mut Experiment, excited: [bool; 2], out: &TickOutput) {
    let t = &out.telemetry;
    let planes = Plane::BOTH.into_iter().filter(|p| excited[p.index()]);
    for (plane, record) in planes.zip(&mut experiment.planes) {
        let i = plane.index();
        record.d.push(t.excitation[i]);
        record.x.push(t.states[i]);
        record.u.push(t.planar[i]);
        record.error.push(t.inner_error[i]);
        record.integral.push(t.inner_integral[i]);
    }
}

fn spawn_identification(
    experiment: Experiment,
    params: crate::Params,
    truth: Option<[f64; 8]>,
) -> Worker {
    std::thread::spawn(move || {
        let settings = IdentifySettings {
            fit_min: params.get(crate::P::ID_FIT_MIN),
            ..IdentifySettings::default()
        };
        identify(&experiment, &params, &settings, truth)
            .into_iter()
            .zip(&experiment.planes)
            .map(|(result, record)| IdentifyOutcome {
                plane: record.plane.clone(),
                result,
            })
            .collect()
    })
}

/// Installs the accepted models; returns whether any was.
fn adopt(core: &mut Core, outcomes: &[IdentifyOutcome]) -> bool {
    let mut any = false;
    for outcome in outcomes {
        match &outcome.result {
            Ok(id) if id.accepted => {
                let plane: Plane = outcome.plane.parse().expect("identified planes are x or y");
                match design_plane(
                    core,
                    plane,
                    &PlanarModel::new(id.p),
                    ModelSource::Identified,
                ) {
                    Ok(()) => {
                        tracing::info!(plane = %outcome.plane, p = ?id.p, "model accepted");
                        any = true;
                    }
                    Err(e) => {
                        tracing::error!(plane = %outcome.plane, error = %e, "LQR design failed")
                    }
                }
            }
            Ok(id) => tracing::warn!(plane = %outcome.plane, reason = %id.reason, "model refused"),
            Err(e) => tracing::warn!(plane = %outcome.plane, error = %e, "identification refused"),
        }
    }
    any
}

/// Runs until the duration is reached.
///
/// # Errors
/// A board error other than a frame timeout (which fires the failsafe and goes on).
pub fn run(
    board: &mut dyn Board,
    core: &mut Core,
    config: &RunConfig,
    commands: Option<&Receiver<Command>>,
    mut observe: impl FnMut(&TickOutput, &dyn Board),
) -> Result<RunSummary, BoardError> {
    let wall_start = Instant::now();
    let mut first_time: Option<u64> = None;
    let mut last_time = 0u64;
    let mut hash = CommandHash::default();
    let mut tick = TickTimes::new(1000.0);
    let mut tilt = Magnitude::default();
    let mut tilt_unexcited = Magnitude::default();
    // The last tick in IDENTIFY: its excitation's swing is left out for `settle` s after.
    let mut identify_seen_at: Option<f64> = None;
    let mut failsafes = Vec::new();
    let mut refusals = Vec::new();
    let mut pending: Vec<Command> = Vec::with_capacity(64);
    let mut next_scheduled = 0usize;
    let mut armed_at: Option<f64> = None;
    let mut max_abs_position = [0.0f64; 2];
    let mut frame_timeouts = 0u64;
    let mut sim_seconds = 0.0;
    let mut last_frame_at = Instant::now();
    let mut last_warned: Option<Instant> = None;
    let mut recording: Option<Experiment> = None;
    let mut worker: Option<Worker> = None;
    let mut identifications = Vec::new();
    let mut queued: Vec<Command> = Vec::with_capacity(8);
    let mut track_samples: Vec<crate::mpc::metrics::TrackSample> = Vec::new();
    let mut last_track = None;
    let mut mpc_counts = MpcCounts::default();
    let mut mpc_ticks = TickTimes::new(1000.0);
    let mut exported: Vec<crate::mpc::ExportedQp> = Vec::new();
    let mut structures: Vec<crate::mpc::QpStructure> = Vec::new();
    let tick_period = core.params().loop_period();
    let mut interrupted = false;
    let mut final_mode;
    loop {
        final_mode = core.mode();
        let frame = match board.read_frame() {
            Ok(frame) => frame,
            Err(BoardError::Timeout(_)) => {
                frame_timeouts += 1;
                // Say so once a second: a board that never answers must not look like a hang.
                if last_warned.is_none_or(|at: Instant| at.elapsed() >= Duration::from_secs(1)) {
                    let silent = last_frame_at.elapsed().as_secs_f64();
                    if first_time.is_none() {
                        tracing::warn!(silent_s = silent, "no sensor frame from the board yet");
                    } else {
                        tracing::warn!(silent_s = silent, "the board has stopped sending frames");
                    }
                    last_warned = Some(Instant::now());
                }
                let (stop, events) = core.frames_lost(last_time);
                board.write_command(&stop)?;
                hash.add(&stop);
                for event in events.iter() {
                    if let Event::Failsafe(kind, action) = event {
                        failsafes.push(FailsafeRecord {
                            t: sim_seconds,
                            kind: *kind,
                            action: *action,
                        });
                    }
                }
                let stop_asked = config
                    .interrupt
                    .as_ref()
                    .is_some_and(|flag| flag.load(std::sync::atomic::Ordering::Relaxed));
                if stop_asked {
                    // The stop command above has already gone out.
                    interrupted = true;
                    final_mode = core.mode();
                    break;
                }
                if config
                    .give_up_after
                    .is_some_and(|limit| last_frame_at.elapsed() >= limit)
                {
                    break;
                }
                continue;
            }
            Err(e) => return Err(e),
        };
        last_frame_at = Instant::now();
        last_warned = None;
        let start = *first_time.get_or_insert(frame.time_us);
        last_time = frame.time_us;
        let t = (frame.time_us - start) as f64 * 1e-6;
        sim_seconds = t;
        interrupted = config
            .interrupt
            .as_ref()
            .is_some_and(|flag| flag.load(std::sync::atomic::Ordering::Relaxed));
        if t > config.duration + 1e-9 || interrupted {
            // The end of a run answers its last frame with a disarm: motors off now, not when
            // the board's own motor timeout notices the silence.
            final_mode = core.mode();
            if core.armed() {
                let out = core.tick(&frame, &[Command::Disarm]);
                board.write_command(&out.motor)?;
                hash.add(&out.motor);
            }
            break;
        }
        pending.clear();
        pending.append(&mut queued);
        while next_scheduled < config.schedule.len()
            && config.schedule[next_scheduled].t <= t + 1e-9
        {
            pending.push(config.schedule[next_scheduled].command);
            next_scheduled += 1;
        }
        if let Some(rx) = commands {
            while pending.len() < pending.capacity() {
                match rx.try_recv() {
                    Ok(c) => pending.push(c),
                    Err(_) => break,
                }
            }
        }
        let began = Instant::now();
        let out = core.tick(&frame, &pending);
        let tick_us = began.elapsed().as_secs_f64() * 1e6;
        // The command goes out first; the bookkeeping below waits, the motors do not.
        board.write_command(&out.motor)?;
        hash.add(&out.motor);
        tick.record(tick_us);
        if core.mode() == Mode::Track {
            let mut solved = false;
            for plane in Plane::BOTH {
                if let Some(step) = core.last_mpc(plane)
                    && step.time_us == frame.time_us
                {
                    solved = true;
                    mpc_counts.solves += 1;
                    match step.kind {
                        crate::mpc::SolveKind::Failed => mpc_counts.failures += 1,
                        crate::mpc::SolveKind::ActiveSet => mpc_counts.constrained += 1,
                        crate::mpc::SolveKind::Clarabel => {
                            mpc_counts.constrained += 1;
                            mpc_counts.clarabel += 1;
                        }
                        crate::mpc::SolveKind::Unconstrained => {}
                    }
                    if config.export_qps.is_some()
                        && let Some(mpc) = core.mpc(plane)
                    {
                        if !structures.iter().any(|s| s.plane == plane.name()) {
                            structures.push(mpc.structure(plane.name()));
                        }
                        let mut qp = mpc.export(plane.name(), t, &step.z0, step.u0, step.kind);
                        qp.tick_us = tick_us;
                        exported.push(qp);
                    }
                }
            }
            if solved {
                mpc_ticks.record(tick_us);
            }
            let s = &out.telemetry.states;
            track_samples.push(crate::mpc::metrics::TrackSample {
                t,
                position: [s[0][0], s[1][0]],
                tilt_deg: s[0][1].abs().max(s[1][1].abs()).to_degrees(),
                speed: s[0][2].hypot(s[1][2]),
            });
        } else if !track_samples.is_empty() {
            // TRACK ended: keep its samples and measure them after the run (measuring a path
            // takes far longer than a frame period).
            last_track = Some((
                core.reference(),
                core.track_origin(),
                std::mem::take(&mut track_samples),
            ));
        }
        if out.telemetry.recording {
            let excited = core.excitation().map_or([false; 2], |e| e.planes);
            record(
                recording.get_or_insert_with(|| start_recording(core)),
                excited,
                &out,
            );
        }
        for event in out.events.iter() {
            match event {
                Event::Failsafe(kind, action) => {
                    tracing::warn!(t, kind = kind.name(), action = action.name(), "failsafe");
                    failsafes.push(FailsafeRecord {
                        t,
                        kind: *kind,
                        action: *action,
                    });
                }
                Event::ModeChanged { from, to } => {
                    tracing::info!(t, from = from.name(), to = to.name(), "mode");
                    if *to == Mode::Track && config.duration.is_finite() {
                        let left = ((config.duration - t) / tick_period).ceil().max(0.0) as usize;
                        track_samples.reserve(left + 1);
                    }
                    if *to == Mode::Balance && *from == Mode::Idle {
                        armed_at = Some(t);
                    }
                }
                Event::Refused(command, why) => {
                    tracing::warn!(t, ?command, why, "command refused");
                    refusals.push((t, *command, *why));
                }
                Event::RedesignNeeded => redesign(core),
                Event::IdentifyDone => {
                    if let Some(experiment) = recording.take() {
                        if let Some(path) = &config.identify.experiment_path
                            && let Err(e) = experiment.save(path)
                        {
                            tracing::error!(error = %e, "cannot save the experiment");
                        }
                        worker = Some(spawn_identification(
                            experiment,
                            core.params().clone(),
                            config.identify.truth,
                        ));
                    }
                }
                Event::Accepted(_) => {}
            }
        }
        if let Some(armed) = armed_at
            && core.armed()
            && t >= armed + config.settle
        {
            let truth = board.plant().map(|p| [p.tilt(Plane::X), p.tilt(Plane::Y)]);
            let tilts = truth.unwrap_or([out.telemetry.states[0][1], out.telemetry.states[1][1]]);
            let magnitude = tilts[0].hypot(tilts[1]).to_degrees();
            tilt.add(magnitude);
            if core.mode() == Mode::Identify {
                identify_seen_at = Some(t);
            } else if identify_seen_at.is_none_or(|seen| t >= seen + config.settle) {
                tilt_unexcited.add(magnitude);
            }
            if matches!(core.mode(), Mode::Lqr | Mode::Track) {
                for i in 0..2 {
                    let drift = out.telemetry.states[i][0] - out.telemetry.position_ref[i];
                    max_abs_position[i] = max_abs_position[i].max(drift.abs());
                }
            }
        }
        let finished = worker
            .as_ref()
            .is_some_and(|w| config.identify.wait || w.is_finished());
        if finished && let Some(handle) = worker.take() {
            let outcomes = handle.join().unwrap_or_default();
            if adopt(core, &outcomes)
                && let Some(mode) = config.identify.then
            {
                queued.push(Command::SetMode(mode));
            }
            identifications.extend(outcomes);
        }
        observe(&out, board);
        if config.stop_on_fall && board.plant().is_some_and(|p| p.fallen()) {
            break;
        }
        if let Speed::Factor(k) = config.speed {
            let due = wall_start + Duration::from_secs_f64(t / k);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }
    if let Some(handle) = worker.take() {
        // The run ended before the identification did (a board faster than real time): its
        // result still belongs in the report (and `--save-model`), though nothing flew it.
        identifications.extend(handle.join().unwrap_or_default());
    }
    if !track_samples.is_empty() {
        last_track = Some((core.reference(), core.track_origin(), track_samples));
    }
    // The last TRACK period.
    let tracking = last_track.map(|(reference, origin, samples)| {
        crate::mpc::metrics::measure(&reference, origin, &samples)
    });
    if let Some(path) = &config.export_qps {
        let json = serde_json::json!({ "structure": structures, "qps": exported });
        if let Err(e) = std::fs::write(path, json.to_string()) {
            tracing::error!(path = %path.display(), error = %e, "cannot write the exported QPs");
        }
    }
    let fallen = board.plant().is_some_and(|p| p.fallen()) || core.mode() == Mode::Fallen;
    Ok(RunSummary {
        sim_seconds,
        wall_seconds: wall_start.elapsed().as_secs_f64(),
        fallen,
        final_mode,
        interrupted,
        motor_command_hash: hash.hex(),
        tilt_deg: tilt,
        tilt_unexcited_deg: tilt_unexcited,
        max_abs_position,
        tick,
        failsafes,
        refusals,
        frame_timeouts,
        identifications,
        tracking,
        mpc_counts,
        mpc_ticks,
    })
}

/// Redesigns the installed LQRs after their weights changed.
pub fn redesign(core: &mut Core) {
    for plane in Plane::BOTH {
        if let Some(old) = core.lqr(plane).copied() {
            match design_plane(core, plane, &old.model, old.source) {
                Ok(()) => {}
                Err(e) => {
                    tracing::error!(plane = plane.name(), error = %e, "LQR redesign failed; keeping the old gain");
                }
            }
        }
    }
}

/// Installs a model in both planes (designing their LQRs).
///
/// # Errors
/// The LQR error of the first plane that failed.
pub fn install_model(
    core: &mut Core,
    models: [crate::PlanarModel; 2],
    source: ModelSource,
) -> Result<(), crate::lqr::LqrError> {
    for plane in Plane::BOTH {
        design_plane(core, plane, &models[plane.index()], source)?;
    }
    Ok(())
}
