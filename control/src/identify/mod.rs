//! Indirect closed-loop grey-box identification (the paper's section III-C, made concrete in
//! `docs/identification.md`): fit `p1..p8` of the paper's model so that the closed loop as it
//! ran, driven by the recorded excitation `d` alone, reproduces the measured states. `d` is
//! uncorrelated with the sensor noise that the feedback carries into the plant's input, so the
//! estimate is unbiased where a direct fit from `(u, x)` is not.
//!
//! Steps: the first period's DFT ([`spectrum`]), an initial estimate on the excited lines
//! ([`initial`]), then `p` by one of two fits over the first excitation period: Levenberg-
//! Marquardt ([`lm`]) on the excited lines weighted by the noise beside them ([`lines`],
//! [`frequency_fit`]; the default), or on the simulation error of the ZOH-discretised closed
//! loop with the initial state estimated ([`closed_loop`]); `p`'s covariance; the initial state
//! and offset with `p` held (one least-squares solve); the paper's fit per channel on the second
//! period, a frequency-domain check at the excited lines, and the quality gate.

mod bounded;
mod check;
pub mod closed_loop;
pub mod direct;
pub mod experiment;
mod fit;
pub mod frequency_fit;
pub mod frequency_response;
mod gate;
pub mod initial;
pub mod lines;
pub mod lm;
pub mod multisine;
mod simulation_error;
pub mod spectrum;
mod validate;

use std::time::Instant;

use serde::Serialize;

use crate::design::LqrWeights;
use bounded::bounded_svd;
use check::Plan;
use experiment::{Experiment, PlaneRecord};
use validate::Validation;
pub use validate::validation_outputs;

/// Fit per channel, percent (the paper's `100 (1 - |y - yhat| / |y - mean y|)`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fits {
    /// Tilt.
    pub tilt: f64,
    /// Ball speed.
    pub pos_rate: f64,
    /// Tilt rate.
    pub tilt_rate: f64,
}

impl Fits {
    fn min(&self) -> f64 {
        self.tilt.min(self.pos_rate).min(self.tilt_rate)
    }
}

/// Measured and modelled response at one excited line: `|X / D|` per channel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LineCheck {
    /// Frequency, Hz.
    pub hz: f64,
    /// Measured magnitudes (tilt, pos', tilt') per unit of `d`.
    pub measured: [f64; 3],
    /// The model's.
    pub model: [f64; 3],
}

/// One plane's identification.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identification {
    /// "x" or "y".
    pub plane: String,
    /// `p1..p8`.
    pub p: [f64; 8],
    /// The standard deviation of each of `p1..p8`, predicted from the data: the estimate's
    /// covariance at the excited lines, with the noise there estimated from the bins beside
    /// them ([`lines`], [`frequency_fit::covariance`]). `None` when it cannot be formed.
    pub p_sigma: Option<[f64; 8]>,
    /// How `p` was fitted: "lines" (on the excited lines, weighted by the noise) or
    /// "simulation" (the simulation error over the estimation period).
    pub method: String,
    /// Where LM started.
    pub p_initial: [f64; 8],
    /// The estimated offset of the tilt measurement, rad.
    pub tilt_offset: f64,
    /// The estimated plant state `[tilt, pos', tilt']` at the record's second sample.
    pub initial_state: [f64; 3],
    /// Validation fits.
    pub fit_percent: Fits,
    /// SITL: the true linearization's fit on the same data (the noise ceiling).
    pub fit_truth_percent: Option<Fits>,
    /// Passed the quality gate.
    pub accepted: bool,
    /// Why (or why not).
    pub reason: String,
    /// LM iterations.
    pub iterations: usize,
    /// Wall time, s.
    pub seconds: f64,
    /// Wall time to `p` and `p_sigma` (the initial estimate, the fit and its covariance), s;
    /// `seconds` adds, for the lines fit, the initial state and offset, and for both the
    /// validation and the LQR design.
    pub fit_seconds: f64,
    /// Samples used (estimation plus validation).
    pub samples: usize,
    /// The excited lines, measured against the model (validation period).
    pub lines: Vec<LineCheck>,
    /// The designed LQR's largest closed-loop eigenvalue magnitude, when designed.
    pub lqr_max_abs_eig: Option<f64>,
}

/// Why no model came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// Not enough samples.
    #[error("too little data: {have} samples, need {need} (two excitation periods of {period} s)")]
    TooLittleData {
        /// Samples recorded.
        have: usize,
        /// Samples needed.
        need: usize,
        /// Period, s.
        period: f64,
    },
    /// `d` is (nearly) zero over a segment, or the record says nothing of the excitation.
    #[error("the {0} segment has no excitation")]
    NoExcitation(&'static str),
    /// The record lacks the loop's description.
    #[error("the record does not say which loop ran")]
    NoController,
    /// The initial estimate failed.
    #[error("the initial estimate failed (the excited lines do not determine the model)")]
    InitialEstimate,
    /// The fit went nowhere usable.
    #[error("the fit diverged: {0}")]
    Diverged(String),
}

/// How `p1..p8` are fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The simulation error of the closed loop over the estimation period, the initial state
    /// and the tilt offset estimated with `p` (Levenberg-Marquardt on every sample).
    Simulation,
    /// The excited lines of the estimation period, weighted by the inverse of the noise's
    /// covariance at each ([`frequency_fit`]); the initial state and offset are then fitted
    /// with `p` held, for the validation's simulation.
    Lines,
}

impl Method {
    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Simulation => "simulation",
            Method::Lines => "lines",
        }
    }
}

/// Settings of an identification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifySettings {
    /// How `p` is fitted.
    pub method: Method,
    /// Accept only when every validation fit reaches this, percent.
    pub fit_min: f64,
    /// LM iteration limit.
    pub max_iterations: usize,
    /// Residuals of the first seconds are left out (the loop's start transient), s.
    pub skip_seconds: f64,
    /// The weights of the LQR the acceptance gate designs on the identified model.
    pub lqr: LqrWeights,
}

impl Default for IdentifySettings {
    fn default() -> Self {
        Self {
            method: Method::Lines,
            fit_min: 40.0,
            max_iterations: 100,
            skip_seconds: 1.0,
            lqr: LqrWeights::default(),
        }
    }
}

/// Identifies one plane of an experiment. `truth`, in SITL, gives `fit_truth_percent`;
/// `initial` overrides the initial estimate (to test convergence from a poor start).
///
/// The steps: the record's check ([`check`]), the initial estimate on the excited lines
/// ([`initial`]), the fit of `p` and its covariance ([`fit`]), the initial state and offset
/// with `p` held ([`simulation_error`]), the validation ([`validate`]) and the gate ([`gate`]).
///
/// # Errors
/// [`IdentifyError`] for too little data, no excitation, or a fit that went nowhere: a refusal,
/// never a model.
pub fn identify_plane(
    experiment: &Experiment,
    record: &PlaneRecord,
    settings: &IdentifySettings,
    truth: Option<[f64; 8]>,
    initial: Option<[f64; 8]>,
) -> Result<Identification, IdentifyError> {
    let started = Instant::now();
    let plan = Plan::check(experiment, record)?;
    let bins = plan.multisine.bins(experiment.period);
    let spectrum = fit::excited_spectrum(&plan, record, &bins);
    let p_initial = match initial {
        Some(p) => p,
        None => initial::estimate_from_spectrum(&spectrum, &bins, plan.ts)
            .ok_or(IdentifyError::InitialEstimate)?,
    };
    let tilts = plan.estimation_states(record);
    let offset0 = tilts.iter().map(|x| x[1]).sum::<f64>() / tilts.len() as f64;
    let first = record.x[plan.estimation.start];
    let x0 = [first[1] - offset0, first[2], first[3]];
    let line_data = lines::LineData::from_spectrum(&spectrum, &bins);
    let fitted = fit::fit(
        &plan,
        record,
        settings,
        line_data.as_ref(),
        p_initial,
        (x0, offset0),
    )?;
    let fit_seconds = started.elapsed().as_secs_f64();
    let p = fitted.p;
    let mut problem = fitted
        .problem
        .unwrap_or_else(|| plan.problem(record, settings));
    let validation = Validation {
        plan: &plan,
        record,
    };
    let (x0, offset, simulated) = match fitted.state {
        Some((x0, offset)) => (x0, offset, validation.simulate(&p, &x0, offset).0),
        None => {
            let (held, simulated) = validation
                .held_and_simulated(&mut problem, &p, [x0[0], x0[1], x0[2], offset0])
                .ok_or_else(|| {
                    IdentifyError::Diverged("the simulation error is not finite".into())
                })?;
            ([held[0], held[1], held[2]], held[3], simulated)
        }
    };
    let fit_percent = validate::fits(validation.measured(), &simulated);
    if !(fit_percent.min().is_finite() && fit_percent.min() > -100.0) {
        return Err(IdentifyError::Diverged(format!(
            "validation fits {fit_percent:?}"
        )));
    }
    let fit_truth_percent = truth.map(|tp| {
        // The truth's own best initial state and offset on the same data (the model's where
        // there is none).
        let sim =
            match validation.held_and_simulated(&mut problem, &tp, [x0[0], x0[1], x0[2], offset]) {
                Some((_, sim)) => sim,
                None => validation.simulate(&tp, &x0, offset).0,
            };
        validate::fits(validation.measured(), &sim)
    });
    let lines = validate::line_checks(
        record,
        &simulated,
        plan.validation,
        &bins,
        &plan.multisine.frequencies,
    );
    let verdict = gate::gate(p, &fit_percent, fitted.converged, settings, plan.ts);
    Ok(Identification {
        plane: record.plane.clone(),
        p,
        p_sigma: fitted.p_sigma,
        method: settings.method.name().to_string(),
        p_initial,
        tilt_offset: offset,
        initial_state: x0,
        fit_percent,
        fit_truth_percent,
        accepted: verdict.accepted,
        reason: verdict.reason,
        iterations: fitted.iterations,
        seconds: started.elapsed().as_secs_f64(),
        fit_seconds,
        samples: plan.need,
        lines,
        lqr_max_abs_eig: verdict.lqr_max_abs_eig,
    })
}

/// Identifies every plane of an experiment.
pub fn identify(
    experiment: &Experiment,
    settings: &IdentifySettings,
    truth: Option<[f64; 8]>,
) -> Vec<Result<Identification, IdentifyError>> {
    experiment
        .planes
        .iter()
        .map(|record| identify_plane(experiment, record, settings, truth, None))
        .collect()
}

#[cfg(test)]
mod tests;
