//! The fit of `p1..p8` over the estimation period, from the initial estimate: on the excited
//! lines weighted by the noise beside them ([`super::frequency_fit`], the default), or on the
//! simulation error of the closed loop with the initial state and offset ([`Problem`]); then
//! `p`'s standard deviations from its covariance at the lines.

use super::check::Plan;
use super::experiment::PlaneRecord;
use super::frequency_fit;
use super::lines::{self, LineData};
use super::lm;
use super::simulation_error::Problem;
use super::spectrum::{BinDft, PeriodSpectrum};
use super::{IdentifyError, IdentifySettings, Method};

/// The first period's spectrum at the bins the fits read: the excited lines (where the initial
/// estimate reads `u(k-1)` too) and the lines fit's noise bins beside them.
pub(super) fn excited_spectrum(
    plan: &Plan,
    record: &PlaneRecord,
    bins: &[usize; 5],
) -> PeriodSpectrum {
    let n = plan.period_samples;
    let lines_below: Vec<usize> = bins.iter().copied().filter(|&b| b <= n / 2).collect();
    let mut read = lines::bins_read(bins, n);
    read.extend(&lines_below);
    read.sort_unstable();
    read.dedup();
    PeriodSpectrum::with_u_at(
        &BinDft::at(n, &read),
        &BinDft::at(n, &lines_below),
        record,
        0,
    )
}

/// What the fit of `p` gave.
pub(super) struct Fitted<'a> {
    /// `p1..p8`.
    pub p: [f64; 8],
    /// The initial state and offset, when the fit estimated them with `p` (the simulation fit).
    pub state: Option<([f64; 3], f64)>,
    /// LM iterations.
    pub iterations: usize,
    /// Whether LM converged.
    pub converged: bool,
    /// The standard deviations of `p`, when its covariance could be formed.
    pub p_sigma: Option<[f64; 8]>,
    /// The simulation-error problem, when the fit built it.
    pub problem: Option<Problem<'a>>,
}

/// Fits `p` by `settings.method` from `p_initial`, the initial state `x0` and the offset
/// `offset0` (the simulation fit's start).
///
/// # Errors
/// [`IdentifyError::Diverged`] when the fit goes nowhere finite.
pub(super) fn fit<'a>(
    plan: &Plan,
    record: &'a PlaneRecord,
    settings: &IdentifySettings,
    line_data: Option<&LineData>,
    p_initial: [f64; 8],
    (x0, offset0): ([f64; 3], f64),
) -> Result<Fitted<'a>, IdentifyError> {
    let context = frequency_fit::LoopContext {
        controller: &plan.controller,
        ts: plan.ts,
        radius: plan.radius,
    };
    let diverged = |why: &str| IdentifyError::Diverged(why.into());
    let (fitted, problem) = match settings.method {
        Method::Simulation => {
            let mut problem = plan.problem(record, settings);
            let n_res = problem.residual_count();
            let mut start = p_initial.to_vec();
            start.extend_from_slice(&x0);
            start.push(offset0);
            let outcome =
                lm::levenberg_marquardt(&start, n_res, settings.max_iterations, |v, out| {
                    let p: [f64; 8] = v[..8].try_into().expect("8 parameters");
                    let x0: [f64; 3] = v[8..11].try_into().expect("3 initial states");
                    problem.residuals(&p, &x0, v[11], out)
                });
            if !outcome.cost.is_finite() || outcome.x.iter().any(|v| !v.is_finite()) {
                return Err(diverged("the simulation error is not finite"));
            }
            let state: [f64; 3] = outcome.x[8..11].try_into().expect("3 initial states");
            let fitted = (
                outcome.x[..8].try_into().expect("8 parameters"),
                Some((state, outcome.x[11])),
                outcome.iterations,
                outcome.converged,
            );
            (fitted, Some(problem))
        }
        Method::Lines => {
            let data =
                line_data.ok_or_else(|| diverged("no noise estimate at the excited lines"))?;
            let outcome = frequency_fit::fit(
                &context,
                data,
                &frequency_fit::Weighting::Noise,
                &p_initial,
                settings.max_iterations,
            )
            .ok_or_else(|| diverged("the noise at the excited lines is singular"))?;
            if !outcome.cost.is_finite() || outcome.x.iter().any(|v| !v.is_finite()) {
                return Err(diverged("the error at the excited lines is not finite"));
            }
            let fitted = (
                outcome.x[..].try_into().expect("8 parameters"),
                None,
                outcome.iterations,
                outcome.converged,
            );
            (fitted, None)
        }
    };
    let (p, state, iterations, converged) = fitted;
    let weighting = match &problem {
        Some(problem) => frequency_fit::Weighting::Channels(problem.scale),
        None => frequency_fit::Weighting::Noise,
    };
    let covariance =
        line_data.and_then(|data| frequency_fit::covariance(&context, data, &weighting, &p));
    Ok(Fitted {
        p,
        state,
        iterations,
        converged,
        p_sigma: covariance.map(|cov| frequency_fit::standard_deviations(&cov)),
        problem,
    })
}
