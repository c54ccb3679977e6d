//! The frequency-domain fit on the excited lines: `p1..p8` minimising
//! `sum_k (Y_k - T_k(p) D_k)^H W_k (Y_k - T_k(p) D_k)` over the lines `k` of one period, with
//! `T_k` the closed loop's response ([`super::frequency_response`]) and `W_k` a weighting:
//! the inverse of the noise's covariance at the line (the maximum-likelihood weighting for
//! Gaussian noise, [`Weighting::Noise`]), or the time-domain fit's, one over each channel's
//! variance ([`Weighting::Channels`]).
//!
//! A periodic excitation in periodic steady state puts all of the model's information on its
//! lines, so this fit uses the same information as the simulation-error fit, at a cost that
//! does not grow with the record (five complex 8x8 solves per evaluation). The lines are fitted
//! with the leakage of the record's transient removed ([`LineData`]); the same residuals give
//! the estimate's covariance ([`covariance`]).

use nalgebra::{DMatrix, Matrix3, SMatrix};

use super::experiment::LoopRecord;
use super::frequency_response::{C64, ClosedLoopModel};
use super::lines::LineData;
use super::lm::{self, LmOutcome};
use crate::model::PlanarModel;

/// How the lines' residuals are weighted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Weighting {
    /// By the inverse of the noise's covariance at each line.
    Noise,
    /// By one over each channel's scale squared (tilt, pos', tilt'), as the time-domain fit.
    Channels([f64; 3]),
}

/// The loop the lines came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopContext<'a> {
    /// The loop as it ran.
    pub controller: &'a LoopRecord,
    /// Sample period, s.
    pub ts: f64,
    /// Ball radius, m.
    pub radius: f64,
}

impl LoopContext<'_> {
    /// `T_k(p) D_k` at every line, or `None` for an unusable `p` or a line on a pole.
    pub fn predicted(&self, p: &[f64; 8], lines: &LineData) -> Option<Vec<[C64; 3]>> {
        if !PlanarModel::new(*p).is_usable() {
            return None;
        }
        let model = ClosedLoopModel::new(p, self.controller, self.ts, self.radius);
        (0..lines.bins.len())
            .map(|i| {
                model
                    .response(lines.omega(i))
                    .map(|t| t.map(|v| v * lines.d[i]))
            })
            .collect()
    }
}

/// `L_k` with `L_k^H L_k = W_k`: the residuals `L_k (Y_k - T_k D_k)` are then white under the
/// noise weighting.
fn whiteners(weighting: &Weighting, lines: &LineData) -> Option<Vec<Matrix3<C64>>> {
    (0..lines.bins.len())
        .map(|i| match weighting {
            Weighting::Noise => lines.line_noise(i).cholesky()?.l().try_inverse(),
            Weighting::Channels(scale) => Some(Matrix3::from_diagonal(
                &nalgebra::Vector3::from(*scale).map(|s| C64::new(1.0 / s, 0.0)),
            )),
        })
        .collect()
}

/// Fits `p1..p8` on the lines from `start` with at most `max_iterations` LM iterations.
/// `None` when the weighting cannot be formed.
pub fn fit(
    context: &LoopContext,
    lines: &LineData,
    weighting: &Weighting,
    start: &[f64; 8],
    max_iterations: usize,
) -> Option<LmOutcome> {
    let whiten = whiteners(weighting, lines)?;
    let n_res = 6 * lines.bins.len();
    Some(lm::levenberg_marquardt(
        start,
        n_res,
        max_iterations,
        |v, out| {
            let p: [f64; 8] = v.try_into().expect("8 parameters");
            let Some(predicted) = context.predicted(&p, lines) else {
                return false;
            };
            for (i, (y, t)) in lines.y.iter().zip(&predicted).enumerate() {
                let e = nalgebra::Vector3::new(y[0] - t[0], y[1] - t[1], y[2] - t[2]);
                let r = whiten[i] * e;
                for c in 0..3 {
                    out[6 * i + 2 * c] = r[c].re;
                    out[6 * i + 2 * c + 1] = r[c].im;
                }
            }
            out.iter().all(|v| v.is_finite())
        },
    ))
}

/// The covariance of the estimate `p` fitted on `lines` with `weighting`. `G_k` is the
/// derivative of `T_k(p) D_k`; the lines' noise is independent from line to line, so this
/// holds however coloured the noise is in time. `None` when `p` is unusable or the
/// information is singular.
///
/// - [`Weighting::Noise`] (the fit on the lines, the leakage removed): the inverse of the Fisher
///   information `sum_k 2 Re(G_k^H Phi_k^-1 G_k)`, with `Phi_k^-1` the inverse of the line's
///   estimated noise ([`LineData::line_noise`]) scaled by [`LineData::precision_scale`]: the
///   inverse of an estimated covariance overstates the precision by `dof / (dof - 3)`, 1.2 with
///   16 degrees of freedom, which made this prediction optimistic by about 10 % in sd.
/// - [`Weighting::Channels`] (standing for the simulation-error fit, whose estimated initial
///   state accounts for the transient): the sandwich `H^-1 B H^-1` with `H = 2 sum Re(G^H W G)`,
///   `B = 2 sum Re(G^H W Phi W G)` and `Phi_k` the noise of one bin
///   ([`LineData::noise`]).
pub fn covariance(
    context: &LoopContext,
    lines: &LineData,
    weighting: &Weighting,
    p: &[f64; 8],
) -> Option<SMatrix<f64, 8, 8>> {
    let whiten = whiteners(weighting, lines)?;
    let m = lines.bins.len();
    // G_k by central differences, one column per parameter.
    let mut g = vec![SMatrix::<C64, 3, 8>::zeros(); m];
    for j in 0..8 {
        let h = 1e-6 * p[j].abs().max(1e-9);
        let (mut up, mut down) = (*p, *p);
        up[j] += h;
        down[j] -= h;
        let (a, b) = (
            context.predicted(&up, lines)?,
            context.predicted(&down, lines)?,
        );
        for k in 0..m {
            for c in 0..3 {
                g[k][(c, j)] = (a[k][c] - b[k][c]) / C64::new(2.0 * h, 0.0);
            }
        }
    }
    let mut h = DMatrix::<f64>::zeros(8, 8);
    let mut b = DMatrix::<f64>::zeros(8, 8);
    for k in 0..m {
        let lg = whiten[k] * g[k];
        let hk = lg.adjoint() * lg;
        let (scale, bk) = match weighting {
            // W_k = Phi_k^-1: B = H, both scaled to the unbiased precision.
            Weighting::Noise => (lines.precision_scale(k), hk),
            Weighting::Channels(_) => {
                let noise = whiten[k] * lines.noise[k] * whiten[k].adjoint();
                (1.0, lg.adjoint() * noise * lg)
            }
        };
        for i in 0..8 {
            for j in 0..8 {
                h[(i, j)] += 2.0 * scale * hk[(i, j)].re;
                b[(i, j)] += 2.0 * scale * bk[(i, j)].re;
            }
        }
    }
    let h_inv = h.try_inverse()?;
    let cov = &h_inv * b * &h_inv;
    let cov = SMatrix::<f64, 8, 8>::from_iterator(cov.iter().copied());
    cov.iter().all(|v| v.is_finite()).then_some(cov)
}

/// The standard deviations of a covariance's diagonal.
pub fn standard_deviations(cov: &SMatrix<f64, 8, 8>) -> [f64; 8] {
    std::array::from_fn(|i| cov[(i, i)].max(0.0).sqrt())
}
