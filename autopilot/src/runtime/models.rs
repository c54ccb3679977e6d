//! Installing models into the core: the LQR and the MPC of a plane designed on a model, and
//! redesigned when their weights change.

use hal::Plane;

use crate::core::Core;
use crate::design::{ModelSource, design_lqr};
use crate::model::PlanarModel;

/// Designs the LQR and the MPC of a plane on a model and installs them.
///
/// # Errors
/// The LQR's error. An MPC that cannot be built is logged: a plane that had an LQR and an MPC
/// keeps both, one that had none is left without an MPC (TRACK then refuses).
pub fn design_plane(
    core: &mut Core,
    plane: Plane,
    model: &PlanarModel,
    source: ModelSource,
) -> Result<(), crate::lqr::LqrError> {
    let ts = core.params().loop_period();
    let design = design_lqr(model, source, core.params(), ts)?;
    let settings = <crate::mpc::MpcSettings as crate::FromParams>::from_params(core.params());
    match crate::mpc::DualModeMpc::new(&design, settings, ts) {
        Ok(mpc) => {
            core.set_lqr(plane, Some(design));
            core.set_mpc(plane, Some(mpc));
        }
        // A plane that has an LQR and an MPC keeps both (a redesign that cannot be built, say
        // mid-TRACK, must not take the MPC input away; the MPC predicts the LQR it was built on).
        Err(e) if core.lqr(plane).is_some() && core.mpc(plane).is_some() => {
            tracing::error!(plane = plane.name(), error = %e, "cannot build the MPC; keeping the LQR and the MPC designed before");
        }
        Err(e) => {
            tracing::error!(plane = plane.name(), error = %e, "cannot build the MPC");
            core.set_lqr(plane, Some(design));
            core.set_mpc(plane, None);
        }
    }
    Ok(())
}

/// Redesigns the installed LQRs after their weights changed.
pub fn redesign(core: &mut Core) {
    for plane in Plane::BOTH {
        if let Some(old) = core.lqr(plane).copied()
            && let Err(e) = design_plane(core, plane, &old.model, old.source)
        {
            tracing::error!(plane = plane.name(), error = %e, "LQR redesign failed; keeping the old gain");
        }
    }
}

/// Installs a model in both planes (designing their LQRs).
///
/// # Errors
/// The LQR error of the first plane that failed.
pub fn install_model(
    core: &mut Core,
    models: [PlanarModel; 2],
    source: ModelSource,
) -> Result<(), crate::lqr::LqrError> {
    for plane in Plane::BOTH {
        design_plane(core, plane, &models[plane.index()], source)?;
    }
    Ok(())
}

/// Why the models a run starts with could not be installed.
#[derive(Debug, thiserror::Error)]
pub enum ModelsError {
    /// `--balance lqr` without a model of both planes.
    #[error(
        "--balance lqr needs a model: set MDL_USE = 1 and the MDL_X_P*/MDL_Y_P* parameters \
         (`--identify y --save-model FILE` writes them)"
    )]
    NoModel,
    /// The LQR design.
    #[error("cannot design the LQR: {0}")]
    Lqr(#[from] crate::lqr::LqrError),
}

/// Installs the model of every plane the parameters hold (`MDL_USE = 1`), so a mission need
/// not identify it again; the planes that have one. With `both`, a model of both planes is
/// needed: from the parameters, else from `fallback` (SITL: the plant's own linearization).
///
/// # Errors
/// [`ModelsError`].
pub fn install_known_models(
    core: &mut Core,
    both: bool,
    fallback: Option<PlanarModel>,
) -> Result<[bool; 2], ModelsError> {
    let from_params = Plane::BOTH.map(|p| crate::design::params_model(core.params(), p));
    if both {
        let (models, source) = match (from_params, fallback) {
            ([Some(x), Some(y)], _) => ([x, y], ModelSource::Params),
            (_, Some(m)) => ([m, m], ModelSource::Truth),
            _ => return Err(ModelsError::NoModel),
        };
        install_model(core, models, source)?;
        return Ok([true; 2]);
    }
    for plane in Plane::BOTH {
        if let Some(model) = &from_params[plane.index()] {
            design_plane(core, plane, model, ModelSource::Params)?;
        }
    }
    Ok(from_params.map(|m| m.is_some()))
}
