//! The paper's nonlinear planar model `M(q) q'' + C(q, q') + D(q') + G(q) = B tau`.
//!
//! Coordinates `q = [phi, theta]`: the ball's rotation angle (the ball's position is `r phi`)
//! and the body's tilt, both absolute. `tau` is the torque of the virtual planar wheel's motor,
//! acting between wheel and body; the wheel turns relative to the body at
//! `(r / rw) (phi' - theta')`.

use super::params::PlantParams;

/// A planar state `[phi, theta, phi', theta']` (rad, rad/s).
pub type MechState = [f64; 4];

/// The lumped parameters of one plane (the paper's `b1..b5` and `l`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarMechanics {
    /// `ThK + (mK + mA) r^2 + ThW r^2 / rw^2`.
    pub b1: f64,
    /// `ThW r (r + rw) / rw^2`.
    pub b2: f64,
    /// `ThA + mA lA^2 + ThW (r + rw)^2 / rw^2`.
    pub b3: f64,
    /// Friction on the ball's rotation.
    pub b4: f64,
    /// Friction on the tilt.
    pub b5: f64,
    /// `mA lA`, a mass times a length.
    pub l: f64,
    /// Ball radius.
    pub r: f64,
    /// Wheel radius.
    pub rw: f64,
    /// Gravity.
    pub g: f64,
}

impl PlanarMechanics {
    /// The lumped parameters of a plant.
    pub fn new(p: &PlantParams) -> Self {
        let r = p.ball.radius;
        let rw = p.wheel.radius;
        let thw = p.wheel.inertia;
        Self {
            b1: p.ball.inertia + (p.ball.mass + p.body.mass) * r * r + thw * r * r / (rw * rw),
            b2: thw * r * (r + rw) / (rw * rw),
            b3: p.body.inertia
                + p.body.mass * p.body.com_height * p.body.com_height
                + thw * (r + rw) * (r + rw) / (rw * rw),
            b4: p.friction.ball,
            b5: p.friction.body,
            l: p.body.mass * p.body.com_height,
            r,
            rw,
            g: p.gravity,
        }
    }

    /// The same mechanics without friction.
    pub fn frictionless(mut self) -> Self {
        self.b4 = 0.0;
        self.b5 = 0.0;
        self
    }

    /// `r / rw`: wheel turns per ball turn, relative to the body.
    pub fn ratio(&self) -> f64 {
        self.r / self.rw
    }

    /// The mass matrix at tilt `theta`, as `(m11, m12, m22)`.
    pub fn mass_matrix(&self, theta: f64) -> (f64, f64, f64) {
        (self.b1, -self.b2 + self.l * self.r * theta.cos(), self.b3)
    }

    /// The wheel's speed relative to the body, rad/s.
    pub fn wheel_rate(&self, s: &MechState) -> f64 {
        self.ratio() * (s[2] - s[3])
    }

    /// `q''` for a state and a motor torque.
    pub fn acceleration(&self, s: &MechState, tau: f64) -> [f64; 2] {
        let (sin, _) = s[1].sin_cos();
        let (m11, m12, m22) = self.mass_matrix(s[1]);
        let k = self.ratio();
        let rhs0 = k * tau + self.l * self.r * sin * s[3] * s[3] - self.b4 * s[2];
        let rhs1 = -k * tau - self.b5 * s[3] + self.l * self.g * sin;
        let det = m11 * m22 - m12 * m12;
        [
            (m22 * rhs0 - m12 * rhs1) / det,
            (m11 * rhs1 - m12 * rhs0) / det,
        ]
    }

    /// The time derivative of a state.
    pub fn derivative(&self, s: &MechState, tau: f64) -> MechState {
        let [a0, a1] = self.acceleration(s, tau);
        [s[2], s[3], a0, a1]
    }

    /// Kinetic plus potential energy (zero potential at the ball's centre), J.
    pub fn energy(&self, s: &MechState) -> f64 {
        let (m11, m12, m22) = self.mass_matrix(s[1]);
        let kinetic = 0.5 * (m11 * s[2] * s[2] + 2.0 * m12 * s[2] * s[3] + m22 * s[3] * s[3]);
        kinetic + self.l * self.g * s[1].cos()
    }

    /// One RK4 step of length `h` at a constant torque.
    pub fn rk4(&self, s: &MechState, tau: f64, h: f64) -> MechState {
        let add = |a: &MechState, b: &MechState, k: f64| {
            [
                a[0] + k * b[0],
                a[1] + k * b[1],
                a[2] + k * b[2],
                a[3] + k * b[3],
            ]
        };
        let k1 = self.derivative(s, tau);
        let k2 = self.derivative(&add(s, &k1, h / 2.0), tau);
        let k3 = self.derivative(&add(s, &k2, h / 2.0), tau);
        let k4 = self.derivative(&add(s, &k3, h), tau);
        let mut out = *s;
        for i in 0..4 {
            out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_is_conserved_without_friction_or_input() {
        let mech = PlanarMechanics::new(&PlantParams::default()).frictionless();
        let mut s = [0.0, 5f64.to_radians(), 0.0, 0.0];
        let e0 = mech.energy(&s);
        let mut worst: f64 = 0.0;
        for _ in 0..10_000 {
            s = mech.rk4(&s, 0.0, 1e-3);
            worst = worst.max(((mech.energy(&s) - e0) / e0).abs());
        }
        // The body fell through large angles: the test covers the whole nonlinear model.
        assert!(
            s[1].abs() > 1.0,
            "the body should have fallen, tilt {}",
            s[1]
        );
        assert!(
            worst < 1e-3,
            "energy drifted by {:.2e} of its initial value",
            worst
        );
    }

    #[test]
    fn the_bare_mechanics_have_an_unstable_pole_near_6_4() {
        let mech = PlanarMechanics::new(&PlantParams::default());
        // Small-angle, friction-free: theta'' = (m11 l g / det) theta.
        let (m11, m12, m22) = mech.mass_matrix(0.0);
        let pole = (m11 * mech.l * mech.g / (m11 * m22 - m12 * m12)).sqrt();
        assert!((pole - 6.4).abs() < 0.1, "pole {pole}");
    }
}
