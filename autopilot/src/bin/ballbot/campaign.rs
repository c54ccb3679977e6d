//! `ballbot campaign`: the paper's pipeline on many plants. Its flags are each checked when
//! the command line is parsed: a plant file that does not load, `--plants 0`, a spread outside
//! (0, 1), `--jobs 0` never start a campaign.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use autopilot::Params;
use autopilot::campaign::CampaignOptions;
use autopilot::campaign::draw::Spread;
use hal::PlantParams;

/// The most plants one campaign draws.
pub const MAX_PLANTS: usize = 10_000;

/// `ballbot campaign`.
#[derive(Debug, Clone, clap::Args)]
pub struct CampaignArgs {
    /// The plant file the plants are drawn around (TOML; default hal/plants/default.toml).
    #[arg(long, value_parser = plant_file)]
    pub plant: Option<(PathBuf, PlantParams)>,
    /// How many plants to draw and fly.
    #[arg(long, default_value = "50", value_parser = plant_count)]
    pub plants: usize,
    /// Each physical parameter (masses, inertias, centre-of-mass height, frictions, servo time
    /// constant, sensor noise) is scaled by its own factor, uniform in [1 - spread, 1 + spread].
    #[arg(long, default_value = "0.25")]
    pub spread: Spread,
    /// The seed the plants and their sensor-noise seeds are drawn from.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: every core). The report does not depend on it.
    #[arg(long, value_parser = job_count)]
    pub jobs: Option<usize>,
    /// Parameter file every plant's run uses (TOML, NAME = value).
    #[arg(long, value_parser = params_file)]
    pub params: Option<PathBuf>,
    /// Folder for campaign.json, campaign.md, errors.png/svg and plants/plant-NN.toml.
    #[arg(long, default_value = "campaign")]
    pub out: PathBuf,
}

impl CampaignArgs {
    /// The campaign these flags ask for.
    pub fn options(&self) -> CampaignOptions {
        let (base_file, base) = match &self.plant {
            Some((path, plant)) => (Some(path.clone()), plant.clone()),
            None => (None, PlantParams::default()),
        };
        CampaignOptions {
            base,
            base_file,
            params: self.params.clone(),
            plants: self.plants,
            spread: self.spread,
            seed: self.seed,
            jobs: self
                .jobs
                .unwrap_or_else(autopilot::campaign::pool::default_jobs),
            out: self.out.clone(),
        }
    }
}

/// Runs the campaign, prints the table, writes the report; fails if a plant did.
pub fn campaign(args: &CampaignArgs) -> Result<ExitCode> {
    let options = args.options();
    let report = autopilot::campaign::run_campaign(&options, |line| eprintln!("{line}"))?;
    print!("{}", report.table());
    for path in autopilot::campaign::write_report(&report, &options.out)? {
        println!("  written: {}", path.display());
    }
    if report.summary.failed > 0 {
        anyhow::bail!(
            "{} of {} plants failed (the verdict column says why)",
            report.summary.failed,
            report.summary.plants
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A plant file that loads and is physical.
fn plant_file(text: &str) -> Result<(PathBuf, PlantParams), String> {
    let path = PathBuf::from(text);
    let plant = PlantParams::load(&path).map_err(|e| e.to_string())?;
    Ok((path, plant))
}

/// A parameter file that loads.
fn params_file(text: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(text);
    Params::load(&path).map_err(|e| e.to_string())?;
    Ok(path)
}

fn count(text: &str, what: &str, max: usize) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        _ => Err(format!(
            "`{text}` is not a number of {what}: give 1 to {max}"
        )),
    }
}

/// 1 to [`MAX_PLANTS`].
fn plant_count(text: &str) -> Result<usize, String> {
    count(text, "plants", MAX_PLANTS)
}

/// 1 to 1024.
fn job_count(text: &str) -> Result<usize, String> {
    count(text, "worker threads", 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_outside_their_range_are_refused_with_the_range() {
        assert_eq!(plant_count("8"), Ok(8));
        for bad in ["0", "-3", "many", "10001", "2.5"] {
            let err = plant_count(bad).unwrap_err();
            assert!(err.contains("1 to 10000"), "{bad}: {err}");
        }
        assert!(job_count("0").unwrap_err().contains("worker threads"));
    }

    #[test]
    fn a_missing_or_broken_plant_file_is_refused_naming_it() {
        let err = plant_file("/nonexistent/plant.toml").unwrap_err();
        assert!(err.contains("/nonexistent/plant.toml"), "{err}");
        let path = std::env::temp_dir().join(format!("campaign-bad-{}.toml", std::process::id()));
        let text = hal::plant::DEFAULT_PLANT_TOML.replace("mass = 3.6", "mass = -3.6");
        std::fs::write(&path, text).unwrap();
        let err = plant_file(path.to_str().unwrap()).unwrap_err();
        let _ = std::fs::remove_file(&path);
        assert!(err.contains("ball.mass") && err.contains("-3.6"), "{err}");
    }
}
