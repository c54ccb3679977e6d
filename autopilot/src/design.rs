//! LQR designs from a model, done outside the control tick (it allocates and iterates).

use crate::lqr::{LqrError, dlqr};
use crate::model::{PlanarModel, V4};
use crate::params::{P, Params};
use nalgebra::SVector;

/// Where a model came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelSource {
    /// The `MDL_*` parameters.
    Params,
    /// The simulated plant's own linearization (SITL).
    Truth,
    /// Closed-loop identification.
    Identified,
}

impl ModelSource {
    /// snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            ModelSource::Params => "params",
            ModelSource::Truth => "truth",
            ModelSource::Identified => "identified",
        }
    }
}

/// An LQR designed for one plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrDesign {
    /// The model it was designed on.
    pub model: PlanarModel,
    /// Where that came from.
    pub source: ModelSource,
    /// `u = -K x`; `k[4]` on the previous command when designed with the delay, else 0.
    pub k: [f64; 5],
    /// Whether the delay state is part of the design.
    pub with_delay: bool,
    /// State weights.
    pub q: [f64; 4],
    /// Input weight.
    pub r: f64,
    /// Largest closed-loop eigenvalue magnitude (below 1: stable).
    pub max_abs_eig: f64,
    /// Relative residual of the Riccati equation.
    pub residual: f64,
}

impl LqrDesign {
    /// Whether the closed loop it gives on its model is stable: every eigenvalue inside the
    /// unit circle. The one rule for accepting a model and for holding a robot on it.
    pub fn stabilises(&self) -> bool {
        self.max_abs_eig < 1.0
    }
}

/// Designs the LQR of a model with the LQR parameters, at period `ts`.
///
/// # Errors
/// [`LqrError`] when the Riccati equation has no stabilizing solution.
pub fn design_lqr(
    model: &PlanarModel,
    source: ModelSource,
    params: &Params,
    ts: f64,
) -> Result<LqrDesign, LqrError> {
    let q = [
        params.get(P::LQR_Q_Y),
        params.get(P::LQR_Q_TH),
        params.get(P::LQR_Q_YD),
        params.get(P::LQR_Q_THD),
    ];
    let r = params.get(P::LQR_R);
    let with_delay = params.get(P::LQR_DELAY) >= 0.5;
    let discrete = model.discretize(ts);
    let (k, max_abs_eig, residual) = if with_delay {
        let delayed = discrete.with_input_delay();
        let qv = SVector::<f64, 5>::new(q[0], q[1], q[2], q[3], 0.0);
        let lqr = dlqr(&delayed.a, &delayed.b, &qv, r)?;
        (
            [lqr.k[0], lqr.k[1], lqr.k[2], lqr.k[3], lqr.k[4]],
            lqr.max_abs_eig,
            lqr.residual,
        )
    } else {
        let qv = V4::new(q[0], q[1], q[2], q[3]);
        let lqr = dlqr::<4>(&discrete.a, &discrete.b, &qv, r)?;
        (
            [lqr.k[0], lqr.k[1], lqr.k[2], lqr.k[3], 0.0],
            lqr.max_abs_eig,
            lqr.residual,
        )
    };
    Ok(LqrDesign {
        model: *model,
        source,
        k,
        with_delay,
        q,
        r,
        max_abs_eig,
        residual,
    })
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
    fn the_riccati_residual_on_the_ballbot_model_is_below_1e_9() {
        let lin = Plant::new(PlantParams::default(), 0).linearize();
        let model = PlanarModel::from_ab(&lin.a, &lin.b);
        let mut params = Params::default();
        for delay in [0.0, 1.0] {
            params.set(P::LQR_DELAY, delay).unwrap();
            let d = design_lqr(&model, ModelSource::Truth, &params, 0.005).unwrap();
            assert!(
                d.residual < 1e-9,
                "delay {delay}: residual {:e}",
                d.residual
            );
            assert!(d.max_abs_eig < 1.0);
        }
    }
}
