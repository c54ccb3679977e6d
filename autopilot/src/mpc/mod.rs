//! TRACK: the paper's dual-mode MPC. The predictor is the LQR closed loop (the model with its
//! one sample of input delay and `u = -K z + u_mpc`) lifted to the MPC period; the MPC input
//! is held over that period, passes a 2nd-order Butterworth low-pass at the control rate, and
//! is added to the LQR's command.
//!
//! The QP is condensed over the horizon (`U` only) and built once per design, with the state
//! bounds softened (one slack per bound and step, penalised linearly and quadratically by
//! `MPC_SOFT`) so a noisy state never makes it infeasible. Each solve takes, in order:
//! 1. the unconstrained optimum (a precomputed Cholesky factor): when it meets every bound it is
//!    the QP's optimum;
//! 2. else the dual active-set method on the least-distance form ([`soft_dual`]): the slacks are
//!    no variables (40, not 70), a softened bound's violation is priced in its dual, and only
//!    the LDL' factor of the active rows' Gram matrix (precomputed) is updated. It starts from
//!    the active set the previous constrained solve ended with (the factor depends on the set
//!    alone), or after an unconstrained solve from the empty set;
//! 3. else (iteration limit, numerical trouble) Goldfarb and Idnani's dual active-set method
//!    ([`active_set`]) on the QP with the slacks as variables, warm-started the same way;
//! 4. else clarabel's interior point on the same softened QP in its sparse form, data updated in
//!    place (`update_q`, `update_b`).

pub mod active_set;
pub mod estimator;
pub mod metrics;
pub mod reference;
pub mod soft_dual;
pub mod track_spec;
pub mod tracking;
pub mod warm_start;
pub mod waypoints;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use serde::Serialize;

use crate::control::Butterworth2;
use crate::design::LqrDesign;
use crate::params::{P, Params};
use active_set::{ActiveSetError, DualActiveSet, Normal};
use estimator::{EstimatorError, EstimatorNoise, StateEstimator};
use soft_dual::{Row, SoftDual};

/// The MPC's settings (from the `MPC_*` parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcSettings {
    /// Horizon, MPC steps.
    pub horizon: usize,
    /// Steps of the horizon on which the state bounds hold (the constraint horizon).
    pub bounded: usize,
    /// Control ticks per MPC step.
    pub ratio: usize,
    /// Weight on the position error, 1/m^2 (the paper's 1e3 per cm^2).
    pub q_position: f64,
    /// Weight on the MPC input.
    pub r: f64,
    /// Bounds on the prediction: |tilt| rad, |pos'| m/s, |tilt'| rad/s (`MPC_TILT_MAX`,
    /// `MPC_SPEED_MAX`, `MPC_RATE_MAX` less `MPC_BACKOFF`).
    pub state_bounds: [f64; 3],
    /// |u_mpc|, steps/s; with `input_reference`, |u_mpc - c_ff|: the bound is on the input's
    /// departure from the one that holds the reference, so how far the reference is from where
    /// the LQR holds does not use it up.
    pub u_max: f64,
    /// Penalty on the softened state bounds.
    pub softness: f64,
    /// Active-set steps per solve before clarabel takes over.
    pub active_set_budget: usize,
    /// The Butterworth low-pass on the MPC input: cutoff, Hz.
    pub lowpass_hz: f64,
    /// The predictor models that low-pass (`MPC_LPF_PRED`; the paper's does not).
    pub model_lowpass: bool,
    /// `r` weighs the input's departure from the input that holds the reference, not the input
    /// itself (`MPC_R_REF`; the paper weighs the input).
    pub input_reference: bool,
    /// The noise the state estimator is designed for; `None`: the MPC predicts from the measured
    /// state (`MPC_EST = 0`, the paper's).
    pub estimator: Option<EstimatorNoise>,
}

impl MpcSettings {
    /// From the parameters.
    pub fn new(p: &Params) -> Self {
        let tick = p.loop_period();
        Self {
            horizon: p.get(P::MPC_N).round() as usize,
            bounded: (p.get(P::MPC_NC).round() as usize).min(p.get(P::MPC_N).round() as usize),
            ratio: ((p.get(P::MPC_DT) / tick).round() as usize).max(1),
            q_position: p.get(P::MPC_Q_Y),
            r: p.get(P::MPC_R),
            // Tightened by MPC_BACKOFF: the prediction keeps clear of the bounds by what it
            // does not see.
            state_bounds: [
                p.get(P::MPC_TILT_MAX).to_radians(),
                p.get(P::MPC_SPEED_MAX),
                p.get(P::MPC_RATE_MAX).to_radians(),
            ]
            .map(|b| b * (1.0 - p.get(P::MPC_BACKOFF))),
            u_max: p.get(P::MPC_U_MAX),
            softness: p.get(P::MPC_SOFT),
            active_set_budget: p.get(P::MPC_AS_ITER).round() as usize,
            lowpass_hz: p.get(P::MPC_LPF_HZ),
            model_lowpass: p.get(P::MPC_LPF_PRED) >= 0.5,
            input_reference: p.get(P::MPC_R_REF) >= 0.5,
            estimator: (p.get(P::MPC_EST) >= 0.5).then(|| {
                // The position is the counts (uniform within one count) plus r times the tilt.
                let count = 0.0254 / p.get(P::TRK_CPI);
                let tilt = p.get(P::EST_TILT_SD).to_radians();
                EstimatorNoise {
                    position: (count * count / 12.0 + (p.get(P::BALL_RADIUS) * tilt).powi(2))
                        .sqrt(),
                    tilt,
                    tilt_rate: p.get(P::EST_RATE_SD).to_radians(),
                    acceleration: [p.get(P::EST_ACC_SD), p.get(P::EST_ALPHA_SD)],
                }
            }),
        }
    }
}

/// How a solve went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SolveKind {
    /// The unconstrained optimum met every bound.
    Unconstrained,
    /// The active-set method (the least-distance dual) solved the constrained QP.
    ActiveSet,
    /// The least-distance dual could not; Goldfarb and Idnani's method solved it.
    GoldfarbIdnani,
    /// clarabel solved the constrained QP (the active-set method could not).
    Clarabel,
    /// No solution: the MPC input holds the position where the failures began (the input that
    /// keeps the LQR's closed loop there, like a position hold; not limited by `MPC_U_MAX`)
    /// until a solve succeeds or TRACK starts again.
    Failed,
}

/// The longest horizon `MPC_N` allows (the predicted trajectory's room in a tick's sample).
pub const MAX_HORIZON: usize = 200;

/// The predictor's state: the plant's `[pos - hold, tilt, pos', tilt', u_prev]` and the input
/// low-pass's memory `[c_1, c_2, y_1, y_2]` (its last two inputs and outputs).
pub const STATES: usize = 9;

type State = SVector<f64, STATES>;
type Transition = SMatrix<f64, STATES, STATES>;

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
    /// The centre of each input's bounds: the input that holds the step's reference
    /// (`MPC_R_REF`), else 0.
    pub u_centre: Vec<f64>,
    /// Our first input.
    pub u0: f64,
    /// How we solved it.
    pub kind: SolveKind,
    /// Wall time of the control tick that solved it (both planes' solves when both ran), us;
    /// filled by the runtime.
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

/// The MPC of one plane.
pub struct DualModeMpc {
    settings: MpcSettings,
    /// Lifted closed-loop predictor.
    a_m: Transition,
    b_m: State,
    /// The held MPC input that keeps the predictor at unit position in the steady state is
    /// `1 / hold_gain`.
    hold_gain: f64,
    /// The predictor state of the last solve.
    state: State,
    /// While solves fail: the position (relative to the LQR's) held since the first of them.
    failure_hold: Option<f64>,
    /// The state estimate the prediction starts from (`MPC_EST`).
    estimator: Option<StateEstimator>,
    /// Predicted position: `Gamma_p z0 + Theta_p U`.
    gamma: [DMatrix<f64>; 4],
    theta: [DMatrix<f64>; 4],
    hessian: DMatrix<f64>,
    cholesky: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    /// The first constrained solver: the least-distance dual, slacks out of the variables.
    soft_dual: SoftDual,
    /// The second: Goldfarb-Idnani with the slacks as variables.
    active_set: DualActiveSet,
    solver: DefaultSolver<f64>,
    /// Forces the clarabel path (tests of the fallback).
    skip_active_set: bool,
    /// Skips the least-distance dual (tests and benchmarks of the Goldfarb-Idnani path).
    skip_soft_dual: bool,
    // Buffers, reused every solve.
    f: DVector<f64>,
    u: DVector<f64>,
    /// The inputs that would hold each step's reference (`MPC_R_REF`).
    feedforward: DVector<f64>,
    /// `Gamma z0` of the bounded steps, per bound (tilt, pos', tilt') and step.
    offsets: Vec<f64>,
    q_buf: Vec<f64>,
    b_buf: Vec<f64>,
    error: DVector<f64>,
    as_linear: Vec<f64>,
    as_bounds: Vec<f64>,
    as_x: Vec<f64>,
    sd_lo: Vec<f64>,
    sd_hi: Vec<f64>,
    sd_x: Vec<f64>,
}

impl std::fmt::Debug for DualModeMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DualModeMpc")
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

/// Why no MPC could be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpcError {
    /// The Hessian is not positive definite.
    #[error("the MPC Hessian is not positive definite")]
    Hessian,
    /// clarabel refused the problem.
    #[error("clarabel refused the MPC problem: {0}")]
    Solver(String),
    /// The active-set solver could not be set up.
    #[error("the MPC's active-set solver: {0}")]
    ActiveSet(#[from] ActiveSetError),
    /// The state estimator could not be designed.
    #[error("the MPC's state estimator: {0}")]
    Estimator(#[from] EstimatorError),
}

impl DualModeMpc {
    /// Builds the MPC on an LQR design, at control period `ts`.
    ///
    /// # Errors
    /// [`MpcError`] when the QP cannot be set up.
    pub fn new(design: &LqrDesign, settings: MpcSettings, ts: f64) -> Result<Self, MpcError> {
        let (a_tick, b_tick) = Self::tick_predictor(design, &settings, ts);
        let estimator = match &settings.estimator {
            Some(noise) => Some(StateEstimator::new(&design.model, ts, noise)?),
            None => None,
        };
        let mut a_m = Transition::identity();
        let mut b_m = State::zeros();
        for _ in 0..settings.ratio {
            b_m += a_m * b_tick;
            a_m = a_tick * a_m;
        }
        // Steady state under a held input c: z = (I - A_M)^-1 B_M c (the closed loop is stable).
        let hold_gain = (Transition::identity() - a_m)
            .try_inverse()
            .map(|m| (m * b_m)[0])
            .filter(|g| g.is_finite() && g.abs() > 1e-12)
            .ok_or(MpcError::Hessian)?;
        let n = settings.horizon;
        // Z_k = A^k z0 + sum_{j<k} A^(k-1-j) B U_j, k = 1..N; rows per state.
        let mut powers = Vec::with_capacity(n + 1);
        powers.push(Transition::identity());
        for i in 0..n {
            powers.push(a_m * powers[i]);
        }
        let mut gamma: [DMatrix<f64>; 4] = std::array::from_fn(|_| DMatrix::zeros(n, STATES));
        let mut theta: [DMatrix<f64>; 4] = std::array::from_fn(|_| DMatrix::zeros(n, n));
        for step in 1..=n {
            for s in 0..4 {
                for c in 0..STATES {
                    gamma[s][(step - 1, c)] = powers[step][(s, c)];
                }
                for j in 0..step {
                    theta[s][(step - 1, j)] = (powers[step - 1 - j] * b_m)[s];
                }
            }
        }
        let hessian = (theta[0].transpose() * &theta[0]) * settings.q_position
            + DMatrix::<f64>::identity(n, n) * settings.r;
        let cholesky = hessian.clone().cholesky().ok_or(MpcError::Hessian)?;
        let active_set = Self::build_active_set(&hessian, &theta, &settings)?;
        let soft_dual = Self::build_soft_dual(&hessian, &theta, &settings)?;
        let sd_rows = 3 * settings.bounded + n;
        let solver = Self::build_solver(&a_m, &b_m, &settings)?;
        let (as_vars, as_rows) = (active_set.variables(), active_set.constraints());
        Ok(Self {
            settings,
            a_m,
            b_m,
            hold_gain,
            failure_hold: None,
            state: State::zeros(),
            estimator,
            gamma,
            theta,
            hessian,
            cholesky,
            soft_dual,
            active_set,
            solver,
            skip_active_set: false,
            skip_soft_dual: false,
            f: DVector::zeros(n),
            u: DVector::zeros(n),
            feedforward: DVector::zeros(n),
            offsets: vec![0.0; 3 * settings.bounded],
            q_buf: vec![0.0; (1 + STATES) * n + 3 * settings.bounded],
            b_buf: Self::initial_b(&settings),
            error: DVector::zeros(n),
            as_linear: vec![0.0; as_vars],
            as_bounds: vec![0.0; as_rows],
            as_x: vec![0.0; as_vars],
            sd_lo: vec![0.0; sd_rows],
            sd_hi: vec![0.0; sd_rows],
            sd_x: vec![0.0; n],
        })
    }

    /// One control tick of the predictor: the model with its input delay under `u = -K z + y`,
    /// `y` the MPC input `c` through the Butterworth low-pass when the predictor models it
    /// (`y = b0 c + b1 c_1 + b2 c_2 - a1 y_1 - a2 y_2`), else `c` itself (the paper's).
    fn tick_predictor(design: &LqrDesign, s: &MpcSettings, ts: f64) -> (Transition, State) {
        let d = design.model.discretize(ts).with_input_delay();
        let k = SVector::<f64, 5>::from_column_slice(&design.k);
        let phi = d.a - d.b * k.transpose();
        let (fb, fa) = if s.model_lowpass {
            Butterworth2::new(s.lowpass_hz, 1.0 / ts).coefficients()
        } else {
            ([1.0, 0.0, 0.0], [0.0, 0.0])
        };
        // y = fb[0] c + memory . out.
        let out = [fb[1], fb[2], -fa[0], -fa[1]];
        let mut a = Transition::zeros();
        let mut b = State::zeros();
        a.fixed_view_mut::<5, 5>(0, 0).copy_from(&phi);
        for (j, &w) in out.iter().enumerate() {
            for r in 0..5 {
                a[(r, 5 + j)] = d.b[r] * w;
            }
            a[(7, 5 + j)] = w;
        }
        for r in 0..5 {
            b[r] = d.b[r] * fb[0];
        }
        b[5] = 1.0; // c_1 <- c
        a[(6, 5)] = 1.0; // c_2 <- c_1
        b[7] = fb[0]; // y_1 <- y
        a[(8, 7)] = 1.0; // y_2 <- y_1
        (a, b)
    }

    /// The softened condensed QP for the active-set method, in scaled slacks
    /// `sigma = sqrt(MPC_SOFT) s` so that their Hessian block is the identity:
    /// variables `[U (N), sigma (3 NC)]`, minimise `U'HU/2 + f'U + |sigma|^2/2 + sqrt(MPC_SOFT)
    /// sum(sigma)` (the same objective as `MPC_SOFT (s + s^2/2)`) subject to, per bound `b` and
    /// step `k`, `-+ (G U)_bk + sigma_bk / sqrt(MPC_SOFT) >= +-offset_bk - bound_b`,
    /// `sigma >= 0` (active at the start), and `+-U >= -u_max`.
    fn build_active_set(
        hessian: &DMatrix<f64>,
        theta: &[DMatrix<f64>; 4],
        s: &MpcSettings,
    ) -> Result<DualActiveSet, MpcError> {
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
        Ok(solver)
    }

    /// The softened condensed QP for [`SoftDual`]: variables `U`; rows `|(G U)_bk + offset_bk|
    /// <= bound_b` per bound `b` and bounded step `k`, softened with `MPC_SOFT (s + s^2 / 2)`,
    /// then `|U_k| <= u_max`, hard.
    fn build_soft_dual(
        hessian: &DMatrix<f64>,
        theta: &[DMatrix<f64>; 4],
        s: &MpcSettings,
    ) -> Result<SoftDual, MpcError> {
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
        Ok(solver)
    }

    /// The [`SoftDual`] solve from the unconstrained optimum `self.u`; the first input.
    fn solve_soft_dual(&mut self) -> Option<f64> {
        let s = self.settings;
        let (n, nc) = (s.horizon, s.bounded);
        for b in 0..3 {
            for k in 0..nc {
                let offset = self.offsets[b * nc + k];
                self.sd_lo[b * nc + k] = -s.state_bounds[b] - offset;
                self.sd_hi[b * nc + k] = s.state_bounds[b] - offset;
            }
        }
        for k in 0..n {
            self.sd_lo[3 * nc + k] = self.feedforward[k] - s.u_max;
            self.sd_hi[3 * nc + k] = self.feedforward[k] + s.u_max;
        }
        let mut result =
            self.soft_dual
                .solve(self.u.as_slice(), &self.sd_lo, &self.sd_hi, &mut self.sd_x);
        if matches!(result, Err(ActiveSetError::IterationLimit(_))) {
            // Started from the last solve's active set, far from this one's (a state that
            // jumped): once more from the empty set before handing over to Goldfarb-Idnani.
            self.soft_dual.forget();
            result =
                self.soft_dual
                    .solve(self.u.as_slice(), &self.sd_lo, &self.sd_hi, &mut self.sd_x);
        }
        match result {
            Ok(_) if self.sd_x[0].is_finite() => {
                self.as_x[..n].copy_from_slice(&self.sd_x);
                Some(self.clamp_first(self.sd_x[0]))
            }
            _ => None,
        }
    }

    /// The active-set solve of the softened QP for state `z` (with `self.f` set); the first input.
    fn solve_active_set(&mut self) -> Option<f64> {
        let s = self.settings;
        let (n, nc) = (s.horizon, s.bounded);
        let root = s.softness.sqrt();
        self.as_linear[..n].copy_from_slice(self.f.as_slice());
        self.as_linear[n..].iter_mut().for_each(|v| *v = root);
        let mut row = 0;
        for b in 0..3 {
            for &offset in &self.offsets[b * nc..(b + 1) * nc] {
                self.as_bounds[row] = offset - s.state_bounds[b];
                self.as_bounds[row + 1] = -offset - s.state_bounds[b];
                row += 2;
            }
        }
        self.as_bounds[row..row + 3 * nc]
            .iter_mut()
            .for_each(|v| *v = 0.0);
        // +U_k >= c_ff,k - u_max and -U_k >= -c_ff,k - u_max.
        for k in 0..n {
            self.as_bounds[row + 3 * nc + 2 * k] = self.feedforward[k] - s.u_max;
            self.as_bounds[row + 3 * nc + 2 * k + 1] = -self.feedforward[k] - s.u_max;
        }
        match self
            .active_set
            .solve(&self.as_linear, &self.as_bounds, &mut self.as_x)
        {
            Ok(_) if self.as_x[0].is_finite() => Some(self.clamp_first(self.as_x[0])),
            _ => None,
        }
    }

    /// The constrained QP in its sparse form (states as variables, so the KKT system is banded):
    /// variables `[U (N), z_1..z_N (STATES N), s (3N)]`; equalities `z_1 - B u_0 = A z0`,
    /// `z_(k+1) - A z_k - B u_k = 0`; inequalities `+-z_k[b] - s <= bound`, `-s <= 0`,
    /// `|u| <= u_max`. Its optimum is the condensed QP's.
    fn build_solver(
        a_m: &Transition,
        b_m: &State,
        s: &MpcSettings,
    ) -> Result<DefaultSolver<f64>, MpcError> {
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
        // Dynamics, STATES N equality rows, on the states scaled by `clarabel_scale` (the
        // inputs held in them by u_max too).
        let d = clarabel_scale(s);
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
        let b = Self::initial_b(s);
        let cones = [
            SupportedConeT::ZeroConeT(STATES * n),
            SupportedConeT::NonnegativeConeT(row - STATES * n),
        ];
        let settings = DefaultSettings {
            verbose: std::env::var_os("BALLBOT_CLARABEL_VERBOSE").is_some(),
            presolve_enable: false,
            iterative_refinement_enable: false,
            tol_gap_abs: 1e-6,
            tol_gap_rel: 1e-6,
            tol_feas: 1e-7,
            // 13 to 17 iterations at ~90 us on the default problem; the budget keeps the worst
            // tick (active set exhausted, then clarabel) within a control period.
            max_iter: 25,
            ..DefaultSettings::default()
        };
        DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| MpcError::Solver(e.to_string()))
    }

    /// The constraint vector of the sparse QP with the dynamics rows still to fill (`A z0`):
    /// state bounds, slack rows 0, input rows `u_max`.
    fn initial_b(s: &MpcSettings) -> Vec<f64> {
        let (n, nc) = (s.horizon, s.bounded);
        let dynamics = STATES * n;
        let mut b = vec![0.0; dynamics + 9 * nc + 2 * n];
        for bound in 0..3 {
            for v in &mut b[dynamics + 2 * nc * bound..dynamics + 2 * nc * (bound + 1)] {
                *v = s.state_bounds[bound];
            }
        }
        // |U / u_max| <= 1.
        for v in &mut b[dynamics + 9 * nc..] {
            *v = 1.0;
        }
        b
    }

    /// A first input within its bounds (`u_max` about its centre).
    fn clamp_first(&self, u0: f64) -> f64 {
        let c = self.feedforward[0];
        u0.clamp(c - self.settings.u_max, c + self.settings.u_max)
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// One control tick's measured state `[pos, tilt, pos', tilt']` and the command sent last
    /// tick, for the state estimate ([`DualModeMpc::estimate`]; nothing with `MPC_EST = 0`).
    pub fn observe(&mut self, measured: &[f64; 4], previous: f64) {
        if let Some(e) = &mut self.estimator {
            e.update(measured, previous);
        }
    }

    /// The last state estimate (`None` with `MPC_EST = 0`, or before the first [`observe`]).
    ///
    /// [`observe`]: DualModeMpc::observe
    pub fn estimate(&self) -> Option<[f64; 4]> {
        self.estimator.as_ref().and_then(StateEstimator::estimate)
    }

    /// Starts the state estimate afresh (entering TRACK).
    pub fn reset_estimate(&mut self) {
        if let Some(e) = &mut self.estimator {
            e.reset();
        }
    }

    /// One solve: the first MPC input for the plant's state `z0 = [pos, tilt, pos', tilt',
    /// u_prev]`, the input low-pass's memory `lowpass` ([`Butterworth2::memory`]) and the
    /// position reference over the horizon (`reference[k]` for step `k + 1`). With `force_fail`
    /// the solve is treated as failed (tests).
    pub fn solve(
        &mut self,
        z0: &[f64; 5],
        lowpass: &[f64; 4],
        reference: &[f64],
        force_fail: bool,
    ) -> (f64, SolveKind) {
        let (u0, kind) = self.solve_for(z0, lowpass, reference, force_fail);
        if kind != SolveKind::Failed {
            self.failure_hold = None;
            return (u0, kind);
        }
        // A zero input would take the LQR back to where TRACK began, however far that is: hold
        // the position the failures began at instead.
        (self.failure_input(z0[0]), kind)
    }

    /// Forgets the position a run of failed solves holds (a new TRACK starts afresh).
    pub fn forget_failure(&mut self) {
        self.failure_hold = None;
    }

    /// The input while solves fail: the one that holds the position of the first failure of the
    /// run of them (`position` if this is the first).
    fn failure_input(&mut self, position: f64) -> f64 {
        let held =
            *self
                .failure_hold
                .get_or_insert(if position.is_finite() { position } else { 0.0 });
        held / self.hold_gain
    }

    fn solve_for(
        &mut self,
        z0: &[f64; 5],
        lowpass: &[f64; 4],
        reference: &[f64],
        force_fail: bool,
    ) -> (f64, SolveKind) {
        let s = self.settings;
        let n = s.horizon;
        let mut z = State::zeros();
        z.fixed_rows_mut::<5>(0).copy_from_slice(z0);
        z.fixed_rows_mut::<4>(5).copy_from_slice(lowpass);
        self.state = z;
        // f = q Theta_p' (Gamma_p z0 - r) - r_u c_ff: the input that holds step k's reference
        // is c_ff[k] = reference[k] / hold_gain (MPC_R_REF; else c_ff = 0, the paper's).
        self.gamma[0].mul_to(&z, &mut self.error);
        for k in 0..n {
            self.error[k] -= reference[k];
        }
        self.theta[0].tr_mul_to(&self.error, &mut self.f);
        self.f *= s.q_position;
        if s.input_reference {
            for k in 0..n {
                self.feedforward[k] = reference[k] / self.hold_gain;
            }
            self.f.axpy(-s.r, &self.feedforward, 1.0);
        }
        if force_fail || !self.f.iter().all(|v| v.is_finite()) {
            return (0.0, SolveKind::Failed);
        }
        bound_offsets(&self.gamma, &z, s.bounded, &mut self.offsets);
        // Unconstrained optimum.
        self.u.copy_from(&self.f);
        self.u.neg_mut();
        self.cholesky.solve_mut(&mut self.u);
        if self.meets_bounds() {
            // The next constrained solve starts afresh: the last active set is stale.
            self.active_set.forget();
            self.soft_dual.forget();
            return (self.u[0], SolveKind::Unconstrained);
        }
        if !self.skip_active_set {
            if !self.skip_soft_dual
                && let Some(u0) = self.solve_soft_dual()
            {
                return (u0, SolveKind::ActiveSet);
            }
            if let Some(u0) = self.solve_active_set() {
                return (u0, SolveKind::GoldfarbIdnani);
            }
        }
        match self.solve_clarabel(&z, reference) {
            Some(u0) => (u0, SolveKind::Clarabel),
            None => (0.0, SolveKind::Failed),
        }
    }

    /// The input sequence of the last solve of kind `kind` (`None` after a failure: the held
    /// input then, [`DualModeMpc::failure_input`]).
    fn last_inputs(&self, kind: SolveKind) -> Option<&[f64]> {
        let n = self.settings.horizon;
        match kind {
            SolveKind::Unconstrained => Some(self.u.as_slice()),
            SolveKind::ActiveSet | SolveKind::GoldfarbIdnani | SolveKind::Clarabel => {
                Some(&self.as_x[..n])
            }
            SolveKind::Failed => None,
        }
    }

    /// The positions the last solve (of kind `kind`) predicts over the horizon,
    /// relative to the position the LQR holds: `out[k]` for step `k + 1`, the predictor
    /// stepped forward (`z <- A_m z + B_m u_k`, O(81 N), the same as `Gamma_p z0 + Theta_p U`);
    /// the entries past the horizon are left alone. Allocation-free.
    pub fn predicted_positions(&self, kind: SolveKind, out: &mut [f32]) {
        let n = self.settings.horizon.min(out.len());
        let inputs = self.last_inputs(kind);
        let held = self.failure_hold.map_or(0.0, |p| p / self.hold_gain);
        let mut z = self.state;
        for (k, slot) in out[..n].iter_mut().enumerate() {
            let u = inputs.and_then(|u| u.get(k)).copied().unwrap_or(held);
            z = self.a_m * z + self.b_m * u;
            *slot = z[0] as f32;
        }
    }

    /// clarabel on the softened QP in its sparse form: q on the positions and the slacks, b on
    /// the first dynamics rows. The first input.
    fn solve_clarabel(&mut self, z: &State, reference: &[f64]) -> Option<f64> {
        let s = self.settings;
        let n = s.horizon;
        for k in 0..n {
            self.q_buf[k] = if s.input_reference {
                -s.r * self.feedforward[k] * s.u_max / s.q_position
            } else {
                0.0
            };
            self.q_buf[n + STATES * k] = -reference[k];
        }
        for v in &mut self.q_buf[(1 + STATES) * n..] {
            *v = s.softness / s.q_position;
        }
        let first = self.a_m * z;
        let d = clarabel_scale(&s);
        for r in 0..STATES {
            self.b_buf[r] = first[r] / d[r];
        }
        // U / u_max <= 1 + c_ff / u_max, then -U / u_max <= 1 - c_ff / u_max.
        let inputs = STATES * n + 9 * s.bounded;
        for k in 0..n {
            let centre = self.feedforward[k] / s.u_max;
            self.b_buf[inputs + k] = 1.0 + centre;
            self.b_buf[inputs + n + k] = 1.0 - centre;
        }
        let updated =
            self.solver.update_q(&self.q_buf).is_ok() && self.solver.update_b(&self.b_buf).is_ok();
        if !updated {
            return None;
        }
        self.solver.solve();
        match self.solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                for (x, scaled) in self.as_x[..n].iter_mut().zip(&self.solver.solution.x) {
                    *x = scaled * s.u_max;
                }
                let u0 = self.as_x[0];
                u0.is_finite().then(|| self.clamp_first(u0))
            }
            _ => None,
        }
    }

    /// Sends every constrained solve to clarabel (tests and benchmarks of the fallback).
    pub fn set_skip_active_set(&mut self, skip: bool) {
        self.skip_active_set = skip;
    }

    /// Sends every constrained solve to the Goldfarb-Idnani method (then clarabel), skipping
    /// the least-distance dual (tests and benchmarks).
    pub fn set_skip_soft_dual(&mut self, skip: bool) {
        self.skip_soft_dual = skip;
    }

    /// Whether the active-set methods start from the previous solve's active set (default).
    pub fn set_warm_start(&mut self, on: bool) {
        self.active_set.set_warm_start(on);
        self.soft_dual.set_warm_start(on);
    }

    /// Whether the unconstrained optimum `self.u` meets every bound.
    fn meets_bounds(&self) -> bool {
        let s = self.settings;
        let nc = s.bounded;
        if self
            .u
            .iter()
            .zip(self.feedforward.iter())
            .any(|(u, c)| !u.is_finite() || (u - c).abs() > s.u_max)
        {
            return false;
        }
        (0..3).all(|b| {
            let theta = &self.theta[b + 1];
            (0..nc).all(|step| {
                let value = self.offsets[b * nc + step] + theta.row(step).tr_dot(&self.u);
                value.abs() <= s.state_bounds[b]
            })
        })
    }

    /// The QP of the last solve, for export (allocates; not for the control tick).
    pub fn export(&self, plane: &str, t: f64, u0: f64, kind: SolveKind) -> ExportedQp {
        let mut offset = vec![0.0; 3 * self.settings.bounded];
        bound_offsets(&self.gamma, &self.state, self.settings.bounded, &mut offset);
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
            g.extend(rows(&self.theta[b + 1]).into_iter().take(nc));
            bound.extend(std::iter::repeat_n(self.settings.state_bounds[b], nc));
        }
        QpStructure {
            plane: plane.to_string(),
            h: rows(&self.hessian),
            g,
            bound,
            u_max: self.settings.u_max,
            softness: self.settings.softness,
        }
    }

    /// The lifted predictor `(A_M, B_M)` on the [`STATES`] predictor states.
    pub fn predictor(&self) -> (&Transition, &State) {
        (&self.a_m, &self.b_m)
    }
}

/// The scale of each predictor state in clarabel's sparse form: the plant's states as they are,
/// the inputs it holds (`u_prev` and the low-pass's memory, up to `u_max` steps/s) by `u_max`.
fn clarabel_scale(s: &MpcSettings) -> [f64; STATES] {
    let mut d = [s.u_max; STATES];
    d[..4].fill(1.0);
    d
}

/// `Gamma z0` of the first `nc` steps for each bounded state (tilt, pos', tilt'), into `out`
/// (bound-major, 3 `nc` values).
fn bound_offsets(gamma: &[DMatrix<f64>; 4], z: &State, nc: usize, out: &mut [f64]) {
    for b in 0..3 {
        for (k, o) in out[b * nc..(b + 1) * nc].iter_mut().enumerate() {
            *o = gamma[b + 1].row(k).tr_dot(z);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::{ModelSource, design_lqr};
    use crate::model::PlanarModel;
    use hal::{Plant, PlantParams};

    fn mpc() -> DualModeMpc {
        mpc_with_budget(None)
    }

    /// With an active-set budget of `budget` steps (None: `MPC_AS_ITER`'s default).
    fn mpc_with_budget(budget: Option<usize>) -> DualModeMpc {
        let lin = Plant::new(PlantParams::default(), 0).linearize();
        let model = PlanarModel::from_ab(&lin.a, &lin.b);
        let params = Params::default();
        let design = design_lqr(&model, ModelSource::Truth, &params, 0.005).unwrap();
        let mut settings = MpcSettings::new(&params);
        if let Some(budget) = budget {
            settings.active_set_budget = budget;
        }
        DualModeMpc::new(&design, settings, 0.005).unwrap()
    }

    #[test]
    fn the_predicted_trajectory_is_the_condensed_prediction_of_the_solution() {
        // GIVEN the MPC on each of its paths (unconstrained, least-distance dual,
        // Goldfarb-Idnani, clarabel), from rest and from a state whose bounds bind
        let mut paths = [mpc(), mpc(), mpc()];
        paths[1].set_skip_soft_dual(true);
        paths[2].set_skip_active_set(true);
        let mut kinds = Vec::new();
        for m in &mut paths {
            for (z0, target) in [([0.0; 5], 0.01), ([0.0, 0.03, 0.12, 0.1, 0.0], 2.0)] {
                let reference = vec![target; m.settings().horizon];
                let (_, kind) = m.solve(&z0, &[0.0; 4], &reference, false);
                kinds.push(kind);
                // WHEN its predicted positions are stepped forward
                let mut out = [0.0f32; MAX_HORIZON];
                m.predicted_positions(kind, &mut out);
                // THEN they are Gamma_p z0 + Theta_p U of its input sequence
                let n = m.settings().horizon;
                let u = DVector::from_column_slice(&m.last_inputs(kind).unwrap()[..n]);
                let condensed = &m.gamma[0] * m.state + &m.theta[0] * u;
                for k in 0..n {
                    assert!(
                        (f64::from(out[k]) - condensed[k]).abs() < 1e-5,
                        "{kind:?}, step {k}: {} against {}",
                        out[k],
                        condensed[k]
                    );
                }
            }
        }
        for kind in [
            SolveKind::Unconstrained,
            SolveKind::ActiveSet,
            SolveKind::GoldfarbIdnani,
            SolveKind::Clarabel,
        ] {
            assert!(kinds.contains(&kind), "{kind:?} not reached: {kinds:?}");
        }
    }

    #[test]
    fn a_failed_solve_holds_the_position_where_the_failures_began() {
        let mut m = mpc();
        let reference = vec![1.0; m.settings().horizon];
        let at = |pos: f64| [pos, 0.0, 0.0, 0.0, 0.0];
        // The input a solve would hold 0.4 m with: the steady state of the predictor.
        let (u, kind) = m.solve(&at(0.4), &[0.0; 4], &reference, true);
        assert_eq!(kind, SolveKind::Failed);
        let held = u * m.hold_gain;
        assert!((held - 0.4).abs() < 1e-12, "holds {held}");
        // Later failures of the same run keep that position, wherever the robot has got to.
        let (u_later, _) = m.solve(&at(0.43), &[0.0; 4], &reference, true);
        assert_eq!(u_later, u);
        // The prediction shown for a failed solve is of that held input: it stays near 0.4 m.
        let mut out = [0.0f32; MAX_HORIZON];
        m.predicted_positions(SolveKind::Failed, &mut out);
        let last = f64::from(out[m.settings().horizon - 1]);
        assert!((last - 0.4).abs() < 0.03, "predicted end {last}");
        // A solve that succeeds ends the run; the next failure holds where it happens.
        let (_, kind) = m.solve(&at(0.5), &[0.0; 4], &reference, false);
        assert_ne!(kind, SolveKind::Failed);
        let (u_next, _) = m.solve(&at(0.7), &[0.0; 4], &reference, true);
        assert!((u_next * m.hold_gain - 0.7).abs() < 1e-12);
        // So does a new TRACK.
        m.forget_failure();
        let (u_new, _) = m.solve(&at(0.2), &[0.0; 4], &reference, true);
        assert!((u_new * m.hold_gain - 0.2).abs() < 1e-12);
    }

    #[test]
    fn the_active_set_and_clarabel_agree_where_the_bounds_bind() {
        let mut fast = mpc();
        let mut slow = mpc();
        slow.set_skip_active_set(true);
        // The Goldfarb-Idnani method (slacks as variables) on the same QPs: the same optimum.
        // From its cold start (the slack bounds) the hardest of these states take it more than
        // the run's budget; here it is the reference, so it gets room.
        let mut gi = mpc_with_budget(Some(2000));
        gi.set_skip_soft_dual(true);
        let u_max = fast.settings().u_max;
        let mut compared = 0;
        let mut degenerate = 0;
        // States from rest to beyond the bounds (a state past a bound needs the slack), and
        // references up to 2 m away on either side.
        for (i, tilt) in [-0.06, -0.02, 0.0, 0.03, 0.07].into_iter().enumerate() {
            for speed in [-0.2, -0.1, 0.0, 0.12, 0.16] {
                for (j, target) in [-2.0, -0.5, 0.3, 1.0, 2.0].into_iter().enumerate() {
                    let z0 = [
                        0.1 * i as f64,
                        tilt,
                        speed,
                        4.0 * tilt,
                        200.0 * (j as f64 - 2.0),
                    ];
                    let reference = vec![target; 40];
                    let (u_fast, kind) = fast.solve(&z0, &[0.0; 4], &reference, false);
                    if kind == SolveKind::Unconstrained {
                        continue;
                    }
                    // The least-distance dual (Goldfarb-Idnani only where it gives up: none here).
                    if kind == SolveKind::GoldfarbIdnani {
                        degenerate += 1;
                    } else {
                        assert_eq!(kind, SolveKind::ActiveSet, "{z0:?} -> {target}");
                    }
                    let (u_gi, kind) = gi.solve(&z0, &[0.0; 4], &reference, false);
                    assert_eq!(kind, SolveKind::GoldfarbIdnani, "{z0:?} -> {target}");
                    assert!(
                        (u_fast - u_gi).abs() < 1e-7 * u_max,
                        "{z0:?} -> {target}: least-distance dual {u_fast}, Goldfarb-Idnani {u_gi}"
                    );
                    let (u_slow, kind) = slow.solve(&z0, &[0.0; 4], &reference, false);
                    assert_eq!(kind, SolveKind::Clarabel);
                    assert!(
                        (u_fast - u_slow).abs() < 1e-3 * u_max,
                        "{z0:?} -> {target}: active set {u_fast}, clarabel {u_slow}"
                    );
                    // Ours is the exact optimum: never worse than clarabel's (which stops at a
                    // relative gap of 1e-6).
                    let ours = objective(&fast, &fast.as_x[..40]);
                    let theirs = objective(&slow, &slow.as_x[..40]);
                    assert!(
                        ours <= theirs + 1e-9 * theirs.abs(),
                        "{z0:?} -> {target}: objective {ours} vs clarabel's {theirs}"
                    );
                    compared += 1;
                }
            }
        }
        assert!(compared > 50, "only {compared} constrained cases");
        assert_eq!(
            degenerate, 0,
            "{degenerate} of {compared} left to Goldfarb-Idnani"
        );
    }

    /// The softened QP's objective at `u`, every slack at its least.
    fn objective(m: &DualModeMpc, u: &[f64]) -> f64 {
        let s = m.settings;
        let z = m.state;
        let u = DVector::from_column_slice(u);
        let mut j = 0.5 * u.dot(&(&m.hessian * &u)) + m.f.dot(&u);
        for b in 0..3 {
            let predicted = &m.gamma[b + 1] * z + &m.theta[b + 1] * &u;
            for k in 0..s.bounded {
                let slack = (predicted[k].abs() - s.state_bounds[b]).max(0.0);
                j += s.softness * (slack + slack * slack / 2.0);
            }
        }
        j
    }
}
