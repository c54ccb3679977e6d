//! The second constrained formulation: the softened condensed QP with the slacks as variables,
//! for Goldfarb and Idnani's dual active-set method ([`DualActiveSet`]). The slacks are scaled,
//! `sigma = sqrt(softness) s`, so that their Hessian block is the identity: variables
//! `[U (N), sigma (3 NC)]`, minimise `U'HU/2 + f'U + |sigma|^2/2 + sqrt(softness) sum(sigma)`
//! (the same objective as `softness (s + s^2/2)`) subject to, per bound `b` and step `k`,
//! `-+ (G U)_bk + sigma_bk / sqrt(softness) >= +-offset_bk - bound_b`, `sigma >= 0` (active at
//! the start), and `+-U >= +-c_ff - u_max`.

use nalgebra::DMatrix;

use super::MpcError;
use super::active_set::{DualActiveSet, Normal};
use super::settings::MpcSettings;

/// The QP with the slacks as variables, with its solver and buffers.
pub(super) struct SlackQp {
    solver: DualActiveSet,
    linear: Vec<f64>,
    bounds: Vec<f64>,
    x: Vec<f64>,
}

impl SlackQp {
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
        let vars = n + 3 * nc;
        let mut h = DMatrix::<f64>::identity(vars, vars);
        h.view_mut((0, 0), (n, n)).copy_from(hessian);
        let root = s.softness.sqrt();
        let mut normals = Vec::with_capacity(9 * nc + 2 * n);
        for b in 0..3 {
            for k in 0..nc {
                for sign in [-1.0, 1.0] {
                    let mut entries: Vec<(usize, f64)> = (0..n)
                        .map(|j| (j, sign * theta[b + 1][(k, j)]))
                        .filter(|e| e.1 != 0.0)
                        .collect();
                    entries.push((n + b * nc + k, 1.0 / root));
                    normals.push(Normal {
                        entries,
                        scale: s.state_bounds[b],
                    });
                }
            }
        }
        let first_slack_bound = normals.len();
        for b in 0..3 {
            for k in 0..nc {
                normals.push(Normal {
                    entries: vec![(n + b * nc + k, 1.0)],
                    scale: root * s.state_bounds[b],
                });
            }
        }
        for k in 0..n {
            for sign in [1.0, -1.0] {
                normals.push(Normal {
                    entries: vec![(k, sign)],
                    scale: s.u_max,
                });
            }
        }
        let initial = (first_slack_bound..first_slack_bound + 3 * nc).collect();
        let mut solver = DualActiveSet::new(&h, normals, initial)?;
        solver.set_iteration_limit(s.active_set_budget);
        let (vars, rows) = (solver.variables(), solver.constraints());
        Ok(Self {
            solver,
            linear: vec![0.0; vars],
            bounds: vec![0.0; rows],
            x: vec![0.0; vars],
        })
    }

    /// The solve for the linear term `f`, the bound rows' offsets `Gamma z0` and the inputs'
    /// centres `feedforward`; the first input (unclamped).
    pub fn solve(
        &mut self,
        s: &MpcSettings,
        f: &[f64],
        offsets: &[f64],
        feedforward: &[f64],
    ) -> Option<f64> {
        let (n, nc) = (s.horizon, s.bounded);
        let root = s.softness.sqrt();
        self.linear[..n].copy_from_slice(f);
        self.linear[n..].iter_mut().for_each(|v| *v = root);
        let mut row = 0;
        for b in 0..3 {
            for &offset in &offsets[b * nc..(b + 1) * nc] {
                self.bounds[row] = offset - s.state_bounds[b];
                self.bounds[row + 1] = -offset - s.state_bounds[b];
                row += 2;
            }
        }
        self.bounds[row..row + 3 * nc]
            .iter_mut()
            .for_each(|v| *v = 0.0);
        // +U_k >= c_ff,k - u_max and -U_k >= -c_ff,k - u_max.
        for k in 0..n {
            self.bounds[row + 3 * nc + 2 * k] = feedforward[k] - s.u_max;
            self.bounds[row + 3 * nc + 2 * k + 1] = -feedforward[k] - s.u_max;
        }
        match self.solver.solve(&self.linear, &self.bounds, &mut self.x) {
            Ok(_) if self.x[0].is_finite() => Some(self.x[0]),
            _ => None,
        }
    }

    /// The inputs of the last successful solve (`horizon` of them).
    pub fn inputs(&self, horizon: usize) -> &[f64] {
        &self.x[..horizon]
    }

    /// The next solve starts from the initial active set.
    pub fn forget(&mut self) {
        self.solver.forget();
    }

    /// Whether a solve starts from the previous solve's active set.
    pub fn set_warm_start(&mut self, on: bool) {
        self.solver.set_warm_start(on);
    }
}
