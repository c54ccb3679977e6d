//! The first constrained formulation: the softened condensed QP for [`SoftDual`], the dual
//! active-set method on the least-distance form. Variables `U`; rows `|(G U)_bk + offset_bk| <=
//! bound_b` per bound `b` and bounded step `k`, softened with `softness (s + s^2 / 2)`, then
//! `|U_k - c_ff,k| <= u_max`, hard. The slacks are no variables: a softened bound's violation is
//! priced in its dual.

use nalgebra::DMatrix;

use super::MpcError;
use super::active_set::ActiveSetError;
use super::settings::MpcSettings;
use super::soft_dual::{Row, SoftDual};

/// The least-distance QP with its solver and buffers.
pub(super) struct LeastDistanceQp {
    solver: SoftDual,
    lo: Vec<f64>,
    hi: Vec<f64>,
    x: Vec<f64>,
}

impl LeastDistanceQp {
    /// The QP of `hessian` and the condensed predictions `theta` (position, tilt, pos', tilt').
    ///
    /// # Errors
    /// [`MpcError::ActiveSet`] when the solver cannot be set up.
    pub fn new(
        hessian: &DMatrix<f64>,
        theta: &[DMatrix<f64>; 4],
        s: &MpcSettings,
    ) -> Result<Self, MpcError> {
        let (n, nc) = (s.horizon, s.bounded);
        let mut rows = Vec::with_capacity(3 * nc + n);
        for b in 0..3 {
            for k in 0..nc {
                rows.push(Row {
                    entries: (0..n)
                        .map(|j| (j, theta[b + 1][(k, j)]))
                        .filter(|e| e.1 != 0.0)
                        .collect(),
                    scale: s.state_bounds[b],
                    soft: Some((s.softness, s.softness)),
                });
            }
        }
        for k in 0..n {
            rows.push(Row {
                entries: vec![(k, 1.0)],
                scale: s.u_max,
                soft: None,
            });
        }
        let mut solver = SoftDual::new(hessian, rows)?;
        solver.set_iteration_limit(s.active_set_budget);
        let count = 3 * nc + n;
        Ok(Self {
            solver,
            lo: vec![0.0; count],
            hi: vec![0.0; count],
            x: vec![0.0; n],
        })
    }

    /// The solve from the unconstrained optimum `unconstrained`, with the bound rows' offsets
    /// `Gamma z0` and the inputs' centres `feedforward`; the first input (unclamped).
    pub fn solve(
        &mut self,
        s: &MpcSettings,
        unconstrained: &[f64],
        offsets: &[f64],
        feedforward: &[f64],
    ) -> Option<f64> {
        let (n, nc) = (s.horizon, s.bounded);
        for b in 0..3 {
            for k in 0..nc {
                let offset = offsets[b * nc + k];
                self.lo[b * nc + k] = -s.state_bounds[b] - offset;
                self.hi[b * nc + k] = s.state_bounds[b] - offset;
            }
        }
        for k in 0..n {
            self.lo[3 * nc + k] = feedforward[k] - s.u_max;
            self.hi[3 * nc + k] = feedforward[k] + s.u_max;
        }
        let mut result = self
            .solver
            .solve(unconstrained, &self.lo, &self.hi, &mut self.x);
        if matches!(result, Err(ActiveSetError::IterationLimit(_))) {
            // Started from the last solve's active set, far from this one's (a state that
            // jumped): once more from the empty set before handing over.
            self.solver.forget();
            result = self
                .solver
                .solve(unconstrained, &self.lo, &self.hi, &mut self.x);
        }
        match result {
            Ok(_) if self.x[0].is_finite() => Some(self.x[0]),
            _ => None,
        }
    }

    /// The inputs of the last successful solve.
    pub fn inputs(&self) -> &[f64] {
        &self.x
    }

    /// The next solve starts from the empty active set.
    pub fn forget(&mut self) {
        self.solver.forget();
    }

    /// Whether a solve starts from the previous solve's active set.
    pub fn set_warm_start(&mut self, on: bool) {
        self.solver.set_warm_start(on);
    }
}
