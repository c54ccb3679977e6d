//! A dual active-set method on the least-distance form of a small, dense, strictly convex QP
//! with two-sided, optionally softened rows:
//!
//! ```text
//! minimise x' H x / 2 + f' x + sum_soft (c1 s_r + c2 s_r^2 / 2)
//! subject to lo_r - s_r <= a_r' x <= hi_r + s_r,  s_r >= 0 (s_r = 0 for a hard row)
//! ```
//!
//! With `H = R'R` and `v = R x + R^-T f` the objective is `|v|^2 / 2` (plus a constant): the
//! QP is the least distance from the origin to the polyhedron `M v >= d`, `M = A R^-1`. Its dual
//! is a QP in the multipliers alone, with only `lambda >= 0` as constraints, and the matrix the
//! method factors is the active rows' Gram matrix `K = M_A M_A' = A_A H^-1 A_A'`: precomputed
//! for every pair of rows when the solver is built, so a step costs no product with `H^-1`.
//!
//! A softened row's slack is no variable. Minimising `c1 s + c2 s^2 / 2 - lambda s` over
//! `s >= 0` gives `s = (lambda - c1)_+ / c2`: while its multiplier is below `c1` the row is hard;
//! above, it is met with the slack `rho (lambda - c1)`, `rho = 1 / c2`, which adds `rho` to its
//! diagonal of `K` and `rho c1` to its right-hand side. An active soft row is in one of these
//! two modes, and its multiplier crossing `c1` is a step's event like a multiplier reaching
//! zero. The dual is piecewise quadratic and every step lowers it.
//!
//! Each iteration: the multipliers `lambda*` that minimise the dual on the active set (an LDL'
//! factor of `K_A`, updated by one row when a constraint enters, by a rank-one update when one
//! leaves); if they are consistent (non-negative, every soft row in the mode its multiplier
//! says) they are the iterate and the most violated inactive row enters; else the iterate moves
//! towards them until the first event, whose row leaves or changes mode. The primal point is
//! `x = x_unc + H^-1 A_A' lambda` with `x_unc = -H^-1 f`. A row that enters dependent on the
//! active hard rows (`K_A` would turn singular) first shifts multiplier onto itself along the
//! null direction until an active row's multiplier reaches zero, and that row leaves.
//!
//! The active set and its factor depend on the rows and their modes only, not on the data, so a
//! solve can start from the set the previous one ended with (warm start): only the few rows
//! that enter or leave cost work. Nothing is allocated in a solve.

use super::warm_start::WarmStart;
use nalgebra::DMatrix;

use super::active_set::ActiveSetError;

/// A two-sided row `lo <= a' x <= hi`, sparse.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// `(variable, coefficient)` pairs.
    pub entries: Vec<(usize, f64)>,
    /// The violation that counts as one unit when choosing the most violated row and judging
    /// feasibility.
    pub scale: f64,
    /// `Some((c1, c2))`: the row is softened, its violation `s` costing `c1 s + c2 s^2 / 2`.
    pub soft: Option<(f64, f64)>,
}

/// The solver, built once for a fixed `H` and rows.
#[derive(Debug, Clone)]
pub struct SoftDual {
    n: usize,
    rows: Vec<Row>,
    /// `H^-1 a_r`, row `r` (contiguous).
    hinv_a: Vec<f64>,
    /// `a_r' H^-1 a_s`, row-major.
    gram: Vec<f64>,
    budget: WarmStart,
    tolerance: f64,
    // The active set: row, side (+1 lower bound, -1 upper), soft mode, multiplier.
    q: usize,
    active_row: Vec<usize>,
    sign: Vec<f64>,
    softened: Vec<bool>,
    lambda: Vec<f64>,
    lambda_star: Vec<f64>,
    /// Per row: 0 inactive, else the side that is active.
    side: Vec<i8>,
    /// Unit lower triangular `L` (row-major, stride `cap`) and `D` of `K_A = L D L'`.
    l: Vec<f64>,
    dg: Vec<f64>,
    cap: usize,
    // Work.
    d: Vec<f64>,
    work: Vec<f64>,
    work2: Vec<f64>,
}

impl SoftDual {
    /// The solver for `H` (positive definite) and the rows.
    ///
    /// # Errors
    /// [`ActiveSetError::Hessian`] when `H` has no Cholesky factor.
    pub fn new(hessian: &DMatrix<f64>, rows: Vec<Row>) -> Result<Self, ActiveSetError> {
        let n = hessian.nrows();
        let chol = hessian.clone().cholesky().ok_or(ActiveSetError::Hessian)?;
        let m = rows.len();
        let mut hinv_a = vec![0.0; m * n];
        for (r, row) in rows.iter().enumerate() {
            let mut a = nalgebra::DVector::zeros(n);
            for &(j, v) in &row.entries {
                a[j] += v;
            }
            chol.solve_mut(&mut a);
            hinv_a[r * n..(r + 1) * n].copy_from_slice(a.as_slice());
        }
        let mut gram = vec![0.0; m * m];
        for r in 0..m {
            for (s, row) in rows.iter().enumerate() {
                gram[r * m + s] = row
                    .entries
                    .iter()
                    .map(|&(j, v)| v * hinv_a[r * n + j])
                    .sum();
            }
        }
        // One side of a row at a time: at most one active entry per row.
        let cap = m.max(1);
        Ok(Self {
            n,
            hinv_a,
            gram,
            budget: WarmStart::new(10 * (m + n)),
            tolerance: 1e-9,
            q: 0,
            active_row: vec![0; cap],
            sign: vec![0.0; cap],
            softened: vec![false; cap],
            lambda: vec![0.0; cap],
            lambda_star: vec![0.0; cap],
            side: vec![0; m],
            l: vec![0.0; cap * cap],
            dg: vec![0.0; cap],
            cap,
            d: vec![0.0; 2 * m],
            work: vec![0.0; cap],
            work2: vec![0.0; cap],
            rows,
        })
    }

    /// Whether a solve starts from the previous solve's active set (default) or from none.
    pub fn set_warm_start(&mut self, on: bool) {
        self.budget.set_enabled(on);
    }

    /// At most `limit` iterations (rows added, dropped or switched) per solve.
    pub fn set_iteration_limit(&mut self, limit: usize) {
        self.budget.set_iteration_limit(limit);
    }

    /// The next solve starts from the empty active set.
    pub fn forget(&mut self) {
        self.budget.forget();
    }

    /// Solves for the unconstrained optimum `x_unc = -H^-1 f` and the bounds `lo`, `hi` (one
    /// each per row), writing the optimum to `x`. Returns the number of iterations.
    ///
    /// # Errors
    /// [`ActiveSetError`]; `x` is then unspecified.
    pub fn solve(
        &mut self,
        x_unc: &[f64],
        lo: &[f64],
        hi: &[f64],
        x: &mut [f64],
    ) -> Result<usize, ActiveSetError> {
        let m = self.rows.len();
        assert_eq!(x_unc.len(), self.n, "unconstrained optimum length");
        assert_eq!(x.len(), self.n, "solution length");
        assert!(lo.len() == m && hi.len() == m, "one bound each per row");
        let warm = self.budget.begin();
        if !warm {
            self.clear();
        }
        // d per constraint (row r: lower side 2r, upper side 2r + 1): `b - sign a' x_unc`.
        for (r, row) in self.rows.iter().enumerate() {
            let ax = dot(row, x_unc);
            self.d[2 * r] = lo[r] - ax;
            self.d[2 * r + 1] = ax - hi[r];
        }
        let found = self.iterate(x_unc, lo, hi, x, warm);
        self.budget.end(found)
    }

    fn clear(&mut self) {
        for k in 0..self.q {
            self.side[self.active_row[k]] = 0;
        }
        self.q = 0;
    }

    fn iterate(
        &mut self,
        x_unc: &[f64],
        lo: &[f64],
        hi: &[f64],
        x: &mut [f64],
        warm: bool,
    ) -> Result<usize, ActiveSetError> {
        let mut iterations = 0;
        // A warm start's multipliers are those of the new data on the old set: not yet known,
        // so the first consistent `lambda*` is taken as they are (any `lambda >= 0` is dual
        // feasible); until then inconsistent entries leave or switch one at a time.
        let mut have_iterate = !warm;
        if !have_iterate {
            for k in 0..self.q {
                self.lambda[k] = 0.0;
            }
        }
        loop {
            iterations += 1;
            self.budget.check(iterations)?;
            self.solve_lambda_star();
            // Consistency, and the first event on the way from lambda to lambda*.
            let mut alpha = f64::INFINITY;
            let mut blocking = None;
            let mut worst = 0.0;
            let mut worst_k = None;
            for k in 0..self.q {
                let star = self.lambda_star[k];
                if !star.is_finite() {
                    return Err(ActiveSetError::NonFinite);
                }
                let now = self.lambda[k];
                let c1 = self.rows[self.active_row[k]]
                    .soft
                    .map_or(f64::INFINITY, |s| s.0);
                // (the event's step, how far out of its range lambda* is, whether it leaves)
                let event = if self.softened[k] {
                    (star < c1).then(|| ((now - c1) / (now - star), c1 - star, false))
                } else if star < 0.0 {
                    Some((now / (now - star), -star, true))
                } else if star > c1 {
                    Some(((c1 - now) / (star - now), star - c1, false))
                } else {
                    None
                };
                if let Some((step, by, leaves)) = event {
                    let step = if step.is_finite() { step.max(0.0) } else { 0.0 };
                    if step < alpha {
                        alpha = step;
                        blocking = Some((k, leaves));
                    }
                    if by > worst {
                        worst = by;
                        worst_k = Some((k, leaves));
                    }
                }
            }
            if blocking.is_none() {
                self.lambda[..self.q].copy_from_slice(&self.lambda_star[..self.q]);
                have_iterate = true;
                self.primal(x_unc, x);
                // The most violated inactive row enters.
                let Some((r, sign)) = self.most_violated(lo, hi, x)? else {
                    return Ok(iterations);
                };
                self.enter(r, sign, &mut iterations)?;
                continue;
            }
            if !have_iterate {
                // Warm start: the worst entry leaves or switches, lambda* again.
                let (k, leaves) = worst_k.expect("an inconsistent entry");
                self.event(k, leaves)?;
                continue;
            }
            let (k, leaves) = blocking.expect("checked");
            for j in 0..self.q {
                self.lambda[j] += alpha * (self.lambda_star[j] - self.lambda[j]);
            }
            self.event(k, leaves)?;
        }
    }

    /// Entry `k` reached zero (it leaves) or `c1` (it switches mode).
    fn event(&mut self, k: usize, leaves: bool) -> Result<(), ActiveSetError> {
        let r = self.active_row[k];
        let soft = self.rows[r].soft;
        let (sign, softened) = (self.sign[k], self.softened[k]);
        self.remove(k);
        if !leaves && let Some((c1, _)) = soft {
            // Re-entered in the other mode, at the threshold. In soft mode it is regularised, never
            // dependent; back in hard mode it can depend on the active hard rows, and then its
            // multiplier moves onto them along the null direction (the point stays) until it is
            // zero (it leaves) or an active multiplier meets an event.
            let mut lambda_r = c1;
            for _ in 0..self.cap {
                if !matches!(self.add(r, sign, !softened, lambda_r), Added::Dependent) {
                    return Ok(());
                }
                let mut t = lambda_r;
                let mut blocking = None;
                for j in 0..self.q {
                    let y = self.work2[j];
                    let c1j = self.rows[self.active_row[j]]
                        .soft
                        .map_or(f64::INFINITY, |s| s.0);
                    let (step, leaves) = if self.softened[j] {
                        if y < 0.0 {
                            ((self.lambda[j] - c1j) / -y, false)
                        } else {
                            continue;
                        }
                    } else if y < 0.0 {
                        (self.lambda[j] / -y, true)
                    } else if y > 0.0 {
                        ((c1j - self.lambda[j]) / y, false)
                    } else {
                        continue;
                    };
                    if step < t {
                        t = step.max(0.0);
                        blocking = Some((j, leaves));
                    }
                }
                for j in 0..self.q {
                    self.lambda[j] += t * self.work2[j];
                }
                lambda_r -= t;
                let Some((j, leaves)) = blocking else {
                    return Ok(());
                };
                let row = self.active_row[j];
                let (sign_j, softened_j) = (self.sign[j], self.softened[j]);
                self.remove(j);
                if !leaves {
                    let c1j = self.rows[row].soft.map_or(0.0, |s| s.0);
                    // (if dependent in turn it stays out, its multiplier lost)
                    let _ = self.add(row, sign_j, !softened_j, c1j);
                }
            }
        }
        Ok(())
    }

    /// Row `r` enters on side `sign` with multiplier zero (after steps along the null
    /// direction when it depends on the active hard rows).
    fn enter(&mut self, r: usize, sign: f64, iterations: &mut usize) -> Result<(), ActiveSetError> {
        let mut lambda_new = 0.0;
        loop {
            match self.add(r, sign, false, lambda_new) {
                Added::Yes => return Ok(()),
                Added::Dependent => {
                    *iterations += 1;
                    self.budget.check(*iterations)?;
                    // lambda_A -= t y, lambda_new += t, until an active hard multiplier reaches
                    // zero (it leaves), a soft one reaches c1 (it switches mode), or the
                    // entering row's reaches its c1 (it enters in soft mode, regularised).
                    let c1_new = self.rows[r].soft.map_or(f64::INFINITY, |s| s.0);
                    let mut t = c1_new - lambda_new;
                    let mut blocking = None;
                    for k in 0..self.q {
                        let y = self.work2[k];
                        let c1 = self.rows[self.active_row[k]]
                            .soft
                            .map_or(f64::INFINITY, |s| s.0);
                        let (step, leaves) = if self.softened[k] {
                            // Down to c1 from above: it switches to hard mode.
                            if y > 0.0 {
                                ((self.lambda[k] - c1) / y, false)
                            } else {
                                continue;
                            }
                        } else if y > 0.0 {
                            (self.lambda[k] / y, true)
                        } else if y < 0.0 {
                            ((c1 - self.lambda[k]) / -y, false)
                        } else {
                            continue;
                        };
                        if step < t {
                            t = step.max(0.0);
                            blocking = Some((k, leaves));
                        }
                    }
                    if t == f64::INFINITY {
                        return Err(ActiveSetError::Infeasible);
                    }
                    for j in 0..self.q {
                        self.lambda[j] -= t * self.work2[j];
                    }
                    lambda_new += t;
                    let Some((k, leaves)) = blocking else {
                        // At its threshold: in soft mode.
                        match self.add(r, sign, true, lambda_new) {
                            Added::Yes => return Ok(()),
                            Added::Dependent => return Err(ActiveSetError::Infeasible),
                        }
                    };
                    if leaves {
                        self.lambda[k] = 0.0;
                    }
                    self.event(k, leaves)?;
                }
            }
        }
    }

    /// `x = x_unc + H^-1 A_A' lambda`.
    fn primal(&self, x_unc: &[f64], x: &mut [f64]) {
        let n = self.n;
        x.copy_from_slice(x_unc);
        for k in 0..self.q {
            let w = self.sign[k] * self.lambda[k];
            let r = self.active_row[k];
            for (xi, h) in x.iter_mut().zip(&self.hinv_a[r * n..(r + 1) * n]) {
                *xi += w * h;
            }
        }
    }

    fn most_violated(
        &self,
        lo: &[f64],
        hi: &[f64],
        x: &[f64],
    ) -> Result<Option<(usize, f64)>, ActiveSetError> {
        let mut worst = self.tolerance;
        let mut chosen = None;
        for (r, row) in self.rows.iter().enumerate() {
            if self.side[r] != 0 {
                continue;
            }
            let ax = dot(row, x);
            let below = (lo[r] - ax) / row.scale;
            let above = (ax - hi[r]) / row.scale;
            if !(below.is_finite() && above.is_finite()) {
                return Err(ActiveSetError::NonFinite);
            }
            if below > worst {
                worst = below;
                chosen = Some((r, 1.0));
            }
            if above > worst {
                worst = above;
                chosen = Some((r, -1.0));
            }
        }
        Ok(chosen)
    }

    /// `K_A`'s entry of active rows `(r, sign)` and `(s, sign_s)`.
    fn k(&self, r: usize, sr: f64, s: usize, ss: f64) -> f64 {
        sr * ss * self.gram[r * self.rows.len() + s]
    }

    /// `d` of row `r` on side `sign`.
    fn d_of(&self, r: usize, sign: f64) -> f64 {
        if sign > 0.0 {
            self.d[2 * r]
        } else {
            self.d[2 * r + 1]
        }
    }

    /// The multipliers of the last solve, per row (signed: positive on the lower side) into `out`.
    pub fn multipliers(&self, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..self.q {
            out[self.active_row[k]] = self.sign[k] * self.lambda[k];
        }
    }
}

/// `a' x`.
fn dot(row: &Row, x: &[f64]) -> f64 {
    row.entries.iter().map(|&(i, v)| v * x[i]).sum()
}

mod factor;

use factor::Added;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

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

    fn unconstrained(h: &DMatrix<f64>, f: &[f64]) -> Vec<f64> {
        let mut u = -DVector::from_column_slice(f);
        h.clone().cholesky().unwrap().solve_mut(&mut u);
        u.iter().copied().collect()
    }

    #[test]
    fn a_box_clips_a_separable_problem() {
        let h = DMatrix::identity(2, 2);
        let row = |i| Row {
            entries: vec![(i, 1.0)],
            scale: 1.0,
            soft: None,
        };
        let mut qp = SoftDual::new(&h, vec![row(0), row(1)]).unwrap();
        let mut x = [0.0; 2];
        qp.solve(&[3.0, -2.0], &[-1.0; 2], &[1.0; 2], &mut x)
            .unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-12 && (x[1] + 1.0).abs() < 1e-12,
            "{x:?}"
        );
    }

    #[test]
    fn a_soft_row_pays_its_penalty() {
        // min (x - 3)^2 / 2 + c1 s + c2 s^2 / 2, x <= 1 + s: x = 1 + (2 - c1) / (1 + c2)
        // while 2 > c1.
        let h = DMatrix::identity(1, 1);
        let rows = vec![Row {
            entries: vec![(0, 1.0)],
            scale: 1.0,
            soft: Some((0.5, 3.0)),
        }];
        let mut qp = SoftDual::new(&h, rows).unwrap();
        let mut x = [0.0];
        qp.solve(&[3.0], &[-10.0], &[1.0], &mut x).unwrap();
        assert!((x[0] - (1.0 + 1.5 / 4.0)).abs() < 1e-12, "{x:?}");
        // A pull below c1 leaves it hard: x = 1.
        qp.solve(&[1.4], &[-10.0], &[1.0], &mut x).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-12, "{x:?}");
    }

    /// 200 random QPs, each solved four times on the same solver (warm starts), with hard and
    /// soft rows and dependent ones: the optimality conditions with the slacks at their optimum.
    #[test]
    fn random_problems_meet_the_optimality_conditions() {
        let mut rng = Lcg(11);
        for trial in 0..200 {
            let n = 2 + trial % 9;
            let m = 1 + (trial * 7) % 25;
            let a_rand = DMatrix::from_fn(n, n, |_, _| rng.next());
            let h = &a_rand * a_rand.transpose() + DMatrix::identity(n, n) * 0.1;
            let x_f: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let mut rows: Vec<Row> = (0..m)
                .map(|i| Row {
                    entries: (0..n)
                        .map(|j| (j, rng.next(), rng.next()))
                        .filter(|e| e.2 > -0.3)
                        .map(|(j, v, _)| (j, v))
                        .collect(),
                    scale: 1.0,
                    soft: (i % 3 == 1)
                        .then(|| (2.0 * rng.next().abs(), 1.0 + 5.0 * rng.next().abs())),
                })
                .collect();
            // Simple bounds on every variable too (a row of the others may depend on them).
            for j in 0..n {
                rows.push(Row {
                    entries: vec![(j, 1.0)],
                    scale: 1.0,
                    soft: None,
                });
            }
            let mut qp = SoftDual::new(&h, rows.clone()).unwrap();
            for attempt in 0..4 {
                // Feasible by construction at x_f for the hard rows; soft rows may be tight.
                let (mut lo, mut hi) = (Vec::new(), Vec::new());
                for row in &rows {
                    let v = dot(row, &x_f);
                    let squeeze = if row.soft.is_some() { 0.5 } else { 0.0 };
                    lo.push(v - rng.next().abs() + squeeze);
                    hi.push(v + rng.next().abs() * 0.5 - squeeze);
                }
                for j in 0..rows.len() {
                    if lo[j] > hi[j] {
                        let mid = 0.5 * (lo[j] + hi[j]);
                        lo[j] = mid - 1e-3;
                        hi[j] = mid + 1e-3;
                    }
                }
                let f: Vec<f64> = (0..n).map(|_| 5.0 * rng.next()).collect();
                let x_unc = unconstrained(&h, &f);
                let mut x = vec![0.0; n];
                if let Err(e) = qp.solve(&x_unc, &lo, &hi, &mut x) {
                    let mut cold = SoftDual::new(&h, rows.clone()).unwrap();
                    let again = cold.solve(&x_unc, &lo, &hi, &mut x);
                    panic!("trial {trial} attempt {attempt} n {n} m {m}: {e:?}; cold {again:?}");
                }
                let mut mult = vec![0.0; rows.len()];
                qp.multipliers(&mut mult);
                let mut g = &h * DVector::from_column_slice(&x) + DVector::from_column_slice(&f);
                for (r, row) in rows.iter().enumerate() {
                    let ax = dot(row, &x);
                    let u = mult[r];
                    let (c1, c2) = row.soft.unwrap_or((f64::INFINITY, 1.0));
                    // The optimal slack for this x.
                    let viol = (lo[r] - ax).max(ax - hi[r]).max(0.0);
                    if row.soft.is_none() {
                        assert!(viol < 1e-8, "trial {trial}: row {r} violated by {viol}");
                    }
                    assert!(
                        u.abs() <= c1 + (viol * c2) + 1e-8,
                        "trial {trial}: multiplier"
                    );
                    if u > 0.0 {
                        assert!(
                            (ax - lo[r] + (u.abs() - c1).max(0.0) / c2).abs() < 1e-8,
                            "trial {trial}: lower row {r} not tight"
                        );
                    } else if u < 0.0 {
                        assert!(
                            (ax - hi[r] - (u.abs() - c1).max(0.0) / c2).abs() < 1e-8,
                            "trial {trial}: upper row {r} not tight"
                        );
                    } else {
                        assert!(
                            viol < 1e-8,
                            "trial {trial}: inactive row {r} violated {viol}"
                        );
                    }
                    for &(j, v) in &row.entries {
                        g[j] -= u * v;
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
}
