//! The last formulation: the softened QP in its sparse form for clarabel's interior point
//! (states as variables, so the KKT system is banded), its data updated in place (`update_q`,
//! `update_b`). Variables `[U (N), z_1..z_N (STATES N), s (3 NC)]`; equalities `z_1 - B u_0 =
//! A z0`, `z_(k+1) - A z_k - B u_k = 0`; inequalities `+-z_k[b] - s <= bound`, `-s <= 0`,
//! `|u - c_ff| <= u_max`. Its optimum is the condensed QP's.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::settings::MpcSettings;
use super::{MpcError, STATES, State, Transition};

/// The sparse QP with clarabel and its buffers.
pub(super) struct SparseQp {
    solver: DefaultSolver<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    x: Vec<f64>,
}

impl SparseQp {
    /// The QP of the lifted predictor `(a_m, b_m)`.
    ///
    /// # Errors
    /// [`MpcError::Solver`] when clarabel refuses it.
    pub fn new(a_m: &Transition, b_m: &State, s: &MpcSettings) -> Result<Self, MpcError> {
        let n = s.horizon;
        let nc = s.bounded;
        let (u0, z0, s0) = (0, n, (1 + STATES) * n);
        let vars = (1 + STATES) * n + 3 * nc;
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        let mut diag = |i: usize, v: f64| {
            pi.push(i);
            pj.push(i);
            pv.push(v);
        };
        // The objective divided by the position weight and the inputs by their bound (the
        // variables are `U / u_max`): the same optimum, better scaled.
        let w = 1.0 / s.q_position;
        let us = s.u_max;
        for k in 0..n {
            diag(u0 + k, s.r * w * us * us);
            diag(z0 + STATES * k, 1.0);
        }
        for j in s0..vars {
            diag(j, s.softness * w);
        }
        let p = CscMatrix::new_from_triplets(vars, vars, pi, pj, pv);
        let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
        let mut put = |i: usize, j: usize, v: f64| {
            if v != 0.0 {
                ai.push(i);
                aj.push(j);
                av.push(v);
            }
        };
        // Dynamics, STATES N equality rows, on the states scaled by `state_scale` (the inputs
        // held in them by u_max too).
        let d = state_scale(s);
        for k in 0..n {
            for r in 0..STATES {
                let row = STATES * k + r;
                put(row, z0 + STATES * k + r, 1.0);
                put(row, u0 + k, -b_m[r] * us / d[r]);
                if k > 0 {
                    for c in 0..STATES {
                        put(row, z0 + STATES * (k - 1) + c, -a_m[(r, c)] * d[c] / d[r]);
                    }
                }
            }
        }
        let mut row = STATES * n;
        for b in 0..3 {
            for k in 0..nc {
                for sign in [1.0, -1.0] {
                    put(row, z0 + STATES * k + b + 1, sign);
                    put(row, s0 + b * nc + k, -1.0);
                    row += 1;
                }
            }
        }
        for j in s0..vars {
            put(row, j, -1.0);
            row += 1;
        }
        for sign in [1.0, -1.0] {
            for k in 0..n {
                put(row, u0 + k, sign);
                row += 1;
            }
        }
        let a = CscMatrix::new_from_triplets(row, vars, ai, aj, av);
        let q = vec![0.0; vars];
        let b = initial_b(s);
        let cones = [
            SupportedConeT::ZeroConeT(STATES * n),
            SupportedConeT::NonnegativeConeT(row - STATES * n),
        ];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            iterative_refinement_enable: false,
            tol_gap_abs: 1e-6,
            tol_gap_rel: 1e-6,
            tol_feas: 1e-7,
            // The budget keeps the worst tick (active set exhausted, then clarabel) within a
            // control period.
            max_iter: 25,
            ..DefaultSettings::default()
        };
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| MpcError::Solver(e.to_string()))?;
        Ok(Self {
            solver,
            q: vec![0.0; (1 + STATES) * n + 3 * nc],
            b,
            x: vec![0.0; n],
        })
    }

    /// The solve for the predictor state `z`, the position reference over the horizon and the
    /// inputs' centres `feedforward`: q on the positions and the slacks, b on the first dynamics
    /// rows. The first input (unclamped).
    pub fn solve(
        &mut self,
        s: &MpcSettings,
        a_m: &Transition,
        z: &State,
        reference: &[f64],
        feedforward: &[f64],
    ) -> Option<f64> {
        let n = s.horizon;
        for k in 0..n {
            self.q[k] = if s.input_reference {
                -s.r * feedforward[k] * s.u_max / s.q_position
            } else {
                0.0
            };
            self.q[n + STATES * k] = -reference[k];
        }
        for v in &mut self.q[(1 + STATES) * n..] {
            *v = s.softness / s.q_position;
        }
        let first = a_m * z;
        let d = state_scale(s);
        for r in 0..STATES {
            self.b[r] = first[r] / d[r];
        }
        // U / u_max <= 1 + c_ff / u_max, then -U / u_max <= 1 - c_ff / u_max.
        let inputs = STATES * n + 9 * s.bounded;
        for k in 0..n {
            let centre = feedforward[k] / s.u_max;
            self.b[inputs + k] = 1.0 + centre;
            self.b[inputs + n + k] = 1.0 - centre;
        }
        let updated =
            self.solver.update_q(&self.q).is_ok() && self.solver.update_b(&self.b).is_ok();
        if !updated {
            return None;
        }
        self.solver.solve();
        match self.solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                for (x, scaled) in self.x.iter_mut().zip(&self.solver.solution.x) {
                    *x = scaled * s.u_max;
                }
                let u0 = self.x[0];
                u0.is_finite().then_some(u0)
            }
            _ => None,
        }
    }

    /// The inputs of the last successful solve.
    pub fn inputs(&self) -> &[f64] {
        &self.x
    }
}

/// The scale of each predictor state in the sparse form: the plant's states as they are, the
/// inputs it holds (`u_prev` and the low-pass's memory, up to `u_max` steps/s) by `u_max`.
fn state_scale(s: &MpcSettings) -> [f64; STATES] {
    let mut d = [s.u_max; STATES];
    d[..4].fill(1.0);
    d
}

/// The constraint vector with the dynamics rows still to fill (`A z0`): state bounds, slack
/// rows 0, input rows 1 (the inputs scaled by `u_max`).
fn initial_b(s: &MpcSettings) -> Vec<f64> {
    let (n, nc) = (s.horizon, s.bounded);
    let dynamics = STATES * n;
    let mut b = vec![0.0; dynamics + 9 * nc + 2 * n];
    for bound in 0..3 {
        for v in &mut b[dynamics + 2 * nc * bound..dynamics + 2 * nc * (bound + 1)] {
            *v = s.state_bounds[bound];
        }
    }
    for v in &mut b[dynamics + 9 * nc..] {
        *v = 1.0;
    }
    b
}
