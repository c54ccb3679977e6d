//! LQR designs from a model, done outside the control tick (it allocates and iterates).

use crate::lqr::{LqrError, dlqr};
use crate::model::{PlanarModel, V4};
use nalgebra::SVector;

/// Where a model came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelSource {
    /// Given by the user (the autopilot's `MDL_*` parameters).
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

/// The LQR's weights: `J = sum x' Q x + r u^2`, `Q = diag(q)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrWeights {
    /// State weights on `[pos, tilt, pos', tilt']`.
    pub q: [f64; 4],
    /// Input weight.
    pub r: f64,
    /// Whether the design includes the one sample of input delay (the previous command as a
    /// fifth state).
    pub with_delay: bool,
}

impl Default for LqrWeights {
    /// The autopilot's defaults (its `LQR_*` parameters).
    fn default() -> Self {
        Self {
            q: [20.0, 100.0, 10.0, 50.0],
            r: 1.0e-4,
            with_delay: true,
        }
    }
}

/// Designs the LQR of a model with `weights`, at period `ts`.
///
/// # Errors
/// [`LqrError`] when the Riccati equation has no stabilizing solution.
pub fn design_lqr(
    model: &PlanarModel,
    source: ModelSource,
    weights: &LqrWeights,
    ts: f64,
) -> Result<LqrDesign, LqrError> {
    let LqrWeights { q, r, with_delay } = *weights;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    #[test]
    fn the_riccati_residual_on_the_ballbot_model_is_below_1e_9() {
        let model = testing::ballbot();
        for delay in [false, true] {
            let weights = LqrWeights {
                with_delay: delay,
                ..testing::lqr_weights()
            };
            let d = design_lqr(&model, ModelSource::Truth, &weights, 0.005).unwrap();
            assert!(
                d.residual < 1e-9,
                "delay {delay}: residual {:e}",
                d.residual
            );
            assert!(d.max_abs_eig < 1.0);
        }
    }
}
