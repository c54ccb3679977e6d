//! `ballbot params`: the parameter table, and a file of every parameter.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use autopilot::Params;

/// `ballbot params`.
#[derive(Debug, clap::Args)]
pub struct ParamsArgs {
    /// Read values from this file first.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Write every parameter to this TOML file.
    #[arg(long)]
    save: Option<PathBuf>,
}

/// Prints the parameters (name, value, range, unit, description) and saves them if asked.
pub fn params(args: ParamsArgs) -> Result<ExitCode> {
    let values = match &args.params {
        Some(path) => Params::load(path)?,
        None => Params::default(),
    };
    print!("{}", values.table());
    if let Some(path) = args.save {
        values.save(&path)?;
        println!("saved to {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
