//! The MPC's settings: its horizon, weights, bounds, the input's low-pass, the state estimate's
//! noise and which solvers the cascade tries.

use super::estimator::EstimatorNoise;

/// The constrained solvers the cascade tries, in order, before clarabel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Solvers {
    /// The dual active-set method on the least-distance form ([`super::soft_dual`]).
    pub least_distance: bool,
    /// Goldfarb and Idnani's dual active-set method with the slacks as variables
    /// ([`super::active_set`]).
    pub goldfarb_idnani: bool,
}

impl Default for Solvers {
    /// Both, as TRACK runs.
    fn default() -> Self {
        Self {
            least_distance: true,
            goldfarb_idnani: true,
        }
    }
}

/// The MPC's settings.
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
    /// Bounds on the prediction: |tilt| rad, |pos'| m/s, |tilt'| rad/s.
    pub state_bounds: [f64; 3],
    /// |u_mpc|, steps/s; with `input_reference`, |u_mpc - c_ff|: the bound is on the input's
    /// departure from the one that holds the reference, so how far the reference is from where
    /// the LQR holds does not use it up.
    pub u_max: f64,
    /// Penalty on the softened state bounds.
    pub softness: f64,
    /// Active-set steps per solve before the next solver takes over.
    pub active_set_budget: usize,
    /// The Butterworth low-pass on the MPC input: cutoff, Hz.
    pub lowpass_hz: f64,
    /// The predictor models that low-pass (the paper's does not).
    pub model_lowpass: bool,
    /// `r` weighs the input's departure from the input that holds the reference, not the input
    /// itself (the paper weighs the input).
    pub input_reference: bool,
    /// The noise the state estimator is designed for; `None`: the MPC predicts from the measured
    /// state (the paper's).
    pub estimator: Option<EstimatorNoise>,
    /// The constrained solvers tried before clarabel.
    pub solvers: Solvers,
}

impl Default for MpcSettings {
    /// The autopilot's defaults (its `MPC_*` and `EST_*` parameters) at a 5 ms control period.
    fn default() -> Self {
        let backoff = 0.05;
        let count: f64 = 0.0254 / 400.0;
        let tilt = 0.05f64.to_radians();
        Self {
            horizon: 40,
            bounded: 10,
            ratio: 20,
            q_position: 1.0e7,
            r: 0.01,
            state_bounds: [3.0f64.to_radians(), 0.15, 25.0f64.to_radians()]
                .map(|b| b * (1.0 - backoff)),
            u_max: 1000.0,
            softness: 1.0e8,
            active_set_budget: 140,
            lowpass_hz: 1.0,
            model_lowpass: true,
            input_reference: true,
            estimator: Some(EstimatorNoise {
                position: (count * count / 12.0 + (0.1085 * tilt).powi(2)).sqrt(),
                tilt,
                tilt_rate: 0.2f64.to_radians(),
                acceleration: [0.05, 0.5],
            }),
            solvers: Solvers::default(),
        }
    }
}
