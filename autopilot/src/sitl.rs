//! Software in the loop: the autopilot against the simulated plant in-process, in lockstep.

use std::collections::BTreeMap;
use std::path::PathBuf;

use hal::{Plane, Plant, PlantParams, SimBoard};

use crate::design::{ModelSource, params_model};
use crate::model::PlanarModel;
use crate::report::{LqrReport, Report, TruthPlane};
use crate::runtime::{
    IdentifyConfig, IdentifyOutcome, RunConfig, Scheduled, Speed, install_model, run,
};
use crate::{Command, Core, Mode, P, Params};

/// The report's `identification` entries.
pub fn identification_entries(outcomes: &[IdentifyOutcome]) -> Vec<serde_json::Value> {
    outcomes
        .iter()
        .map(|o| match &o.result {
            Ok(id) => serde_json::to_value(id).expect("an identification serializes"),
            Err(e) => serde_json::json!({
                "plane": o.plane,
                "accepted": false,
                "reason": e.to_string(),
            }),
        })
        .collect()
}

/// What a SITL run does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    /// Nothing: wait for commands.
    Idle,
    /// Arm and hold in BALANCE (the double loop).
    BalancePid,
    /// Arm and hold in LQR.
    BalanceLqr,
    /// Balance, excite the planes (x, y), identify, switch to LQR if accepted, hold 30 s.
    Identify([bool; 2]),
    /// The paper's pipeline, as far as this build has it.
    Pipeline,
}

impl Scenario {
    /// Its name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Idle => "idle",
            Scenario::BalancePid => "balance-pid",
            Scenario::BalanceLqr => "balance-lqr",
            Scenario::Identify([true, true]) => "identify-both",
            Scenario::Identify([true, false]) => "identify-x",
            Scenario::Identify(_) => "identify-y",
            Scenario::Pipeline => "paper-pipeline",
        }
    }

    fn default_duration(self, params: &Params) -> f64 {
        let identify = IDENTIFY_AT
            + params.get(P::ID_LEAD_S)
            + params.get(P::ID_PERIODS).round() * crate::identify::multisine::PERIOD
            + HOLD_AFTER;
        match self {
            Scenario::Idle | Scenario::BalancePid | Scenario::BalanceLqr => 60.0,
            Scenario::Identify(_) | Scenario::Pipeline => identify,
        }
    }
}

/// Options of a SITL run.
#[derive(Debug, Clone)]
pub struct SitlOptions {
    /// What to do.
    pub scenario: Scenario,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Pacing.
    pub speed: Speed,
    /// Vehicle time, s (the scenario's default if absent).
    pub duration: Option<f64>,
    /// Plant file.
    pub plant: Option<PathBuf>,
    /// Parameter file.
    pub params: Option<PathBuf>,
    /// Tilt x, y at which the hand holds the body before arming, deg.
    pub initial_tilt_deg: Option<[f64; 2]>,
    /// Write IDENTIFY's recording here (for `ballbot identify`).
    pub experiment: Option<PathBuf>,
}

impl Default for SitlOptions {
    fn default() -> Self {
        Self {
            scenario: Scenario::Pipeline,
            seed: 1,
            speed: Speed::Max,
            duration: None,
            plant: None,
            params: None,
            initial_tilt_deg: None,
            experiment: None,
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
    /// The LQR design.
    #[error("cannot design the LQR: {0}")]
    Lqr(#[from] crate::lqr::LqrError),
    /// The board.
    #[error(transparent)]
    Board(#[from] hal::BoardError),
}

/// When the scenarios arm, s of vehicle time (the hand holds the body still until then while
/// the gyro bias is measured).
pub const ARM_AT: f64 = 0.2;
/// When the identification scenarios switch to IDENTIFY, s.
pub const IDENTIFY_AT: f64 = 2.0;
/// How long they hold after the identification, s.
pub const HOLD_AFTER: f64 = 30.0;

/// Arm, then excite `planes` (x, y) from BALANCE.
fn identify_schedule(schedule: &mut Vec<Scheduled>, planes: [bool; 2]) {
    let code = f64::from(u8::from(planes[0]) + 2 * u8::from(planes[1]));
    schedule.push(Scheduled {
        t: ARM_AT,
        command: Command::SetParam(P::ID_PLANES, code),
    });
    schedule.push(Scheduled {
        t: ARM_AT,
        command: Command::Arm,
    });
    schedule.push(Scheduled {
        t: IDENTIFY_AT,
        command: Command::SetMode(Mode::Identify),
    });
}

/// Runs a SITL scenario and returns its report.
///
/// # Errors
/// [`SitlError`] for a bad plant or parameter file or a failed design.
pub fn run_sitl(options: &SitlOptions) -> Result<Report, SitlError> {
    let mut plant_params = match &options.plant {
        Some(path) => PlantParams::load(path)?,
        None => PlantParams::default(),
    };
    if let Some(tilt) = options.initial_tilt_deg {
        plant_params.sim.hold_tilt_deg = tilt;
        plant_params.validate("--initial-tilt")?;
    }
    let params = match &options.params {
        Some(path) => Params::load(path)?,
        None => Params::default(),
    };
    let alpha = plant_params.wheel.latitude_deg.to_radians();
    let plant = Plant::new(plant_params, options.seed);
    let truth = plant.linearize();
    let mut core = Core::new(params, alpha);
    let duration = options
        .duration
        .unwrap_or(options.scenario.default_duration(core.params()));
    let mut schedule = Vec::new();
    let needs_model = matches!(options.scenario, Scenario::BalanceLqr);
    if needs_model {
        let from_params = [Plane::X, Plane::Y].map(|p| params_model(core.params(), p));
        let (models, source) = match from_params {
            [Some(x), Some(y)] => ([x, y], ModelSource::Params),
            _ => {
                let m = PlanarModel::from_ab(&truth.a, &truth.b);
                ([m, m], ModelSource::Truth)
            }
        };
        install_model(&mut core, models, source)?;
    }
    match options.scenario {
        Scenario::Idle => {}
        Scenario::BalancePid => schedule.push(Scheduled {
            t: ARM_AT,
            command: Command::Arm,
        }),
        Scenario::BalanceLqr => {
            schedule.push(Scheduled {
                t: ARM_AT,
                command: Command::Arm,
            });
            schedule.push(Scheduled {
                t: ARM_AT + 0.05,
                command: Command::SetMode(Mode::Lqr),
            });
        }
        Scenario::Identify(planes) => identify_schedule(&mut schedule, planes),
        Scenario::Pipeline => identify_schedule(&mut schedule, [false, true]),
    }
    let config = RunConfig {
        duration,
        speed: options.speed,
        schedule,
        stop_on_fall: true,
        settle: 2.0,
        give_up_after: None,
        identify: IdentifyConfig {
            truth: Some(truth.paper_parameters()),
            then: Some(Mode::Lqr),
            experiment_path: options.experiment.clone(),
            wait: options.speed == Speed::Max,
        },
    };
    let mut board = SimBoard::new(plant);
    let summary = run(&mut board, &mut core, &config, None, |_, _| {})?;
    let plant_name = options
        .plant
        .as_ref()
        .map_or("default".to_string(), |p| p.display().to_string());
    let mut report =
        Report::from_summary(&summary, options.seed, options.scenario.name(), &plant_name);
    let truth_plane = TruthPlane {
        A: truth.a,
        B: truth.b,
        p: truth.paper_parameters(),
    };
    report.truth = Some(BTreeMap::from([
        ("x".to_string(), truth_plane.clone()),
        ("y".to_string(), truth_plane),
    ]));
    report.identification = identification_entries(&summary.identifications);
    for plane in Plane::BOTH {
        if let Some(design) = core.lqr(plane) {
            report
                .lqr
                .insert(plane.name().to_string(), LqrReport::from(design));
        }
    }
    Ok(report)
}
