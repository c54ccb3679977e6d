//! A mission's calls as the core's commands: `arm()`, `set_mode()`, `set_param()`,
//! `excite()` and `path()` become [`Command`]s that go through the core with everyone else's
//! in one tick, and a failed mission leaves the robot in its safest mode.

use hal::Plane;
use missions::{Excitation, PathSpec};

use crate::mode::{Command, Mode};
use crate::mpc::reference::Reference;
use crate::mpc::track_spec::TrackSpec;
use crate::mpc::tracking::TRACK_LEAD;
use crate::mpc::waypoints::WaypointPath;
use crate::{Core, P, Telemetry};

use super::protocol::Call;

/// What the mission waits for once its commands are carried out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Then {
    /// Nothing: the answer comes after the tick.
    Answer,
    /// IDENTIFY's recording.
    Recording,
    /// The end of the path.
    PathEnd,
}

/// What a mission's call became.
#[derive(Debug, Clone, PartialEq)]
pub enum Translated {
    /// Commands for this tick (pushed), then this wait.
    Commands(Then),
    /// The call was refused before any command, with the reason.
    Refused(String),
    /// The call is carried out by the run itself (a wait, an identification, a log line).
    NotACommand,
}

/// Pushes the commands that carry out `call` onto `commands`: `time_us` is the tick's vehicle
/// time and `last` the last tick's telemetry (where a path starts from).
pub fn translate(
    call: &Call,
    core: &Core,
    last: Option<&Telemetry>,
    time_us: u64,
    commands: &mut Vec<Command>,
) -> Translated {
    match call {
        Call::Arm => commands.push(Command::Arm),
        Call::Disarm => commands.push(Command::Disarm),
        Call::SetMode(mode) => commands.push(Command::SetMode(*mode)),
        Call::SetParam(p, v) => {
            // The declaration's range and the rules between parameters, named.
            if let Err(e) = core.params().clone().set_checked(*p, *v) {
                return Translated::Refused(e.to_string());
            }
            commands.push(Command::SetParam(*p, *v));
        }
        Call::Excite(excitation) => {
            excite_commands(excitation, commands);
            return Translated::Commands(Then::Recording);
        }
        Call::Follow(path) => {
            return match path_commands(path, core, last, time_us, commands) {
                Ok(()) => Translated::Commands(Then::PathEnd),
                Err(why) => Translated::Refused(why),
            };
        }
        Call::Until(_)
        | Call::NextTick(_)
        | Call::Identify(_)
        | Call::UseModel(_)
        | Call::Param(_)
        | Call::SaveModel(..)
        | Call::Log(_)
        | Call::Ended(_) => return Translated::NotACommand,
    }
    Translated::Commands(Then::Answer)
}

/// The safest mode to leave the robot in after a failed mission: LQR with a model, else
/// BALANCE (`None`: disarmed or fallen, or already there).
pub fn safe_mode(core: &Core) -> Option<Mode> {
    if !core.armed() || core.mode() == Mode::Fallen {
        return None;
    }
    // The core's own rule: LQR with any plane's accepted (stabilising) model.
    let accepted = Plane::BOTH
        .iter()
        .any(|p| core.lqr(*p).is_some_and(|d| d.stabilises()));
    let target = if accepted { Mode::Lqr } else { Mode::Balance };
    (core.mode() != target && !(core.mode() == Mode::Lqr && target == Mode::Balance))
        .then_some(target)
}

/// IDENTIFY's parameters and the switch, in one tick.
fn excite_commands(excitation: &Excitation, commands: &mut Vec<Command>) {
    let code = crate::params::id_planes_code(excitation.planes);
    commands.push(Command::SetParam(P::ID_PLANES, code));
    if let Some(alpha) = excitation.alpha {
        commands.push(Command::SetParam(P::ID_ALPHA, alpha));
    }
    if let Some(periods) = excitation.periods {
        commands.push(Command::SetParam(P::ID_PERIODS, periods.round()));
    }
    if let Some(lead) = excitation.lead {
        commands.push(Command::SetParam(P::ID_LEAD_S, lead));
    }
    commands.push(Command::SetMode(Mode::Identify));
}

/// The commands that make TRACK follow `path` from where the vehicle is: entering TRACK
/// or from where TRACK holds now; the path starts [`TRACK_LEAD`] after `time_us`.
fn path_commands(
    path: &PathSpec,
    core: &Core,
    last: Option<&Telemetry>,
    time_us: u64,
    commands: &mut Vec<Command>,
) -> Result<(), String> {
    let now = time_us as f64 * 1e-6;
    let in_track = core.mode() == Mode::Track;
    let (from, start) = match (in_track, last) {
        (true, Some(tm)) => {
            let origin = core.track_origin();
            (
                [tm.reference[0] - origin[0], tm.reference[1] - origin[1]],
                now + TRACK_LEAD,
            )
        }
        _ => ([0.0; 2], now + TRACK_LEAD),
    };
    let reference = match path {
        PathSpec::SmoothStep {
            axis,
            distance,
            duration,
        } => Reference::SmoothStep {
            axis: axis.parse::<Plane>().map_err(|e| e.to_string())?,
            from,
            distance: *distance,
            start,
            duration: *duration,
        },
        PathSpec::Circle { radius, period } => Reference::Circle {
            from,
            radius: *radius,
            period: *period,
            start,
        },
        PathSpec::FigureEight { size, period } => Reference::FigureEight {
            from,
            size: *size,
            period: *period,
            start,
        },
        PathSpec::Track(spec) => spec.parse::<TrackSpec>()?.reference_from(from, start),
        PathSpec::Waypoints {
            points,
            speed,
            dwell,
        } => {
            // In the local frame, from where the ball is: the core moves it into TRACK's.
            let speed = speed.unwrap_or_else(|| core.params().get(P::MIS_SPEED));
            let here = last.map_or([0.0; 2], |tm| [tm.states[0][0], tm.states[1][0]]);
            let path =
                WaypointPath::new(here, points, speed, *dwell, now).map_err(|e| e.to_string())?;
            commands.push(Command::FlyPath(path));
            return Ok(());
        }
    };
    if let Some(problem) = reference.problem() {
        return Err(problem.to_string());
    }
    if !in_track {
        commands.push(Command::SetMode(Mode::Track));
    }
    commands.push(Command::SetReference(reference));
    Ok(())
}
