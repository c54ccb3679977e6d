//! The deterministic control core: given a sensor frame and the commands that arrived since the
//! last tick, it returns the motor command, telemetry and events. No I/O, no clock (time comes
//! in with the frame), no threads, no allocation.
//!
//! This module is the wiring: [`Core::tick_with`] runs the pipeline of `docs/architecture.md`
//! (clock, validate, condition, commands, failsafes, controller, limit, motors) as named steps.
//! The steps live in files of their own ideas: the settings from the parameters in `gains.rs`,
//! the commander in `commands.rs`, the failsafes in `failsafes.rs`, the mode controllers in
//! `controllers.rs`, the telemetry in `telemetry.rs`; the control laws themselves are the plain
//! structs of [`crate::control`].

mod clock;
mod commands;
mod controllers;
mod failsafes;
mod gains;
mod telemetry;

pub use clock::{ClockStep, VehicleClock};
pub use failsafes::BoardFaults;
pub use telemetry::Telemetry;

pub use crate::identify::excitation::Excitation;
pub use crate::mpc::tracking::MpcStep;

use hal::{Kinematics, MotorCommand, PlanarCommand, Plane, SensorFrame};

use crate::conditioning::{Conditioner, PlanarStates};
use crate::control::{DoubleLoop, DoubleLoopGains, StateFeedback, YawDamper};
use crate::design::LqrDesign;
use crate::mode::{Command, Events, FailsafeKind, Mode, Outcome};
use crate::mpc::DualModeMpc;
use crate::mpc::reference::Reference;
use crate::mpc::tracking::Tracker;
use crate::params::{P, Params};
use gains::Settings;

/// The result of a tick.
#[derive(Debug, Clone, Copy)]
pub struct TickOutput {
    /// To the motors.
    pub motor: MotorCommand,
    /// To the log and the ground station.
    pub telemetry: Telemetry,
    /// What happened.
    pub events: Events,
}

/// The control core.
#[derive(Debug)]
pub struct Core {
    params: Params,
    settings: Settings,
    kinematics: Kinematics,
    conditioner: Conditioner,
    balance: [DoubleLoop; 2],
    feedback: [StateFeedback; 2],
    lqr: [Option<LqrDesign>; 2],
    yaw: YawDamper,
    mode: Mode,
    armed: bool,
    clock: VehicleClock,
    faults: BoardFaults,
    frames_since_fault: [u32; 2],
    bad_inputs: u32,
    /// The position the LQR holds per plane, m.
    hold: [f64; 2],
    last_states: PlanarStates,
    excitation: Option<Excitation>,
    last_d: [f64; 2],
    recording: bool,
    tracking: Tracker,
    gcs_last_us: Option<u64>,
    gcs_lost: bool,
}

impl Core {
    /// A core with parameters, disarmed. The wheel geometry is `WHEEL_LAT_DEG`.
    pub fn new(params: Params) -> Self {
        Self {
            settings: Settings::new(&params),
            kinematics: Kinematics::new(params.get(P::WHEEL_LAT_DEG).to_radians()),
            params,
            conditioner: Conditioner::default(),
            balance: Default::default(),
            feedback: Default::default(),
            lqr: [None, None],
            yaw: YawDamper,
            mode: Mode::Idle,
            armed: false,
            clock: VehicleClock::default(),
            faults: BoardFaults::default(),
            frames_since_fault: [u32::MAX; 2],
            bad_inputs: 0,
            hold: [0.0; 2],
            last_states: [[0.0; 4]; 2],
            excitation: None,
            last_d: [0.0; 2],
            recording: false,
            tracking: Tracker::default(),
            gcs_last_us: None,
            gcs_lost: false,
        }
    }

    /// Installs (or removes) the MPC of a plane. Call between ticks (it holds the QP).
    pub fn set_mpc(&mut self, plane: Plane, mpc: Option<DualModeMpc>) {
        self.tracking.set_mpc(plane.index(), mpc);
    }

    /// The MPC of a plane.
    pub fn mpc(&self, plane: Plane) -> Option<&DualModeMpc> {
        self.tracking.mpc(plane.index())
    }

    /// The last MPC solve of a plane.
    pub fn last_mpc(&self, plane: Plane) -> Option<MpcStep> {
        self.tracking.last(plane.index())
    }

    /// Where TRACK measures its reference from (the position at TRACK's start).
    pub fn track_origin(&self) -> [f64; 2] {
        self.tracking.origin()
    }

    /// The reference now being tracked (relative to [`Core::track_origin`]).
    pub fn reference(&self) -> Reference {
        self.tracking.reference()
    }

    /// Tests: treat every MPC solve as failed (feature `test-hooks`).
    #[cfg(any(test, feature = "test-hooks"))]
    pub fn force_mpc_failure(&mut self, on: bool) {
        self.tracking.force_failure(on);
    }

    /// The running (or last started) IDENTIFY.
    pub fn excitation(&self) -> Option<&Excitation> {
        self.excitation.as_ref()
    }

    /// The gains BALANCE (and IDENTIFY) run now, the same for both planes.
    pub fn balance_gains(&self) -> DoubleLoopGains {
        self.settings.controllers.balance
    }

    /// The limit on each planar command (`BAL_U_MAX`), steps/s.
    pub fn command_limit(&self) -> f64 {
        self.settings.controllers.u_max
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Whether armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The LQR design of a plane, if a model is installed.
    pub fn lqr(&self, plane: Plane) -> Option<&LqrDesign> {
        self.lqr[plane.index()].as_ref()
    }

    /// The conditioned states of the last tick.
    pub fn states(&self) -> &PlanarStates {
        &self.last_states
    }

    /// Installs (or with `None` removes) the LQR design of a plane. Call between ticks.
    pub fn set_lqr(&mut self, plane: Plane, design: Option<LqrDesign>) {
        self.lqr[plane.index()] = design;
        self.feedback[plane.index()].reset();
        if design.is_none() && matches!(self.mode, Mode::Lqr | Mode::Track) {
            self.set_mode(Mode::Balance, &mut Events::default());
        }
    }

    /// The vehicle time a frame would get (see [`VehicleClock`]), us, without taking it: the
    /// runtime's clock for the schedule and the run's duration.
    pub fn vehicle_time_us(&self, frame: &SensorFrame) -> u64 {
        let s = &self.settings;
        self.clock
            .peek(frame.time_us, s.period_us(), s.failsafes.clock_jump_us)
            .0
    }

    /// One control tick.
    pub fn tick(&mut self, frame: &SensorFrame, commands: &[Command]) -> TickOutput {
        self.tick_with(frame, commands, &mut [])
    }

    /// One control tick that also says what became of each command: `outcomes[i]` is the
    /// outcome of `commands[i]` (as far as `outcomes` reaches).
    pub fn tick_with(
        &mut self,
        frame: &SensorFrame,
        commands: &[Command],
        outcomes: &mut [Outcome],
    ) -> TickOutput {
        let mut events = Events::default();
        // Everything below runs on vehicle time; the motor command answers the board's time.
        let board_us = frame.time_us;
        let (frame, dt) = self.advance_clock(frame, &mut events);
        let frame = &frame;
        if !self.validate(frame, commands, outcomes, &mut events) {
            return self.zero_command(board_us, frame, dt, events);
        }
        let states = self.condition(frame, dt, &mut events);
        self.carry_out_all(commands, outcomes, frame, &mut events);
        self.check_failsafes(frame, &states, &mut events);
        self.advance_excitation(frame.time_us, &mut events);
        let (planar, yaw) = self.control(frame, &states, dt);
        let (planar, yaw) = self.limit(planar, yaw, &mut events);
        self.motors(board_us, frame, planar, yaw, dt, events)
    }

    /// The frame on vehicle time and the tick's `dt`, s (clamped to a quarter to twice the
    /// loop period); a board clock that went back or jumped is a board fault.
    fn advance_clock(&mut self, frame: &SensorFrame, events: &mut Events) -> (SensorFrame, f64) {
        let s = self.settings;
        let (vehicle_us, step) =
            self.clock
                .take(frame.time_us, s.period_us(), s.failsafes.clock_jump_us);
        for count in &mut self.frames_since_fault {
            *count = count.saturating_add(1);
        }
        let dt = match step {
            ClockStep::Steady { step_us } => {
                (step_us as f64 * 1e-6).clamp(0.25 * s.period, 2.0 * s.period)
            }
            ClockStep::Back { .. } => {
                self.faults.clock_back += 1;
                self.board_fault(FailsafeKind::ClockBack, events);
                s.period
            }
            ClockStep::Jump { .. } => {
                self.faults.clock_jump += 1;
                self.board_fault(FailsafeKind::ClockJump, events);
                s.period
            }
            ClockStep::First | ClockStep::Repeated | ClockStep::Resumed => s.period,
        };
        let frame = SensorFrame {
            time_us: vehicle_us,
            ..*frame
        };
        (frame, dt)
    }

    /// The conditioned states of the frame; a trackball reading that jumped is a board fault.
    fn condition(&mut self, frame: &SensorFrame, dt: f64, events: &mut Events) -> PlanarStates {
        let states = self
            .conditioner
            .update(&self.settings.conditioning, frame, dt, !self.armed);
        self.last_states = states;
        if self.conditioner.jumped().contains(&true) {
            self.board_fault(FailsafeKind::TrackballJump, events);
        }
        states
    }

    /// The commands within `BAL_U_MAX` (a non-finite one zeroed), which the LQR remembers as
    /// sent.
    fn limit(&mut self, planar: [f64; 2], yaw: f64, events: &mut Events) -> ([f64; 2], f64) {
        let (mut planar, mut yaw) = (planar, yaw);
        self.zero_non_finite(&mut planar, &mut yaw, events);
        let u_max = self.settings.controllers.u_max;
        for (i, u) in planar.iter_mut().enumerate() {
            *u = u.clamp(-u_max, u_max);
            self.feedback[i].sent(*u);
        }
        (planar, yaw.clamp(-u_max, u_max))
    }

    /// Whether the motors run: armed and not FALLEN.
    fn motors_enabled(&self) -> bool {
        self.armed && self.mode != Mode::Fallen
    }

    /// The motors' step rates of the limited commands (zero unless enabled), and the tick's
    /// output.
    fn motors(
        &self,
        board_us: u64,
        frame: &SensorFrame,
        planar: [f64; 2],
        yaw: f64,
        dt: f64,
        events: Events,
    ) -> TickOutput {
        let enable = self.motors_enabled();
        let step_rate = if enable {
            self.kinematics.motors(&PlanarCommand {
                x: planar[0],
                y: planar[1],
                yaw,
            })
        } else {
            [0.0; 3]
        };
        TickOutput {
            motor: MotorCommand {
                time_us: board_us,
                step_rate,
                enable,
            },
            telemetry: self.telemetry(frame, planar, yaw, dt),
            events,
        }
    }

    /// A tick whose frame was not finite: the controllers keep their state, the motors get zero
    /// speed.
    fn zero_command(
        &self,
        board_us: u64,
        frame: &SensorFrame,
        dt: f64,
        events: Events,
    ) -> TickOutput {
        TickOutput {
            motor: MotorCommand {
                time_us: board_us,
                step_rate: [0.0; 3],
                enable: self.motors_enabled(),
            },
            telemetry: self.telemetry(frame, [0.0; 2], 0.0, dt),
            events,
        }
    }
}

#[cfg(test)]
mod failsafe_tests;
#[cfg(test)]
mod fault_tests;
#[cfg(test)]
mod tests;
