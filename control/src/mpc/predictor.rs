//! The MPC's predictor: the LQR closed loop (the model with its one sample of input delay and
//! `u = -K z + y`, `y` the MPC input through the modelled low-pass) lifted to the MPC period,
//! and its prediction condensed over the horizon.

use nalgebra::{DMatrix, SVector};

use super::settings::MpcSettings;
use super::{MpcError, STATES, State, Transition};
use crate::controllers::Butterworth2;
use crate::design::LqrDesign;

/// The lifted predictor and its condensed prediction over the horizon.
pub(super) struct Predictor {
    /// Lifted closed-loop predictor: `z <- A_M z + B_M c` over one MPC step.
    pub a_m: Transition,
    pub b_m: State,
    /// The held MPC input that keeps the predictor at unit position in the steady state is
    /// `1 / hold_gain`.
    pub hold_gain: f64,
    /// Predicted state `s` (position, tilt, pos', tilt') over the horizon:
    /// `gamma[s] z0 + theta[s] U`.
    pub gamma: [DMatrix<f64>; 4],
    pub theta: [DMatrix<f64>; 4],
    /// The condensed QP's Hessian `q Theta_p' Theta_p + r I`.
    pub hessian: DMatrix<f64>,
}

impl Predictor {
    /// The predictor of `design`'s closed loop at control period `ts`.
    ///
    /// # Errors
    /// [`MpcError::HoldGain`] when no held input holds a position.
    pub fn new(design: &LqrDesign, settings: &MpcSettings, ts: f64) -> Result<Self, MpcError> {
        let (a_tick, b_tick) = tick_predictor(design, settings, ts);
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
            .ok_or(MpcError::HoldGain)?;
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
        Ok(Self {
            a_m,
            b_m,
            hold_gain,
            gamma,
            theta,
            hessian,
        })
    }

    /// `Gamma z0` of the first `nc` steps for each bounded state (tilt, pos', tilt'), into `out`
    /// (bound-major, 3 `nc` values).
    pub fn bound_offsets(&self, z: &State, nc: usize, out: &mut [f64]) {
        for b in 0..3 {
            for (k, o) in out[b * nc..(b + 1) * nc].iter_mut().enumerate() {
                *o = self.gamma[b + 1].row(k).tr_dot(z);
            }
        }
    }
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
