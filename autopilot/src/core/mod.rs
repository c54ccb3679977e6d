//! The deterministic control core: given a sensor frame and the commands that arrived since the
//! last tick, it returns the motor command, telemetry and events. No I/O, no clock (time comes
//! in with the frame), no threads, no allocation. This file is the thin wiring layer: params to
//! gains, `dt` checks, resets on arm and disarm, the commander and the failsafes; the control
//! laws themselves are the plain structs of [`crate::control`].

mod clock;

pub use clock::{ClockStep, VehicleClock};

use hal::{Kinematics, MotorCommand, PlanarCommand, Plane, SensorFrame, SensorStatus};

use crate::conditioning::{Conditioner, ConditioningSettings, PlanarStates};
use crate::control::{DoubleLoop, DoubleLoopGains, InnerLoop, PidGains, StateFeedback, YawDamper};
use crate::design::LqrDesign;
pub use crate::identify::excitation::Excitation;
use crate::identify::excitation::{ExcitationAt, ExcitationSettings};
use crate::identify::multisine::{self, Phases};
use crate::mode::{Command, Event, Events, FailsafeAction, FailsafeKind, Mode, Outcome};
use crate::mpc::DualModeMpc;
use crate::mpc::reference::{Reference, SpeedBound};
pub use crate::mpc::tracking::MpcStep;
use crate::mpc::tracking::{PlaneLoop, Tracker};
use crate::params::{P, Params};

/// Gains derived from the parameters (rebuilt when a parameter changes).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Gains {
    conditioning: ConditioningSettings,
    balance: DoubleLoopGains,
    yaw: f64,
    u_max: f64,
    arm_tilt: f64,
    fs_tilt: f64,
    /// In TRACK the LQR acts on the state estimate (`MPC_EST = 2`).
    lqr_on_estimate: bool,
    nan_ticks: u32,
    gcs_timeout_us: u64,
    gcs_action: u32,
    clock_jump_us: u64,
    clock_action: u32,
    period: f64,
    excitation: ExcitationSettings,
}

impl Gains {
    fn new(p: &Params) -> Self {
        let inner = if p.get(P::BAL_INNER) >= 0.5 {
            InnerLoop::P(p.get(P::ID_KP))
        } else {
            InnerLoop::Pid(PidGains {
                kp: p.get(P::BAL_KP),
                ki: p.get(P::BAL_KI),
                kd: p.get(P::BAL_KD),
                integral_limit: p.get(P::BAL_I_MAX),
            })
        };
        Self {
            conditioning: ConditioningSettings {
                ball_radius: p.get(P::BALL_RADIUS),
                counts_per_metre: p.get(P::TRK_CPI) / 0.0254,
                max_speed: p.get(P::TRK_MAX_SPEED),
                tilt_offset: [
                    p.get(P::CAL_TILT_X).to_radians(),
                    p.get(P::CAL_TILT_Y).to_radians(),
                ],
                gyro_calibration: p.get(P::CAL_GYRO) >= 0.5,
                lpf_tilt_hz: p.get(P::LPF_TILT_HZ),
                lpf_rate_hz: p.get(P::LPF_RATE_HZ),
                lpf_speed_hz: p.get(P::LPF_SPEED_HZ),
            },
            balance: DoubleLoopGains {
                k: [
                    p.get(P::BAL_K_Y),
                    p.get(P::BAL_K_TH),
                    p.get(P::BAL_K_YD),
                    p.get(P::BAL_K_THD),
                ],
                inner,
            },
            yaw: p.get(P::YAW_K),
            u_max: p.get(P::BAL_U_MAX),
            arm_tilt: p.get(P::ARM_TILT_DEG).to_radians(),
            fs_tilt: p.get(P::FS_TILT_DEG).to_radians(),
            lqr_on_estimate: p.get(P::MPC_EST) >= 1.5,
            nan_ticks: p.get(P::FS_NAN_TICKS) as u32,
            gcs_timeout_us: (p.get(P::FS_GCS_TO) * 1e6) as u64,
            gcs_action: p.get(P::FS_GCS_ACT).round() as u32,
            clock_jump_us: (p.get(P::FS_CLK_JUMP) * 1e6 / p.get(P::LOOP_HZ)).round() as u64,
            clock_action: p.get(P::FS_CLK_ACT).round() as u32,
            period: p.loop_period(),
            excitation: ExcitationSettings {
                alpha: p.get(P::ID_ALPHA),
                planes: crate::params::id_planes_of(p.get(P::ID_PLANES)),
                length: p.get(P::ID_PERIODS).round() * multisine::PERIOD,
                lead_in: p.get(P::ID_LEAD_S),
                designed: p.get(P::ID_DESIGN) >= 0.5,
                phases: if p.get(P::ID_PHASES) >= 0.5 {
                    Phases::Schroeder
                } else {
                    Phases::Zero
                },
            },
        }
    }
}

/// What one tick produced, for the log and the ground station.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry {
    /// Vehicle time of the frame (the board's clock made monotone, [`VehicleClock`]), us.
    pub time_us: u64,
    /// Mode.
    pub mode: Mode,
    /// Armed.
    pub armed: bool,
    /// Conditioned states per plane `[pos, tilt, pos', tilt']`.
    pub states: PlanarStates,
    /// Position reference per plane, m.
    pub position_ref: [f64; 2],
    /// Planar commands per plane, steps/s.
    pub planar: [f64; 2],
    /// Yaw command, steps/s.
    pub yaw_command: f64,
    /// The yaw rate, rad/s.
    pub yaw_rate: f64,
    /// The speed reference of the double loop per plane, m/s.
    pub speed_ref: [f64; 2],
    /// `dt` used, s.
    pub dt: f64,
    /// The excitation `d` added to the speed error per plane, m/s.
    pub excitation: [f64; 2],
    /// IDENTIFY is recording this tick.
    pub recording: bool,
    /// The inner loop's speed error (with `d`) per plane, m/s.
    pub inner_error: [f64; 2],
    /// The inner PID's integral per plane, m.
    pub inner_integral: [f64; 2],
    /// The MPC's raw input per plane (held between solves), steps/s.
    pub mpc_raw: [f64; 2],
    /// The MPC's input after the Butterworth low-pass (what is added to the LQR), steps/s.
    pub mpc_filtered: [f64; 2],
    /// The position reference now, per plane, m.
    pub reference: [f64; 2],
    /// In TRACK on a waypoint path: how many waypoints the reference has reached.
    pub waypoints_reached: u8,
}

/// Faults of the board's frames the core has seen since it started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct BoardFaults {
    /// Frames whose board clock went back.
    pub clock_back: u64,
    /// Frames whose board clock jumped forward past `FS_CLK_JUMP` frames.
    pub clock_jump: u64,
    /// Trackball readings (per plane) that jumped past `TRK_MAX_SPEED`, taken as no motion.
    pub trackball_jump: u64,
}

/// Faults of one kind within this many frames of the last are counted but not reported again
/// (a board that keeps failing must not flood the events).
const FAULT_QUIET_FRAMES: u32 = 200;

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
    gains: Gains,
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
    position_ref: [f64; 2],
    last_states: PlanarStates,
    excitation: Option<Excitation>,
    last_d: [f64; 2],
    recording: bool,
    tracking: Tracker,
    gcs_last_us: Option<u64>,
    gcs_lost: bool,
}

/// A failsafe action parameter (`FS_GCS_ACT`, `FS_CLK_ACT`): 0 report, 1 hold, 2 disarm.
fn configured_action(code: u32) -> FailsafeAction {
    match code {
        0 => FailsafeAction::Report,
        1 => FailsafeAction::Hold,
        _ => FailsafeAction::Disarm,
    }
}

fn finite_frame(frame: &SensorFrame) -> bool {
    frame
        .tilt
        .iter()
        .chain(frame.tilt_rate.iter())
        .all(|v| v.is_finite())
        && frame.yaw_rate.is_finite()
}

impl Core {
    /// A core with parameters, disarmed. The wheel geometry is `WHEEL_LAT_DEG`.
    pub fn new(params: Params) -> Self {
        Self {
            gains: Gains::new(&params),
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
            position_ref: [0.0; 2],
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
        self.gains.balance
    }

    /// The limit on each planar command (`BAL_U_MAX`), steps/s.
    pub fn command_limit(&self) -> f64 {
        self.gains.u_max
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

    /// Whether every plane with an LQR has its MPC (a plane without an LQR keeps the double
    /// loop in LQR and TRACK).
    fn mpc_ready(&self) -> bool {
        self.tracking
            .ready([self.lqr[0].is_some(), self.lqr[1].is_some()])
    }

    fn model_accepted(&self) -> bool {
        self.lqr.iter().any(|d| d.is_some_and(|d| d.stabilises()))
    }

    fn set_mode(&mut self, to: Mode, events: &mut Events) {
        if self.mode != to {
            events.push(Event::ModeChanged {
                from: self.mode,
                to,
            });
            // Entering a mode starts its controllers afresh; LQR holds where it is.
            if matches!(to, Mode::Balance | Mode::Identify) {
                self.balance.iter_mut().for_each(DoubleLoop::reset);
            }
            if matches!(to, Mode::Lqr | Mode::Track) {
                if !matches!(self.mode, Mode::Lqr | Mode::Track) {
                    self.tracking.reset_estimates();
                }
                self.feedback.iter_mut().for_each(StateFeedback::reset);
                for i in 0..2 {
                    self.position_ref[i] = self.last_states[i][0];
                }
            }
            if to == Mode::Track {
                let fc = self.params.get(P::MPC_LPF_HZ);
                self.tracking
                    .start(self.position_ref, fc, 1.0 / self.gains.period);
            }
            self.mode = to;
        }
    }

    fn disarm(&mut self, events: &mut Events) {
        self.set_mode(Mode::Idle, events);
        self.armed = false;
        self.conditioner.disarm();
    }

    /// Whether `mode` may be entered now, and why not.
    fn can_enter(&self, mode: Mode) -> Result<(), Outcome> {
        if !self.armed && mode != Mode::Idle {
            return Err(Outcome::NotNow("arm first"));
        }
        // IDLE is a disarm, which is what ends the FALLEN latch.
        if self.mode == Mode::Fallen && mode != Mode::Idle {
            return Err(Outcome::NotNow("FALLEN is latched: disarm first"));
        }
        match mode {
            Mode::Idle | Mode::Balance => Ok(()),
            Mode::Identify if self.mode != Mode::Balance => {
                Err(Outcome::NotNow("IDENTIFY starts from BALANCE"))
            }
            Mode::Identify => Ok(()),
            Mode::Lqr if !self.model_accepted() => {
                Err(Outcome::NotNow("LQR needs an accepted model"))
            }
            Mode::Lqr => Ok(()),
            Mode::Track if !self.model_accepted() => {
                Err(Outcome::NotNow("TRACK needs an accepted model"))
            }
            Mode::Track if !self.mpc_ready() => Err(Outcome::NotNow(
                "TRACK needs the MPC of every plane with a model",
            )),
            Mode::Track => Ok(()),
            Mode::Fallen => Err(Outcome::Denied("FALLEN is entered by the failsafe only")),
        }
    }

    fn handle(&mut self, command: Command, frame: &SensorFrame, events: &mut Events) -> Outcome {
        let outcome = match self.carry_out(command, frame, events) {
            Ok(()) => Outcome::Accepted,
            Err(refusal) => refusal,
        };
        match outcome {
            // Heartbeats arrive every second from each ground station: not worth an event.
            _ if command == Command::GcsHeartbeat => {}
            Outcome::Accepted => events.push(Event::Accepted(command)),
            Outcome::Denied(why) | Outcome::NotNow(why) => {
                events.push(Event::Refused(command, why))
            }
        }
        outcome
    }

    fn carry_out(
        &mut self,
        command: Command,
        frame: &SensorFrame,
        events: &mut Events,
    ) -> Result<(), Outcome> {
        match command {
            Command::Arm => {
                if self.armed {
                    return Err(Outcome::Denied("already armed"));
                }
                if !frame.status.has(SensorStatus::IMU_OK) {
                    return Err(Outcome::NotNow("the IMU reports no valid sample"));
                }
                if frame.tilt.iter().any(|t| t.abs() > self.gains.arm_tilt) {
                    return Err(Outcome::NotNow(
                        "the body is not near upright (see ARM_TILT_DEG)",
                    ));
                }
                self.armed = true;
                self.conditioner.arm();
                self.last_states = *self.conditioner.states();
                self.set_mode(Mode::Balance, events);
            }
            Command::Disarm => {
                if !self.armed {
                    return Err(Outcome::Denied("not armed"));
                }
                self.disarm(events);
            }
            Command::SetMode(mode) => {
                self.can_enter(mode)?;
                match mode {
                    Mode::Idle => self.disarm(events),
                    Mode::Identify => {
                        self.excitation =
                            Some(Excitation::start(&self.gains.excitation, frame.time_us));
                        self.set_mode(mode, events);
                    }
                    _ => self.set_mode(mode, events),
                }
            }
            Command::SetParam(p, value) => {
                if p == P::WHEEL_LAT_DEG && self.armed {
                    return Err(Outcome::NotNow(
                        "the wheel geometry can only change while disarmed",
                    ));
                }
                // As `Params::set_checked`, without its message (the tick does not allocate).
                let old = self.params.get(p);
                if self.params.set(p, value).is_err() {
                    return Err(Outcome::Denied("value out of the parameter's range"));
                }
                if let Some(rule) = crate::params::rules::broken_by(&self.params, p) {
                    let _ = self.params.set(p, old);
                    return Err(Outcome::Denied(rule.text));
                }
                self.gains = Gains::new(&self.params);
                if p == P::WHEEL_LAT_DEG {
                    self.kinematics = Kinematics::new(value.to_radians());
                }
                if p.shapes_design() {
                    events.push(Event::RedesignNeeded);
                }
            }
            Command::SetReference(reference) => {
                if self.mode != Mode::Track {
                    // Entering TRACK starts with a hold, so a reference kept from before would be
                    // dropped there: say so now instead.
                    return Err(Outcome::NotNow(
                        "references are followed in TRACK: switch to TRACK first (it holds position)",
                    ));
                }
                if let Some(problem) = reference.problem() {
                    return Err(Outcome::Denied(problem));
                }
                let (reference, slowed) = reference
                    .within_speed_bound(&self.speed_bound())
                    .map_err(Outcome::Denied)?;
                self.tracking.set_reference(reference);
                if let Some(slowed) = slowed {
                    events.push(Event::ReferenceSlowed(slowed));
                }
            }
            Command::FlyPath(path) => {
                // TRACK measures its reference from where it started; a path in the local frame
                // is moved into that frame (entering TRACK here starts it at the ball).
                let origin = if self.mode == Mode::Track {
                    self.tracking.origin()
                } else {
                    [self.last_states[0][0], self.last_states[1][0]]
                };
                // The path leaves TRACK_LEAD after it was given, as every reference does: the MPC
                // sees it coming.
                let lead = crate::mpc::tracking::TRACK_LEAD;
                let relative = crate::mpc::tracking::relative_path(
                    &path,
                    origin,
                    [self.last_states[0][0], self.last_states[1][0]],
                    frame.time_us as f64 * 1e-6 + lead,
                )
                .map_err(|_| Outcome::Denied("the path is not one TRACK can follow"))?;
                if self.mode != Mode::Track {
                    self.can_enter(Mode::Track)?;
                }
                let (reference, slowed) = Reference::Waypoints(relative)
                    .within_speed_bound(&self.speed_bound())
                    .map_err(Outcome::Denied)?;
                if self.mode != Mode::Track {
                    self.set_mode(Mode::Track, events);
                }
                self.tracking.set_reference(reference);
                if let Some(slowed) = slowed {
                    events.push(Event::ReferenceSlowed(slowed));
                }
            }
            Command::SetPositionRef(plane, pos) => {
                if !pos.is_finite() {
                    return Err(Outcome::Denied("the position reference must be finite"));
                }
                self.position_ref[plane.index()] = pos;
            }
            Command::GcsHeartbeat => {
                self.gcs_last_us = Some(frame.time_us);
                self.gcs_lost = false;
            }
            Command::Terminate => {
                if self.armed && self.mode != Mode::Fallen {
                    events.push(Event::Failsafe(
                        FailsafeKind::Terminated,
                        FailsafeAction::MotorsOff,
                    ));
                    self.set_mode(Mode::Fallen, events);
                }
            }
        }
        Ok(())
    }

    /// How fast a commanded reference may ask the ball to go.
    fn speed_bound(&self) -> SpeedBound {
        SpeedBound {
            speed_max: self.params.get(P::MPC_SPEED_MAX),
            speed_fraction: self.params.get(P::MPC_REF_SPEED),
            acceleration_max: self.params.get(P::MPC_REF_ACC),
            leg_acceleration: self.params.get(P::MIS_ACC),
        }
    }

    /// The ground-station failsafe: no heartbeat for `FS_GCS_TO` once one was seen.
    fn check_gcs(&mut self, time_us: u64, events: &mut Events) {
        let g = self.gains;
        let Some(last) = self.gcs_last_us else {
            return;
        };
        if g.gcs_timeout_us == 0
            || self.gcs_lost
            || !self.armed
            || time_us.saturating_sub(last) <= g.gcs_timeout_us
        {
            return;
        }
        self.gcs_lost = true;
        let action = configured_action(g.gcs_action);
        events.push(Event::Failsafe(FailsafeKind::GcsLost, action));
        self.fail_safe(action, events);
    }

    /// Carries out a configured failsafe action (report, hold, disarm).
    fn fail_safe(&mut self, action: FailsafeAction, events: &mut Events) {
        match action {
            FailsafeAction::Hold if self.mode != Mode::Fallen => {
                let hold = if self.model_accepted() {
                    Mode::Lqr
                } else {
                    Mode::Balance
                };
                self.set_mode(hold, events);
            }
            FailsafeAction::Disarm => self.disarm(events),
            _ => {}
        }
    }

    /// A fault of the board's frames: counted, reported unless one of its kind was within
    /// [`FAULT_QUIET_FRAMES`]; armed, a failsafe with the configured action (`FS_CLK_ACT` for
    /// the clock), else reported only.
    fn board_fault(&mut self, kind: FailsafeKind, events: &mut Events) {
        let (slot, action) = match kind {
            FailsafeKind::TrackballJump => (1, FailsafeAction::Report),
            _ => (0, configured_action(self.gains.clock_action)),
        };
        let quiet = self.frames_since_fault[slot] < FAULT_QUIET_FRAMES;
        self.frames_since_fault[slot] = 0;
        if quiet {
            return;
        }
        let action = if self.armed {
            action
        } else {
            FailsafeAction::Report
        };
        events.push(Event::Failsafe(kind, action));
        self.fail_safe(action, events);
    }

    /// The faults of the board's frames seen so far.
    pub fn board_faults(&self) -> BoardFaults {
        BoardFaults {
            trackball_jump: self.conditioner.jumps(),
            ..self.faults
        }
    }

    /// The vehicle time a frame would get (see [`VehicleClock`]), us, without taking it: the
    /// runtime's clock for the schedule and the run's duration.
    pub fn vehicle_time_us(&self, frame: &SensorFrame) -> u64 {
        let g = &self.gains;
        self.clock
            .peek(
                frame.time_us,
                (g.period * 1e6).round() as u64,
                g.clock_jump_us,
            )
            .0
    }

    /// Sensor frames stopped: motors stop and the core disarms. Returns the stop command.
    pub fn frames_lost(&mut self, time_us: u64) -> (MotorCommand, Events) {
        let mut events = Events::default();
        if self.armed {
            events.push(Event::Failsafe(
                FailsafeKind::HalTimeout,
                FailsafeAction::Disarm,
            ));
            self.disarm(&mut events);
        }
        self.clock.frames_lost();
        (MotorCommand::stop(time_us), events)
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
        let g = self.gains;
        // Everything below runs on vehicle time; the motor command answers the board's time.
        let board_us = frame.time_us;
        let (vehicle_us, step) =
            self.clock
                .take(board_us, (g.period * 1e6).round() as u64, g.clock_jump_us);
        let frame = &SensorFrame {
            time_us: vehicle_us,
            ..*frame
        };
        for count in &mut self.frames_since_fault {
            *count = count.saturating_add(1);
        }
        let dt = match step {
            ClockStep::Steady { step_us } => {
                (step_us as f64 * 1e-6).clamp(0.25 * g.period, 2.0 * g.period)
            }
            ClockStep::Back { .. } => {
                self.faults.clock_back += 1;
                self.board_fault(FailsafeKind::ClockBack, &mut events);
                g.period
            }
            ClockStep::Jump { .. } => {
                self.faults.clock_jump += 1;
                self.board_fault(FailsafeKind::ClockJump, &mut events);
                g.period
            }
            ClockStep::First | ClockStep::Repeated | ClockStep::Resumed => g.period,
        };

        if !finite_frame(frame) {
            self.bad_inputs += 1;
            if self.bad_inputs == 1 {
                events.push(Event::Failsafe(
                    FailsafeKind::NonFiniteInput,
                    FailsafeAction::ZeroCommand,
                ));
            }
            if self.armed && self.bad_inputs >= g.nan_ticks {
                events.push(Event::Failsafe(
                    FailsafeKind::NonFiniteInput,
                    FailsafeAction::Disarm,
                ));
                self.disarm(&mut events);
            }
            // Commands need a sound frame (arming checks the tilt): refuse them, never drop them.
            for (i, command) in commands.iter().enumerate() {
                let why = "the sensor frame was not finite: try again";
                if *command != Command::GcsHeartbeat {
                    events.push(Event::Refused(*command, why));
                }
                if let Some(slot) = outcomes.get_mut(i) {
                    *slot = Outcome::NotNow(why);
                }
            }
            // The controllers keep their state; the motors get zero speed this tick.
            let motor = MotorCommand {
                time_us: board_us,
                step_rate: [0.0; 3],
                enable: self.armed && self.mode != Mode::Fallen,
            };
            return TickOutput {
                motor,
                telemetry: self.telemetry(frame, [0.0; 2], 0.0, dt),
                events,
            };
        }
        self.bad_inputs = 0;

        let states = self
            .conditioner
            .update(&g.conditioning, frame, dt, !self.armed);
        self.last_states = states;
        if self.conditioner.jumped().contains(&true) {
            self.board_fault(FailsafeKind::TrackballJump, &mut events);
        }
        for (i, command) in commands.iter().enumerate() {
            let outcome = self.handle(*command, frame, &mut events);
            if let Some(slot) = outcomes.get_mut(i) {
                *slot = outcome;
            }
        }
        self.check_gcs(frame.time_us, &mut events);
        let g = self.gains;

        let fallen =
            frame.status.has(SensorStatus::FALLEN) || states.iter().any(|s| s[1].abs() > g.fs_tilt);
        if self.armed && fallen && self.mode != Mode::Fallen {
            events.push(Event::Failsafe(
                FailsafeKind::TiltLimit,
                FailsafeAction::MotorsOff,
            ));
            self.set_mode(Mode::Fallen, &mut events);
        }

        self.last_d = [0.0; 2];
        self.recording = false;
        if self.mode == Mode::Identify
            && let Some(ex) = self.excitation
        {
            match ex.at(frame.time_us) {
                ExcitationAt::Done => {
                    events.push(Event::IdentifyDone);
                    self.set_mode(Mode::Balance, &mut events);
                }
                ExcitationAt::Running { d, recording } => {
                    self.last_d = d;
                    self.recording = recording;
                }
            }
        }

        let mut planar = [0.0; 2];
        match self.mode {
            Mode::Balance | Mode::Identify => {
                for i in 0..2 {
                    planar[i] = self.balance[i].update(&g.balance, &states[i], self.last_d[i], dt);
                }
            }
            Mode::Lqr | Mode::Track => {
                // The state estimate runs in LQR too, so that TRACK starts from a settled one.
                let previous = [0, 1].map(|i| self.feedback[i].previous());
                self.tracking.observe(&states, previous);
                let mpc_input = if self.mode == Mode::Track {
                    self.track(frame.time_us, &states)
                } else {
                    [0.0; 2]
                };
                for i in 0..2 {
                    if let Some(design) = &self.lqr[i] {
                        // In TRACK with MPC_EST = 2 the LQR too acts on the estimated state.
                        let estimated = (self.mode == Mode::Track && g.lqr_on_estimate)
                            .then(|| self.tracking.estimate(i))
                            .flatten();
                        let s = &estimated.unwrap_or(states[i]);
                        let error = [s[0] - self.position_ref[i], s[1], s[2], s[3]];
                        planar[i] = self.feedback[i].update(&design.k, &error, mpc_input[i]);
                    } else {
                        planar[i] = self.balance[i].update(&g.balance, &states[i], 0.0, dt);
                    }
                }
            }
            Mode::Idle | Mode::Fallen => {}
        }
        let mut yaw = if self.armed && self.mode != Mode::Fallen {
            self.yaw.update(g.yaw, frame.yaw_rate)
        } else {
            0.0
        };
        if planar.iter().any(|u| !u.is_finite()) || !yaw.is_finite() {
            events.push(Event::Failsafe(
                FailsafeKind::NonFiniteOutput,
                FailsafeAction::ZeroCommand,
            ));
            planar = [0.0; 2];
            yaw = 0.0;
            self.balance.iter_mut().for_each(DoubleLoop::reset);
            self.feedback.iter_mut().for_each(StateFeedback::reset);
        }
        for (i, u) in planar.iter_mut().enumerate() {
            *u = u.clamp(-g.u_max, g.u_max);
            self.feedback[i].sent(*u);
        }
        yaw = yaw.clamp(-g.u_max, g.u_max);
        let enable = self.armed && self.mode != Mode::Fallen;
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

    /// TRACK's MPC step (the inputs added to the LQR's commands).
    fn track(&mut self, time_us: u64, states: &PlanarStates) -> [f64; 2] {
        let loops = [0, 1].map(|i| PlaneLoop {
            active: self.lqr[i].is_some(),
            hold: self.position_ref[i],
            previous: self.feedback[i].previous(),
        });
        self.tracking
            .step(time_us, states, loops, self.gains.period)
    }

    fn telemetry(&self, frame: &SensorFrame, planar: [f64; 2], yaw: f64, dt: f64) -> Telemetry {
        let tracking = self.mode == Mode::Track;
        let (raw, filtered) = self.tracking.inputs();
        Telemetry {
            time_us: frame.time_us,
            mode: self.mode,
            armed: self.armed,
            states: self.last_states,
            position_ref: self.position_ref,
            planar,
            yaw_command: yaw,
            yaw_rate: frame.yaw_rate,
            speed_ref: [
                self.balance[0].status().speed_ref,
                self.balance[1].status().speed_ref,
            ],
            dt,
            excitation: self.last_d,
            recording: self.recording,
            inner_error: [
                self.balance[0].status().error,
                self.balance[1].status().error,
            ],
            mpc_raw: if tracking { raw } else { [0.0; 2] },
            mpc_filtered: if tracking { filtered } else { [0.0; 2] },
            reference: if tracking {
                self.tracking.position_at(frame.time_us)
            } else {
                self.position_ref
            },
            waypoints_reached: if tracking {
                self.tracking.waypoints_reached(frame.time_us) as u8
            } else {
                0
            },
            inner_integral: [
                self.balance[0].status().integral,
                self.balance[1].status().integral,
            ],
        }
    }
}

#[cfg(test)]
mod fault_tests;
#[cfg(test)]
mod tests;
