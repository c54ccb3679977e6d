//! What identification costs in one process, as `ballbot identify` runs it (the default
//! settings, the lines fit): each plane of an experiment file identified `RUNS` times, the first
//! call and the warm ones (the second on) timed apart. Prints one JSON line per plane:
//! `{"plane", "first_fit_seconds", "first_seconds", "fit_seconds", "seconds", "min_fit_seconds",
//! "min_seconds"}`, the warm figures the medians and the least (`fit_seconds` the estimate, p and
//! its sd; `seconds` the whole identification, as in the report).
//! `bench/identify_lines_scipy.py` reads it.
//! `cargo run --release -p autopilot --example identify_time -- EXPERIMENT [RUNS]`.

use autopilot::FromParams;
use autopilot::Params;
use autopilot::identify::experiment::Experiment;
use autopilot::identify::{ExperimentFile, IdentifySettings, identify_plane};

/// The median (of an even count, the mean of the middle two) and the least.
fn median_and_least(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let half = v.len() / 2;
    let median = if v.len().is_multiple_of(2) {
        (v[half - 1] + v[half]) / 2.0
    } else {
        v[half]
    };
    (median, v[0])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // As `ballbot` does at start.
    autopilot::identify::spectrum::detect_cpu_features();
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: identify_time EXPERIMENT [RUNS]")?;
    let runs: usize = match args.next() {
        Some(runs) => runs.parse().map_err(|e| format!("RUNS {runs:?}: {e}"))?,
        None => 21,
    };
    if runs < 2 {
        return Err("RUNS: at least 2 (the first call and one warm)".into());
    }
    let experiment = Experiment::load(std::path::Path::new(&path))?;
    let params = Params::default();
    let settings = IdentifySettings::from_params(&params);
    for record in &experiment.planes {
        let mut fit = Vec::with_capacity(runs);
        let mut whole = Vec::with_capacity(runs);
        for _ in 0..runs {
            let id = identify_plane(&experiment, record, &settings, None, None)?;
            fit.push(id.fit_seconds);
            whole.push(id.seconds);
        }
        let (fit_median, fit_least) = median_and_least(fit[1..].to_vec());
        let (whole_median, whole_least) = median_and_least(whole[1..].to_vec());
        println!(
            "{{\"plane\": \"{}\", \"first_fit_seconds\": {:e}, \"first_seconds\": {:e}, \
             \"fit_seconds\": {fit_median:e}, \"seconds\": {whole_median:e}, \
             \"min_fit_seconds\": {fit_least:e}, \"min_seconds\": {whole_least:e}}}",
            record.plane, fit[0], whole[0],
        );
    }
    Ok(())
}
