//! The paper's dual-mode MPC. The predictor is the LQR closed loop (the model with its one
//! sample of input delay and `u = -K z + u_mpc`) lifted to the MPC period ([`predictor`]); the
//! MPC input is held over that period, passes a 2nd-order Butterworth low-pass at the control
//! rate, and is added to the LQR's command.
//!
//! The QP is condensed over the horizon (`U` only) and built once per design, with the state
//! bounds softened (one slack per bound and step, penalised linearly and quadratically by
//! `softness`) so a noisy state never makes it infeasible. Each solve takes, in order (the
//! cascade, [`DualModeMpc::solve`]):
//! 1. the unconstrained optimum (a precomputed Cholesky factor): when it meets every bound it is
//!    the QP's optimum;
//! 2. else the dual active-set method on the least-distance form ([`least_distance`],
//!    [`soft_dual`]), warm-started from the active set the previous constrained solve ended
//!    with;
//! 3. else (iteration limit, numerical trouble) Goldfarb and Idnani's dual active-set method on
//!    the QP with the slacks as variables ([`slack_qp`], [`active_set`]), warm-started the same
//!    way;
//! 4. else clarabel's interior point on the same softened QP in its sparse form ([`sparse_qp`]).

pub mod active_set;
pub mod estimator;
pub mod export;
mod least_distance;
mod predictor;
pub mod settings;
mod slack_qp;
pub mod soft_dual;
mod sparse_qp;
pub mod warm_start;

use nalgebra::{DVector, SMatrix, SVector};
use serde::Serialize;

use crate::design::LqrDesign;
use active_set::ActiveSetError;
use estimator::{EstimatorError, StateEstimator};
pub use export::{ExportedQp, QpStructure};
use least_distance::LeastDistanceQp;
use predictor::Predictor;
pub use settings::{MpcSettings, Solvers};
use slack_qp::SlackQp;
use sparse_qp::SparseQp;

/// How a solve went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SolveKind {
    /// The unconstrained optimum met every bound.
    Unconstrained,
    /// The dual active-set method on the least-distance form solved the constrained QP.
    LeastDistance,
    /// The least-distance form could not; Goldfarb and Idnani's method solved it.
    GoldfarbIdnani,
    /// clarabel solved the constrained QP (the active-set methods could not).
    Clarabel,
    /// No solution: the MPC input holds the position where the failures began (the input that
    /// keeps the LQR's closed loop there, like a position hold; not limited by `u_max`)
    /// until a solve succeeds or [`DualModeMpc::forget_failure`].
    Failed,
}

/// The longest horizon allowed (the predicted trajectory's room in a tick's sample).
pub const MAX_HORIZON: usize = 200;

/// The predictor's state: the plant's `[pos - hold, tilt, pos', tilt', u_prev]` and the input
/// low-pass's memory `[c_1, c_2, y_1, y_2]` (its last two inputs and outputs).
pub const STATES: usize = 9;

type State = SVector<f64, STATES>;
type Transition = SMatrix<f64, STATES, STATES>;

/// The MPC of one plane.
pub struct DualModeMpc {
    settings: MpcSettings,
    predictor: Predictor,
    /// The predictor state of the last solve.
    state: State,
    /// While solves fail: the position (relative to the LQR's) held since the first of them.
    failure_hold: Option<f64>,
    /// The state estimate the prediction starts from.
    estimator: Option<StateEstimator>,
    cholesky: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    least_distance: LeastDistanceQp,
    slack_qp: SlackQp,
    sparse_qp: SparseQp,
    /// Every solve fails (tests of what a failure does).
    #[cfg(any(test, feature = "test-hooks"))]
    fail_solves: bool,
    // Buffers, reused every solve.
    f: DVector<f64>,
    /// The unconstrained optimum.
    u: DVector<f64>,
    /// The inputs that would hold each step's reference (`input_reference`).
    feedforward: DVector<f64>,
    /// `Gamma z0` of the bounded steps, per bound (tilt, pos', tilt') and step.
    offsets: Vec<f64>,
    error: DVector<f64>,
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
    /// No held input holds the predictor at a position (its closed loop has no steady state).
    #[error("the MPC's predictor has no steady state under a held input")]
    HoldGain,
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
        let predictor = Predictor::new(design, &settings, ts)?;
        let estimator = match &settings.estimator {
            Some(noise) => Some(StateEstimator::new(&design.model, ts, noise)?),
            None => None,
        };
        let n = settings.horizon;
        let cholesky = predictor
            .hessian
            .clone()
            .cholesky()
            .ok_or(MpcError::Hessian)?;
        let slack_qp = SlackQp::new(&predictor.hessian, &predictor.theta, &settings)?;
        let least_distance = LeastDistanceQp::new(&predictor.hessian, &predictor.theta, &settings)?;
        let sparse_qp = SparseQp::new(&predictor.a_m, &predictor.b_m, &settings)?;
        Ok(Self {
            settings,
            predictor,
            failure_hold: None,
            state: State::zeros(),
            estimator,
            cholesky,
            least_distance,
            slack_qp,
            sparse_qp,
            #[cfg(any(test, feature = "test-hooks"))]
            fail_solves: false,
            f: DVector::zeros(n),
            u: DVector::zeros(n),
            feedforward: DVector::zeros(n),
            offsets: vec![0.0; 3 * settings.bounded],
            error: DVector::zeros(n),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// One control tick's measured state `[pos, tilt, pos', tilt']` and the command sent last
    /// tick, for the state estimate ([`DualModeMpc::estimate`]; nothing without an estimator).
    pub fn observe(&mut self, measured: &[f64; 4], previous: f64) {
        if let Some(e) = &mut self.estimator {
            e.update(measured, previous);
        }
    }

    /// The last state estimate (`None` without an estimator, or before the first [`observe`]).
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
    /// u_prev]`, the input low-pass's memory `lowpass` ([`crate::controllers::Butterworth2::memory`])
    /// and the position reference over the horizon (`reference[k]` for step `k + 1`).
    pub fn solve(
        &mut self,
        z0: &[f64; 5],
        lowpass: &[f64; 4],
        reference: &[f64],
    ) -> (f64, SolveKind) {
        let (u0, kind) = self.solve_for(z0, lowpass, reference);
        if kind != SolveKind::Failed {
            self.failure_hold = None;
            return (u0, kind);
        }
        // A zero input would take the LQR back to where TRACK began, however far that is: hold
        // the position the failures began at instead.
        (self.failure_input(z0[0]), kind)
    }

    /// Makes every solve fail (`on`) or solve again (tests of what a failure does).
    #[cfg(any(test, feature = "test-hooks"))]
    pub fn fail_solves(&mut self, on: bool) {
        self.fail_solves = on;
    }

    /// Whether solves are made to fail (`fail_solves`, with the `test-hooks` feature).
    fn failing_on_purpose(&self) -> bool {
        #[cfg(any(test, feature = "test-hooks"))]
        return self.fail_solves;
        #[cfg(not(any(test, feature = "test-hooks")))]
        false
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
        held / self.predictor.hold_gain
    }

    /// The cascade: the unconstrained optimum if it meets the bounds, else each constrained
    /// formulation in turn.
    fn solve_for(
        &mut self,
        z0: &[f64; 5],
        lowpass: &[f64; 4],
        reference: &[f64],
    ) -> (f64, SolveKind) {
        let z = self.linear_term(z0, lowpass, reference);
        if self.failing_on_purpose() || !self.f.iter().all(|v| v.is_finite()) {
            return (0.0, SolveKind::Failed);
        }
        let s = self.settings;
        self.predictor
            .bound_offsets(&z, s.bounded, &mut self.offsets);
        // Unconstrained optimum.
        self.u.copy_from(&self.f);
        self.u.neg_mut();
        self.cholesky.solve_mut(&mut self.u);
        if self.meets_bounds() {
            // The next constrained solve starts afresh: the last active set is stale.
            self.slack_qp.forget();
            self.least_distance.forget();
            return (self.u[0], SolveKind::Unconstrained);
        }
        let ff = self.feedforward.as_slice();
        if s.solvers.least_distance
            && let Some(u0) = self
                .least_distance
                .solve(&s, self.u.as_slice(), &self.offsets, ff)
        {
            return (self.clamp_first(u0), SolveKind::LeastDistance);
        }
        if s.solvers.goldfarb_idnani
            && let Some(u0) = self
                .slack_qp
                .solve(&s, self.f.as_slice(), &self.offsets, ff)
        {
            return (self.clamp_first(u0), SolveKind::GoldfarbIdnani);
        }
        match self
            .sparse_qp
            .solve(&s, &self.predictor.a_m, &z, reference, ff)
        {
            Some(u0) => (self.clamp_first(u0), SolveKind::Clarabel),
            None => (0.0, SolveKind::Failed),
        }
    }

    /// Sets the predictor state of this solve and the QP's linear term `f = q Theta_p' (Gamma_p
    /// z0 - r) - r_u c_ff`, the input that holds step k's reference `c_ff[k] = reference[k] /
    /// hold_gain` (with `input_reference`; else `c_ff = 0`, the paper's). The predictor state.
    fn linear_term(&mut self, z0: &[f64; 5], lowpass: &[f64; 4], reference: &[f64]) -> State {
        let s = self.settings;
        let n = s.horizon;
        let mut z = State::zeros();
        z.fixed_rows_mut::<5>(0).copy_from_slice(z0);
        z.fixed_rows_mut::<4>(5).copy_from_slice(lowpass);
        self.state = z;
        self.predictor.gamma[0].mul_to(&z, &mut self.error);
        for k in 0..n {
            self.error[k] -= reference[k];
        }
        self.predictor.theta[0].tr_mul_to(&self.error, &mut self.f);
        self.f *= s.q_position;
        if s.input_reference {
            for k in 0..n {
                self.feedforward[k] = reference[k] / self.predictor.hold_gain;
            }
            self.f.axpy(-s.r, &self.feedforward, 1.0);
        }
        z
    }

    /// A first input within its bounds (`u_max` about its centre).
    fn clamp_first(&self, u0: f64) -> f64 {
        let c = self.feedforward[0];
        u0.clamp(c - self.settings.u_max, c + self.settings.u_max)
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
            let theta = &self.predictor.theta[b + 1];
            (0..nc).all(|step| {
                let value = self.offsets[b * nc + step] + theta.row(step).tr_dot(&self.u);
                value.abs() <= s.state_bounds[b]
            })
        })
    }

    /// The input sequence of the last solve of kind `kind` (`None` after a failure: the held
    /// input then, [`DualModeMpc::failure_input`]).
    fn last_inputs(&self, kind: SolveKind) -> Option<&[f64]> {
        match kind {
            SolveKind::Unconstrained => Some(self.u.as_slice()),
            SolveKind::LeastDistance => Some(self.least_distance.inputs()),
            SolveKind::GoldfarbIdnani => Some(self.slack_qp.inputs(self.settings.horizon)),
            SolveKind::Clarabel => Some(self.sparse_qp.inputs()),
            SolveKind::Failed => None,
        }
    }

    /// The positions the last solve (of kind `kind`) predicts over the horizon,
    /// relative to the position the LQR holds: `out[k]` for step `k + 1`, the predictor
    /// stepped forward (`z <- A_m z + B_m u_k`, the same as `Gamma_p z0 + Theta_p U`);
    /// the entries past the horizon are left alone. Allocation-free.
    pub fn predicted_positions(&self, kind: SolveKind, out: &mut [f32]) {
        let n = self.settings.horizon.min(out.len());
        let inputs = self.last_inputs(kind);
        let held = self
            .failure_hold
            .map_or(0.0, |p| p / self.predictor.hold_gain);
        let mut z = self.state;
        for (k, slot) in out[..n].iter_mut().enumerate() {
            let u = inputs.and_then(|u| u.get(k)).copied().unwrap_or(held);
            z = self.predictor.a_m * z + self.predictor.b_m * u;
            *slot = z[0] as f32;
        }
    }

    /// Whether the active-set methods start from the previous solve's active set (default).
    pub fn set_warm_start(&mut self, on: bool) {
        self.slack_qp.set_warm_start(on);
        self.least_distance.set_warm_start(on);
    }
}

#[cfg(test)]
mod tests;
