//! When someone else takes the vehicle from a mission: a ground station's command that was
//! carried out, a failsafe that acts, or a mode change the mission did not ask for. The mission
//! is then aborted.

use crate::TickOutput;
use crate::mode::{Command, Event, FailsafeAction, Mode, Outcome};

/// Whether someone else took over in this tick, and how: a ground station's mode change,
/// arm, disarm, path or termination that was carried out, a failsafe, or a mode change the
/// mission did not ask for (IDENTIFY's own return to BALANCE excepted). `mine` and `outcomes`
/// are the mission's commands of the tick and their outcomes, `others` the hub's clients'.
pub(super) fn takeover(
    out: &TickOutput,
    mine: &[Command],
    outcomes: &[Outcome],
    others: &[(Command, Outcome)],
    awaiting_recording: bool,
) -> Option<String> {
    for (command, outcome) in others {
        let takes_over = matches!(
            command,
            Command::Arm
                | Command::Disarm
                | Command::SetMode(_)
                | Command::FlyPath(_)
                | Command::SetReference(_)
                | Command::SetPositionRef(..)
                | Command::Terminate
        );
        if takes_over && *outcome == Outcome::Accepted {
            let what = match command {
                Command::SetMode(mode) => format!("set the mode to {}", mode.name()),
                other => other.name().to_string(),
            };
            return Some(format!("a ground station took over ({what})"));
        }
    }
    let changed_by_mission = mine
        .iter()
        .zip(outcomes)
        .any(|(c, o)| *o == Outcome::Accepted && changes_mode(c));
    for event in out.events.iter() {
        if let Some(why) = failsafe_takes_over(event) {
            return Some(why);
        }
        if let Event::ModeChanged { from, to } = event {
            // IDENTIFY's own return to BALANCE at the end of its recording.
            let identify_done = *from == Mode::Identify
                && *to == Mode::Balance
                && (awaiting_recording || out.events.iter().any(|e| *e == Event::IdentifyDone));
            if !changed_by_mission && !identify_done {
                return Some(format!(
                    "the mode changed from {} to {}",
                    from.name(),
                    to.name()
                ));
            }
        }
    }
    None
}

/// Why `event` takes the vehicle from the mission, if it is a failsafe that acts (one that only
/// reports, or zeroes one command, leaves the mode alone).
pub(super) fn failsafe_takes_over(event: &Event) -> Option<String> {
    match event {
        Event::Failsafe(kind, action)
            if !matches!(action, FailsafeAction::Report | FailsafeAction::ZeroCommand) =>
        {
            Some(format!("failsafe {kind:?} ({action:?})"))
        }
        _ => None,
    }
}

/// Whether a command of the mission's own changes the mode.
fn changes_mode(command: &Command) -> bool {
    matches!(
        command,
        Command::Arm | Command::Disarm | Command::SetMode(_) | Command::FlyPath(_)
    )
}
