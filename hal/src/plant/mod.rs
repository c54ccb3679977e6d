//! The simulated ballbot: two planar models, the yaw axis, the stepper servos, the sensors,
//! the simulated hand that holds the body until the motors are enabled, and fall detection.

mod linear;
mod params;
mod planar;
mod sensors;

pub use linear::LinearModel;
pub use params::{DEFAULT_PLANT_TOML, PlantFileError, PlantParams};
pub use planar::{MechState, PlanarMechanics};
pub use sensors::{Reading, Sensors};

use crate::frame::{MotorCommand, Plane, SensorFrame, SensorStatus};
use crate::kinematics::Kinematics;

/// The true state of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueState {
    /// Per plane `[phi, theta, phi', theta']`.
    pub planes: [MechState; 2],
    /// Yaw angle, rad.
    pub yaw: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
}

/// The simulated plant, stepped one sensor frame at a time.
///
/// A motor command takes effect at the next frame boundary (one sample of transport delay):
/// [`Plant::step`] integrates one frame period with the command delivered before it.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    mech: PlanarMechanics,
    kin: Kinematics,
    servo_gain: f64,
    radians_per_step: f64,
    state: TrueState,
    time_us: u64,
    substeps: u32,
    held: bool,
    fallen: bool,
    applied: MotorCommand,
    pending: MotorCommand,
    since_command: f64,
    timed_out: bool,
    sensors: Sensors,
}

impl Plant {
    /// A plant held upright by the hand, seeded for its sensor noise.
    pub fn new(params: PlantParams, seed: u64) -> Self {
        let mech = PlanarMechanics::new(&params);
        let kin = Kinematics::new(params.wheel.latitude_deg.to_radians());
        // Stiff velocity servo: tau = k (omega_cmd - omega_wheel) with k = J_eff / T, where
        // J_eff is the inertia the motor sees at the upright (1 / (B' M^-1 B)).
        let (m11, m12, m22) = mech.mass_matrix(0.0);
        let det = m11 * m22 - m12 * m12;
        let k = mech.ratio();
        let inverse_inertia = k * k * (m22 + m11 + 2.0 * m12) / det;
        let servo_gain = 1.0 / (inverse_inertia * params.motor.servo_time_constant);
        let mut plant = Self {
            servo_gain,
            radians_per_step: params.radians_per_step(),
            substeps: params.sim.step_hz / params.sim.frame_hz,
            sensors: Sensors::new(&params, seed),
            params,
            mech,
            kin,
            state: TrueState {
                planes: [[0.0; 4]; 2],
                yaw: 0.0,
                yaw_rate: 0.0,
            },
            time_us: 0,
            held: true,
            fallen: false,
            applied: MotorCommand::default(),
            pending: MotorCommand::default(),
            since_command: 0.0,
            timed_out: false,
        };
        plant.hold();
        plant
    }

    /// The parameters the plant was built from.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The lumped planar parameters.
    pub fn mechanics(&self) -> &PlanarMechanics {
        &self.mech
    }

    /// The motor kinematics.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The true state.
    pub fn state(&self) -> &TrueState {
        &self.state
    }

    /// Sets the true state (tests and scenarios); releases the hand.
    pub fn set_state(&mut self, state: TrueState) {
        self.state = state;
        self.held = false;
        self.fallen = false;
    }

    /// Simulated time, us.
    pub fn time_us(&self) -> u64 {
        self.time_us
    }

    /// Whether the hand holds the body.
    pub fn held(&self) -> bool {
        self.held
    }

    /// Whether the body has fallen.
    pub fn fallen(&self) -> bool {
        self.fallen
    }

    /// The ball's position per plane, m.
    pub fn position(&self, plane: Plane) -> f64 {
        self.mech.r * self.state.planes[plane.index()][0]
    }

    /// The body's tilt per plane, rad.
    pub fn tilt(&self, plane: Plane) -> f64 {
        self.state.planes[plane.index()][1]
    }

    /// The ball's speed per plane, m/s.
    pub fn speed(&self, plane: Plane) -> f64 {
        self.mech.r * self.state.planes[plane.index()][2]
    }

    fn hold(&mut self) {
        self.held = true;
        self.fallen = false;
        for plane in Plane::BOTH {
            let s = &mut self.state.planes[plane.index()];
            let theta = self.params.sim.hold_tilt_deg[plane.index()].to_radians();
            // The hand holds the body still at its tilt; the ball keeps its place under it.
            *s = [s[0] - s[1] + theta, theta, 0.0, 0.0];
        }
        self.state.yaw_rate = 0.0;
    }

    /// What the sensors read now.
    pub fn frame(&mut self) -> SensorFrame {
        let reading = self.sensors.read(&self.state.planes, self.state.yaw_rate);
        let mut status = SensorStatus::IMU_OK | SensorStatus::TRACKBALL_OK;
        if self.applied.enable && !self.timed_out {
            status |= SensorStatus::MOTORS_ENABLED;
        }
        if self.held {
            status |= SensorStatus::HELD;
        }
        if self.fallen {
            status |= SensorStatus::FALLEN;
        }
        if self.timed_out {
            status |= SensorStatus::MOTOR_TIMEOUT;
        }
        SensorFrame {
            time_us: self.time_us,
            tilt: reading.tilt,
            tilt_rate: reading.tilt_rate,
            yaw_rate: reading.yaw_rate,
            trackball: reading.trackball,
            status: SensorStatus(status),
        }
    }

    /// Delivers a motor command; it takes effect at the next frame boundary.
    pub fn command(&mut self, command: &MotorCommand) {
        self.pending = *command;
        self.since_command = 0.0;
    }

    /// Integrates one frame period with the command delivered before the last boundary, then
    /// makes the newest command current.
    pub fn step(&mut self) {
        let period = self.params.frame_period();
        let enabled = self.applied.enable && !self.timed_out;
        if self.held && enabled {
            self.held = false;
            self.state.yaw_rate = self.params.yaw.initial_rate_dps.to_radians();
        }
        if !self.held && !self.fallen {
            let h = period / f64::from(self.substeps);
            for _ in 0..self.substeps {
                self.substep(h, enabled);
            }
            let limit = self.params.sim.fall_tilt_deg.to_radians();
            if self
                .state
                .planes
                .iter()
                .any(|s| s[1].abs() > limit || !s[1].is_finite())
            {
                self.fallen = true;
            }
        }
        self.time_us += (period * 1e6).round() as u64;
        // The command that arrived during this frame becomes current at its end.
        self.since_command += period;
        self.timed_out = self.since_command > self.params.motor.timeout + 1e-9;
        self.applied = self.pending;
        let now_enabled = self.applied.enable && !self.timed_out;
        if enabled && !now_enabled {
            // Motors off: the hand catches the body again (a fallen one is picked up).
            self.hold();
        }
    }

    /// The planar servo torques (paper order), saturated per motor.
    fn servo_torques(&self, planes: &[MechState; 2], enabled: bool) -> [f64; 3] {
        if !enabled {
            return [0.0; 3];
        }
        let planar = self.kin.planar(self.applied.step_rate);
        let torque = |plane: Plane, command: f64| {
            let omega = command * self.radians_per_step;
            self.servo_gain * (omega - self.mech.wheel_rate(&planes[plane.index()]))
        };
        let demand = [torque(Plane::Y, planar.y), torque(Plane::X, planar.x), 0.0];
        let limit = self.params.motor.pullout_torque;
        let motors = self
            .kin
            .motor_torques(demand)
            .map(|t| t.clamp(-limit, limit));
        self.kin.planar_torques(motors)
    }

    fn derivative(&self, planes: &[MechState; 2], enabled: bool) -> [MechState; 2] {
        let tau = self.servo_torques(planes, enabled);
        [
            self.mech.derivative(&planes[0], tau[1]),
            self.mech.derivative(&planes[1], tau[0]),
        ]
    }

    fn substep(&mut self, h: f64, enabled: bool) {
        let s = self.state.planes;
        let add = |a: &[MechState; 2], b: &[MechState; 2], k: f64| {
            let mut out = *a;
            for p in 0..2 {
                for i in 0..4 {
                    out[p][i] += k * b[p][i];
                }
            }
            out
        };
        let k1 = self.derivative(&s, enabled);
        let k2 = self.derivative(&add(&s, &k1, h / 2.0), enabled);
        let k3 = self.derivative(&add(&s, &k2, h / 2.0), enabled);
        let k4 = self.derivative(&add(&s, &k3, h), enabled);
        for p in 0..2 {
            for i in 0..4 {
                self.state.planes[p][i] +=
                    h / 6.0 * (k1[p][i] + 2.0 * k2[p][i] + 2.0 * k3[p][i] + k4[p][i]);
            }
        }
        // Yaw: with the motors on, the body turns at the rate the wheels set (the ball is held
        // by the floor); with them off it coasts down. Exact first-order step.
        let target = if enabled {
            let yaw_command = self.kin.planar(self.applied.step_rate).yaw;
            -yaw_command * self.radians_per_step * self.params.wheel.radius / self.mech.r
        } else {
            0.0
        };
        let tc = if enabled {
            self.params.motor.servo_time_constant
        } else {
            self.params.yaw.time_constant
        };
        let decay = (-h / tc).exp();
        let rate0 = self.state.yaw_rate;
        self.state.yaw_rate = target + (rate0 - target) * decay;
        self.state.yaw += target * h + (rate0 - target) * tc * (1.0 - decay);
    }

    /// The plant's linearization at the upright for a plane, in the autopilot's units: state
    /// `[pos m, tilt rad, pos' m/s, tilt' rad/s]`, input the planar command in steps/s.
    pub fn linearize(&self) -> LinearModel {
        LinearModel::analytic(&self.mech, self.servo_gain, self.radians_per_step)
    }

    /// The same by central finite differences of the nonlinear model (a check).
    pub fn linearize_numerically(&self) -> LinearModel {
        LinearModel::numeric(&self.mech, self.servo_gain, self.radians_per_step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enabled_command(time_us: u64, x: f64) -> MotorCommand {
        let kin = Kinematics::new(45f64.to_radians());
        MotorCommand {
            time_us,
            step_rate: kin.motors(&crate::kinematics::PlanarCommand {
                x,
                y: 0.0,
                yaw: 0.0,
            }),
            enable: true,
        }
    }

    #[test]
    fn the_hand_holds_until_the_motors_are_enabled() {
        let mut params = PlantParams::default();
        params.sim.hold_tilt_deg = [2.0, 0.0];
        let mut plant = Plant::new(params, 1);
        for _ in 0..100 {
            plant.command(&MotorCommand::stop(plant.time_us()));
            plant.step();
        }
        assert!(plant.held());
        assert!(plant.frame().status.has(SensorStatus::HELD));
        // Enabled, but with nothing to balance it, the body falls and the plant says so.
        for _ in 0..1000 {
            let t = plant.time_us();
            plant.command(&enabled_command(t, 0.0));
            plant.step();
        }
        assert!(!plant.held());
        assert!(plant.fallen());
        assert!(plant.frame().status.has(SensorStatus::FALLEN));
        // Motors off: the hand picks it up again.
        plant.command(&MotorCommand::stop(plant.time_us()));
        plant.step();
        plant.step();
        assert!(plant.held() && !plant.fallen());
    }

    #[test]
    fn a_command_takes_effect_one_frame_later() {
        let mut a = Plant::new(PlantParams::default(), 1);
        a.set_state(a.state);
        a.applied = enabled_command(0, 0.0);
        a.command(&enabled_command(0, 500.0));
        a.step();
        // During the first frame the old (zero) command ran: the body still sits still.
        assert!(a.speed(Plane::X).abs() < 1e-12);
        a.step();
        assert!(a.speed(Plane::X) > 0.0);
    }

    #[test]
    fn the_motors_stop_when_commands_stop() {
        let mut plant = Plant::new(PlantParams::default(), 1);
        plant.command(&enabled_command(0, 0.0));
        plant.step();
        for _ in 0..20 {
            plant.step();
        }
        assert!(plant.frame().status.has(SensorStatus::MOTOR_TIMEOUT));
        assert!(
            plant.held(),
            "the hand catches the body when the motors stop"
        );
    }
}
