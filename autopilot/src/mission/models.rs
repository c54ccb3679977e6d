//! A mission's models: `use_model()` installs an identification's models in the core and
//! designs their LQR, `save_model()` writes them for a later run.

use std::path::Path;

use hal::Plane;

use crate::design::ModelSource;
use crate::model::PlanarModel;
use crate::runtime::{IdentifyOutcome, design_plane};
use crate::{Core, Params};

/// Installs the models of an identification whose every plane was accepted.
///
/// # Errors
/// Why not: no plane, a plane without an accepted model, or a failed LQR design.
pub fn use_model(core: &mut Core, outcomes: &[IdentifyOutcome]) -> Result<(), String> {
    if outcomes.is_empty() {
        return Err("the identification has no plane".to_string());
    }
    for outcome in outcomes {
        match &outcome.result {
            Ok(id) if id.accepted => {}
            Ok(id) => {
                return Err(format!(
                    "the model of {} was not accepted: {}",
                    outcome.plane, id.reason
                ));
            }
            Err(e) => return Err(format!("no model of {}: {e}", outcome.plane)),
        }
    }
    for outcome in outcomes {
        let (Ok(id), Ok(plane)) = (&outcome.result, outcome.plane.parse::<Plane>()) else {
            continue;
        };
        design_plane(
            core,
            plane,
            &PlanarModel::new(id.p),
            ModelSource::Identified,
        )
        .map_err(|e| {
            format!(
                "the LQR design on the model of {} failed: {e}",
                outcome.plane
            )
        })?;
        tracing::info!(plane = %outcome.plane, p = ?id.p, "model installed by the mission");
    }
    Ok(())
}

/// Saves an identification's models to `path`; the line that tells the mission so.
///
/// # Errors
/// Why the models could not be saved.
pub fn save_model(
    path: &Path,
    params: &Params,
    outcomes: &[IdentifyOutcome],
) -> Result<String, String> {
    match crate::saved_model::save_identified(path, params, outcomes) {
        Ok(planes) => Ok(format!(
            "the model of {} saved to {} (MDL_USE = 1)",
            planes
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(" and "),
            path.display()
        )),
        Err(e) => Err(e.to_string()),
    }
}
