//! Software in the loop: the autopilot against the simulated plant in-process, in lockstep.

use std::collections::BTreeMap;
use std::path::PathBuf;

use hal::{Plane, Plant, PlantParams, SimBoard};

use crate::design::{ModelSource, params_model};
use crate::model::PlanarModel;
use crate::mpc::reference::Reference;
use crate::mpc::waypoints::WaypointPath;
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

/// What TRACK follows in a SITL run.
#[derive(Debug, Clone, Copy, PartialEq)]
// Holds a waypoint path inline (about 0.5 KB), as `Reference` does; built once per run.
#[allow(clippy::large_enum_variant)]
pub enum TrackSpec {
    /// The paper's smooth step along an axis, m (3 s transition).
    SmoothStep(Plane, f64),
    /// Waypoints from the TRACK origin (`waypoints:SPEED:DWELL:X,Y:...`, or a square:
    /// `square:SIDE:SPEED`, 2 s dwell at each corner).
    Waypoints(WaypointPath),
    /// A circle of radius m, one turn in s.
    Circle(f64, f64),
    /// A figure-eight of half-width m, one figure in s.
    FigureEight(f64, f64),
    /// Hold position for a minute.
    Hold,
}

impl std::str::FromStr for TrackSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = text.split(':').collect();
        let number = |s: &str, what: &str| -> Result<f64, String> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("`{text}`: {what} must be a number above zero, not `{s}`"))
        };
        match parts.as_slice() {
            ["hold"] => Ok(TrackSpec::Hold),
            ["smooth-step", axis, metres] => {
                let axis: Plane = axis.parse().map_err(|e| format!("`{text}`: {e}"))?;
                let d: f64 = metres
                    .parse()
                    .map_err(|_| format!("`{text}`: the distance must be a number"))?;
                if d == 0.0 || !d.is_finite() || d.abs() > 5.0 {
                    return Err(format!(
                        "`{text}`: the distance must be between -5 and 5 m and not zero"
                    ));
                }
                Ok(TrackSpec::SmoothStep(axis, d))
            }
            ["square", side, speed] => WaypointPath::square(
                [0.0; 2],
                number(side, "the side")?,
                number(speed, "the speed")?,
                2.0,
                0.0,
            )
            .map(TrackSpec::Waypoints)
            .map_err(|e| format!("`{text}`: {e}")),
            ["waypoints", speed, dwell, points @ ..] => {
                let speed = number(speed, "the speed")?;
                let dwell: f64 = dwell
                    .parse()
                    .map_err(|_| format!("`{text}`: the dwell must be a number of seconds"))?;
                let points = points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let xy: Vec<Option<f64>> =
                            p.split(',').map(|v| v.trim().parse().ok()).collect();
                        match xy.as_slice() {
                            [Some(x), Some(y)] => Ok([*x, *y]),
                            _ => Err(format!(
                                "`{text}`: waypoint {} is `{p}`, not X,Y in metres",
                                i + 1
                            )),
                        }
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                WaypointPath::new([0.0; 2], &points, speed, dwell, 0.0)
                    .map(TrackSpec::Waypoints)
                    .map_err(|e| format!("`{text}`: {e}"))
            }
            ["circle", r, period] => Ok(TrackSpec::Circle(
                number(r, "the radius")?,
                number(period, "the period")?,
            )),
            ["figure-eight", size, period] => Ok(TrackSpec::FigureEight(
                number(size, "the size")?,
                number(period, "the period")?,
            )),
            _ => Err(format!(
                "`{text}` is not a track: use smooth-step:AXIS:METRES, square:SIDE_M:SPEED_M_S, \
                 waypoints:SPEED_M_S:DWELL_S:X,Y[:X,Y...], circle:RADIUS_M:PERIOD_S, \
                 figure-eight:SIZE_M:PERIOD_S or hold"
            )),
        }
    }
}

impl TrackSpec {
    fn planes(self) -> [bool; 2] {
        match self {
            TrackSpec::SmoothStep(Plane::X, _) => [true, false],
            TrackSpec::SmoothStep(Plane::Y, _) => [false, true],
            _ => [true, true],
        }
    }

    /// The reference, starting at `start` s.
    pub fn reference(self, start: f64) -> Reference {
        let from = [0.0; 2];
        match self {
            TrackSpec::SmoothStep(axis, distance) => Reference::SmoothStep {
                axis,
                from,
                distance,
                start,
                duration: 3.0,
            },
            TrackSpec::Waypoints(path) => Reference::Waypoints(path.starting_at(start)),
            TrackSpec::Circle(radius, period) => Reference::Circle {
                from,
                radius,
                period,
                start,
            },
            TrackSpec::FigureEight(size, period) => Reference::FigureEight {
                from,
                size,
                period,
                start,
            },
            TrackSpec::Hold => Reference::Hold { at: from },
        }
    }

    /// How long TRACK runs: the path and 20 s to settle (a minute for hold).
    fn seconds(self) -> f64 {
        match self {
            TrackSpec::Hold => 60.0,
            _ => 1.0 + (self.reference(0.0).end()) + 20.0,
        }
    }
}

/// What a SITL run does.
#[derive(Debug, Clone, Copy, PartialEq)]
// Holds a `TrackSpec` inline; built once per run.
#[allow(clippy::large_enum_variant)]
pub enum Scenario {
    /// Nothing: wait for commands.
    Idle,
    /// Arm and hold in BALANCE (the double loop).
    BalancePid,
    /// Arm and hold in LQR.
    BalanceLqr,
    /// Balance, excite the planes (x, y), identify, switch to LQR if accepted, hold 30 s.
    Identify([bool; 2]),
    /// Balance, identify the planes the path needs, LQR, then TRACK the path.
    Track(TrackSpec),
    /// The paper's pipeline: balance, identify y, LQR, TRACK a 20 cm smooth step in y, hold.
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
            Scenario::Track(_) => "track",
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
            Scenario::Identify(_) => identify,
            Scenario::Track(spec) => track_start(params) + spec.seconds(),
            Scenario::Pipeline => track_start(params) + PIPELINE_STEP.seconds(),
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
    /// Write the QPs the MPC solved here.
    pub export_qps: Option<PathBuf>,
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
            export_qps: None,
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

/// The pipeline's step: 20 cm in y, as the paper.
pub const PIPELINE_STEP: TrackSpec = TrackSpec::SmoothStep(Plane::Y, 0.2);

/// When the track scenarios enter TRACK: 2 s of LQR after the identification, s.
fn track_start(params: &Params) -> f64 {
    IDENTIFY_AT
        + params.get(P::ID_LEAD_S)
        + params.get(P::ID_PERIODS).round() * crate::identify::multisine::PERIOD
        + 2.0
}

/// Identify the planes a path needs, then TRACK it (its transition 1 s after TRACK starts).
fn track_schedule(schedule: &mut Vec<Scheduled>, spec: TrackSpec, params: &Params) {
    identify_schedule(schedule, spec.planes());
    let t = track_start(params);
    schedule.push(Scheduled {
        t,
        command: Command::SetMode(Mode::Track),
    });
    schedule.push(Scheduled {
        t,
        command: Command::SetReference(spec.reference(t + 1.0)),
    });
}

/// A lockstep run that balances, excites `planes` (x, y), records the IDENTIFY run into
/// `experiment` and stops: the data of an identification, for tests and benchmarks.
pub fn record_identify_config(
    planes: [bool; 2],
    experiment: PathBuf,
    params: &Params,
) -> RunConfig {
    let mut schedule = Vec::new();
    identify_schedule(&mut schedule, planes);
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
    }
}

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
    let mut params = match &options.params {
        Some(path) => Params::load(path)?,
        None => Params::default(),
    };
    // The simulated robot's geometry is known: the plant file's wheel latitude is the autopilot's.
    params.set(P::WHEEL_LAT_DEG, plant_params.wheel.latitude_deg)?;
    let plant = Plant::new(plant_params, options.seed);
    let truth = plant.linearize();
    let mut core = Core::new(params);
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
        Scenario::Track(spec) => track_schedule(&mut schedule, spec, core.params()),
        Scenario::Pipeline => track_schedule(&mut schedule, PIPELINE_STEP, core.params()),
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
        export_qps: options.export_qps.clone(),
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
    if let Some(tracking) = &summary.tracking {
        report
            .tracking
            .push(serde_json::to_value(tracking).expect("a tracking report serializes"));
    }
    if summary.mpc_counts.solves > 0 {
        report.mpc = Some(serde_json::json!({
            "solves": summary.mpc_counts.solves,
            "failures": summary.mpc_counts.failures,
            "constrained": summary.mpc_counts.constrained,
            "clarabel": summary.mpc_counts.clarabel,
            "solve_us_p50": summary.mpc_ticks.quantile(0.5),
            "solve_us_p99": summary.mpc_ticks.quantile(0.99),
            "timing": "wall time of the control ticks that ran an MPC solve (one or two planes)",
        }));
    }
    for plane in Plane::BOTH {
        if let Some(design) = core.lqr(plane) {
            report
                .lqr
                .insert(plane.name().to_string(), LqrReport::from(design));
        }
    }
    Ok(report)
}
