//! The plant's linearization at the upright, in the autopilot's units: the truth that
//! identification is measured against.

use super::planar::PlanarMechanics;

/// `x' = A x + B u` with `x = [pos m, tilt rad, pos' m/s, tilt' rad/s]` and `u` the planar
/// command in steps/s. Its structure is the paper's: rows 3 and 4 hold `p1, p2, p7 | p4, p5, p8`
/// and `B = [0, 0, p3, p6]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel {
    /// The system matrix.
    pub a: [[f64; 4]; 4],
    /// The input vector.
    pub b: [f64; 4],
}

/// `x'` of the nonlinear plane with an unsaturated servo, in the autopilot's units.
fn dynamics(
    mech: &PlanarMechanics,
    servo_gain: f64,
    rad_per_step: f64,
    x: &[f64; 4],
    u: f64,
) -> [f64; 4] {
    let r = mech.r;
    let s = [x[0] / r, x[1], x[2] / r, x[3]];
    let tau = servo_gain * (u * rad_per_step - mech.wheel_rate(&s));
    let d = mech.derivative(&s, tau);
    [r * d[0], d[1], r * d[2], d[3]]
}

impl LinearModel {
    /// The analytic linearization.
    pub fn analytic(mech: &PlanarMechanics, servo_gain: f64, rad_per_step: f64) -> Self {
        let r = mech.r;
        let k = mech.ratio();
        let (m11, m12, m22) = mech.mass_matrix(0.0);
        let det = m11 * m22 - m12 * m12;
        let inv = [[m22 / det, -m12 / det], [-m12 / det, m11 / det]];
        // M q'' = [0, l g] theta + Dq q' + Bq u, with q = [phi, theta].
        let g = [0.0, mech.l * mech.g];
        let servo = servo_gain * k * k;
        let dq = [[-mech.b4 - servo, servo], [servo, -mech.b5 - servo]];
        let bq = [
            servo_gain * k * rad_per_step,
            -servo_gain * k * rad_per_step,
        ];
        let mul = |v: [f64; 2]| {
            [
                inv[0][0] * v[0] + inv[0][1] * v[1],
                inv[1][0] * v[0] + inv[1][1] * v[1],
            ]
        };
        let gt = mul(g);
        let d_phi = mul([dq[0][0], dq[1][0]]);
        let d_theta = mul([dq[0][1], dq[1][1]]);
        let bu = mul(bq);
        // Back to x = [y, theta, y', theta'] with y = r phi.
        let a = [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, r * gt[0], d_phi[0], r * d_theta[0]],
            [0.0, gt[1], d_phi[1] / r, d_theta[1]],
        ];
        let b = [0.0, 0.0, r * bu[0], bu[1]];
        Self { a, b }
    }

    /// Central finite differences of the nonlinear model.
    pub fn numeric(mech: &PlanarMechanics, servo_gain: f64, rad_per_step: f64) -> Self {
        let f = |x: &[f64; 4], u: f64| dynamics(mech, servo_gain, rad_per_step, x, u);
        let mut a = [[0.0; 4]; 4];
        let steps = [1e-5, 1e-5, 1e-5, 1e-5];
        for j in 0..4 {
            let mut plus = [0.0; 4];
            let mut minus = [0.0; 4];
            plus[j] = steps[j];
            minus[j] = -steps[j];
            let fp = f(&plus, 0.0);
            let fm = f(&minus, 0.0);
            for i in 0..4 {
                a[i][j] = (fp[i] - fm[i]) / (2.0 * steps[j]);
            }
        }
        let du = 1e-2;
        let fp = f(&[0.0; 4], du);
        let fm = f(&[0.0; 4], -du);
        let b = [0, 1, 2, 3].map(|i| (fp[i] - fm[i]) / (2.0 * du));
        Self { a, b }
    }

    /// The paper's parameters `p1..p8` read off this model.
    pub fn paper_parameters(&self) -> [f64; 8] {
        let a = &self.a;
        [
            a[2][1], a[2][2], self.b[2], a[3][1], a[3][2], self.b[3], a[2][3], a[3][3],
        ]
    }

    /// The model with the paper's structure from `p1..p8`.
    pub fn from_paper_parameters(p: &[f64; 8]) -> Self {
        Self {
            a: [
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [0.0, p[0], p[1], p[6]],
                [0.0, p[3], p[4], p[7]],
            ],
            b: [0.0, 0.0, p[2], p[5]],
        }
    }

    /// The eigenvalues of `A` as (real part, imaginary part).
    pub fn poles(&self) -> Vec<(f64, f64)> {
        // A has a zero first column: one pole at zero, the rest from the block on
        // [theta, y', theta'].
        let m = [
            [self.a[1][1], self.a[1][2], self.a[1][3]],
            [self.a[2][1], self.a[2][2], self.a[2][3]],
            [self.a[3][1], self.a[3][2], self.a[3][3]],
        ];
        let tr = m[0][0] + m[1][1] + m[2][2];
        let minors = m[0][0] * m[1][1] - m[0][1] * m[1][0] + m[0][0] * m[2][2] - m[0][2] * m[2][0]
            + m[1][1] * m[2][2]
            - m[1][2] * m[2][1];
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        let mut poles = vec![(0.0, 0.0)];
        poles.extend(cubic_roots(-tr, minors, -det));
        poles
    }
}

/// Roots of `s^3 + a s^2 + b s + c` as (re, im).
fn cubic_roots(a: f64, b: f64, c: f64) -> Vec<(f64, f64)> {
    // Find one real root by Newton from a Cauchy bound, deflate, solve the quadratic.
    let bound = 1.0 + a.abs().max(b.abs()).max(c.abs());
    let f = |s: f64| ((s + a) * s + b) * s + c;
    let df = |s: f64| (3.0 * s + 2.0 * a) * s + b;
    let (mut lo, mut hi) = (-bound, bound);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(lo) * f(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let mut root = 0.5 * (lo + hi);
    for _ in 0..5 {
        let d = df(root);
        if d != 0.0 {
            root -= f(root) / d;
        }
    }
    // s^3 + a s^2 + b s + c = (s - root)(s^2 + p s + q)
    let p = a + root;
    let q = b + p * root;
    let disc = p * p - 4.0 * q;
    let mut roots = vec![(root, 0.0)];
    if disc >= 0.0 {
        let sq = disc.sqrt();
        roots.push(((-p + sq) / 2.0, 0.0));
        roots.push(((-p - sq) / 2.0, 0.0));
    } else {
        let sq = (-disc).sqrt();
        roots.push((-p / 2.0, sq / 2.0));
        roots.push((-p / 2.0, -sq / 2.0));
    }
    roots
}

#[cfg(test)]
mod tests {
    use crate::plant::{Plant, PlantParams};

    #[test]
    fn analytic_and_numeric_linearizations_agree() {
        let plant = Plant::new(PlantParams::default(), 0);
        let a = plant.linearize();
        let n = plant.linearize_numerically();
        let scale = |v: f64| v.abs().max(1e-9);
        for i in 0..4 {
            for j in 0..4 {
                let (x, y) = (a.a[i][j], n.a[i][j]);
                assert!(
                    (x - y).abs() <= 1e-6 * scale(x).max(1e-3),
                    "A[{i}][{j}] {x} vs {y}"
                );
            }
            let (x, y) = (a.b[i], n.b[i]);
            assert!(
                (x - y).abs() <= 1e-6 * scale(x).max(1e-6),
                "B[{i}] {x} vs {y}"
            );
        }
    }

    #[test]
    fn the_servo_plant_has_one_unstable_pole_near_4() {
        let plant = Plant::new(PlantParams::default(), 0);
        let poles = plant.linearize().poles();
        let unstable: Vec<_> = poles.iter().filter(|p| p.0 > 1e-9).collect();
        assert_eq!(unstable.len(), 1, "{poles:?}");
        assert!(
            unstable[0].1 == 0.0 && (unstable[0].0 - 4.0).abs() < 0.3,
            "{poles:?}"
        );
        assert!(
            poles.iter().any(|p| (p.0 + 143.0).abs() < 15.0),
            "servo pole: {poles:?}"
        );
    }
}
