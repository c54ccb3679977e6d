//! The LQR design at the autopilot's boundary: the `LQR_*` parameters as weights, and a plane's
//! model in the `MDL_*` parameters.

pub use ballbot_control::design::{LqrDesign, LqrWeights, ModelSource};
use ballbot_control::lqr::LqrError;

use crate::model::PlanarModel;
use crate::params::{P, Params};
use crate::settings::FromParams;

/// Designs the LQR of a model with the LQR parameters, at period `ts`
/// ([`ballbot_control::design_lqr`] with the weights [`FromParams`] gives).
///
/// # Errors
/// [`LqrError`] when the Riccati equation has no stabilizing solution.
pub fn design_lqr(
    model: &PlanarModel,
    source: ModelSource,
    params: &Params,
    ts: f64,
) -> Result<LqrDesign, LqrError> {
    ballbot_control::design_lqr(model, source, &LqrWeights::from_params(params), ts)
}

/// The model in the `MDL_*` parameters of a plane, if `MDL_USE` is set.
pub fn params_model(params: &Params, plane: hal::Plane) -> Option<PlanarModel> {
    if params.get(P::MDL_USE) < 0.5 {
        return None;
    }
    let model = PlanarModel::new(model_ids(plane).map(|p| params.get(p)));
    model.is_usable().then_some(model)
}

/// Puts a plane's `p1..p8` into the `MDL_*` parameters and sets `MDL_USE`, so the next run uses
/// the model without identifying again.
///
/// # Errors
/// A value outside its parameter's range; `params` is then unchanged.
pub fn store_model(
    params: &mut Params,
    plane: hal::Plane,
    p: &[f64; 8],
) -> Result<(), crate::ParamError> {
    let mut next = params.clone();
    for (id, value) in model_ids(plane).iter().zip(p) {
        next.set(*id, *value)?;
    }
    next.set(P::MDL_USE, 1.0)?;
    *params = next;
    Ok(())
}

fn model_ids(plane: hal::Plane) -> [P; 8] {
    match plane {
        hal::Plane::X => [
            P::MDL_X_P1,
            P::MDL_X_P2,
            P::MDL_X_P3,
            P::MDL_X_P4,
            P::MDL_X_P5,
            P::MDL_X_P6,
            P::MDL_X_P7,
            P::MDL_X_P8,
        ],
        hal::Plane::Y => [
            P::MDL_Y_P1,
            P::MDL_Y_P2,
            P::MDL_Y_P3,
            P::MDL_Y_P4,
            P::MDL_Y_P5,
            P::MDL_Y_P6,
            P::MDL_Y_P7,
            P::MDL_Y_P8,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hal::{Plant, PlantParams};

    #[test]
    fn the_control_crates_reference_data_is_the_default_plant_and_parameters() {
        use ballbot_control::testing;
        let plant = PlantParams::default();
        let lin = Plant::new(plant.clone(), 0).linearize();
        assert_eq!(testing::ballbot().p, lin.paper_parameters());
        assert_eq!(testing::RADIUS, plant.ball.radius);
        let params = Params::default();
        assert_eq!(testing::TS, params.loop_period());
        assert_eq!(
            testing::balance_gains(),
            crate::Core::new(params).balance_gains()
        );
    }

    #[test]
    fn a_model_stored_in_the_parameters_is_read_back() {
        let mut params = Params::default();
        let p = [-4.3, -96.7, 0.022, 40.9, 418.2, -0.095, 10.5, -45.3];
        store_model(&mut params, hal::Plane::Y, &p).unwrap();
        assert_eq!(params_model(&params, hal::Plane::Y).map(|m| m.p), Some(p));
        assert_eq!(params_model(&params, hal::Plane::X), None);
    }
}
