//! Keeping an identified model: the accepted identifications of a run (or of `ballbot
//! identify`) written into a parameter file (`MDL_USE = 1`, `MDL_X_P*`/`MDL_Y_P*`), so the next
//! run balances with LQR or tracks without identifying again.

use std::path::Path;

use hal::Plane;

use crate::Params;
use crate::design::store_model;
use crate::runtime::IdentifyOutcome;

/// Why no model was saved.
#[derive(Debug, thiserror::Error)]
pub enum SaveModelError {
    /// No identification was accepted.
    #[error("no identification was accepted ({0}): nothing was saved")]
    NoneAccepted(String),
    /// A parameter out of range, or the file.
    #[error(transparent)]
    Params(#[from] crate::ParamError),
}

/// Writes `params` with the model of every accepted identification to `path`; the planes saved.
/// A plane identified but refused keeps the model `params` had (if any).
///
/// # Errors
/// [`SaveModelError::NoneAccepted`] naming why each was refused, or the file's error.
pub fn save_identified(
    path: &Path,
    params: &Params,
    outcomes: &[IdentifyOutcome],
) -> Result<Vec<Plane>, SaveModelError> {
    let mut next = params.clone();
    let mut saved = Vec::new();
    let mut refused = Vec::new();
    for outcome in outcomes {
        let Ok(plane) = outcome.plane.parse::<Plane>() else {
            continue;
        };
        match &outcome.result {
            Ok(id) if id.accepted => {
                store_model(&mut next, plane, &id.p)?;
                saved.push(plane);
            }
            Ok(id) => refused.push(format!("{}: {}", outcome.plane, id.reason)),
            Err(e) => refused.push(format!("{}: {e}", outcome.plane)),
        }
    }
    if saved.is_empty() {
        let why = if refused.is_empty() {
            "none ran".to_string()
        } else {
            refused.join("; ")
        };
        return Err(SaveModelError::NoneAccepted(why));
    }
    next.save(path)?;
    Ok(saved)
}
