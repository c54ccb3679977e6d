//! Software in the loop: the autopilot against the simulated plant in-process, in lockstep.

use std::collections::BTreeMap;
use std::path::PathBuf;

use hal::{Plant, PlantParams, SimBoard};

use crate::flight::{Clients, Flight, FlightError, fly};
use crate::flightlog::RecorderSettings;
use crate::gcs::{GcsOptions, LinkReport};
use crate::mission::MissionReport;
use crate::mission::shortcuts::Shortcut;
use crate::model::PlanarModel;
pub use crate::mpc::track_spec::TrackSpec;
use crate::report::{Report, TruthPlane};
use crate::runtime::{
    IdentifyConfig, ModelsError, RunConfig, Scheduled, Speed, install_known_models,
};
use crate::{Command, Core, Mode, P, Params};

/// When the test harness's identification runs arm, s of vehicle time.
pub const ARM_AT: f64 = 0.2;
/// When they switch to IDENTIFY, s.
pub const IDENTIFY_AT: f64 = 2.0;

/// What sequences a run.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionChoice {
    /// Nothing: stay disarmed and wait for commands.
    Idle,
    /// A mission file.
    File(PathBuf),
    /// A built-in mission (the shortcut flags, the paper's pipeline).
    Shortcut(Shortcut),
}

impl MissionChoice {
    /// Loads the mission and its `args` (`None` for idle).
    ///
    /// # Errors
    /// [`missions::MissionError`] (a file that cannot be read, a syntax or check error).
    pub fn load(
        &self,
        params: &Params,
    ) -> Result<Option<(missions::Mission, missions::Map)>, missions::MissionError> {
        let limits = crate::mission::limits(params);
        Ok(match self {
            MissionChoice::Idle => None,
            MissionChoice::File(path) => {
                Some((missions::Mission::load(path, limits)?, missions::Map::new()))
            }
            MissionChoice::Shortcut(s) => Some(s.mission(limits)?),
        })
    }

    /// Its name in the report.
    pub fn name(&self) -> String {
        match self {
            MissionChoice::Idle => "idle".to_string(),
            MissionChoice::File(path) => path.display().to_string(),
            MissionChoice::Shortcut(s) => s.name().to_string(),
        }
    }

    /// Whether the models it starts with must cover both planes (`--balance lqr`).
    pub fn needs_both_models(&self) -> bool {
        *self == MissionChoice::Shortcut(Shortcut::Balance { lqr: true })
    }
}

/// Options of a SITL run.
#[derive(Debug, Clone)]
pub struct SitlOptions {
    /// What sequences the run.
    pub mission: MissionChoice,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Pacing.
    pub speed: Speed,
    /// Vehicle time, s (absent: until the mission ends, or Ctrl-C when idle).
    pub duration: Option<f64>,
    /// Plant file.
    pub plant: Option<PathBuf>,
    /// Parameter file.
    pub params: Option<PathBuf>,
    /// Tilt x, y at which the hand holds the body before arming, deg.
    pub initial_tilt_deg: Option<[f64; 2]>,
    /// Write IDENTIFY's recording here (for `ballbot identify`).
    pub experiment: Option<PathBuf>,
    /// Write the QPs the MPC solved here.
    pub export_qps: Option<PathBuf>,
    /// Set to end the run early (Ctrl-C).
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Ground-station endpoints (none by default in the library; the CLI opens one).
    pub gcs: GcsOptions,
    /// Write the flight log (MCAP) here (none by default in the library; the CLI writes one).
    pub log: Option<PathBuf>,
    /// Serve the live view (Foxglove WebSocket) on this address.
    pub live: Option<String>,
}

impl From<FlightError> for SitlError {
    fn from(e: FlightError) -> Self {
        match e {
            FlightError::Gcs(e) => SitlError::Gcs(e),
            FlightError::Log(e) => SitlError::Log(e),
            FlightError::Board(e) => SitlError::Board(e),
        }
    }
}

impl Default for SitlOptions {
    fn default() -> Self {
        Self {
            mission: MissionChoice::Shortcut(Shortcut::Paper),
            seed: 1,
            speed: Speed::Max,
            duration: None,
            plant: None,
            params: None,
            initial_tilt_deg: None,
            experiment: None,
            export_qps: None,
            interrupt: None,
            gcs: GcsOptions::default(),
            log: None,
            live: None,
        }
    }
}

/// Why a SITL run could not start or went wrong.
#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    /// The plant file.
    #[error(transparent)]
    Plant(#[from] hal::plant::PlantFileError),
    /// The parameter file.
    #[error(transparent)]
    Params(#[from] crate::ParamError),
    /// The models the run starts with.
    #[error(transparent)]
    Models(#[from] ModelsError),
    /// The mission.
    #[error(transparent)]
    Mission(#[from] missions::MissionError),
    /// The board.
    #[error(transparent)]
    Board(#[from] hal::BoardError),
    /// A ground-station endpoint.
    #[error("ground-station link: {0}")]
    Gcs(#[from] link::LinkError),
    /// The flight log.
    #[error("flight log: {0}")]
    Log(#[from] crate::flightlog::LogError),
}

/// A lockstep run that balances, excites `planes` (x, y), records the IDENTIFY run into
/// `experiment` and stops: the data of an identification, for tests and benchmarks.
pub fn record_identify_config(
    planes: [bool; 2],
    experiment: PathBuf,
    params: &Params,
) -> RunConfig {
    let code = crate::params::id_planes_code(planes);
    let schedule = vec![
        Scheduled {
            t: ARM_AT,
            command: Command::SetParam(P::ID_PLANES, code),
        },
        Scheduled {
            t: ARM_AT,
            command: Command::Arm,
        },
        Scheduled {
            t: IDENTIFY_AT,
            command: Command::SetMode(Mode::Identify),
        },
    ];
    RunConfig {
        duration: IDENTIFY_AT
            + params.get(P::ID_LEAD_S)
            + params.get(P::ID_PERIODS).round() * crate::identify::multisine::PERIOD
            + 0.5,
        speed: Speed::Max,
        schedule,
        stop_on_fall: true,
        settle: 2.0,
        give_up_after: None,
        identify: IdentifyConfig {
            truth: None,
            then: None,
            experiment_path: Some(experiment),
            wait: true,
        },
        export_qps: None,
        interrupt: None,
    }
}

/// What a SITL run leaves.
#[derive(Debug)]
pub struct SitlRun {
    /// The report.
    pub report: Report,
    /// The identifications it ran.
    pub identifications: Vec<crate::runtime::IdentifyOutcome>,
    /// The parameters at the end (with the plant's wheel latitude).
    pub params: Params,
    /// What each ground-station link counted.
    pub links: Vec<LinkReport>,
    /// What the mission did, when one ran.
    pub mission: Option<MissionReport>,
    /// What the flight recorder wrote, when there was one.
    pub log: Option<crate::flightlog::RecorderReport>,
}

/// Runs SITL and returns its report.
///
/// # Errors
/// [`SitlError`] for a bad plant or parameter file or a failed design.
pub fn run_sitl(options: &SitlOptions) -> Result<Report, SitlError> {
    Ok(run_sitl_full(options)?.report)
}

/// Runs SITL; the report, the identifications and the final parameters.
///
/// # Errors
/// As [`run_sitl`].
pub fn run_sitl_full(options: &SitlOptions) -> Result<SitlRun, SitlError> {
    let plant_params = match &options.plant {
        Some(path) => PlantParams::load(path)?,
        None => PlantParams::default(),
    };
    run_sitl_on(options, plant_params)
}

/// Runs SITL on `plant_params` (in place of `options.plant`'s file, which only names the plant
/// in the report): what `ballbot campaign` runs for each plant it draws.
///
/// # Errors
/// As [`run_sitl`].
pub fn run_sitl_on(
    options: &SitlOptions,
    mut plant_params: PlantParams,
) -> Result<SitlRun, SitlError> {
    if let Some(tilt) = options.initial_tilt_deg {
        plant_params.sim.hold_tilt_deg = tilt;
        plant_params.validate("--initial-tilt")?;
    }
    let mut params = match &options.params {
        Some(path) => Params::load(path)?,
        None => Params::default(),
    };
    // The simulated robot's geometry is known: the plant file's wheel latitude is the autopilot's.
    params.set(P::WHEEL_LAT_DEG, plant_params.wheel.latitude_deg)?;
    let plant = Plant::new(plant_params, options.seed);
    let truth = plant.linearize();
    let mut core = Core::new(params);
    let models = install_known_models(
        &mut core,
        options.mission.needs_both_models(),
        Some(PlanarModel::from_ab(&truth.a, &truth.b)),
    )?;
    // A syntax or check error stops the run before anything is armed.
    let mission = options.mission.load(core.params())?;
    let config = RunConfig {
        // A mission ends the run; idle waits for commands until Ctrl-C.
        duration: options.duration.unwrap_or(f64::INFINITY),
        speed: options.speed,
        schedule: Vec::new(),
        stop_on_fall: true,
        settle: 2.0,
        give_up_after: None,
        identify: IdentifyConfig {
            truth: Some(truth.paper_parameters()),
            then: Some(Mode::Lqr),
            experiment_path: options.experiment.clone(),
            wait: options.speed == Speed::Max,
        },
        export_qps: options.export_qps.clone(),
        interrupt: options.interrupt.clone(),
    };
    let mut board = SimBoard::new(plant);
    let plant_name = options
        .plant
        .as_ref()
        .map_or("default".to_string(), |p| p.display().to_string());
    let log = options.log.as_ref().map(|path| RecorderSettings {
        path: path.clone(),
        // Lockstep at full speed: the run waits for the recorder, the log is complete.
        lossless: options.speed == Speed::Max,
        metadata: BTreeMap::from([
            ("seed".to_string(), options.seed.to_string()),
            ("mission".to_string(), options.mission.name()),
            ("plant".to_string(), plant_name.clone()),
            ("board".to_string(), "sitl".to_string()),
        ]),
    });
    let flight = fly(
        &mut board,
        &mut core,
        &config,
        Clients {
            gcs: &options.gcs,
            log,
            live: options.live.as_deref(),
            mission,
            // SITL is in lockstep with its mission: vehicle time stands still while the
            // script runs.
            lockstep: true,
            models,
            progress: matches!(options.speed, Speed::Factor(f) if f <= 10.0),
        },
    )?;
    let Flight {
        summary,
        links,
        mission: mission_report,
        log,
    } = flight;
    let mut report = Report::of_run(
        &summary,
        &core,
        options.seed,
        &options.mission.name(),
        &plant_name,
    );
    report.mission_run = mission_report.as_ref().map(Into::into);
    let truth_plane = TruthPlane {
        A: truth.a,
        B: truth.b,
        p: truth.paper_parameters(),
    };
    report.gcs = links.clone();
    report.log = log.as_ref().map(|l| l.path.display().to_string());
    report.truth = Some(BTreeMap::from([
        ("x".to_string(), truth_plane.clone()),
        ("y".to_string(), truth_plane),
    ]));
    Ok(SitlRun {
        report,
        identifications: summary.identifications,
        params: core.params().clone(),
        links,
        mission: mission_report,
        log,
    })
}
