//! The core's settings from the parameters, rebuilt when a parameter changes: the conditioning,
//! the controllers' gains, the failsafes' thresholds and actions, and IDENTIFY's excitation.
//! This is the one place where the core reads the parameter table into plain settings.

use crate::conditioning::ConditioningSettings;
use crate::control::DoubleLoopGains;
use crate::identify::excitation::ExcitationSettings;
use crate::identify::multisine::{self, Phases};
use crate::mode::FailsafeAction;
use crate::mpc::reference::SpeedBound;
use crate::params::{P, Params};
use crate::settings::FromParams;

/// Everything the tick needs from the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Settings {
    /// The loop period, s (`LOOP_HZ`).
    pub(super) period: f64,
    /// The sensors' conditioning.
    pub(super) conditioning: ConditioningSettings,
    /// The mode controllers' gains.
    pub(super) controllers: ControllerGains,
    /// The arming check and the failsafes.
    pub(super) failsafes: FailsafeSettings,
    /// IDENTIFY's multisine.
    pub(super) excitation: ExcitationSettings,
    /// How fast a commanded reference may ask the ball to go.
    pub(super) speed_bound: SpeedBound,
}

/// The mode controllers' gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ControllerGains {
    /// The double loop of BALANCE and IDENTIFY (and of a plane without an LQR).
    pub(super) balance: DoubleLoopGains,
    /// The yaw damper's gain (`YAW_K`).
    pub(super) yaw: f64,
    /// The limit on each planar and the yaw command, steps/s (`BAL_U_MAX`).
    pub(super) u_max: f64,
    /// In TRACK the LQR acts on the state estimate (`MPC_EST = 2`).
    pub(super) lqr_on_estimate: bool,
    /// The Butterworth cutoff on the MPC input, Hz (`MPC_LPF_HZ`).
    pub(super) mpc_lowpass_hz: f64,
}

/// The arming check, the failsafes' thresholds and timeouts, and their configured actions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FailsafeSettings {
    /// Arming needs the body within this tilt, rad (`ARM_TILT_DEG`).
    pub(super) arm_tilt: f64,
    /// Past this tilt the vehicle has fallen, rad (`FS_TILT_DEG`).
    pub(super) tilt_limit: f64,
    /// Non-finite frames in a row that disarm (`FS_NAN_TICKS`).
    pub(super) non_finite_ticks: u32,
    /// No ground-station heartbeat for this long is a lost ground station, us (0: off).
    pub(super) gcs_timeout_us: u64,
    /// What a lost ground station does (`FS_GCS_ACT`).
    pub(super) gcs_action: FailsafeAction,
    /// A board clock that steps forward past this is a jump, us (`FS_CLK_JUMP` frames).
    pub(super) clock_jump_us: u64,
    /// What a clock that goes back or jumps does while armed (`FS_CLK_ACT`).
    pub(super) clock_action: FailsafeAction,
}

impl Settings {
    /// The settings of the parameters `p`.
    pub(super) fn new(p: &Params) -> Self {
        Self {
            period: p.loop_period(),
            conditioning: conditioning(p),
            controllers: ControllerGains {
                balance: DoubleLoopGains::from_params(p),
                yaw: p.get(P::YAW_K),
                u_max: p.get(P::BAL_U_MAX),
                lqr_on_estimate: p.get(P::MPC_EST) >= 1.5,
                mpc_lowpass_hz: p.get(P::MPC_LPF_HZ),
            },
            failsafes: FailsafeSettings {
                arm_tilt: p.get(P::ARM_TILT_DEG).to_radians(),
                tilt_limit: p.get(P::FS_TILT_DEG).to_radians(),
                non_finite_ticks: p.get(P::FS_NAN_TICKS) as u32,
                gcs_timeout_us: (p.get(P::FS_GCS_TO) * 1e6) as u64,
                gcs_action: configured_action(p.get(P::FS_GCS_ACT).round() as u32),
                clock_jump_us: (p.get(P::FS_CLK_JUMP) * 1e6 / p.get(P::LOOP_HZ)).round() as u64,
                clock_action: configured_action(p.get(P::FS_CLK_ACT).round() as u32),
            },
            excitation: excitation(p),
            speed_bound: speed_bound(p),
        }
    }

    /// The loop period, us.
    pub(super) fn period_us(&self) -> u64 {
        (self.period * 1e6).round() as u64
    }
}

/// The conditioning of the parameters `p`.
fn conditioning(p: &Params) -> ConditioningSettings {
    ConditioningSettings {
        ball_radius: p.get(P::BALL_RADIUS),
        counts_per_metre: p.get(P::TRK_CPI) / 0.0254,
        max_speed: p.get(P::TRK_MAX_SPEED),
        tilt_offset: [
            p.get(P::CAL_TILT_X).to_radians(),
            p.get(P::CAL_TILT_Y).to_radians(),
        ],
        gyro_calibration: p.get(P::CAL_GYRO) >= 0.5,
        lpf_tilt_hz: p.get(P::LPF_TILT_HZ),
        lpf_rate_hz: p.get(P::LPF_RATE_HZ),
        lpf_speed_hz: p.get(P::LPF_SPEED_HZ),
    }
}

/// IDENTIFY's excitation of the parameters `p`.
fn excitation(p: &Params) -> ExcitationSettings {
    ExcitationSettings {
        alpha: p.get(P::ID_ALPHA),
        planes: crate::params::id_planes_of(p.get(P::ID_PLANES)),
        length: p.get(P::ID_PERIODS).round() * multisine::PERIOD,
        lead_in: p.get(P::ID_LEAD_S),
        designed: p.get(P::ID_DESIGN) >= 0.5,
        phases: if p.get(P::ID_PHASES) >= 0.5 {
            Phases::Schroeder
        } else {
            Phases::Zero
        },
    }
}

/// A failsafe action parameter (`FS_GCS_ACT`, `FS_CLK_ACT`): 0 report, 1 hold, 2 disarm.
fn configured_action(code: u32) -> FailsafeAction {
    match code {
        0 => FailsafeAction::Report,
        1 => FailsafeAction::Hold,
        _ => FailsafeAction::Disarm,
    }
}

/// How fast a commanded reference may ask the ball to go, from the parameters `p`.
fn speed_bound(p: &Params) -> SpeedBound {
    SpeedBound {
        speed_max: p.get(P::MPC_SPEED_MAX),
        speed_fraction: p.get(P::MPC_REF_SPEED),
        acceleration_max: p.get(P::MPC_REF_ACC),
        leg_acceleration: p.get(P::MIS_ACC),
    }
}
