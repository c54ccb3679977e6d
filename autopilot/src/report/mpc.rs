//! The report's `mpc` entry: how often TRACK's MPC solved, how, and the ticks that solved.

use serde::Serialize;

use crate::runtime::RunSummary;

/// What the timing figures measure.
const TIMING: &str = "wall time of the control ticks that ran an MPC solve (one or two planes)";

/// MPC statistics of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MpcReport {
    /// Solves.
    pub solves: u64,
    /// Failed solves (LQR alone until the next one).
    pub failures: u64,
    /// Solves that needed the constrained QP.
    pub constrained: u64,
    /// Of those, the ones clarabel solved.
    pub clarabel: u64,
    /// Median duration of a tick that solved, us.
    pub solve_us_p50: f64,
    /// 99th percentile of the same, us.
    pub solve_us_p99: f64,
    /// What the durations measure.
    pub timing: String,
}

impl MpcReport {
    /// The MPC statistics of a run, if the MPC solved at all.
    pub fn of(summary: &RunSummary) -> Option<Self> {
        let counts = summary.mpc_counts;
        (counts.solves > 0).then(|| Self {
            solves: counts.solves,
            failures: counts.failures,
            constrained: counts.constrained,
            clarabel: counts.clarabel,
            solve_us_p50: summary.mpc_ticks.quantile(0.5),
            solve_us_p99: summary.mpc_ticks.quantile(0.99),
            timing: TIMING.to_string(),
        })
    }
}
