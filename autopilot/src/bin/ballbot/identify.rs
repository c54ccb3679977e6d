//! `ballbot identify FILE`: the offline identification of an experiment file or of a flight
//! log's IDENTIFY periods, printed and written (the work is `autopilot::offline`'s).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use autopilot::Params;
use autopilot::identify::experiment::Experiment;
use autopilot::offline;
use autopilot::runtime::IdentifyOutcome;

use crate::outcome::save_model_file;

/// `ballbot identify`.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// The experiment file.
    experiment: PathBuf,
    /// Only this plane (x or y).
    #[arg(long, value_parser = ["x", "y"])]
    plane: Option<String>,
    /// Write identification.json and identification.md here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Parameter file (LQR weights, ID_FIT_MIN).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Write the parameters with the accepted model(s) to this file (of the last period
    /// identified, for a flight log).
    #[arg(long)]
    save_model: Option<PathBuf>,
    /// A flight log: only its K-th IDENTIFY period (1 is the first; all by default).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    period: Option<u32>,
}

/// Identifies the file's experiments, prints each summary, writes each to its folder and saves
/// the model kept.
pub fn identify(args: IdentifyArgs) -> Result<ExitCode> {
    let given = args
        .params
        .as_ref()
        .map(|path| Params::load(path))
        .transpose()?;
    let sources = offline::sources(&args.experiment, given, args.period, args.out.as_deref())?;
    if let Some(n) = sources.periods {
        println!("{}: {n} IDENTIFY period(s)", args.experiment.display());
    }
    let done = offline::identify(sources, args.plane.as_deref())?;
    for identified in &done.identified {
        let source = &identified.source;
        if let Some(heading) = &source.heading {
            println!("\n## {heading}\n");
        }
        print!("{}", identified.markdown);
        if let Some(dir) = &source.out {
            write_identification(
                dir,
                &source.experiment,
                &identified.markdown,
                &identified.outcomes,
            )?;
        }
    }
    if let (Some(path), Some(kept)) = (&args.save_model, done.kept()) {
        save_model_file(path, &kept.source.params, &kept.outcomes)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `identification.json`, `identification.md` and the figures of one identification in `dir`.
fn write_identification(
    dir: &Path,
    data: &Experiment,
    markdown: &str,
    outcomes: &[IdentifyOutcome],
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let json = serde_json::to_string_pretty(&autopilot::report::identification_entries(outcomes))?;
    std::fs::write(dir.join("identification.json"), json)?;
    std::fs::write(dir.join("identification.md"), markdown)?;
    for outcome in outcomes {
        if let Ok(id) = &outcome.result
            && let Some(record) = data.planes.iter().find(|r| r.plane == outcome.plane)
        {
            for ext in ["png", "svg"] {
                autopilot::identify::write_plots(dir, ext, data, record, id)?;
            }
        }
    }
    println!("written to {}", dir.display());
    Ok(())
}
