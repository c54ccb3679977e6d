//! The missions shipped in `missions/`, built into the binary (so `ballbot sitl` runs the
//! paper's pipeline from any directory), and the shortcut flags as those missions with their
//! arguments.

use hal::Plane;
use missions::{Dynamic, Limits, Map, Mission, MissionError};

use crate::mpc::track_spec::TrackSpec;

/// The shipped missions: name and text.
pub const SHIPPED: &[(&str, &str)] = &[
    ("paper.rhai", include_str!("../../../missions/paper.rhai")),
    (
        "identify.rhai",
        include_str!("../../../missions/identify.rhai"),
    ),
    (
        "balance.rhai",
        include_str!("../../../missions/balance.rhai"),
    ),
    ("track.rhai", include_str!("../../../missions/track.rhai")),
    ("square.rhai", include_str!("../../../missions/square.rhai")),
    (
        "waypoints.rhai",
        include_str!("../../../missions/waypoints.rhai"),
    ),
    (
        "identify_until_good.rhai",
        include_str!("../../../missions/identify_until_good.rhai"),
    ),
];

/// What a run does when no mission file is given.
#[derive(Debug, Clone, PartialEq)]
pub enum Shortcut {
    /// The paper's pipeline (`missions/paper.rhai`).
    Paper,
    /// `--balance pid|lqr`.
    Balance {
        /// LQR rather than the double loop.
        lqr: bool,
    },
    /// `--identify x|y|both`.
    Identify([bool; 2]),
    /// `--track SPEC` (checked when the command line was parsed).
    Track(String),
}

impl Shortcut {
    /// Its name in the report.
    pub fn name(&self) -> &'static str {
        match self {
            Shortcut::Paper => "paper-pipeline",
            Shortcut::Balance { lqr: false } => "balance-pid",
            Shortcut::Balance { lqr: true } => "balance-lqr",
            Shortcut::Identify([true, true]) => "identify-both",
            Shortcut::Identify([true, false]) => "identify-x",
            Shortcut::Identify(_) => "identify-y",
            Shortcut::Track(..) => "track",
        }
    }

    /// The built-in mission and its `args`.
    ///
    /// # Errors
    /// A shipped mission that does not compile (a build defect the tests catch).
    pub fn mission(&self, limits: Limits) -> Result<(Mission, Map), MissionError> {
        let mut args = Map::new();
        let file = match self {
            Shortcut::Paper => "paper.rhai",
            Shortcut::Balance { lqr } => {
                args.insert("lqr".into(), Dynamic::from_bool(*lqr));
                "balance.rhai"
            }
            Shortcut::Identify(planes) => {
                let plane = match planes {
                    [true, true] => "both",
                    [true, false] => "x",
                    _ => "y",
                };
                args.insert("plane".into(), Dynamic::from(plane.to_string()));
                "identify.rhai"
            }
            Shortcut::Track(text) => {
                let spec: TrackSpec = text.parse().map_err(|message| MissionError::Check {
                    name: "--track".to_string(),
                    problem: missions::Problem {
                        line: 0,
                        column: 0,
                        message,
                    },
                })?;
                let planes: Vec<Dynamic> = Plane::BOTH
                    .into_iter()
                    .filter(|p| spec.planes()[p.index()])
                    .map(|p| Dynamic::from(p.name().to_string()))
                    .collect();
                args.insert("planes".into(), Dynamic::from_array(planes));
                args.insert("track".into(), Dynamic::from(text.clone()));
                let hold = if spec == TrackSpec::Hold { 60.0 } else { 20.0 };
                args.insert("hold".into(), Dynamic::from_float(hold));
                "track.rhai"
            }
        };
        Ok((shipped(file, limits)?, args))
    }
}

/// A shipped mission by file name.
///
/// # Errors
/// As [`Mission::parse`]; an unknown name is a check error.
pub fn shipped(file: &str, limits: Limits) -> Result<Mission, MissionError> {
    let (name, text) = SHIPPED
        .iter()
        .find(|(name, _)| *name == file)
        .ok_or_else(|| MissionError::Check {
            name: file.to_string(),
            problem: missions::Problem {
                line: 0,
                column: 0,
                message: "no such shipped mission".to_string(),
            },
        })?;
    Mission::parse(&format!("missions/{name} (built in)"), text, None, limits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_mission_compiles_and_checks() {
        for (name, _) in SHIPPED {
            if let Err(e) = shipped(name, Limits::default()) {
                panic!("{name}: {e}");
            }
        }
    }
}
