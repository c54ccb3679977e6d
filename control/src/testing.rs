//! Reference data for tests and examples: the default simulated ballbot's linear model and the
//! autopilot's default gains and settings, so the algorithms' tests run without the plant or the
//! parameter table (the autopilot's tests hold them equal to the plant's and the parameters').

use crate::controllers::{DoubleLoopGains, InnerLoop, PidGains};
use crate::design::LqrWeights;
use crate::model::PlanarModel;
use crate::mpc::MpcSettings;

/// The control period, s (200 Hz).
pub const TS: f64 = 0.005;

/// The ball's radius, m.
pub const RADIUS: f64 = 0.1085;

/// The default simulated plant's linearization, `p1..p8`.
pub fn ballbot() -> PlanarModel {
    PlanarModel::new([
        -4.413189210270973,
        -97.3876302457983,
        0.022126306870509857,
        41.430943308442544,
        421.9881989991253,
        -0.09595960407069257,
        10.548244673480653,
        -45.787090325803234,
    ])
}

/// The default double loop: the paper's outer gains and PID.
pub fn balance_gains() -> DoubleLoopGains {
    DoubleLoopGains {
        k: [0.0, 2.0, 1.1, 0.05],
        inner: InnerLoop::Pid(PidGains {
            kp: 4000.0,
            ki: 40000.0,
            kd: 0.0,
            integral_limit: 8000.0,
        }),
    }
}

/// The default LQR weights.
pub fn lqr_weights() -> LqrWeights {
    LqrWeights::default()
}

/// The default MPC settings at [`TS`].
pub fn mpc_settings() -> MpcSettings {
    MpcSettings::default()
}
