//! `ballbot log info | export | plot | recover`: reviewing a flight log (MCAP).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use autopilot::flightlog::{FlightLog, experiments, export, info, plot, recover};

/// `ballbot log`'s actions.
#[derive(Debug, clap::Subcommand)]
pub enum LogCmd {
    /// Duration, channels with message counts and rates, the mode timeline, failsafes,
    /// identification results and the mission.
    Info {
        /// The log.
        file: PathBuf,
    },
    /// One channel as JSON lines (or CSV), to standard output or a file.
    Export {
        /// The log.
        file: PathBuf,
        /// The channel, e.g. /state/y.
        #[arg(long)]
        topic: String,
        /// CSV (nested fields flattened) instead of JSON lines.
        #[arg(long)]
        csv: bool,
        /// Write here instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The paper's figures as PNG and SVG: y and its reference with the settling band, the
    /// x-y path, u_mpc raw and filtered, the tilt, and the identification fit.
    Plot {
        /// The log.
        file: PathBuf,
        /// The folder to write them in.
        #[arg(long)]
        out: PathBuf,
    },
    /// Rewrite a log that was never finished (killed, power lost) as a finished MCAP file,
    /// keeping every whole chunk.
    Recover {
        /// The log.
        file: PathBuf,
        /// The file to write (default: NAME.recovered.mcap beside it).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Carries out one `ballbot log` action.
pub fn log(action: LogCmd) -> Result<ExitCode> {
    match action {
        LogCmd::Info { file } => print!("{}", info::summary(&FlightLog::open(&file)?)?),
        LogCmd::Export {
            file,
            topic,
            csv,
            out,
        } => export_topic(&file, &topic, csv, out.as_deref())?,
        LogCmd::Plot { file, out } => {
            for path in plot_figures(&file, &out)? {
                println!("{}", path.display());
            }
        }
        LogCmd::Recover { file, out } => {
            let out = out.unwrap_or_else(|| recover::default_output(&file));
            let done = recover::recover(&file, &out)?;
            println!(
                "{}: {} messages from {:.3} s to {:.3} s written to {}{}",
                file.display(),
                done.messages,
                done.span.0,
                done.span.1,
                done.path.display(),
                done.torn.map_or(String::new(), |t| format!(
                    " (the input stopped at a torn record: {t})"
                ))
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `log export`: one channel to `out` (with a count on standard error) or standard output.
fn export_topic(file: &Path, topic: &str, csv: bool, out: Option<&Path>) -> Result<()> {
    let log = FlightLog::open(file)?;
    match out {
        Some(path) => {
            let mut w = std::io::BufWriter::new(
                std::fs::File::create(path)
                    .with_context(|| format!("cannot create {}", path.display()))?,
            );
            let n = export::export(&log, topic, csv, &mut w)?;
            w.flush()?;
            eprintln!("{n} messages written to {}", path.display());
        }
        None => {
            let mut w = std::io::BufWriter::new(std::io::stdout().lock());
            export::export(&log, topic, csv, &mut w)?;
            w.flush()?;
        }
    }
    Ok(())
}

/// `log plot`: the run's figures, and the identification's if the log has an IDENTIFY.
fn plot_figures(file: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let log = FlightLog::open(file)?;
    let mut written = plot::write_figures(&log, out)?;
    if log.topic("/excitation").next().is_some() {
        written.extend(experiments::write_identification_figures(&log, out)?);
    }
    Ok(written)
}
