//! What a run does, on the simulated plant (`ballbot sitl`) or on the robot (`ballbot run`): the
//! scenarios as schedules of core commands in vehicle time, and the paths TRACK follows. A plane
//! whose model is known already (the `MDL_*` parameters with `MDL_USE = 1`) is not identified
//! again.

use hal::Plane;

use crate::design::{ModelSource, params_model};
use crate::model::PlanarModel;
use crate::mpc::reference::Reference;
use crate::mpc::waypoints::WaypointPath;
use crate::runtime::{Scheduled, design_plane, install_model};
use crate::{Command, Core, Mode, P, Params};

/// Why a scenario's models could not be installed.
#[derive(Debug, thiserror::Error)]
pub enum ModelsError {
    /// `--balance lqr` without a model of both planes.
    #[error(
        "--balance lqr needs a model: set MDL_USE = 1 and the MDL_X_P*/MDL_Y_P* parameters \
         (`--identify y --save-model FILE` writes them)"
    )]
    NoModel,
    /// The LQR design.
    #[error("cannot design the LQR: {0}")]
    Lqr(#[from] crate::lqr::LqrError),
}

/// What TRACK follows in a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
// Holds a waypoint path inline (about 0.5 KB), as `Reference` does; built once per run.
#[allow(clippy::large_enum_variant)]
pub enum TrackSpec {
    /// The paper's smooth step along an axis, m (3 s transition).
    SmoothStep(Plane, f64, f64),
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
            ["smooth-step", axis, metres, rest @ ..] if rest.len() <= 1 => {
                let axis: Plane = axis.parse().map_err(|e| format!("`{text}`: {e}"))?;
                let d: f64 = metres
                    .parse()
                    .map_err(|_| format!("`{text}`: the distance must be a number"))?;
                if d == 0.0 || !d.is_finite() || d.abs() > 5.0 {
                    return Err(format!(
                        "`{text}`: the distance must be between -5 and 5 m and not zero"
                    ));
                }
                let duration = match rest {
                    [seconds] => number(seconds, "the transition's duration")?,
                    _ => 3.0,
                };
                Ok(TrackSpec::SmoothStep(axis, d, duration))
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
                "`{text}` is not a track: use smooth-step:AXIS:METRES[:SECONDS], square:SIDE_M:SPEED_M_S, \
                 waypoints:SPEED_M_S:DWELL_S:X,Y[:X,Y...], circle:RADIUS_M:PERIOD_S, \
                 figure-eight:SIZE_M:PERIOD_S or hold"
            )),
        }
    }
}

impl TrackSpec {
    /// The planes the path moves (x, y).
    pub fn planes(self) -> [bool; 2] {
        match self {
            TrackSpec::SmoothStep(Plane::X, ..) => [true, false],
            TrackSpec::SmoothStep(Plane::Y, ..) => [false, true],
            _ => [true, true],
        }
    }

    /// The reference, starting at `start` s.
    pub fn reference(self, start: f64) -> Reference {
        let from = [0.0; 2];
        match self {
            TrackSpec::SmoothStep(axis, distance, duration) => Reference::SmoothStep {
                axis,
                from,
                distance,
                start,
                duration,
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
    pub fn seconds(self) -> f64 {
        match self {
            TrackSpec::Hold => 60.0,
            _ => 1.0 + (self.reference(0.0).end()) + 20.0,
        }
    }
}

/// What a run does.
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
    /// Balance, identify the planes the path needs (those without a model), LQR, then TRACK
    /// the path.
    Track(TrackSpec),
    /// The paper's pipeline: balance, identify y, LQR, TRACK a 20 cm smooth step in y, hold.
    Pipeline,
}

/// When the scenarios arm, s of vehicle time (the hand holds the body still until then while
/// the gyro bias is measured).
pub const ARM_AT: f64 = 0.2;
/// When the identification scenarios switch to IDENTIFY, s.
pub const IDENTIFY_AT: f64 = 2.0;
/// How long they hold after the identification, s.
pub const HOLD_AFTER: f64 = 30.0;
/// LQR before TRACK starts, s (after the identification, or after arming with known models).
const LQR_BEFORE_TRACK: f64 = 2.0;

/// The pipeline's step: 20 cm in y, as the paper.
pub const PIPELINE_STEP: TrackSpec = TrackSpec::SmoothStep(Plane::Y, 0.2, 3.0);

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

    /// The path, for the tracking scenarios.
    pub fn track(self) -> Option<TrackSpec> {
        match self {
            Scenario::Track(spec) => Some(spec),
            Scenario::Pipeline => Some(PIPELINE_STEP),
            _ => None,
        }
    }

    /// The planes this scenario identifies, given the planes whose model is known (x, y).
    pub fn identifies(self, known: [bool; 2]) -> [bool; 2] {
        match self {
            Scenario::Identify(planes) => planes,
            _ => match self.track() {
                Some(spec) => {
                    let needed = spec.planes();
                    [needed[0] && !known[0], needed[1] && !known[1]]
                }
                None => [false; 2],
            },
        }
    }

    /// How long it runs by default, s.
    pub fn default_duration(self, params: &Params, known: [bool; 2]) -> f64 {
        match self {
            // Idle waits for a ground station's commands until Ctrl-C (or --duration).
            Scenario::Idle => f64::INFINITY,
            Scenario::BalancePid | Scenario::BalanceLqr => 60.0,
            Scenario::Identify(_) => identify_end(params) + HOLD_AFTER,
            _ => {
                let spec = self.track().expect("a tracking scenario");
                self.track_start(params, known) + spec.seconds()
            }
        }
    }

    /// When TRACK starts, s: after the identification, or soon after arming when every plane
    /// the path needs has a model.
    fn track_start(self, params: &Params, known: [bool; 2]) -> f64 {
        if self.identifies(known).iter().any(|&p| p) {
            identify_end(params) + LQR_BEFORE_TRACK
        } else {
            ARM_AT + LQR_BEFORE_TRACK
        }
    }

    /// Designs the LQR and MPC of every plane whose model the parameters hold (`MDL_USE = 1`),
    /// so the scenario need not identify it again; the planes that have one. `BalanceLqr`
    /// needs both, from the parameters or else from `fallback` (SITL: the plant's own
    /// linearization).
    ///
    /// # Errors
    /// [`ModelsError`].
    pub fn install_models(
        self,
        core: &mut Core,
        fallback: Option<PlanarModel>,
    ) -> Result<[bool; 2], ModelsError> {
        let from_params = Plane::BOTH.map(|p| params_model(core.params(), p));
        if self == Scenario::BalanceLqr {
            let (models, source) = match (from_params, fallback) {
                ([Some(x), Some(y)], _) => ([x, y], ModelSource::Params),
                (_, Some(m)) => ([m, m], ModelSource::Truth),
                _ => return Err(ModelsError::NoModel),
            };
            install_model(core, models, source)?;
        } else {
            for plane in Plane::BOTH {
                if let Some(model) = &from_params[plane.index()] {
                    design_plane(core, plane, model, ModelSource::Params)?;
                }
            }
        }
        Ok(from_params.map(|m| m.is_some()))
    }

    /// The commands, in vehicle time.
    pub fn schedule(self, params: &Params, known: [bool; 2]) -> Vec<Scheduled> {
        let mut schedule = Vec::new();
        let arm = Scheduled {
            t: ARM_AT,
            command: Command::Arm,
        };
        let lqr = Scheduled {
            t: ARM_AT + 0.05,
            command: Command::SetMode(Mode::Lqr),
        };
        match self {
            Scenario::Idle => {}
            Scenario::BalancePid => schedule.push(arm),
            Scenario::BalanceLqr => schedule.extend([arm, lqr]),
            Scenario::Identify(planes) => identify_schedule(&mut schedule, planes),
            Scenario::Track(_) | Scenario::Pipeline => {
                let spec = self.track().expect("a tracking scenario");
                let planes = self.identifies(known);
                if planes.iter().any(|&p| p) {
                    identify_schedule(&mut schedule, planes);
                } else {
                    schedule.extend([arm, lqr]);
                }
                let t = self.track_start(params, known);
                schedule.push(Scheduled {
                    t,
                    command: Command::SetMode(Mode::Track),
                });
                // The transition starts 1 s after TRACK does.
                schedule.push(Scheduled {
                    t,
                    command: Command::SetReference(spec.reference(t + 1.0)),
                });
            }
        }
        schedule
    }
}

/// When the identification's recording ends, s.
fn identify_end(params: &Params) -> f64 {
    IDENTIFY_AT
        + params.get(P::ID_LEAD_S)
        + params.get(P::ID_PERIODS).round() * crate::identify::multisine::PERIOD
}

/// Arm, then excite `planes` (x, y) from BALANCE.
pub(crate) fn identify_schedule(schedule: &mut Vec<Scheduled>, planes: [bool; 2]) {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn modes(schedule: &[Scheduled]) -> Vec<(f64, Mode)> {
        schedule
            .iter()
            .filter_map(|s| match s.command {
                Command::SetMode(m) => Some((s.t, m)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_track_identifies_only_the_planes_without_a_model() {
        let params = Params::default();
        let pipeline = Scenario::Pipeline;
        assert_eq!(pipeline.identifies([false; 2]), [false, true]);
        assert_eq!(pipeline.identifies([false, true]), [false, false]);
        let square = Scenario::Track("square:1:0.1".parse().unwrap());
        assert_eq!(square.identifies([true, false]), [false, true]);
        // Nothing to identify: arm, LQR, TRACK 2 s later.
        let s = pipeline.schedule(&params, [false, true]);
        assert_eq!(
            modes(&s),
            [(ARM_AT + 0.05, Mode::Lqr), (ARM_AT + 2.0, Mode::Track)]
        );
        // y to identify: IDENTIFY, then TRACK 2 s after its recording ends.
        let s = pipeline.schedule(&params, [false; 2]);
        let end = identify_end(&params);
        assert_eq!(
            modes(&s),
            [(IDENTIFY_AT, Mode::Identify), (end + 2.0, Mode::Track)]
        );
        assert!(pipeline.default_duration(&params, [false; 2]) > end + 20.0);
        assert!(pipeline.default_duration(&params, [false, true]) < 30.0);
    }
}
