//! The paper's distribution of planar commands to the three motors, and its inverse.
//!
//! The paper orders planar commands `(u_tx, u_ty, u_tz)` by tilt axis: `u_tx` (tilt about x)
//! drives the y plane, `u_ty` drives the x plane, `u_tz` turns the body about the vertical.
//! [`PlanarCommand`] names them by plane so nobody has to remember that.

/// Planar commands, steps/s of the virtual planar wheels.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanarCommand {
    /// The x plane (the paper's `u_ty`).
    pub x: f64,
    /// The y plane (the paper's `u_tx`).
    pub y: f64,
    /// Yaw (the paper's `u_tz`).
    pub yaw: f64,
}

impl PlanarCommand {
    /// In the paper's order `(u_tx, u_ty, u_tz)`.
    pub fn paper_order(&self) -> [f64; 3] {
        [self.y, self.x, self.yaw]
    }

    /// From the paper's order `(u_tx, u_ty, u_tz)`.
    pub fn from_paper_order(u: [f64; 3]) -> Self {
        Self {
            x: u[1],
            y: u[0],
            yaw: u[2],
        }
    }
}

/// The distribution matrix for wheels touching the ball at latitude alpha, 120 deg apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    to_motors: [[f64; 3]; 3],
    to_planar: [[f64; 3]; 3],
}

fn apply(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

fn transpose(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [m[0][i], m[1][i], m[2][i]])
}

impl Kinematics {
    /// The paper's matrix for latitude `alpha` (radians).
    pub fn new(alpha: f64) -> Self {
        let (s, c) = alpha.sin_cos();
        let r3 = 3f64.sqrt();
        let to_motors = [
            [2.0 / c / 3.0, 0.0, 1.0 / s / 3.0],
            [-1.0 / c / 3.0, r3 / c / 3.0, 1.0 / s / 3.0],
            [-1.0 / c / 3.0, -r3 / c / 3.0, 1.0 / s / 3.0],
        ];
        let to_planar = [
            [c, -c / 2.0, -c / 2.0],
            [0.0, r3 * c / 2.0, -r3 * c / 2.0],
            [s, s, s],
        ];
        Self {
            to_motors,
            to_planar,
        }
    }

    /// The paper's matrix (planar in its order to motors).
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        self.to_motors
    }

    /// Motor step rates for planar commands.
    pub fn motors(&self, planar: &PlanarCommand) -> [f64; 3] {
        apply(&self.to_motors, planar.paper_order())
    }

    /// Planar commands from motor step rates.
    pub fn planar(&self, motors: [f64; 3]) -> PlanarCommand {
        PlanarCommand::from_paper_order(apply(&self.to_planar, motors))
    }

    /// Motor torques that produce planar torques (paper order): the transpose of the inverse,
    /// since the power `tau . omega` is the same in both coordinates.
    pub fn motor_torques(&self, planar_torque: [f64; 3]) -> [f64; 3] {
        apply(&transpose(&self.to_planar), planar_torque)
    }

    /// Planar torques (paper order) from motor torques.
    pub fn planar_torques(&self, motor_torque: [f64; 3]) -> [f64; 3] {
        apply(&transpose(&self.to_motors), motor_torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_to_motors_to_planar_round_trips() {
        let kin = Kinematics::new(45f64.to_radians());
        for planar in [
            PlanarCommand {
                x: 1.0,
                y: 0.0,
                yaw: 0.0,
            },
            PlanarCommand {
                x: -350.0,
                y: 1234.5,
                yaw: 17.25,
            },
            PlanarCommand {
                x: 1e4,
                y: -3e3,
                yaw: -2e2,
            },
        ] {
            let back = kin.planar(kin.motors(&planar));
            for (a, b) in back.paper_order().iter().zip(planar.paper_order()) {
                assert!(
                    (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                    "{back:?} vs {planar:?}"
                );
            }
        }
    }

    #[test]
    fn the_matrix_is_the_papers() {
        let m = Kinematics::new(45f64.to_radians()).matrix();
        let c = 45f64.to_radians().cos();
        let s = 45f64.to_radians().sin();
        let r3 = 3f64.sqrt();
        let paper = [
            [2.0 / c, 0.0, 1.0 / s],
            [-1.0 / c, r3 / c, 1.0 / s],
            [-1.0 / c, -r3 / c, 1.0 / s],
        ];
        for i in 0..3 {
            for j in 0..3 {
                assert!((m[i][j] - paper[i][j] / 3.0).abs() < 1e-15, "entry {i},{j}");
            }
        }
    }

    #[test]
    fn torques_map_with_the_same_power() {
        let kin = Kinematics::new(45f64.to_radians());
        let tau = [0.3, -0.2, 0.05];
        let back = kin.planar_torques(kin.motor_torques(tau));
        for i in 0..3 {
            assert!((back[i] - tau[i]).abs() < 1e-12);
        }
    }
}
