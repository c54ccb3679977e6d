//! Runs the core against a board: the board loop (one tick per sensor frame), commands from a
//! schedule in vehicle time and from the [`Hub`]'s clients (ground stations, missions),
//! telemetry and events out to them, pacing, the hal-timeout failsafe, the identification
//! worker, and the run's statistics. Each concern is a module of its own; a run's steps (a
//! tick, a frame lost, the end) are those of `run::Run`, and [`run_with_mission`] loops over them.

mod identification;
mod inbox;
mod journal;
pub mod mission;
mod models;
mod pacing;
mod publish;
mod run;
mod schedule;
mod silence;
mod statistics;
mod takeover;

use std::ops::ControlFlow;
use std::time::Duration;

use hal::{Board, BoardError};

use crate::hub::Hub;
use crate::mode::{Command, Mode};
use crate::stats::{Magnitude, TickTimes};
use crate::{Core, TickOutput};

use run::Run;

pub use identification::{Identifier, IdentifyOutcome, WorkerResult};
pub use models::{ModelsError, design_plane, install_known_models, install_model, redesign};
pub use pacing::{Pacer, Speed};
pub use schedule::{Schedule, Scheduled};
pub use statistics::{FailsafeRecord, MpcCounts, RunStats};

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
    /// Vehicle time run, s (simulated in SITL, the board's on the robot).
    pub vehicle_seconds: f64,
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
    mission: Option<&mut mission::MissionPort>,
    mut observe: impl FnMut(&TickOutput, &dyn Board),
) -> Result<RunSummary, BoardError> {
    let mut run = Run::new(board, core, config, hub, mission);
    loop {
        let frame = match run.read_frame() {
            Ok(frame) => frame,
            Err(BoardError::Timeout(_)) => match run.frames_lost()? {
                ControlFlow::Continue(()) => continue,
                ControlFlow::Break(()) => break,
            },
            Err(e) => return Err(e),
        };
        let t = run.arrived(&frame);
        if run.over(t) {
            run.end(&frame)?;
            break;
        }
        let out = run.tick(t, &frame)?;
        run.identification_finished();
        observe(&out, run.board());
        if run.fell() {
            break;
        }
        run.pace(t);
    }
    Ok(run.finish())
}
