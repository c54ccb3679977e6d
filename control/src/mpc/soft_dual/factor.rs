//! The LDL' factor of the active rows' Gram matrix `K_A`: a row appended (one new row of `L`),
//! a row removed (a rank-one update), and the multipliers `lambda*` that minimise the dual on
//! the active set solved from it.

use super::SoftDual;

/// What adding a row to the factor found.
#[derive(Clone, Copy)]
pub(super) enum Added {
    Yes,
    /// Dependent on the active hard rows: `work2[..q]` holds `K_A^-1 M_A m`.
    Dependent,
}

impl SoftDual {
    /// Appends row `r` to the factor (a new last row of `L`).
    pub(super) fn add(&mut self, r: usize, sign: f64, softened: bool, lambda: f64) -> Added {
        let q = self.q;
        let cap = self.cap;
        // work = K_A column of the new row; forward solve L y = work into work.
        for j in 0..q {
            self.work[j] = self.k(r, sign, self.active_row[j], self.sign[j]);
        }
        for j in 0..q {
            let row = &self.l[j * cap..j * cap + j];
            let s: f64 = row.iter().zip(&self.work[..j]).map(|(a, b)| a * b).sum();
            self.work[j] -= s;
        }
        let rho = match (softened, self.rows[r].soft) {
            (true, Some((_, c2))) => 1.0 / c2,
            _ => 0.0,
        };
        let diag = self.k(r, sign, r, sign);
        let mut schur = diag + rho;
        for j in 0..q {
            schur -= self.work[j] * self.work[j] / self.dg[j];
        }
        if schur <= 1e-6 * diag.max(f64::MIN_POSITIVE) || !schur.is_finite() {
            // y = K_A^-1 column: L' y = D^-1 work.
            for j in 0..q {
                self.work2[j] = self.work[j] / self.dg[j];
            }
            for j in (0..q).rev() {
                let yj = self.work2[j];
                for i in 0..j {
                    self.work2[i] -= self.l[j * cap + i] * yj;
                }
            }
            return Added::Dependent;
        }
        for j in 0..q {
            self.l[q * cap + j] = self.work[j] / self.dg[j];
        }
        self.l[q * cap + q] = 1.0;
        self.dg[q] = schur;
        self.active_row[q] = r;
        self.sign[q] = sign;
        self.softened[q] = softened;
        self.lambda[q] = lambda;
        self.side[r] = if sign > 0.0 { 1 } else { -1 };
        self.q += 1;
        Added::Yes
    }

    /// Removes active entry `k`: the rows and columns of `L` after it shift, and the trailing
    /// block takes the rank-one update `D_kk l l'` (`l` the removed column below the diagonal).
    pub(super) fn remove(&mut self, k: usize) {
        let q = self.q;
        let cap = self.cap;
        self.side[self.active_row[k]] = 0;
        let mut alpha = self.dg[k];
        let m = q - k - 1;
        for i in 0..m {
            self.work[i] = self.l[(k + 1 + i) * cap + k];
        }
        // Shift: row i > k moves to i - 1, dropping column k.
        for i in k + 1..q {
            let (dst, src) = ((i - 1) * cap, i * cap);
            for j in 0..k {
                self.l[dst + j] = self.l[src + j];
            }
            for j in k + 1..=i {
                self.l[dst + j - 1] = self.l[src + j];
            }
            self.dg[i - 1] = self.dg[i];
            self.active_row[i - 1] = self.active_row[i];
            self.sign[i - 1] = self.sign[i];
            self.softened[i - 1] = self.softened[i];
            self.lambda[i - 1] = self.lambda[i];
            self.lambda_star[i - 1] = self.lambda_star[i];
        }
        self.q -= 1;
        // Rank-one update of the trailing block (rows and columns k..q-1).
        for c in 0..m {
            let p = self.work[c];
            if p == 0.0 {
                continue;
            }
            let col = k + c;
            let d_old = self.dg[col];
            let d_new = d_old + alpha * p * p;
            let beta = p * alpha / d_new;
            alpha *= d_old / d_new;
            self.dg[col] = d_new;
            for i in c + 1..m {
                let li = &mut self.l[(k + i) * cap + col];
                self.work[i] -= p * *li;
                *li += beta * self.work[i];
            }
        }
    }

    /// `lambda* = K_A^-1 (d_A + rho c1)`.
    pub(super) fn solve_lambda_star(&mut self) {
        let (q, cap) = (self.q, self.cap);
        for k in 0..q {
            let r = self.active_row[k];
            let mut v = self.d_of(r, self.sign[k]);
            if self.softened[k]
                && let Some((c1, c2)) = self.rows[r].soft
            {
                v += c1 / c2;
            }
            let row = &self.l[k * cap..k * cap + k];
            let s: f64 = row
                .iter()
                .zip(&self.lambda_star[..k])
                .map(|(a, b)| a * b)
                .sum();
            self.lambda_star[k] = v - s;
        }
        for k in 0..q {
            self.lambda_star[k] /= self.dg[k];
        }
        for k in (0..q).rev() {
            let v = self.lambda_star[k];
            for i in 0..k {
                self.lambda_star[i] -= self.l[k * cap + i] * v;
            }
        }
    }
}
