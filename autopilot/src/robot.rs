//! A run against a board (the robot's microcontroller, or the emulated one): the same mission
//! runtime as SITL, without lockstep: the board keeps its own clock, so nothing waits for the
//! script or the identification, and the robot keeps balancing.

use std::path::PathBuf;
use std::time::Duration;

use hal::MavlinkBoard;

use crate::flight::{Clients, Flight, fly};
use crate::flightlog::RecorderSettings;
use crate::gcs::{GcsOptions, LinkReport};
use crate::mission::MissionReport;
use crate::report::Report;
use crate::runtime::{IdentifyConfig, RunConfig, RunSummary, Speed, install_known_models};
use crate::sitl::MissionChoice;
use crate::{Core, Mode, P, Params};

/// Options of a run on a board.
#[derive(Debug, Clone)]
pub struct RobotOptions {
    /// The board's address.
    pub address: link::Address,
    /// What sequences the run.
    pub mission: MissionChoice,
    /// The parameters.
    pub params: Params,
    /// Seconds to run (until interrupted if absent).
    pub duration: Option<f64>,
    /// Write IDENTIFY's recordings here.
    pub experiment: Option<PathBuf>,
    /// Ends the run (Ctrl-C).
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Ground-station endpoints.
    pub gcs: GcsOptions,
    /// Write the flight log here.
    pub log: Option<PathBuf>,
    /// Serve the live view (Foxglove WebSocket) at this address.
    pub live: Option<String>,
}

/// What a run on a board leaves.
#[derive(Debug)]
pub struct RobotRun {
    /// The report.
    pub report: Report,
    /// The run's summary.
    pub summary: RunSummary,
    /// The parameters at the end.
    pub params: Params,
    /// The board link's counters: frames, bad frames, skipped bytes.
    pub link: link::FrameStats,
    /// What each ground-station link counted.
    pub links: Vec<LinkReport>,
    /// What the mission did, when one ran.
    pub mission: Option<MissionReport>,
    /// What the flight recorder wrote, when there was one.
    pub log: Option<crate::flightlog::RecorderReport>,
}

/// Runs on the board until the mission and `duration` allow, or Ctrl-C.
///
/// # Errors
/// A mission that does not load, a model that cannot be installed, a board that cannot be
/// opened or fails.
pub fn run_robot(options: RobotOptions) -> anyhow::Result<RobotRun> {
    use anyhow::Context;
    let mut core = Core::new(options.params.clone());
    let models = install_known_models(&mut core, options.mission.needs_both_models(), None)?;
    let mission = options.mission.load(core.params())?;
    let timeout = Duration::from_secs_f64(core.params().get(P::FS_HAL_TO_MS) / 1000.0);
    let mut board = MavlinkBoard::open(&options.address, timeout.max(Duration::from_millis(20)))
        .with_context(|| format!("cannot open the board at {}", options.address))?;
    let config = RunConfig {
        // A robot keeps balancing (or holding, after a path) until Ctrl-C.
        duration: options.duration.unwrap_or(f64::INFINITY),
        speed: Speed::Max,
        schedule: Vec::new(),
        stop_on_fall: false,
        settle: 2.0,
        give_up_after: None,
        identify: IdentifyConfig {
            truth: None,
            then: Some(Mode::Lqr),
            experiment_path: options.experiment.clone(),
            wait: false,
        },
        export_qps: None,
        interrupt: options.interrupt.clone(),
    };
    // On the robot the tick never waits on the recorder: a full queue drops and counts.
    let log = options.log.clone().map(|path| RecorderSettings {
        path,
        lossless: false,
        metadata: std::collections::BTreeMap::from([
            ("mission".to_string(), options.mission.name()),
            ("board".to_string(), options.address.to_string()),
        ]),
    });
    let Flight {
        summary,
        links,
        mission: mission_report,
        log,
    } = fly(
        &mut board,
        &mut core,
        &config,
        Clients {
            gcs: &options.gcs,
            log,
            live: options.live.as_deref(),
            mission,
            lockstep: false,
            models,
            progress: true,
        },
    )?;
    let mut report = Report::of_run(
        &summary,
        &core,
        0,
        &options.mission.name(),
        &options.address.to_string(),
    );
    report.gcs = links.clone();
    report.log = log.as_ref().map(|l| l.path.display().to_string());
    report.mission_run = mission_report.as_ref().map(Into::into);
    Ok(RobotRun {
        report,
        summary,
        params: core.params().clone(),
        link: board.stats(),
        links,
        mission: mission_report,
        log,
    })
}
