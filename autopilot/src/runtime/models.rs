//! Installing models into the core: the LQR and the MPC of a plane designed on a model, and
//! redesigned when their weights change.

use hal::Plane;

use crate::core::Core;
use crate::design::{ModelSource, design_lqr};
use crate::model::PlanarModel;

/// Designs the LQR and the MPC of a plane on a model and installs them.
///
/// # Errors
/// The LQR's error; an MPC that cannot be built is logged and left out (TRACK then refuses).
pub fn design_plane(
    core: &mut Core,
    plane: Plane,
    model: &PlanarModel,
    source: ModelSource,
) -> Result<(), crate::lqr::LqrError> {
    let ts = core.params().loop_period();
    let design = design_lqr(model, source, core.params(), ts)?;
    core.set_lqr(plane, Some(design));
    let settings = crate::mpc::MpcSettings::new(core.params());
    match crate::mpc::DualModeMpc::new(&design, settings, ts) {
        Ok(mpc) => core.set_mpc(plane, Some(mpc)),
        Err(e) => {
            tracing::error!(plane = plane.name(), error = %e, "cannot build the MPC");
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
