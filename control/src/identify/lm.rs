//! Levenberg-Marquardt on a residual vector, with a forward-difference Jacobian (relative step
//! 1e-5, as the prototype found sound).

use nalgebra::{DMatrix, DVector};

/// How a fit ended.
#[derive(Debug, Clone, PartialEq)]
pub struct LmOutcome {
    /// The parameters at the end.
    pub x: Vec<f64>,
    /// Half the sum of squared residuals at the end.
    pub cost: f64,
    /// Iterations (Jacobians) taken.
    pub iterations: usize,
    /// Residual evaluations.
    pub evaluations: usize,
    /// Whether it met the tolerance (else it ran out of iterations or diverged).
    pub converged: bool,
}

/// The damping to start from, relative to `J^T J`'s diagonal (Marquardt's scaling): nearly the
/// Gauss-Newton step, as for a start believed good (in the spirit of Madsen, Nielsen and
/// Tingleff's `tau = 1e-6`, there relative to the diagonal's largest), which ours are (the
/// frequency-domain initial estimate, the first sample's state). From 1e-3 the lines fit's
/// first step went into a valley it took 14 Jacobians to leave (MINPACK's trust region: 6);
/// from 1e-6 it takes 7, and the simulation-error fit its 16 as before.
const INITIAL_DAMPING: f64 = 1e-6;

/// The most damping tried in one iteration (each refused step multiplies it by 4) before no
/// step is taken to lower the cost: the range the earlier 12 tries from 1e-3 reached, so a
/// start far off still gets short steps.
const MAX_DAMPING: f64 = 1e4;

/// Minimises `|r(x)|^2 / 2`. `residuals(x, out)` fills `out` (its length is fixed) and returns
/// false when `x` gives a non-finite or unusable model.
pub fn levenberg_marquardt(
    x0: &[f64],
    n_residuals: usize,
    max_iterations: usize,
    mut residuals: impl FnMut(&[f64], &mut [f64]) -> bool,
) -> LmOutcome {
    let n = x0.len();
    let mut x = x0.to_vec();
    let mut r = vec![0.0; n_residuals];
    let mut evaluations = 1;
    let ok = residuals(&x, &mut r);
    let cost_of = |r: &[f64]| 0.5 * r.iter().map(|v| v * v).sum::<f64>();
    if !ok {
        return LmOutcome {
            x,
            cost: f64::INFINITY,
            iterations: 0,
            evaluations,
            converged: false,
        };
    }
    let mut cost = cost_of(&r);
    let mut lambda = INITIAL_DAMPING;
    let mut jac = DMatrix::<f64>::zeros(n_residuals, n);
    let mut r_step = vec![0.0; n_residuals];
    let mut trial = vec![0.0; n];
    let mut converged = false;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        for j in 0..n {
            let h = 1e-5 * x[j].abs().max(1e-3);
            trial.copy_from_slice(&x);
            trial[j] += h;
            evaluations += 1;
            if !residuals(&trial, &mut r_step) {
                return LmOutcome {
                    x,
                    cost,
                    iterations,
                    evaluations,
                    converged: false,
                };
            }
            for i in 0..n_residuals {
                jac[(i, j)] = (r_step[i] - r[i]) / h;
            }
        }
        let jtj = jac.tr_mul(&jac);
        let jtr = jac.tr_mul(&DVector::from_column_slice(&r));
        let mut improved = false;
        while lambda <= MAX_DAMPING {
            let mut a = jtj.clone();
            for j in 0..n {
                a[(j, j)] += lambda * jtj[(j, j)].max(1e-12);
            }
            // A damping too small to factor grows faster than one whose step was refused.
            let Some(step) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                lambda *= 10.0;
                continue;
            };
            for j in 0..n {
                trial[j] = x[j] + step[j];
            }
            evaluations += 1;
            if residuals(&trial, &mut r_step) {
                let new_cost = cost_of(&r_step);
                if new_cost < cost {
                    let relative = (cost - new_cost) / cost.max(1e-300);
                    let step_size =
                        step.norm() / (x.iter().map(|v| v * v).sum::<f64>().sqrt() + 1e-12);
                    x.copy_from_slice(&trial);
                    r.copy_from_slice(&r_step);
                    cost = new_cost;
                    lambda = (lambda / 3.0).max(1e-12);
                    improved = true;
                    if relative < 1e-8 || step_size < 1e-8 {
                        converged = true;
                    }
                    break;
                }
            }
            lambda *= 4.0;
        }
        if !improved {
            // No step lowers the cost: we are at a minimum to working precision.
            converged = true;
        }
        if converged {
            break;
        }
    }
    LmOutcome {
        x,
        cost,
        iterations,
        evaluations,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_fits_the_rosenbrock_valley() {
        let out = levenberg_marquardt(&[-1.2, 1.0], 2, 200, |x, r| {
            r[0] = 10.0 * (x[1] - x[0] * x[0]);
            r[1] = 1.0 - x[0];
            true
        });
        assert!(out.converged);
        assert!(
            (out.x[0] - 1.0).abs() < 1e-6 && (out.x[1] - 1.0).abs() < 1e-6,
            "{:?}",
            out.x
        );
    }
}
