//! Identifies a recorded IDENTIFY experiment and designs an LQR on each accepted model, with
//! the control crate alone (no autopilot, no parameter table):
//!
//! ```sh
//! ballbot sitl --identify y --experiment experiment.json --gcs none --log none
//! cargo run --release -p ballbot-control --example identify_experiment -- experiment.json
//! ```

use std::process::ExitCode;

use ballbot_control::identify::experiment::Experiment;
use ballbot_control::identify::{IdentifySettings, identify_plane};
use ballbot_control::{LqrWeights, ModelSource, PlanarModel, design_lqr};

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: identify_experiment EXPERIMENT.json");
        return ExitCode::from(2);
    };
    let experiment: Experiment = match std::fs::read_to_string(&path)
        .map_err(|e| e.to_string())
        .and_then(|text| serde_json::from_str(&text).map_err(|e| e.to_string()))
    {
        Ok(experiment) => experiment,
        Err(e) => {
            eprintln!("{path}: {e}");
            return ExitCode::FAILURE;
        }
    };
    let settings = IdentifySettings::default();
    let weights = LqrWeights::default();
    let mut failed = false;
    for record in &experiment.planes {
        match identify_plane(&experiment, record, &settings, None, None) {
            Ok(id) => {
                println!(
                    "plane {}: accepted {} ({}), fits {:.1} / {:.1} / {:.1} %",
                    id.plane,
                    id.accepted,
                    id.reason,
                    id.fit_percent.tilt,
                    id.fit_percent.pos_rate,
                    id.fit_percent.tilt_rate
                );
                println!("  p = {:?}", id.p);
                let model = PlanarModel::new(id.p);
                match design_lqr(&model, ModelSource::Identified, &weights, experiment.ts) {
                    Ok(lqr) => println!("  LQR K = {:?}, max |eig| {:.5}", lqr.k, lqr.max_abs_eig),
                    Err(e) => println!("  no LQR: {e}"),
                }
            }
            Err(e) => {
                println!("plane {}: refused: {e}", record.plane);
                failed = true;
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
