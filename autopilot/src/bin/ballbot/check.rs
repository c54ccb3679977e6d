//! `ballbot check MISSION`: a mission script checked without running it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use autopilot::Params;
use missions::{Mission, MissionError};

/// `ballbot check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The mission file.
    mission: PathBuf,
}

/// Prints `NAME: ok`, or every problem of the script with its line and column (exit status 1).
pub fn check(args: &CheckArgs) -> Result<ExitCode> {
    let limits = autopilot::mission::limits(&Params::default());
    match Mission::load(&args.mission, limits) {
        Err(MissionError::Check { name, .. }) => {
            // Every problem, not only the first.
            let text = std::fs::read_to_string(&args.mission)?;
            for p in &Mission::problems_of(&name, &text, limits) {
                eprintln!("{name}:{}:{}: {}", p.line, p.column, p.message);
            }
            Ok(ExitCode::FAILURE)
        }
        Err(e) => {
            eprintln!("{e}");
            Ok(ExitCode::FAILURE)
        }
        Ok(m) => {
            println!("{}: ok", m.name());
            Ok(ExitCode::SUCCESS)
        }
    }
}
