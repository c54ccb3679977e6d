//! The simulation error of the estimation segment: residuals for `p`, the initial state and the
//! tilt offset (the simulation fit's), and the initial state and offset with `p` held (one
//! least-squares step, or Levenberg-Marquardt where the command limit clipped).

use super::bounded::SVD_SWEEPS;
use super::closed_loop::{self, Outputs, Segment, simulate};
use super::experiment::{LoopRecord, PlaneRecord};
use super::lm;
use crate::model::PlanarModel;

/// The simulation-error problem of the estimation segment: the closed loop as it ran, driven by
/// the recorded `d`, against the measured outputs.
pub(super) struct Problem<'a> {
    pub record: &'a PlaneRecord,
    pub controller: LoopRecord,
    pub ts: f64,
    pub radius: f64,
    pub estimation: Segment,
    pub skip: usize,
    /// The record's states over the estimation segment (the outputs: tilt, pos', tilt').
    pub measured: &'a [[f64; 4]],
    pub scale: [f64; 3],
    pub scratch: Vec<Outputs>,
}

impl Problem<'_> {
    pub fn residual_count(&self) -> usize {
        3 * (self.estimation.len - self.skip)
    }

    /// Residuals for `p1..p8`, the initial state and the tilt offset.
    pub fn residuals(&mut self, p: &[f64; 8], x0: &[f64; 3], offset: f64, out: &mut [f64]) -> bool {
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
    pub fn held_step(&mut self, p: &[f64; 8], guess: [f64; 4]) -> Option<([f64; 4], bool)> {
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
    pub fn held_state(&mut self, p: &[f64; 8], guess: [f64; 4]) -> Option<[f64; 4]> {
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
    pub fn held_fit(&mut self, p: &[f64; 8], guess: [f64; 4]) -> Option<[f64; 4]> {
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
pub(super) fn minimum_norm_step(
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

/// The standard deviation of `values` (divided by their count).
pub(super) fn std_dev(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    (values.map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}
