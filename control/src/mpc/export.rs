//! The MPC's QPs exported for comparison with other solvers (allocates; not for the control
//! tick).

use nalgebra::DMatrix;
use serde::Serialize;

use super::{DualModeMpc, SolveKind};

/// One exported QP: minimise `U' H U / 2 + f' U + softness sum(s + s^2 / 2)` subject to
/// `|G U + offset| <= bound + s`, `s >= 0` and `|U - u_centre| <= u_max`.
#[derive(Debug, Clone, Serialize)]
pub struct ExportedQp {
    /// Plane.
    pub plane: String,
    /// Vehicle time, s.
    pub t: f64,
    /// The linear term.
    pub f: Vec<f64>,
    /// The state-bound rows' offsets `Gamma z0` (per bound and step).
    pub offset: Vec<f64>,
    /// The centre of each input's bounds: the input that holds the step's reference (with
    /// `input_reference`), else 0.
    pub u_centre: Vec<f64>,
    /// Our first input.
    pub u0: f64,
    /// How we solved it.
    pub kind: SolveKind,
    /// Wall time of the control tick that solved it (both planes' solves when both ran), us;
    /// filled by the caller.
    pub tick_us: f64,
}

/// The structure every exported QP of a plane shares.
#[derive(Debug, Clone, Serialize)]
pub struct QpStructure {
    /// Plane.
    pub plane: String,
    /// Hessian, row-major N x N.
    pub h: Vec<Vec<f64>>,
    /// State-bound rows (3N x N): tilt, pos', tilt' per step.
    pub g: Vec<Vec<f64>>,
    /// Their bounds (3N).
    pub bound: Vec<f64>,
    /// |U| bound.
    pub u_max: f64,
    /// Penalty per unit of bound violation (linear and quadratic), as in our QP.
    pub softness: f64,
}

impl DualModeMpc {
    /// The QP of the last solve, for export.
    pub fn export(&self, plane: &str, t: f64, u0: f64, kind: SolveKind) -> ExportedQp {
        let mut offset = vec![0.0; 3 * self.settings.bounded];
        self.predictor
            .bound_offsets(&self.state, self.settings.bounded, &mut offset);
        ExportedQp {
            plane: plane.to_string(),
            t,
            f: self.f.iter().copied().collect(),
            offset,
            u_centre: self.feedforward.iter().copied().collect(),
            u0,
            kind,
            tick_us: f64::NAN,
        }
    }

    /// The structure the exported QPs share.
    pub fn structure(&self, plane: &str) -> QpStructure {
        let rows = |m: &DMatrix<f64>| {
            (0..m.nrows())
                .map(|i| m.row(i).iter().copied().collect())
                .collect::<Vec<Vec<f64>>>()
        };
        let mut g = Vec::new();
        let mut bound = Vec::new();
        let nc = self.settings.bounded;
        for b in 0..3 {
            g.extend(rows(&self.predictor.theta[b + 1]).into_iter().take(nc));
            bound.extend(std::iter::repeat_n(self.settings.state_bounds[b], nc));
        }
        QpStructure {
            plane: plane.to_string(),
            h: rows(&self.predictor.hessian),
            g,
            bound,
            u_max: self.settings.u_max,
            softness: self.settings.softness,
        }
    }
}
