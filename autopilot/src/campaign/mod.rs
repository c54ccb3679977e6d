//! `ballbot campaign`: the paper's pipeline on many plants drawn around a plant file, in
//! parallel, and the spread of what it reaches (docs/identification.md, "Robustness across
//! plants").
//!
//! Each plant runs exactly what `ballbot sitl --plant FILE --seed S` runs (the built-in
//! `missions/paper.rhai`: balance, identify y, LQR on the identified model, the MPC's 20 cm
//! step) against `hal`'s simulated plant of its own parameters; its identification is judged
//! against that plant's own linearization. The plants are drawn from the seed alone and each
//! run is in lockstep at full speed, so a campaign's report is the same whatever `--jobs`
//! (only its wall times differ).

pub mod draw;
pub mod figure;
pub mod goal;
pub mod outcome;
pub mod pool;
pub mod report;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use hal::PlantParams;

use crate::mission::shortcuts::Shortcut;
use crate::sitl::{MissionChoice, SitlOptions};
use crate::{P, Params};
use draw::{DISTRIBUTION, DrawnPlant, Spread};
use outcome::PlantOutcome;
use report::{CampaignReport, CampaignSetup, CampaignSummary, CampaignTiming};

/// What a campaign runs.
#[derive(Debug, Clone)]
pub struct CampaignOptions {
    /// The plant the others are drawn around.
    pub base: PlantParams,
    /// Its file, or `None` for the default plant.
    pub base_file: Option<PathBuf>,
    /// A parameter file every plant's run uses.
    pub params: Option<PathBuf>,
    /// How many plants.
    pub plants: usize,
    /// How far each factor may be from 1.
    pub spread: Spread,
    /// The seed the plants (and their sensor-noise seeds) are drawn from.
    pub seed: u64,
    /// Worker threads.
    pub jobs: usize,
    /// Where the plant files and the report go.
    pub out: PathBuf,
}

/// Why a campaign could not run or its report could not be written. A plant that fails is
/// not an error: it is in the report.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The parameter file.
    #[error(transparent)]
    Params(#[from] crate::ParamError),
    /// A file or folder could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The figure.
    #[error(transparent)]
    Plot(#[from] crate::identify::plots::PlotError),
}

fn write(path: &Path, text: &str) -> Result<(), CampaignError> {
    std::fs::write(path, text).map_err(|source| CampaignError::Write {
        path: path.display().to_string(),
        source,
    })
}

impl CampaignOptions {
    /// The command line that runs this campaign again (`--jobs` changes no result).
    pub fn command(&self) -> String {
        let mut cmd = format!(
            "ballbot campaign --plants {} --spread {} --seed {}",
            self.plants,
            self.spread.value(),
            self.seed
        );
        if let Some(f) = &self.base_file {
            cmd.push_str(&format!(" --plant {}", f.display()));
        }
        if let Some(f) = &self.params {
            cmd.push_str(&format!(" --params {}", f.display()));
        }
        cmd.push_str(&format!(" --out {}", self.out.display()));
        cmd
    }

    /// Plant `index`'s file.
    pub fn plant_file(&self, index: usize) -> PathBuf {
        self.out
            .join("plants")
            .join(format!("plant-{index:02}.toml"))
    }

    /// The command that runs one drawn plant alone.
    fn reproduce(&self, drawn: &DrawnPlant) -> String {
        let mut cmd = format!(
            "ballbot sitl --plant {} --seed {} --gcs none",
            self.plant_file(drawn.index).display(),
            drawn.seed
        );
        if let Some(f) = &self.params {
            cmd.push_str(&format!(" --params {}", f.display()));
        }
        cmd
    }

    /// The SITL run of one plant: `ballbot sitl`'s defaults with its seed and files.
    fn sitl(&self, drawn: &DrawnPlant) -> SitlOptions {
        SitlOptions {
            mission: MissionChoice::Shortcut(Shortcut::Paper),
            seed: drawn.seed,
            plant: Some(self.plant_file(drawn.index)),
            params: self.params.clone(),
            ..SitlOptions::default()
        }
    }
}

/// Runs one drawn plant and judges it. A run that cannot start is that plant's failure.
fn run_plant(options: &CampaignOptions, drawn: &DrawnPlant, fit_min: f64) -> PlantOutcome {
    let started = Instant::now();
    let file = Some(options.plant_file(drawn.index).display().to_string());
    let reproduce = options.reproduce(drawn);
    let mut outcome = match crate::sitl::run_sitl_on(&options.sitl(drawn), drawn.plant.clone()) {
        Ok(run) => PlantOutcome::of_run(drawn, reproduce, file, &run.report, fit_min),
        Err(e) => PlantOutcome::not_run(drawn, reproduce, file, format!("run error: {e}")),
    };
    if let (Some(id), Some(truth)) = (&mut outcome.identification, outcome.truth_p)
        && id.needs_noise_check()
    {
        let seeds: Vec<u64> = (1..=goal::NOISE_SEEDS)
            .map(|k| drawn.seed.wrapping_add(k))
            .collect();
        let others = seeds
            .iter()
            .map(|&seed| identified_error(options, drawn, seed, &truth))
            .collect();
        id.check_noise(seeds, others);
    }
    outcome.conclude();
    outcome.wall_seconds = started.elapsed().as_secs_f64();
    outcome
}

/// The error of `p` when `drawn` flies with another noise seed (`None`: no identification).
fn identified_error(
    options: &CampaignOptions,
    drawn: &DrawnPlant,
    seed: u64,
    truth: &[f64; 8],
) -> Option<[f64; 8]> {
    let sitl = SitlOptions {
        seed,
        ..options.sitl(drawn)
    };
    let run = crate::sitl::run_sitl_on(&sitl, drawn.plant.clone()).ok()?;
    run.report
        .identification
        .iter()
        .find(|e| e.plane() == "y")
        .and_then(|e| e.p())
        .map(|p| goal::errors_percent(&p, truth))
}

/// One progress line.
fn progress_line(done: usize, total: usize, p: &PlantOutcome) -> String {
    let status = if p.passed() {
        "ok".to_string()
    } else {
        format!("FAIL: {}", p.failures.join("; "))
    };
    format!(
        "campaign: plant {:02} done ({done}/{total}) in {:.2} s: {status}",
        p.index, p.wall_seconds
    )
}

/// Draws the plants, writes their files into `options.out/plants`, runs them on
/// `options.jobs` threads and gathers the report; `progress` gets a line as each plant ends.
///
/// # Errors
/// [`CampaignError`]: a parameter file that does not load, a plant file that cannot be written.
pub fn run_campaign(
    options: &CampaignOptions,
    progress: impl Fn(&str) + Sync,
) -> Result<CampaignReport, CampaignError> {
    let params = match &options.params {
        Some(path) => Params::load(path)?,
        None => Params::default(),
    };
    let fit_min = params.get(P::ID_FIT_MIN);
    let drawn = draw::draw_plants(&options.base, options.spread, options.seed, options.plants);
    let dir = options.out.join("plants");
    std::fs::create_dir_all(&dir).map_err(|source| CampaignError::Write {
        path: dir.display().to_string(),
        source,
    })?;
    for d in &drawn {
        write(&options.plant_file(d.index), &plant_file_text(options, d))?;
    }
    let started = Instant::now();
    let finished = AtomicUsize::new(0);
    let outcomes = pool::run_all(
        &drawn,
        options.jobs,
        |d| run_plant(options, d, fit_min),
        |i, result| {
            let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
            match result {
                Ok(p) => progress(&progress_line(done, drawn.len(), p)),
                Err(why) => progress(&format!(
                    "campaign: plant {i:02} done ({done}/{}): panicked: {why}",
                    drawn.len()
                )),
            }
        },
    );
    let wall_seconds = started.elapsed().as_secs_f64();
    let plants: Vec<PlantOutcome> = outcomes
        .into_iter()
        .zip(&drawn)
        .map(|(result, d)| {
            result.unwrap_or_else(|why| {
                let file = Some(options.plant_file(d.index).display().to_string());
                PlantOutcome::not_run(d, options.reproduce(d), file, format!("panicked: {why}"))
            })
        })
        .collect();
    let per_plant: Vec<f64> = plants.iter().map(|p| p.wall_seconds).collect();
    let timing = CampaignTiming {
        jobs: options.jobs.clamp(1, plants.len().max(1)),
        wall_seconds,
        mean_plant_seconds: per_plant.iter().sum::<f64>() / per_plant.len().max(1) as f64,
        per_plant_seconds: report::Spread::of(per_plant),
    };
    Ok(CampaignReport {
        version: 1,
        setup: CampaignSetup {
            command: options.command(),
            base_plant: options
                .base_file
                .as_ref()
                .map_or("default".to_string(), |f| f.display().to_string()),
            params: options.params.as_ref().map(|f| f.display().to_string()),
            plants: options.plants,
            spread: options.spread.value(),
            distribution: DISTRIBUTION.to_string(),
            seed: options.seed,
            scaled: draw::scaled_fields().collect(),
            mission: Shortcut::Paper
                .mission(crate::mission::limits(&params))
                .map_or_else(|e| e.to_string(), |(m, _)| m.name().to_string()),
            goal_main_percent: 100.0 * goal::GOAL_MAIN,
            goal_small_percent: 100.0 * goal::GOAL_SMALL,
            goal_settle_s: goal::SETTLE_GOAL_S,
            ceiling_margin: goal::CEILING_MARGIN,
            id_fit_min: fit_min,
        },
        summary: CampaignSummary::of(&plants),
        plants,
        timing,
    })
}

/// A drawn plant's file: the factors as comments, then every value.
fn plant_file_text(options: &CampaignOptions, d: &DrawnPlant) -> String {
    let mut text = format!(
        "# Plant {:02} of `{}`.\n# Run it alone: {}\n",
        d.index,
        options.command(),
        options.reproduce(d)
    );
    for (field, factor) in &d.factors {
        text.push_str(&format!("# {field} x {factor:.6}\n"));
    }
    for note in &d.notes {
        text.push_str(&format!("# {note}\n"));
    }
    text.push('\n');
    text.push_str(&d.plant.to_toml());
    text
}

/// Writes `campaign.json`, `campaign.md` and the figure `errors.png` / `errors.svg` into
/// `dir`; returns the files written.
///
/// # Errors
/// [`CampaignError`] when a file cannot be written or drawn.
pub fn write_report(report: &CampaignReport, dir: &Path) -> Result<Vec<PathBuf>, CampaignError> {
    std::fs::create_dir_all(dir).map_err(|source| CampaignError::Write {
        path: dir.display().to_string(),
        source,
    })?;
    let json = dir.join("campaign.json");
    write(
        &json,
        &serde_json::to_string_pretty(report).expect("the report serializes"),
    )?;
    let md = dir.join("campaign.md");
    write(&md, &report.markdown())?;
    let ids: Vec<_> = report
        .plants
        .iter()
        .filter_map(|p| p.identification.as_ref().map(|i| (p.index, i)))
        .collect();
    let title = format!(
        "error of p against each plant's linearization: {} plants, spread {}, seed {}",
        report.setup.plants, report.setup.spread, report.setup.seed
    );
    let mut written = vec![json, md];
    for ext in ["png", "svg"] {
        let path = dir.join(format!("errors.{ext}"));
        figure::plot_errors(&path, &title, &ids)?;
        written.push(path);
    }
    Ok(written)
}
