//! The last step, the quality gate: a model is accepted when every validation fit reaches the
//! threshold, an LQR designed on it stabilises it ([`LqrDesign::stabilises`]) and the fit
//! converged.

use super::{Fits, IdentifySettings};
use crate::design::{LqrDesign, ModelSource, design_lqr};
use crate::model::PlanarModel;

/// The gate's answer.
pub(super) struct Verdict {
    /// Whether the model is accepted.
    pub accepted: bool,
    /// Why (or why not).
    pub reason: String,
    /// The designed LQR's largest closed-loop eigenvalue magnitude, when designed.
    pub lqr_max_abs_eig: Option<f64>,
}

/// The gate on `p` with validation fits `fits` at control period `ts`.
pub(super) fn gate(
    p: [f64; 8],
    fits: &Fits,
    converged: bool,
    settings: &IdentifySettings,
    ts: f64,
) -> Verdict {
    let design = design_lqr(
        &PlanarModel::new(p),
        ModelSource::Identified,
        &settings.lqr,
        ts,
    );
    let lqr_max_abs_eig = design.as_ref().ok().map(|d| d.max_abs_eig);
    let (accepted, reason) = if fits.min() < settings.fit_min {
        (
            false,
            format!(
                "a validation fit is below {:.0} %: {:.1} / {:.1} / {:.1}",
                settings.fit_min, fits.tilt, fits.pos_rate, fits.tilt_rate
            ),
        )
    } else {
        match &design {
            Err(e) => (false, format!("no LQR can be designed on it: {e}")),
            Ok(d) if !LqrDesign::stabilises(d) => (
                false,
                format!(
                    "its LQR does not stabilise it (max |eig| {:.4})",
                    d.max_abs_eig
                ),
            ),
            Ok(_) if !converged => (false, "the fit did not converge".into()),
            Ok(_) => (
                true,
                "validation fits above the threshold and a stabilising LQR".into(),
            ),
        }
    };
    Verdict {
        accepted,
        reason,
        lqr_max_abs_eig,
    }
}
