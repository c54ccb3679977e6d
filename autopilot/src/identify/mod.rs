//! Indirect closed-loop grey-box identification (the paper's section III-C, made concrete in
//! DESIGN.md section 6 step 4): fit `p1..p8` of the paper's model so that the closed loop as it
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

pub mod closed_loop;
pub mod direct;
pub mod excitation;
pub mod experiment;
pub mod frequency_fit;
pub mod frequency_response;
pub mod initial;
pub mod lines;
pub mod lm;
pub mod multisine;
pub mod plots;
pub mod spectrum;
pub mod summary;
pub mod validation;

use std::time::Instant;

/// The most sweeps an SVD or eigen-decomposition of identification takes before it gives up
/// (nalgebra's own default is no limit; its tolerances are kept: 5 eps for an SVD, eps for an
/// eigen-decomposition).
const SVD_SWEEPS: usize = 1000;

/// The SVD of `a` within [`SVD_SWEEPS`], `None` when `a` is not finite (nalgebra's unbounded
/// SVD never returns on such data: a record whose huge values overflow) or it did not settle.
fn bounded_svd(
    a: nalgebra::DMatrix<f64>,
) -> Option<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    a.try_svd(true, true, 5.0 * f64::EPSILON, SVD_SWEEPS)
}

use serde::Serialize;

use crate::design::{ModelSource, design_lqr};
use crate::model::PlanarModel;
use crate::params::Params;
use closed_loop::{Outputs, Segment, measured, simulate};
use experiment::{Experiment, PlaneRecord};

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
}

impl IdentifySettings {
    /// The settings the parameters ask for (`ID_METHOD`, `ID_FIT_MIN`).
    pub fn from_params(params: &Params) -> Self {
        Self {
            method: if params.get(crate::P::ID_METHOD) >= 0.5 {
                Method::Lines
            } else {
                Method::Simulation
            },
            fit_min: params.get(crate::P::ID_FIT_MIN),
            ..Self::default()
        }
    }
}

impl Default for IdentifySettings {
    fn default() -> Self {
        Self {
            method: Method::Lines,
            fit_min: 40.0,
            max_iterations: 100,
            skip_seconds: 1.0,
        }
    }
}

/// The fit `100 (1 - |m - s| / |m - mean m|)` of each output, `measured` the record's states
/// (tilt, pos', tilt' the outputs) and `simulated` the model's outputs over the same samples.
fn fits(measured: &[[f64; 4]], simulated: &[Outputs]) -> Fits {
    let n = measured.len() as f64;
    let mut mean = [0.0; 3];
    for m in measured {
        for c in 0..3 {
            mean[c] += m[c + 1];
        }
    }
    let mean = mean.map(|sum| sum / n);
    let (mut err, mut var) = ([0.0; 3], [0.0; 3]);
    for (m, s) in measured.iter().zip(simulated) {
        for c in 0..3 {
            err[c] += (m[c + 1] - s[c]).powi(2);
            var[c] += (m[c + 1] - mean[c]).powi(2);
        }
    }
    let fit = |c: usize| 100.0 * (1.0 - (err[c] / var[c].max(1e-300)).sqrt());
    Fits {
        tilt: fit(0),
        pos_rate: fit(1),
        tilt_rate: fit(2),
    }
}

struct Problem<'a> {
    record: &'a PlaneRecord,
    controller: experiment::LoopRecord,
    ts: f64,
    radius: f64,
    estimation: Segment,
    skip: usize,
    /// The record's states over the estimation segment (the outputs: tilt, pos', tilt').
    measured: &'a [[f64; 4]],
    scale: [f64; 3],
    scratch: Vec<Outputs>,
}

impl Problem<'_> {
    fn residual_count(&self) -> usize {
        3 * (self.estimation.len - self.skip)
    }

    /// Residuals for `p1..p8`, the initial state and the tilt offset.
    fn residuals(&mut self, p: &[f64; 8], x0: &[f64; 3], offset: f64, out: &mut [f64]) -> bool {
        let model = PlanarModel::new(*p);
        if !model.is_usable() {
            return false;
        }
        simulate(
            p,
            x0,
            offset,
            self.record,
            &self.controller,
            self.ts,
            self.radius,
            self.estimation,
            &mut self.scratch,
        );
        for (i, (m, s)) in self.measured[self.skip..]
            .iter()
            .zip(&self.scratch[self.skip..])
            .enumerate()
        {
            for c in 0..3 {
                out[3 * i + c] = (s[c] - m[c + 1]) / self.scale[c];
            }
        }
        out.iter().all(|v| v.is_finite())
    }

    /// The initial state and tilt offset `[x0, offset]` that best fit the estimation segment
    /// with `p` held, from `guess`, and whether the command limit clipped. The simulation is
    /// affine in them while the limit clips nothing, so one Gauss-Newton step from `guess` (its
    /// Jacobian from four more simulations, all five in one pass, the normal equations summed
    /// as they run) is the least-squares answer, if the limit clips nothing at the answer
    /// either: the caller checks that (by the validation's simulation) and else fits by
    /// [`Problem::held_fit`]. `None` when the simulation is not finite.
    fn held_step(&mut self, p: &[f64; 8], guess: [f64; 4]) -> Option<([f64; 4], bool)> {
        if !PlanarModel::new(*p).is_usable() {
            return None;
        }
        let h: [f64; 4] = std::array::from_fn(|j| 1e-5 * guess[j].abs().max(1e-3));
        let starts: [([f64; 3], f64); 5] = std::array::from_fn(|t| {
            let mut v = guess;
            if t > 0 {
                v[t - 1] += h[t - 1];
            }
            ([v[0], v[1], v[2]], v[3])
        });
        // Sums of the upper triangle of J^T J and of -J^T r, and each channel's weight of the
        // outputs' differences (no division in the loop).
        let mut normal = [[0.0; 4]; 4];
        let mut rhs = [0.0; 4];
        let (skip, measured) = (self.skip, self.measured);
        let inv_scale = self.scale.map(|s| 1.0 / s);
        let weight: [[f64; 4]; 3] = std::array::from_fn(|c| h.map(|h| inv_scale[c] / h));
        let clipped = closed_loop::simulate_each(
            p,
            &starts,
            self.record,
            &self.controller,
            self.ts,
            self.radius,
            self.estimation,
            |i, outputs| {
                if i < skip {
                    return;
                }
                let m = measured[i];
                for c in 0..3 {
                    let base = (outputs[0][c] - m[c + 1]) * inv_scale[c];
                    let column: [f64; 4] =
                        std::array::from_fn(|j| (outputs[j + 1][c] - outputs[0][c]) * weight[c][j]);
                    for j in 0..4 {
                        for l in j..4 {
                            normal[j][l] += column[j] * column[l];
                        }
                        rhs[j] -= column[j] * base;
                    }
                }
            },
        )
        .is_some();
        let normal = nalgebra::Matrix4::from_fn(|j, l| normal[j.min(l)][j.max(l)]);
        let rhs = nalgebra::Vector4::from(rhs);
        if !normal.iter().chain(rhs.iter()).all(|v| v.is_finite()) {
            return None;
        }
        Some(match minimum_norm_step(&normal, &rhs) {
            Some(step) => (std::array::from_fn(|j| guess[j] + step[j]), clipped),
            None => (guess, true),
        })
    }

    /// [`Problem::held_step`], checked by the estimation segment's own simulation: the answer
    /// when the limit clipped nothing there nor at the answer, else [`Problem::held_fit`]
    /// (the tests' way to the held state, without a validation period).
    #[cfg(test)]
    fn held_state(&mut self, p: &[f64; 8], guess: [f64; 4]) -> Option<[f64; 4]> {
        let (answer, clipped) = self.held_step(p, guess)?;
        let clipped_at_answer = closed_loop::simulate_each(
            p,
            &[([answer[0], answer[1], answer[2]], answer[3])],
            self.record,
            &self.controller,
            self.ts,
            self.radius,
            self.estimation,
            |_, _| {},
        )
        .is_some();
        if clipped || clipped_at_answer {
            self.held_fit(p, guess)
        } else {
            Some(answer)
        }
    }

    /// The initial state and offset with `p` held by Levenberg-Marquardt from `guess` (where
    /// the command limit clipped: the simulation is not affine in them then).
    fn held_fit(&mut self, p: &[f64; 8], guess: [f64; 4]) -> Option<[f64; 4]> {
        let n_res = self.residual_count();
        let fit = lm::levenberg_marquardt(&guess, n_res, 10, |v, out| {
            self.residuals(p, &[v[0], v[1], v[2]], v[3], out)
        });
        fit.cost
            .is_finite()
            .then(|| [fit.x[0], fit.x[1], fit.x[2], fit.x[3]])
    }
}

/// The least-squares step of the normal equations `normal step = rhs` that leaves alone the
/// directions the data do not determine (the minimum-norm solution after Jacobi scaling): a
/// fast mode's share of the initial state has died out within the skipped first second, so its
/// eigenvalue is 1e-13 of the largest (3e-9 after the scaling; kept from 1e-6 up). `None` when `normal` is not finite or is zero.
fn minimum_norm_step(
    normal: &nalgebra::Matrix4<f64>,
    rhs: &nalgebra::Vector4<f64>,
) -> Option<nalgebra::Vector4<f64>> {
    let d = normal
        .diagonal()
        .map(|v| if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 });
    let scaled = nalgebra::Matrix4::from_fn(|i, j| d[i] * normal[(i, j)] * d[j]);
    if !scaled.iter().all(|v| v.is_finite()) {
        return None;
    }
    let eigen = scaled.try_symmetric_eigen(f64::EPSILON, SVD_SWEEPS)?;
    let largest = eigen.eigenvalues.max();
    if largest <= 0.0 {
        return None;
    }
    let b = rhs.component_mul(&d);
    let mut step = nalgebra::Vector4::zeros();
    for (i, &value) in eigen.eigenvalues.iter().enumerate() {
        if value > 1e-6 * largest {
            let v = eigen.eigenvectors.column(i);
            step += v * (v.dot(&b) / value);
        }
    }
    Some(step.component_mul(&d))
}

fn std_dev(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    (values.map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// Identifies one plane of an experiment. `truth`, in SITL, gives `fit_truth_percent`;
/// `initial` overrides the initial estimate (to test convergence from a poor start).
///
/// # Errors
/// [`IdentifyError`] for too little data, no excitation, or a fit that went nowhere: a refusal,
/// never a model.
pub fn identify_plane(
    experiment: &Experiment,
    record: &PlaneRecord,
    params: &Params,
    settings: &IdentifySettings,
    truth: Option<[f64; 8]>,
    initial: Option<[f64; 8]>,
) -> Result<Identification, IdentifyError> {
    let started = Instant::now();
    let ts = experiment.ts;
    let period_samples = (experiment.period / ts).round() as usize;
    let need = 2 * period_samples;
    if record.len() < need || period_samples < 100 {
        return Err(IdentifyError::TooLittleData {
            have: record.len(),
            need,
            period: experiment.period,
        });
    }
    let controller = record.controller.ok_or(IdentifyError::NoController)?;
    let multisine = record
        .multisine
        .ok_or(IdentifyError::NoExcitation("recorded"))?;
    // The first sample gives the controller's state before the segment.
    let estimation = Segment {
        start: 1,
        len: period_samples - 1,
    };
    let validation = Segment {
        start: period_samples,
        len: period_samples,
    };
    for (name, seg) in [("estimation", estimation), ("validation", validation)] {
        let rms = std_dev(record.d[seg.start..seg.start + seg.len].iter().copied());
        if rms < 1e-6 {
            return Err(IdentifyError::NoExcitation(name));
        }
    }
    let bins = multisine.bins(experiment.period);
    // The lines the initial estimate reads (u(k-1) there only), and the bins the outputs are
    // read at: those and the lines fit's noise bins beside them.
    let lines_below: Vec<usize> = bins
        .iter()
        .copied()
        .filter(|&b| b <= period_samples / 2)
        .collect();
    let read = {
        let mut read = lines::bins_read(&bins, period_samples);
        read.extend(&lines_below);
        read.sort_unstable();
        read.dedup();
        read
    };
    let spectrum = spectrum::PeriodSpectrum::with_u_at(
        &spectrum::BinDft::at(period_samples, &read),
        &spectrum::BinDft::at(period_samples, &lines_below),
        record,
        0,
    );
    let p_initial = match initial {
        Some(p) => p,
        None => initial::estimate_from_spectrum(&spectrum, &bins, ts)
            .ok_or(IdentifyError::InitialEstimate)?,
    };
    // The simulation-error problem: the simulation fit's, and after the estimate the fit of the
    // initial state and offset with p held (the lines fit does not need it to reach p).
    let new_problem = || {
        let measured = &record.x[estimation.start..estimation.start + estimation.len];
        let scale = [1, 2, 3].map(|c| std_dev(measured.iter().map(|m| m[c])).max(1e-9));
        Problem {
            record,
            controller,
            ts,
            radius: experiment.ball_radius,
            estimation,
            skip: ((settings.skip_seconds / ts) as usize).min(period_samples / 2),
            measured,
            scale,
            scratch: vec![[0.0; 3]; period_samples],
        }
    };
    let tilts = &record.x[estimation.start..estimation.start + estimation.len];
    let offset0 = tilts.iter().map(|x| x[1]).sum::<f64>() / tilts.len() as f64;
    let first = record.x[estimation.start];
    let x0 = [first[1] - offset0, first[2], first[3]];
    let context = frequency_fit::LoopContext {
        controller: &controller,
        ts,
        radius: experiment.ball_radius,
    };
    let line_data = lines::LineData::from_spectrum(&spectrum, &bins);
    // The simulation fit estimates the initial state and offset with p; the lines fit leaves
    // them to a fit with p held, after p's covariance.
    let mut simulation_problem = None;
    let (p, state, iterations, converged) = match settings.method {
        Method::Simulation => {
            let problem = simulation_problem.insert(new_problem());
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
                return Err(IdentifyError::Diverged(
                    "the simulation error is not finite".into(),
                ));
            }
            let state: [f64; 3] = outcome.x[8..11].try_into().expect("3 initial states");
            (
                outcome.x[..8].try_into().expect("8 parameters"),
                Some((state, outcome.x[11])),
                outcome.iterations,
                outcome.converged,
            )
        }
        Method::Lines => {
            let diverged = |why: &str| IdentifyError::Diverged(why.into());
            let data = line_data
                .as_ref()
                .ok_or_else(|| diverged("no noise estimate at the excited lines"))?;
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
            (
                outcome.x[..].try_into().expect("8 parameters"),
                None,
                outcome.iterations,
                outcome.converged,
            )
        }
    };
    let weighting = match &simulation_problem {
        Some(problem) => frequency_fit::Weighting::Channels(problem.scale),
        None => frequency_fit::Weighting::Noise,
    };
    let covariance = line_data
        .as_ref()
        .and_then(|data| frequency_fit::covariance(&context, data, &weighting, &p));
    let p_sigma = covariance.map(|cov| frequency_fit::standard_deviations(&cov));
    let fit_seconds = started.elapsed().as_secs_f64();
    let mut problem = simulation_problem.unwrap_or_else(new_problem);
    // Validation: a pure simulation of both periods from the estimated initial state, its
    // outputs kept over the validation period.
    let whole = Segment {
        start: 1,
        len: need - 1,
    };
    let v = validation.start - whole.start;
    // The validation period's outputs, the first sample (of both periods) at which the command
    // limit clipped, and whether all outputs were finite.
    let simulate_all = |p: &[f64; 8], x0: &[f64; 3], offset: f64| {
        let mut out = vec![[0.0; 3]; validation.len];
        let mut finite = true;
        let clipped = closed_loop::simulate_each(
            p,
            &[(*x0, offset)],
            record,
            &controller,
            ts,
            experiment.ball_radius,
            whole,
            |i, [o]| {
                finite &= o.iter().all(|v| v.is_finite());
                if i >= v {
                    out[i - v] = o;
                }
            },
        );
        (out, clipped, finite)
    };
    // The initial state and offset with p held, and the validation's simulation from them,
    // which (from the estimation segment's first sample on) is the held step's check: the step
    // is the answer if the limit clipped nothing in the estimation segment (where the step
    // fits), at the guess or at the step, and the outputs are finite; a clip after it is the
    // validation's business. Else the damped fit.
    let held_and_simulated = |problem: &mut Problem<'_>, p: &[f64; 8], guess: [f64; 4]| {
        let (step, clipped) = problem.held_step(p, guess)?;
        let (simulated, first_clip, finite) =
            simulate_all(p, &[step[0], step[1], step[2]], step[3]);
        if !clipped && finite && first_clip.is_none_or(|i| i >= estimation.len) {
            return Some((step, simulated));
        }
        let held = problem.held_fit(p, guess)?;
        Some((
            held,
            simulate_all(p, &[held[0], held[1], held[2]], held[3]).0,
        ))
    };
    let (x0, offset, simulated) = match state {
        Some((x0, offset)) => (x0, offset, simulate_all(&p, &x0, offset).0),
        None => {
            let (held, simulated) =
                held_and_simulated(&mut problem, &p, [x0[0], x0[1], x0[2], offset0]).ok_or_else(
                    || IdentifyError::Diverged("the simulation error is not finite".into()),
                )?;
            ([held[0], held[1], held[2]], held[3], simulated)
        }
    };
    let measured_validation = &record.x[validation.start..validation.start + validation.len];
    let fit_percent = fits(measured_validation, &simulated);
    if !(fit_percent.min().is_finite() && fit_percent.min() > -100.0) {
        return Err(IdentifyError::Diverged(format!(
            "validation fits {fit_percent:?}"
        )));
    }
    let fit_truth_percent = truth.map(|tp| {
        // The truth's own best initial state and offset on the same data (the model's where
        // there is none).
        let sim = match held_and_simulated(&mut problem, &tp, [x0[0], x0[1], x0[2], offset]) {
            Some((_, sim)) => sim,
            None => simulate_all(&tp, &x0, offset).0,
        };
        fits(measured_validation, &sim)
    });
    let lines = line_checks(
        record,
        &simulated,
        validation,
        &bins,
        &multisine.frequencies,
    );

    let design = design_lqr(&PlanarModel::new(p), ModelSource::Identified, params, ts);
    let lqr_max_abs_eig = design.as_ref().ok().map(|d| d.max_abs_eig);
    let (accepted, reason) = if fit_percent.min() < settings.fit_min {
        (
            false,
            format!(
                "a validation fit is below {:.0} %: {:.1} / {:.1} / {:.1}",
                settings.fit_min, fit_percent.tilt, fit_percent.pos_rate, fit_percent.tilt_rate
            ),
        )
    } else {
        match &design {
            Err(e) => (false, format!("no LQR can be designed on it: {e}")),
            Ok(d) if !d.stabilises() => (
                false,
                format!(
                    "its LQR does not stabilise it (max |eig| {:.4})",
                    d.max_abs_eig
                ),
            ),
            Ok(_) if !converged => (false, "the fit did not converge".into()),
            Ok(_) => (
                true,
                "validation fits above the threshold and a stabilising LQR".into(),
            ),
        }
    };
    Ok(Identification {
        plane: record.plane.clone(),
        p,
        p_sigma,
        method: settings.method.name().to_string(),
        p_initial,
        tilt_offset: offset,
        initial_state: x0,
        fit_percent,
        fit_truth_percent,
        accepted,
        reason,
        iterations,
        seconds: started.elapsed().as_secs_f64(),
        fit_seconds,
        samples: need,
        lines,
        lqr_max_abs_eig,
    })
}

fn line_checks(
    record: &PlaneRecord,
    simulated_validation: &[Outputs],
    seg: Segment,
    bins: &[usize; 5],
    hz: &[f64; 5],
) -> Vec<LineCheck> {
    let n = seg.len;
    let dft = spectrum::BinDft::at(n, bins);
    let x = &record.x[seg.start..seg.start + n];
    let (d, tilt) = dft.pair(
        record.d[seg.start..seg.start + n].iter().copied(),
        x.iter().map(|s| s[1]),
    );
    let (speed, rate) = dft.pair(x.iter().map(|s| s[2]), x.iter().map(|s| s[3]));
    let sim = &simulated_validation[..n];
    let (sim_tilt, sim_speed) = dft.pair(sim.iter().map(|s| s[0]), sim.iter().map(|s| s[1]));
    let (sim_rate, _) = dft.pair(sim.iter().map(|s| s[2]), std::iter::repeat(0.0));
    // The values are in the order of `bins`.
    hz.iter()
        .enumerate()
        .map(|(i, &f)| LineCheck {
            hz: f,
            measured: [tilt[i], speed[i], rate[i]].map(|v| (v / d[i]).norm()),
            model: [sim_tilt[i], sim_speed[i], sim_rate[i]].map(|v| (v / d[i]).norm()),
        })
        .collect()
}

/// The validation period's measured and simulated outputs of an identification (for plots).
pub fn validation_outputs(
    experiment: &Experiment,
    record: &PlaneRecord,
    id: &Identification,
) -> Option<(Vec<Outputs>, Vec<Outputs>)> {
    let controller = record.controller?;
    let n = (experiment.period / experiment.ts).round() as usize;
    if record.len() < 2 * n {
        return None;
    }
    let whole = Segment {
        start: 1,
        len: 2 * n - 1,
    };
    let mut simulated = vec![[0.0; 3]; whole.len];
    simulate(
        &id.p,
        &id.initial_state,
        id.tilt_offset,
        record,
        &controller,
        experiment.ts,
        experiment.ball_radius,
        whole,
        &mut simulated,
    );
    let measured = measured(record, whole);
    let v = n - 1;
    Some((measured[v..].to_vec(), simulated[v..].to_vec()))
}

/// Writes the identification's figures into `dir`: `identification_{plane}_fit.{ext}` (the
/// first 20 s of the validation period), `identification_{plane}_parameters.{ext}` (each p's
/// predicted standard deviation) and `identification_{plane}_lines.{ext}`.
///
/// # Errors
/// [`plots::PlotError`].
pub fn write_plots(
    dir: &std::path::Path,
    ext: &str,
    experiment: &Experiment,
    record: &PlaneRecord,
    id: &Identification,
) -> Result<Vec<std::path::PathBuf>, plots::PlotError> {
    let mut written = Vec::new();
    if let Some((measured, simulated)) = validation_outputs(experiment, record, id) {
        let n = ((20.0 / experiment.ts) as usize).min(measured.len());
        let path = dir.join(format!("identification_{}_fit.{ext}", id.plane));
        let title = format!(
            "plane {}: measured vs model on validation data (fits {:.1} / {:.1} / {:.1} %)",
            id.plane, id.fit_percent.tilt, id.fit_percent.pos_rate, id.fit_percent.tilt_rate
        );
        plots::plot_fit(
            &path,
            &title,
            &measured[..n],
            &simulated[..n],
            experiment.ts,
        )?;
        written.push(path);
    }
    if let Some(sigma) = &id.p_sigma {
        let path = dir.join(format!("identification_{}_parameters.{ext}", id.plane));
        let worst = (0..8)
            .map(|i| 100.0 * sigma[i] / id.p[i].abs())
            .fold(0.0, f64::max);
        let title = format!(
            "plane {}: predicted standard deviation of p1..p8 (largest {worst:.2} %)",
            id.plane
        );
        plots::plot_parameters(&path, &title, &id.p, sigma)?;
        written.push(path);
    }
    let path = dir.join(format!("identification_{}_lines.{ext}", id.plane));
    plots::plot_lines(
        &path,
        &format!("plane {}: response to d at the excited lines", id.plane),
        &id.lines,
    )?;
    written.push(path);
    Ok(written)
}

/// Identifies every plane of an experiment.
pub fn identify(
    experiment: &Experiment,
    params: &Params,
    settings: &IdentifySettings,
    truth: Option<[f64; 8]>,
) -> Vec<Result<Identification, IdentifyError>> {
    experiment
        .planes
        .iter()
        .map(|record| identify_plane(experiment, record, params, settings, truth, None))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Core;
    use nalgebra::{Matrix4, Vector4};

    /// 15 s of the default plant's closed loop, driven by two sines, from a known initial
    /// state and tilt offset, its outputs recorded exactly; the controller's commands limited
    /// to `u_max`.
    fn recorded(truth: [f64; 4], u_max: f64) -> (PlaneRecord, [f64; 8], f64) {
        let params = Params::default();
        let ts = params.loop_period();
        let plant = hal::Plant::new(hal::PlantParams::default(), 0);
        let p = plant.linearize().paper_parameters();
        let radius = hal::PlantParams::default().ball.radius;
        let core = Core::new(params);
        let n = (15.0 / ts) as usize;
        let mut record = PlaneRecord {
            plane: "y".into(),
            controller: Some(experiment::LoopRecord::of_loop(
                &core.balance_gains(),
                u_max,
            )),
            d: (0..n)
                .map(|k| {
                    let t = k as f64 * ts;
                    0.01 * (2.0 * std::f64::consts::PI * 0.43 * t).sin()
                        + 0.005 * (2.0 * std::f64::consts::PI * 1.7 * t).sin()
                })
                .collect(),
            x: vec![[0.0; 4]; n],
            u: vec![0.0; n],
            error: vec![0.0; n],
            integral: vec![0.0; n],
            ..PlaneRecord::default()
        };
        let segment = Segment {
            start: 1,
            len: n - 1,
        };
        let mut out = vec![[0.0; 3]; n - 1];
        let controller = record.controller.unwrap();
        simulate(
            &p,
            &[truth[0], truth[1], truth[2]],
            truth[3],
            &record,
            &controller,
            ts,
            radius,
            segment,
            &mut out,
        );
        for (i, o) in out.iter().enumerate() {
            record.x[i + 1] = [0.0, o[0], o[1], o[2]];
        }
        (record, p, ts)
    }

    fn problem(record: &PlaneRecord, ts: f64) -> Problem<'_> {
        let estimation = Segment {
            start: 1,
            len: record.len() - 1,
        };
        let measured = &record.x[1..];
        let scale = [1, 2, 3].map(|c| std_dev(measured.iter().map(|m| m[c])).max(1e-9));
        Problem {
            record,
            controller: record.controller.unwrap(),
            ts,
            radius: hal::PlantParams::default().ball.radius,
            estimation,
            skip: (1.0 / ts) as usize,
            measured,
            scale,
            scratch: vec![[0.0; 3]; record.len()],
        }
    }

    #[test]
    fn the_held_fit_recovers_the_initial_state_and_offset_with_the_limit_clipping_or_not() {
        let truth = [0.02, 0.05, -0.1, 0.004];
        let guess = [0.0, 0.0, 0.0, 0.0];
        // Unclipped: one Gauss-Newton step is exact. Clipped (the start asks for more than 400
        // steps/s, the most it asks being under 500): Levenberg-Marquardt does the fit.
        for (u_max, clips) in [(1e9, false), (400.0, true)] {
            let (record, p, ts) = recorded(truth, u_max);
            let mut problem = problem(&record, ts);
            let controller = problem.controller;
            let clipped = closed_loop::simulate_each(
                &p,
                &[([truth[0], truth[1], truth[2]], truth[3])],
                &record,
                &controller,
                ts,
                problem.radius,
                problem.estimation,
                |_, _| {},
            );
            assert_eq!(clipped.is_some(), clips, "u_max {u_max}");
            let held = problem.held_state(&p, guess).expect("a fit");
            assert!(
                (held[3] - truth[3]).abs() < 1e-6 * truth[3].abs(),
                "u_max {u_max}: offset {} against {}",
                held[3],
                truth[3]
            );
            let mut r = vec![0.0; problem.residual_count()];
            assert!(problem.residuals(&p, &[held[0], held[1], held[2]], held[3], &mut r));
            let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt();
            // Not zero: the step leaves alone the share of a fast mode that has died out within
            // the skipped first second (what is left of it is 3e-5 of the outputs' sd here).
            assert!(
                rms < 1e-4,
                "u_max {u_max}: residual rms {rms} (of the outputs' sd)"
            );
        }
    }

    #[test]
    fn the_held_step_solves_what_the_data_determine_and_leaves_the_rest() {
        // Two columns of very different size, one column the data barely see, one zero.
        let columns = [
            Vector4::new(3000.0, 0.0, 0.0, 0.0),
            Vector4::new(0.0, 0.002, 0.0, 0.0),
            Vector4::new(0.0, 0.0, 1e-9, 0.0),
            Vector4::new(0.0, 0.0, 0.0, 0.0),
        ];
        let j = Matrix4::from_columns(&columns).transpose();
        let normal = j.transpose() * j;
        let want = Vector4::new(0.5, -2.0, 7.0, 1.0);
        let rhs = normal * want;
        let step = minimum_norm_step(&normal, &rhs).expect("a step");
        assert!((step[0] - 0.5).abs() < 1e-12, "{step:?}");
        assert!((step[1] + 2.0).abs() < 1e-9, "{step:?}");
        // The third column is determined too (each column is scaled to unit size first).
        assert!((step[2] - 7.0).abs() < 1e-6, "{step:?}");
        assert_eq!(step[3], 0.0, "the direction no data see stays where it was");

        // A direction the data hardly see among ones they do: left alone.
        let mut nearly = Matrix4::identity();
        nearly[(0, 1)] = 1.0 - 1e-9;
        nearly[(1, 0)] = 1.0 - 1e-9;
        let rhs = Vector4::new(1.0, 1.0, 0.0, 0.0);
        let step = minimum_norm_step(&nearly, &rhs).expect("a step");
        assert!(
            (step[0] - 0.5).abs() < 1e-6 && (step[1] - 0.5).abs() < 1e-6,
            "{step:?}"
        );
        assert!(minimum_norm_step(&Matrix4::zeros(), &rhs).is_none());
    }
}
