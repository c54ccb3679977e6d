//! The closed loop's response to `d` at one frequency: the same loop as
//! [`super::closed_loop::simulate`] (the paper's plant ZOH at the sample period, one sample of
//! input delay, the trackball's speed measurement, the inner loop as it ran), written as one
//! discrete state-space model `s+ = A s + B d`, `y = C s + D d`, so that in periodic steady
//! state each excited line obeys `Y_k = T(z_k) D_k` with `T(z) = C (zI - A)^-1 B + D`.
//!
//! The state is `[pos, tilt, pos', tilt', u_prev, integral, e_prev, surface_prev]`. The command
//! limit is left out (the model is linear; the limit never binds under IDENTIFY's small
//! excitation), and so is the tilt offset (it is constant: it only moves the DC bin).

use nalgebra::{Complex, SMatrix, SVector};

use super::experiment::{InnerRecord, LoopRecord};
use crate::model::PlanarModel;

/// A complex number.
pub type C64 = Complex<f64>;
/// `T(z)` for the outputs tilt, measured ball speed, tilt rate.
pub type Response = [C64; 3];

type M8 = SMatrix<f64, 8, 8>;
type V8 = SVector<f64, 8>;

/// The closed loop as a discrete state-space model driven by `d`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopModel {
    a: M8,
    b: V8,
    c: SMatrix<f64, 3, 8>,
    d: SVector<f64, 3>,
}

impl ClosedLoopModel {
    /// The loop `controller` closed around the plant `p1..p8`, sampled at `ts`, with the
    /// trackball riding on a ball of `radius`.
    pub fn new(p: &[f64; 8], controller: &LoopRecord, ts: f64, radius: f64) -> Self {
        let plant = PlanarModel::new(*p).discretize(ts);
        let k = &controller.k;
        // The measured speed: the surface motion over the last sample plus r times the tilt rate.
        let mut speed = SMatrix::<f64, 1, 8>::zeros();
        speed[0] = 1.0 / ts;
        speed[1] = -radius / ts;
        speed[3] = radius;
        speed[7] = -1.0 / ts;
        // The speed error the inner loop sees (d enters with gain 1).
        let mut error = speed * (k[2] - 1.0);
        error[0] += k[0];
        error[1] += k[1];
        error[3] += k[3];
        let mut a = M8::zeros();
        let mut b = V8::zeros();
        a.fixed_view_mut::<4, 4>(0, 0).copy_from(&plant.a);
        a.fixed_view_mut::<4, 1>(0, 4).copy_from(&plant.b);
        let unit = |i: usize| {
            let mut r = SMatrix::<f64, 1, 8>::zeros();
            r[i] = 1.0;
            r
        };
        let (u_row, u_d) = match controller.inner {
            InnerRecord::Pid { kp, ki, kd } => {
                // u = kp e + ki (integral + e ts) + kd (e - e_prev) / ts
                let g = kp + ki * ts + kd / ts;
                (error * g + unit(5) * ki - unit(6) * (kd / ts), g)
            }
            InnerRecord::P { kp } => (error * kp, kp),
        };
        a.fixed_view_mut::<1, 8>(4, 0).copy_from(&u_row);
        b[4] = u_d;
        a.fixed_view_mut::<1, 8>(5, 0)
            .copy_from(&(unit(5) + error * ts));
        b[5] = ts;
        a.fixed_view_mut::<1, 8>(6, 0).copy_from(&error);
        b[6] = 1.0;
        a.fixed_view_mut::<1, 8>(7, 0)
            .copy_from(&(unit(0) - unit(1) * radius));
        let mut c = SMatrix::<f64, 3, 8>::zeros();
        c[(0, 1)] = 1.0;
        c.fixed_view_mut::<1, 8>(1, 0).copy_from(&speed);
        c[(2, 3)] = 1.0;
        Self {
            a,
            b,
            c,
            d: SVector::<f64, 3>::zeros(),
        }
    }

    /// `T(e^{j omega})`, omega in rad per sample; `None` when `omega` is a pole of the loop.
    pub fn response(&self, omega: f64) -> Option<Response> {
        let z = C64::new(omega.cos(), omega.sin());
        let mut m = self.a.map(|v| C64::new(-v, 0.0));
        for i in 0..8 {
            m[(i, i)] += z;
        }
        let s = m.lu().solve(&self.b.map(|v| C64::new(v, 0.0)))?;
        let mut t = [C64::new(0.0, 0.0); 3];
        for (row, out) in t.iter_mut().enumerate() {
            *out = C64::new(self.d[row], 0.0);
            for j in 0..8 {
                *out += s[j] * self.c[(row, j)];
            }
        }
        t.iter()
            .all(|v| v.re.is_finite() && v.im.is_finite())
            .then_some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::closed_loop::{Segment, simulate};
    use crate::identify::experiment::PlaneRecord;
    use crate::identify::initial::dft;

    /// The default plant's linearization.
    pub(crate) fn truth() -> [f64; 8] {
        hal::Plant::new(hal::PlantParams::default(), 1)
            .linearize()
            .paper_parameters()
    }

    fn pid_loop() -> LoopRecord {
        LoopRecord {
            k: [0.0, 2.0, 1.1, 0.05],
            inner: InnerRecord::Pid {
                kp: 4000.0,
                ki: 40000.0,
                kd: 1.0,
            },
            u_max: 1e9,
        }
    }

    #[test]
    fn the_response_at_a_line_is_the_simulations_periodic_steady_state() {
        let (ts, radius, n) = (0.005, 0.1085, 2000);
        let controller = pid_loop();
        let p = truth();
        let model = ClosedLoopModel::new(&p, &controller, ts, radius);
        // Ten periods of one line at bin 7; the last one is in steady state.
        let bin = 7;
        let w = 2.0 * std::f64::consts::PI * bin as f64 / n as f64;
        let len = 10 * n + 1;
        let record = PlaneRecord {
            d: (0..len)
                .map(|k| 0.01 * (w * k as f64 + 0.3).sin())
                .collect(),
            u: vec![0.0; len],
            error: vec![0.0; len],
            integral: vec![0.0; len],
            x: vec![[0.0; 4]; len],
            ..PlaneRecord::default()
        };
        let seg = Segment {
            start: 1,
            len: len - 1,
        };
        let mut out = vec![[0.0; 3]; seg.len];
        simulate(
            &p,
            &[0.0; 3],
            0.0,
            &record,
            &controller,
            ts,
            radius,
            seg,
            &mut out,
        );
        let last = len - 1 - n;
        let d = dft(record.d[last + 1..].iter().copied(), bin, n);
        let t = model.response(w).unwrap();
        for c in 0..3 {
            let y = dft(out[last..].iter().map(|o| o[c]), bin, n);
            let expected = t[c] * d;
            assert!(
                (y - expected).norm() <= 1e-6 * expected.norm(),
                "channel {c}: simulated {y}, T D {expected}"
            );
        }
    }
}
