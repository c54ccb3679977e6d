//! The paper's 8-parameter linear planar model, its ZOH discretization, and the model with one
//! sample of input delay that the loop really has.

use nalgebra::{SMatrix, SVector};

/// 4x4 matrix.
pub type M4 = SMatrix<f64, 4, 4>;
/// 4-vector.
pub type V4 = SVector<f64, 4>;
/// 5x5 matrix (state plus the previous input).
pub type M5 = SMatrix<f64, 5, 5>;
/// 5-vector.
pub type V5 = SVector<f64, 5>;

/// `x' = A x + B u`, `x = [pos, tilt, pos', tilt']` (m, rad, m/s, rad/s), `u` in steps/s, with
/// the paper's structure: `A = [0 0 1 0; 0 0 0 1; 0 p1 p2 p7; 0 p4 p5 p8]`, `B = [0 0 p3 p6]'`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarModel {
    /// `p1..p8`.
    pub p: [f64; 8],
}

impl PlanarModel {
    /// From `p1..p8`.
    pub fn new(p: [f64; 8]) -> Self {
        Self { p }
    }

    /// From a general `(A, B)`, keeping the entries the structure has.
    pub fn from_ab(a: &[[f64; 4]; 4], b: &[f64; 4]) -> Self {
        Self {
            p: [
                a[2][1], a[2][2], b[2], a[3][1], a[3][2], b[3], a[2][3], a[3][3],
            ],
        }
    }

    /// `A`.
    pub fn a(&self) -> M4 {
        let p = &self.p;
        M4::new(
            0.0, 0.0, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            0.0, p[0], p[1], p[6], //
            0.0, p[3], p[4], p[7],
        )
    }

    /// `B`.
    pub fn b(&self) -> V4 {
        V4::new(0.0, 0.0, self.p[2], self.p[5])
    }

    /// Whether every parameter is finite and the input reaches the state.
    pub fn is_usable(&self) -> bool {
        self.p.iter().all(|v| v.is_finite()) && (self.p[2] != 0.0 || self.p[5] != 0.0)
    }

    /// ZOH discretization at period `ts`.
    pub fn discretize(&self, ts: f64) -> Discrete {
        zoh(&self.a(), &self.b(), ts)
    }
}

/// A discrete model `x+ = Ad x + Bd u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discrete {
    /// `Ad`.
    pub a: M4,
    /// `Bd`.
    pub b: V4,
}

impl Discrete {
    /// The model with one sample of input delay: state `[x, u_prev]`, input the new command.
    pub fn with_input_delay(&self) -> DelayedDiscrete {
        let mut a = M5::zeros();
        a.fixed_view_mut::<4, 4>(0, 0).copy_from(&self.a);
        a.fixed_view_mut::<4, 1>(0, 4).copy_from(&self.b);
        let mut b = V5::zeros();
        b[4] = 1.0;
        DelayedDiscrete { a, b }
    }
}

/// A discrete model with one sample of input delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayedDiscrete {
    /// 5x5.
    pub a: M5,
    /// 5x1.
    pub b: V5,
}

/// Exact ZOH discretization: `exp([[A, B], [0, 0]] ts)`.
pub fn zoh(a: &M4, b: &V4, ts: f64) -> Discrete {
    let mut m = M5::zeros();
    m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(a * ts));
    m.fixed_view_mut::<4, 1>(0, 4).copy_from(&(b * ts));
    let e = m.exp();
    Discrete {
        a: e.fixed_view::<4, 4>(0, 0).into_owned(),
        b: e.fixed_view::<4, 1>(0, 4).into_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_of_a_double_integrator_is_exact() {
        let model = PlanarModel::new([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let d = model.discretize(0.1);
        // pos'' = u: Ad = [1 T; 0 1], Bd = [T^2/2; T].
        assert!((d.a[(0, 2)] - 0.1).abs() < 1e-14);
        assert!((d.b[0] - 0.005).abs() < 1e-14);
        assert!((d.b[2] - 0.1).abs() < 1e-14);
    }
}
