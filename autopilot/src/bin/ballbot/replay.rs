//! `ballbot replay LOG`: a log's motor commands reproduced through a fresh core and compared.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use autopilot::flightlog::FlightLog;

/// `ballbot replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The log (MCAP).
    file: PathBuf,
}

/// Prints what was replayed; fails with the first difference if the commands do not match.
pub fn replay(args: &ReplayArgs) -> Result<ExitCode> {
    let file = args.file.display();
    let done = autopilot::replay::replay(&FlightLog::open(&args.file)?)?;
    println!("{file}: {done}");
    match done.mismatch() {
        None => println!("  every motor command matches the log"),
        Some(why) => anyhow::bail!("{file}: {why}"),
    }
    Ok(ExitCode::SUCCESS)
}
