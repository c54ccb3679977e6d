//! What an IDENTIFY run records, per excited plane: the excitation `d`, the measured states,
//! the commands sent and the inner loop's state, with the loop's gains as they ran. It is the
//! input of identification, online and offline.

use serde::{Deserialize, Serialize};

use super::multisine::Multisine;
use crate::controllers::{DoubleLoopGains, InnerLoop};

/// The inner loop as it ran.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum InnerRecord {
    /// The paper's PID.
    Pid {
        /// K_P.
        kp: f64,
        /// K_I.
        ki: f64,
        /// K_D.
        kd: f64,
    },
    /// A P gain.
    P {
        /// k_p.
        kp: f64,
    },
}

/// The loop the data came from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopRecord {
    /// Outer gains `K = [k_y, k_th, k_y', k_th']`.
    pub k: [f64; 4],
    /// The inner loop.
    pub inner: InnerRecord,
    /// Command limit, steps/s.
    pub u_max: f64,
}

impl LoopRecord {
    /// The record of a double loop running `gains` with its commands limited to `u_max`.
    pub fn of_loop(gains: &DoubleLoopGains, u_max: f64) -> Self {
        Self {
            k: gains.k,
            inner: match gains.inner {
                InnerLoop::Pid(pid) => InnerRecord::Pid {
                    kp: pid.kp,
                    ki: pid.ki,
                    kd: pid.kd,
                },
                InnerLoop::P(kp) => InnerRecord::P { kp },
            },
            u_max,
        }
    }
}

/// The excitation as it ran.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MultisineRecord {
    /// Scale.
    pub alpha: f64,
    /// Amplitudes, m/s.
    pub amplitudes: [f64; 5],
    /// Frequencies, Hz.
    pub frequencies: [f64; 5],
    /// Phases, rad.
    pub phases: [f64; 5],
}

impl From<Multisine> for MultisineRecord {
    fn from(m: Multisine) -> Self {
        Self {
            alpha: m.alpha,
            amplitudes: m.amplitudes,
            frequencies: m.frequencies,
            phases: m.phases,
        }
    }
}

impl MultisineRecord {
    /// The DFT bins of its lines for a record of `period` seconds.
    pub fn bins(&self, period: f64) -> [usize; 5] {
        self.frequencies.map(|f| (f * period).round() as usize)
    }
}

/// One plane's recording. Sample `k` holds, for control tick `k`: the excitation, the
/// conditioned state `[pos, tilt, pos', tilt']`, the command sent, and the inner loop's error
/// and integral after the tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct PlaneRecord {
    /// "x" or "y".
    pub plane: String,
    /// The loop.
    pub controller: Option<LoopRecord>,
    /// The excitation.
    pub multisine: Option<MultisineRecord>,
    /// `d`, m/s.
    pub d: Vec<f64>,
    /// States.
    pub x: Vec<[f64; 4]>,
    /// Commands sent, steps/s.
    pub u: Vec<f64>,
    /// Speed error with `d`, m/s.
    pub error: Vec<f64>,
    /// The PID's integral of the error, m.
    pub integral: Vec<f64>,
}

impl PlaneRecord {
    /// Samples recorded.
    pub fn len(&self) -> usize {
        self.d.len()
    }

    /// Whether empty.
    pub fn is_empty(&self) -> bool {
        self.d.is_empty()
    }
}

/// An IDENTIFY run's data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Experiment {
    /// Format version.
    pub version: u32,
    /// Sample period, s.
    pub ts: f64,
    /// Ball radius the conditioning used, m (the speed measurement model needs it).
    pub ball_radius: f64,
    /// One period of the excitation, s.
    pub period: f64,
    /// Excited planes.
    pub planes: Vec<PlaneRecord>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controllers::PidGains;

    #[test]
    fn a_pid_double_loop_is_recorded_with_its_gains_and_limit() {
        let gains = DoubleLoopGains {
            k: [0.0, 2.0, 1.1, 0.05],
            inner: InnerLoop::Pid(PidGains {
                kp: 4000.0,
                ki: 40000.0,
                kd: 1.0,
                integral_limit: 8000.0,
            }),
        };
        let record = LoopRecord::of_loop(&gains, 8000.0);
        assert_eq!(record.k, gains.k);
        assert_eq!(
            record.inner,
            InnerRecord::Pid {
                kp: 4000.0,
                ki: 40000.0,
                kd: 1.0
            }
        );
        assert_eq!(record.u_max, 8000.0);
    }

    #[test]
    fn a_p_inner_loop_is_recorded_as_p() {
        let gains = DoubleLoopGains {
            k: [0.0; 4],
            inner: InnerLoop::P(3000.0),
        };
        assert_eq!(
            LoopRecord::of_loop(&gains, 500.0).inner,
            InnerRecord::P { kp: 3000.0 }
        );
    }
}
