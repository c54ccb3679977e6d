//! The closed loop's response to `d` at one frequency: the same loop as
//! [`super::closed_loop::simulate`] (the paper's plant ZOH at the sample period, one sample of
//! input delay, the trackball's speed measurement, the inner loop as it ran), so that in
//! periodic steady state each excited line obeys `Y_k = T(z_k) D_k`.
//!
//! As one state-space model its state is `[pos, tilt, pos', tilt', u_prev, integral, e_prev,
//! surface_prev]`; only the plant's four need a matrix. At `z` the plant gives
//! `X = G(z) U / z` with `G = (zI - Ad)^-1 Bd` (the delay), the speed the trackball measures is
//! `(X_pos - r X_tilt)(1 - 1/z) / ts + r X_tilt'`, the speed error `E = L(z) U + D` with `L`
//! the outer gains on those, and the inner loop `U = C(z) E` with `C = kp + ki ts z / (z - 1) +
//! kd (1 - 1/z) / ts` (PID, its integral updated before use) or `kp`; so `U = C D / (1 - C L)`.
//! One 4x4 solve per line where the 8-state model takes an 8x8 one. The command limit is left
//! out (the model is linear; the limit never binds under IDENTIFY's small excitation), and so
//! is the tilt offset (it is constant: it only moves the DC bin).

use nalgebra::{Complex, Vector4};

use super::experiment::{InnerRecord, LoopRecord};
use crate::model::{Discrete, PlanarModel};

/// A complex number.
pub type C64 = Complex<f64>;
/// `T(z)` for the outputs tilt, measured ball speed, tilt rate.
pub type Response = [C64; 3];

/// The closed loop as it ran, driven by `d`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopModel {
    plant: Discrete,
    k: [f64; 4],
    inner: InnerRecord,
    ts: f64,
    radius: f64,
}

impl ClosedLoopModel {
    /// The loop `controller` closed around the plant `p1..p8`, sampled at `ts`, with the
    /// trackball riding on a ball of `radius`.
    pub fn new(p: &[f64; 8], controller: &LoopRecord, ts: f64, radius: f64) -> Self {
        Self {
            plant: PlanarModel::new(*p).discretize(ts),
            k: controller.k,
            inner: controller.inner,
            ts,
            radius,
        }
    }

    /// `T(e^{j omega})`, omega in rad per sample; `None` when `omega` is a pole of the loop.
    pub fn response(&self, omega: f64) -> Option<Response> {
        let (ts, r, k) = (self.ts, self.radius, &self.k);
        let z = C64::new(omega.cos(), omega.sin());
        let one = C64::new(1.0, 0.0);
        let z_inv = one / z;
        let mut m = self.plant.a.map(|v| C64::new(-v, 0.0));
        for i in 0..4 {
            m[(i, i)] += z;
        }
        let g: Vector4<C64> = m.lu().solve(&self.plant.b.map(|v| C64::new(v, 0.0)))?;
        // The outputs per unit of U: X = G U / z.
        let x = g * z_inv;
        let speed = (x[0] - x[1] * r) * (one - z_inv) / ts + x[3] * r;
        let loop_gain = speed * (k[2] - 1.0) + x[0] * k[0] + x[1] * k[1] + x[3] * k[3];
        let inner = match self.inner {
            InnerRecord::Pid { kp, ki, kd } => {
                C64::new(kp, 0.0) + z / (z - one) * (ki * ts) + (one - z_inv) * (kd / ts)
            }
            InnerRecord::P { kp } => C64::new(kp, 0.0),
        };
        let u = inner / (one - inner * loop_gain);
        let t = [x[1] * u, speed * u, x[3] * u];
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
        crate::testing::ballbot().p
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
    fn a_p_loop_responds_as_a_pid_without_its_integral_and_derivative() {
        // (The P loop of these gains does not balance, so it has no steady state to simulate.)
        let p_loop = LoopRecord {
            inner: InnerRecord::P { kp: 4000.0 },
            ..pid_loop()
        };
        let pid = LoopRecord {
            inner: InnerRecord::Pid {
                kp: 4000.0,
                ki: 0.0,
                kd: 0.0,
            },
            ..pid_loop()
        };
        let (a, b) = (
            ClosedLoopModel::new(&truth(), &p_loop, 0.005, 0.1085),
            ClosedLoopModel::new(&truth(), &pid, 0.005, 0.1085),
        );
        for omega in [0.01, 0.1, 1.0] {
            let (ta, tb) = (a.response(omega).unwrap(), b.response(omega).unwrap());
            for c in 0..3 {
                assert!(
                    (ta[c] - tb[c]).norm() <= 1e-12 * tb[c].norm(),
                    "{omega} {c}"
                );
            }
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
