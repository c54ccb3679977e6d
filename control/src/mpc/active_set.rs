//! Goldfarb and Idnani's dual active-set method for a small, dense, strictly convex QP:
//!
//! ```text
//! minimise x' H x / 2 + a' x   subject to   n_i' x >= b_i,  i = 1..m
//! ```
//!
//! It starts from the optimum on an initial active set taken as equalities, dropping constraints
//! whose multiplier is negative until the point is dual feasible, and then adds the most violated
//! constraint one at a time, dropping active ones whose multiplier would turn negative, until the
//! point is feasible: that point is the optimum. Every iterate is dual feasible, so the method
//! needs no phase one, and when few constraints bind it takes few steps.
//!
//! The start is either a fixed initial set, factored once, or (warm start) the active set the
//! previous solve ended with: only `a` and `b` change between solves, so its factors still hold,
//! and for a sequence of close problems (an MPC) few constraints enter or leave. The factors follow the paper (D. Goldfarb and
//! A. Idnani, "A numerically stable dual method for solving strictly convex quadratic programs",
//! Math. Programming 27, 1983): `J = L^-T Q` with `H = L L'` and `J' N_A = [R; 0]`, updated by
//! Givens rotations when a constraint enters or leaves.
//!
//! `H`, the constraint normals and the initial active set are fixed when the solver is built;
//! `a` and `b` change per solve. A solve allocates nothing.

use super::warm_start::WarmStart;
use nalgebra::{DMatrix, DVector};

/// Why a solve stopped without an optimum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ActiveSetError {
    /// `H` is not positive definite.
    #[error("the Hessian is not positive definite")]
    Hessian,
    /// A violated constraint cannot be met: the constraints are inconsistent.
    #[error("the constraints are infeasible")]
    Infeasible,
    /// The iteration limit was reached.
    #[error("no optimum within {0} iterations")]
    IterationLimit(usize),
    /// A value turned non-finite.
    #[error("a non-finite value")]
    NonFinite,
}

/// A constraint normal `n_i`, sparse.
#[derive(Debug, Clone, PartialEq)]
pub struct Normal {
    /// `(variable, coefficient)` pairs.
    pub entries: Vec<(usize, f64)>,
    /// The violation that counts as one unit when choosing the most violated constraint and
    /// judging feasibility (the bound's own scale).
    pub scale: f64,
}

/// The solver, built once for a fixed `H`, normals and initial active set.
#[derive(Debug, Clone)]
pub struct DualActiveSet {
    n: usize,
    normals: Vec<Normal>,
    initial: Vec<usize>,
    j_initial: DMatrix<f64>,
    r_initial: DMatrix<f64>,
    budget: WarmStart,
    tolerance: f64,
    // Work, reused every solve.
    j: DMatrix<f64>,
    r: DMatrix<f64>,
    active: Vec<usize>,
    is_active: Vec<bool>,
    u: Vec<f64>,
    d: DVector<f64>,
    z: DVector<f64>,
    dual: Vec<f64>,
    w: Vec<f64>,
}

impl DualActiveSet {
    /// The solver for `H` (n x n, positive definite), the normals, and the constraints active at
    /// the start (given by index; their normals must be linearly independent).
    ///
    /// # Errors
    /// [`ActiveSetError::Hessian`] when `H` has no Cholesky factor or an initial normal depends on
    /// the others.
    pub fn new(
        hessian: &DMatrix<f64>,
        normals: Vec<Normal>,
        initial: Vec<usize>,
    ) -> Result<Self, ActiveSetError> {
        let n = hessian.nrows();
        let l = hessian
            .clone()
            .cholesky()
            .ok_or(ActiveSetError::Hessian)?
            .l();
        let l_inv = l
            .solve_lower_triangular(&DMatrix::identity(n, n))
            .ok_or(ActiveSetError::Hessian)?;
        let m = normals.len();
        let mut solver = Self {
            n,
            initial: Vec::new(),
            j_initial: l_inv.transpose(),
            r_initial: DMatrix::zeros(n, n),
            budget: WarmStart::new(10 * (m + n)),
            tolerance: 1e-9,
            j: DMatrix::zeros(n, n),
            r: DMatrix::zeros(n, n),
            active: Vec::with_capacity(n),
            is_active: vec![false; m],
            u: Vec::with_capacity(n),
            d: DVector::zeros(n),
            z: DVector::zeros(n),
            dual: vec![0.0; n],
            w: vec![0.0; n],
            normals,
        };
        // Factor the initial active set once: the data of a solve do not change it.
        solver.j.copy_from(&solver.j_initial);
        for &i in &initial {
            solver.set_d(i);
            if !solver.add(i, 0.0) {
                return Err(ActiveSetError::Hessian);
            }
        }
        solver.j_initial.copy_from(&solver.j);
        solver.r_initial.copy_from(&solver.r);
        solver.initial = initial;
        Ok(solver)
    }

    /// Whether a solve starts from the previous solve's active set (default) or from the initial
    /// one.
    pub fn set_warm_start(&mut self, on: bool) {
        self.budget.set_enabled(on);
    }

    /// At most `limit` constraints added or dropped per solve (the default is generous:
    /// ten per constraint and variable).
    pub fn set_iteration_limit(&mut self, limit: usize) {
        self.budget.set_iteration_limit(limit);
    }

    /// The next solve starts from the initial active set.
    pub fn forget(&mut self) {
        self.budget.forget();
    }

    /// Number of variables.
    pub fn variables(&self) -> usize {
        self.n
    }

    /// Number of constraints.
    pub fn constraints(&self) -> usize {
        self.normals.len()
    }

    /// Solves for linear term `a` and bounds `b` (one per normal), writing the optimum to `x`.
    /// Returns the number of iterations (constraints added or dropped).
    ///
    /// # Errors
    /// [`ActiveSetError`]; `x` is then unspecified.
    pub fn solve(&mut self, a: &[f64], b: &[f64], x: &mut [f64]) -> Result<usize, ActiveSetError> {
        let n = self.n;
        assert_eq!(a.len(), n, "linear term length");
        assert_eq!(b.len(), self.normals.len(), "one bound per normal");
        assert_eq!(x.len(), n, "solution length");
        let warm = self.budget.begin();
        if !warm {
            self.load_initial();
        }
        let mut iterations = 0;
        // A dual-feasible start: drop the most negative multiplier until none is left.
        while let Some(k) = self.start(a, b, x)? {
            iterations += 1;
            self.drop(k);
        }
        let found = self.add_violated(b, x, iterations);
        self.budget.end(found)
    }

    /// The main loop from a dual-feasible point.
    fn add_violated(
        &mut self,
        b: &[f64],
        x: &mut [f64],
        mut iterations: usize,
    ) -> Result<usize, ActiveSetError> {
        let n = self.n;
        loop {
            // The most violated constraint, relative to its scale.
            let mut worst = -self.tolerance;
            let mut chosen = None;
            for (i, normal) in self.normals.iter().enumerate() {
                if self.is_active[i] {
                    continue;
                }
                let slack = (dot(normal, x) - b[i]) / normal.scale;
                if !slack.is_finite() {
                    return Err(ActiveSetError::NonFinite);
                }
                if slack < worst {
                    worst = slack;
                    chosen = Some(i);
                }
            }
            let Some(p) = chosen else {
                return Ok(iterations);
            };
            let mut u_p = 0.0;
            // Step towards meeting p, dropping blocking constraints, until p is met.
            loop {
                iterations += 1;
                self.budget.check(iterations)?;
                let q = self.active.len();
                self.set_d(p);
                // Primal direction z = J2 d2, dual direction R^-1 d1.
                let d2_norm = self.d.rows(q, n - q).norm_squared();
                let d_norm = self.d.norm_squared();
                self.j
                    .columns(q, n - q)
                    .mul_to(&self.d.rows(q, n - q), &mut self.z);
                for k in 0..q {
                    self.dual[k] = self.d[k];
                }
                back_substitute(&self.r, q, &mut self.dual);
                // Partial step: the first active multiplier to reach zero.
                let mut t1 = f64::INFINITY;
                let mut blocking = None;
                for k in 0..q {
                    if self.dual[k] > 0.0 {
                        let ratio = self.u[k] / self.dual[k];
                        if ratio < t1 {
                            t1 = ratio;
                            blocking = Some(k);
                        }
                    }
                }
                // Full step: p met exactly (z'n_p = |d2|^2).
                let dependent = d2_norm <= 1e-20 * d_norm;
                let t2 = if dependent {
                    f64::INFINITY
                } else {
                    ((b[p] - dot(&self.normals[p], x)) / d2_norm).max(0.0)
                };
                let t = t1.min(t2);
                if t == f64::INFINITY {
                    return Err(ActiveSetError::Infeasible);
                }
                if !t.is_finite() {
                    return Err(ActiveSetError::NonFinite);
                }
                if !dependent {
                    for (xi, zi) in x.iter_mut().zip(self.z.iter()) {
                        *xi += t * zi;
                    }
                }
                for k in 0..q {
                    self.u[k] -= t * self.dual[k];
                }
                u_p += t;
                if t2 <= t1 {
                    if !self.add(p, u_p) {
                        return Err(ActiveSetError::Infeasible);
                    }
                    break;
                }
                let k = blocking.expect("a finite partial step has a blocking constraint");
                self.drop(k);
            }
        }
    }

    /// The factors of the initial active set.
    fn load_initial(&mut self) {
        self.j.copy_from(&self.j_initial);
        self.r.copy_from(&self.r_initial);
        self.is_active.iter_mut().for_each(|v| *v = false);
        self.active.clear();
        for &i in &self.initial {
            self.active.push(i);
            self.is_active[i] = true;
        }
    }

    /// The optimum on the current active set as equalities and its multipliers,
    /// `x = J1 R^-T b_A - J2 J2' a`, `u = R^-1 (R^-T b_A + J1' a)`; the position of the most
    /// negative multiplier, if any.
    fn start(
        &mut self,
        a: &[f64],
        b: &[f64],
        x: &mut [f64],
    ) -> Result<Option<usize>, ActiveSetError> {
        let n = self.n;
        let q = self.active.len();
        self.u.clear();
        // w = J' a.
        for c in 0..n {
            self.w[c] = self.j.column(c).iter().zip(a).map(|(j, a)| j * a).sum();
        }
        // w1 = R^-T b_A (R' is lower triangular).
        for k in 0..q {
            let mut v = b[self.active[k]];
            for i in 0..k {
                v -= self.r[(i, k)] * self.dual[i];
            }
            self.dual[k] = v / self.r[(k, k)];
        }
        x.iter_mut().for_each(|v| *v = 0.0);
        for (c, column) in self.j.column_iter().enumerate() {
            let weight = if c < q { self.dual[c] } else { -self.w[c] };
            for (xi, j) in x.iter_mut().zip(column.iter()) {
                *xi += weight * j;
            }
        }
        for k in 0..q {
            self.dual[k] += self.w[k];
        }
        back_substitute(&self.r, q, &mut self.dual);
        let mut most_negative = None;
        let mut lowest = 0.0;
        for k in 0..q {
            let u = self.dual[k];
            if !u.is_finite() {
                return Err(ActiveSetError::NonFinite);
            }
            if u < lowest {
                lowest = u;
                most_negative = Some(k);
            }
            self.u.push(u);
        }
        Ok(most_negative)
    }

    /// `d = J' n_i`, column by column (contiguous).
    fn set_d(&mut self, i: usize) {
        let entries = &self.normals[i].entries;
        for (d, column) in self.d.iter_mut().zip(self.j.column_iter()) {
            *d = entries.iter().map(|&(var, v)| v * column[var]).sum();
        }
    }

    /// Adds constraint `i` with multiplier `u` to the active set, `d = J' n_i` already set:
    /// rotations zero `d` below position `q`, and `d[..=q]` becomes R's new column.
    fn add(&mut self, i: usize, u: f64) -> bool {
        let (n, q) = (self.n, self.active.len());
        for k in (q + 1..n).rev() {
            let (c, s) = givens(self.d[k - 1], self.d[k]);
            self.d[k - 1] = c * self.d[k - 1] + s * self.d[k];
            self.d[k] = 0.0;
            rotate_columns(&mut self.j, k - 1, k, c, s);
        }
        if self.d[q].abs() <= 1e-12 * self.d.norm() || !self.d[q].is_finite() {
            return false;
        }
        for k in 0..=q {
            self.r[(k, q)] = self.d[k];
        }
        self.active.push(i);
        self.is_active[i] = true;
        self.u.push(u);
        true
    }

    /// Drops the `k`-th active constraint: R's columns after it shift left and rotations make R
    /// triangular again.
    fn drop(&mut self, k: usize) {
        let q = self.active.len();
        let i = self.active.remove(k);
        self.is_active[i] = false;
        self.u.remove(k);
        for c in k..q - 1 {
            for row in 0..=c + 1 {
                self.r[(row, c)] = self.r[(row, c + 1)];
            }
        }
        for c in k..q - 1 {
            let (cs, sn) = givens(self.r[(c, c)], self.r[(c + 1, c)]);
            for col in c..q - 1 {
                let (top, bottom) = (self.r[(c, col)], self.r[(c + 1, col)]);
                self.r[(c, col)] = cs * top + sn * bottom;
                self.r[(c + 1, col)] = -sn * top + cs * bottom;
            }
            self.r[(c + 1, c)] = 0.0;
            rotate_columns(&mut self.j, c, c + 1, cs, sn);
        }
        for row in 0..q {
            self.r[(row, q - 1)] = 0.0;
        }
    }
}

/// `n_i' x`.
fn dot(normal: &Normal, x: &[f64]) -> f64 {
    normal.entries.iter().map(|&(i, v)| v * x[i]).sum()
}

/// Solves `R y = v` in place for the leading `q x q` upper triangle of `R` (by columns, which
/// are contiguous).
fn back_substitute(r: &DMatrix<f64>, q: usize, v: &mut [f64]) {
    for k in (0..q).rev() {
        let column = &r.as_slice()[k * r.nrows()..k * r.nrows() + k + 1];
        v[k] /= column[k];
        let vk = v[k];
        for (vi, ri) in v[..k].iter_mut().zip(&column[..k]) {
            *vi -= ri * vk;
        }
    }
}

/// The rotation `(c, s)` with `[c s; -s c] [a; b] = [h; 0]`.
fn givens(a: f64, b: f64) -> (f64, f64) {
    // No overflow to guard against at these magnitudes; `hypot` costs several times more.
    let h = (a * a + b * b).sqrt();
    if h == 0.0 { (1.0, 0.0) } else { (a / h, b / h) }
}

/// Columns `i, k` of `m` become `c m_i + s m_k` and `-s m_i + c m_k`.
fn rotate_columns(m: &mut DMatrix<f64>, i: usize, k: usize, c: f64, s: f64) {
    debug_assert!(i < k);
    let rows = m.nrows();
    let (left, right) = m.as_mut_slice().split_at_mut(k * rows);
    let first = &mut left[i * rows..(i + 1) * rows];
    let second = &mut right[..rows];
    for (a, b) in first.iter_mut().zip(second.iter_mut()) {
        let (x, y) = (*a, *b);
        *a = c * x + s * y;
        *b = -s * x + c * y;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bound(var: usize, coefficient: f64) -> Normal {
        Normal {
            entries: vec![(var, coefficient)],
            scale: 1.0,
        }
    }

    #[test]
    fn a_box_clips_a_separable_problem() {
        // min (x0 - 3)^2/2 + (x1 + 2)^2/2, |x| <= 1: (1, -1).
        let h = DMatrix::identity(2, 2);
        let normals = vec![bound(0, -1.0), bound(0, 1.0), bound(1, -1.0), bound(1, 1.0)];
        let mut qp = DualActiveSet::new(&h, normals, vec![]).unwrap();
        let mut x = [0.0; 2];
        qp.solve(&[-3.0, 2.0], &[-1.0; 4], &mut x).unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-12 && (x[1] + 1.0).abs() < 1e-12,
            "{x:?}"
        );
    }

    #[test]
    fn the_textbook_problem() {
        // Nocedal & Wright, example 16.4: min (x0-1)^2 + (x1-2.5)^2 subject to
        // x0 - 2 x1 + 2 >= 0, -x0 - 2 x1 + 6 >= 0, -x0 + 2 x1 + 2 >= 0, x >= 0: (1.4, 1.7).
        let h = DMatrix::identity(2, 2) * 2.0;
        let row = |a: f64, b: f64| Normal {
            entries: vec![(0, a), (1, b)],
            scale: 1.0,
        };
        let normals = vec![
            row(1.0, -2.0),
            row(-1.0, -2.0),
            row(-1.0, 2.0),
            bound(0, 1.0),
            bound(1, 1.0),
        ];
        let b = [-2.0, -6.0, -2.0, 0.0, 0.0];
        let mut qp = DualActiveSet::new(&h, normals, vec![]).unwrap();
        let mut x = [0.0; 2];
        qp.solve(&[-2.0, -5.0], &b, &mut x).unwrap();
        assert!(
            (x[0] - 1.4).abs() < 1e-12 && (x[1] - 1.7).abs() < 1e-12,
            "{x:?}"
        );
        assert_eq!(qp.active.as_slice(), &[0]);
        assert!((qp.u[0] - 0.8).abs() < 1e-12, "multiplier {}", qp.u[0]);
    }

    #[test]
    fn a_dual_feasible_initial_set_is_left_when_it_must_be() {
        // min |x|^2/2 + x0 + x1, starting with x >= 0 active (multipliers 1 and 1, x = 0).
        // Adding x0 + x1 >= 1 moves the optimum to (0.5, 0.5): both bounds are dropped.
        let h = DMatrix::identity(2, 2);
        let normals = vec![
            bound(0, 1.0),
            bound(1, 1.0),
            Normal {
                entries: vec![(0, 1.0), (1, 1.0)],
                scale: 1.0,
            },
        ];
        let mut qp = DualActiveSet::new(&h, normals.clone(), vec![0, 1]).unwrap();
        let mut x = [9.0; 2];
        let iterations = qp.solve(&[1.0, 1.0], &[0.0, 0.0, 1.0], &mut x).unwrap();
        assert!(
            (x[0] - 0.5).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12,
            "{x:?}"
        );
        assert!(
            iterations >= 2,
            "both initial bounds are dropped: {iterations}"
        );
        // Without the coupling row the start is the answer.
        let mut qp = DualActiveSet::new(&h, normals[..2].to_vec(), vec![0, 1]).unwrap();
        assert_eq!(qp.solve(&[1.0, 1.0], &[0.0, 0.0], &mut x).unwrap(), 0);
        assert_eq!(x, [0.0, 0.0]);
        // A start whose multiplier is negative (x0 pulled up: min at (1, -1)) drops that bound.
        qp.set_warm_start(false);
        assert_eq!(qp.solve(&[-1.0, 1.0], &[0.0, 0.0], &mut x).unwrap(), 1);
        assert!((x[0] - 1.0).abs() < 1e-12 && x[1].abs() < 1e-12, "{x:?}");
    }

    /// A small deterministic generator for the random problems.
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    #[test]
    fn random_problems_meet_the_optimality_conditions() {
        let mut rng = Lcg(7);
        for trial in 0..200 {
            let n = 2 + trial % 9;
            let m = 1 + (trial * 7) % 25;
            let a_rand = DMatrix::from_fn(n, n, |_, _| rng.next());
            let h = &a_rand * a_rand.transpose() + DMatrix::identity(n, n) * 0.1;
            // Constraints feasible by construction: all hold at x_f.
            let x_f: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let normals: Vec<Normal> = (0..m)
                .map(|_| Normal {
                    entries: (0..n)
                        .map(|i| (i, rng.next(), rng.next()))
                        .filter(|e| e.2 > -0.3)
                        .map(|(i, v, _)| (i, v))
                        .collect(),
                    scale: 1.0,
                })
                .collect();
            let mut qp = DualActiveSet::new(&h, normals.clone(), vec![]).unwrap();
            // A sequence of problems on the same solver: every one after the first starts from
            // the previous active set (warm start).
            for _ in 0..4 {
                let b: Vec<f64> = normals
                    .iter()
                    .map(|c| dot(c, &x_f) - rng.next().abs())
                    .collect();
                let a: Vec<f64> = (0..n).map(|_| 5.0 * rng.next()).collect();
                let mut x = vec![0.0; n];
                qp.solve(&a, &b, &mut x).unwrap();
                // Primal feasibility.
                for (c, bi) in normals.iter().zip(&b) {
                    assert!(dot(c, &x) - bi > -1e-8, "trial {trial}: violated");
                }
                // Stationarity H x + a = sum u_i n_i with u >= 0, and complementarity.
                let mut g = &h * DVector::from_column_slice(&x) + DVector::from_column_slice(&a);
                for (&i, &u) in qp.active.iter().zip(&qp.u) {
                    assert!(u >= -1e-12, "trial {trial}: negative multiplier {u}");
                    assert!(
                        (dot(&normals[i], &x) - b[i]).abs() < 1e-8,
                        "trial {trial}: slack"
                    );
                    for &(var, v) in &normals[i].entries {
                        g[var] -= u * v;
                    }
                }
                assert!(
                    g.norm() < 1e-8 * (1.0 + h.norm()),
                    "trial {trial}: gradient {}",
                    g.norm()
                );
            }
        }
    }

    #[test]
    fn inconsistent_constraints_are_reported() {
        let h = DMatrix::identity(1, 1);
        let normals = vec![bound(0, 1.0), bound(0, -1.0)];
        let mut qp = DualActiveSet::new(&h, normals, vec![]).unwrap();
        let mut x = [0.0];
        // x >= 2 and x <= 1.
        assert_eq!(
            qp.solve(&[0.0], &[2.0, -1.0], &mut x),
            Err(ActiveSetError::Infeasible)
        );
    }
}
