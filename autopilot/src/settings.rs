//! The boundary between the parameters and the algorithms: each settings struct of
//! `ballbot-control` made from the parameters that set it, as PX4's `parameters_updated()`
//! does for its libraries.

use ballbot_control::controllers::{DoubleLoopGains, InnerLoop, PidGains};
use ballbot_control::design::LqrWeights;
use ballbot_control::identify::{IdentifySettings, Method};
use ballbot_control::mpc::estimator::EstimatorNoise;
use ballbot_control::mpc::{MpcSettings, Solvers};

use crate::params::{P, Params};

/// A settings struct the parameters set.
pub trait FromParams {
    /// The settings the parameters ask for.
    fn from_params(params: &Params) -> Self;
}

impl FromParams for LqrWeights {
    /// `LQR_Q_*`, `LQR_R`, `LQR_DELAY`.
    fn from_params(p: &Params) -> Self {
        Self {
            q: [
                p.get(P::LQR_Q_Y),
                p.get(P::LQR_Q_TH),
                p.get(P::LQR_Q_YD),
                p.get(P::LQR_Q_THD),
            ],
            r: p.get(P::LQR_R),
            with_delay: p.get(P::LQR_DELAY) >= 0.5,
        }
    }
}

impl FromParams for DoubleLoopGains {
    /// `BAL_K_*`, and the inner loop `BAL_INNER` picks: the PID (`BAL_KP`, `BAL_KI`, `BAL_KD`,
    /// `BAL_I_MAX`) or a P gain (`ID_KP`).
    fn from_params(p: &Params) -> Self {
        let inner = if p.get(P::BAL_INNER) >= 0.5 {
            InnerLoop::P(p.get(P::ID_KP))
        } else {
            InnerLoop::Pid(PidGains {
                kp: p.get(P::BAL_KP),
                ki: p.get(P::BAL_KI),
                kd: p.get(P::BAL_KD),
                integral_limit: p.get(P::BAL_I_MAX),
            })
        };
        DoubleLoopGains {
            k: [
                p.get(P::BAL_K_Y),
                p.get(P::BAL_K_TH),
                p.get(P::BAL_K_YD),
                p.get(P::BAL_K_THD),
            ],
            inner,
        }
    }
}

impl FromParams for IdentifySettings {
    /// `ID_METHOD`, `ID_FIT_MIN` and the LQR's weights for the acceptance gate.
    fn from_params(p: &Params) -> Self {
        Self {
            method: if p.get(P::ID_METHOD) >= 0.5 {
                Method::Lines
            } else {
                Method::Simulation
            },
            fit_min: p.get(P::ID_FIT_MIN),
            lqr: LqrWeights::from_params(p),
            ..Self::default()
        }
    }
}

impl FromParams for MpcSettings {
    /// `MPC_*` and `EST_*`; the state bounds tightened by `MPC_BACKOFF`, so the prediction keeps
    /// clear of them by what it does not see.
    fn from_params(p: &Params) -> Self {
        let tick = p.loop_period();
        Self {
            horizon: p.get(P::MPC_N).round() as usize,
            bounded: (p.get(P::MPC_NC).round() as usize).min(p.get(P::MPC_N).round() as usize),
            ratio: ((p.get(P::MPC_DT) / tick).round() as usize).max(1),
            q_position: p.get(P::MPC_Q_Y),
            r: p.get(P::MPC_R),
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
            estimator: (p.get(P::MPC_EST) >= 0.5).then(|| estimator_noise(p)),
            solvers: Solvers::default(),
        }
    }
}

/// The noise the state estimator is designed for: the position is the counts (uniform within
/// one count) plus r times the tilt.
fn estimator_noise(p: &Params) -> EstimatorNoise {
    let count = 0.0254 / p.get(P::TRK_CPI);
    let tilt = p.get(P::EST_TILT_SD).to_radians();
    EstimatorNoise {
        position: (count * count / 12.0 + (p.get(P::BALL_RADIUS) * tilt).powi(2)).sqrt(),
        tilt,
        tilt_rate: p.get(P::EST_RATE_SD).to_radians(),
        acceleration: [p.get(P::EST_ACC_SD), p.get(P::EST_ALPHA_SD)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_libraries_defaults_are_the_parameters_defaults() {
        let params = Params::default();
        assert_eq!(LqrWeights::from_params(&params), LqrWeights::default());
        assert_eq!(MpcSettings::from_params(&params), MpcSettings::default());
        assert_eq!(
            IdentifySettings::from_params(&params),
            IdentifySettings::default()
        );
    }
}
