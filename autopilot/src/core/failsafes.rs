//! The failsafes: a sensor frame that is not finite, a board whose clock goes back or jumps or
//! whose trackball jumps, the tilt limit, a lost ground station, a controller's non-finite
//! command, and sensor frames that stop. Each reports a [`Event::Failsafe`] and carries out its
//! action (report, hold, zero command, motors off, disarm).

use hal::{MotorCommand, SensorFrame, SensorStatus};

use super::Core;
use crate::conditioning::PlanarStates;
use crate::control::{DoubleLoop, StateFeedback};
use crate::mode::{Command, Event, Events, FailsafeAction, FailsafeKind, Mode, Outcome};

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

/// Whether every number of the frame the controllers use is finite.
fn finite_frame(frame: &SensorFrame) -> bool {
    frame
        .tilt
        .iter()
        .chain(frame.tilt_rate.iter())
        .all(|v| v.is_finite())
        && frame.yaw_rate.is_finite()
}

impl Core {
    /// Whether the frame is finite. A frame that is not is reported (once in a row), disarms
    /// after `FS_NAN_TICKS` in a row, and has the tick's commands refused for now (arming
    /// checks the tilt).
    pub(super) fn validate(
        &mut self,
        frame: &SensorFrame,
        commands: &[Command],
        outcomes: &mut [Outcome],
        events: &mut Events,
    ) -> bool {
        if finite_frame(frame) {
            self.bad_inputs = 0;
            return true;
        }
        self.bad_inputs += 1;
        if self.bad_inputs == 1 {
            events.push(Event::Failsafe(
                FailsafeKind::NonFiniteInput,
                FailsafeAction::ZeroCommand,
            ));
        }
        if self.armed && self.bad_inputs >= self.settings.failsafes.non_finite_ticks {
            events.push(Event::Failsafe(
                FailsafeKind::NonFiniteInput,
                FailsafeAction::Disarm,
            ));
            self.disarm(events);
        }
        // Commands need a sound frame: refuse them, never drop them.
        let why = "the sensor frame was not finite: try again";
        Self::refuse_all(commands, outcomes, why, events);
        false
    }

    /// The failsafes on the conditioned frame, after the commands: the ground station's
    /// heartbeat and the tilt limit.
    pub(super) fn check_failsafes(
        &mut self,
        frame: &SensorFrame,
        states: &PlanarStates,
        events: &mut Events,
    ) {
        self.check_gcs(frame.time_us, events);
        let fallen = frame.status.has(SensorStatus::FALLEN)
            || states
                .iter()
                .any(|s| s[1].abs() > self.settings.failsafes.tilt_limit);
        if self.armed && fallen && self.mode != Mode::Fallen {
            events.push(Event::Failsafe(
                FailsafeKind::TiltLimit,
                FailsafeAction::MotorsOff,
            ));
            self.set_mode(Mode::Fallen, events);
        }
    }

    /// A controller's non-finite command: zero this tick, the controllers started afresh.
    pub(super) fn zero_non_finite(
        &mut self,
        planar: &mut [f64; 2],
        yaw: &mut f64,
        events: &mut Events,
    ) {
        if planar.iter().all(|u| u.is_finite()) && yaw.is_finite() {
            return;
        }
        events.push(Event::Failsafe(
            FailsafeKind::NonFiniteOutput,
            FailsafeAction::ZeroCommand,
        ));
        *planar = [0.0; 2];
        *yaw = 0.0;
        self.balance.iter_mut().for_each(DoubleLoop::reset);
        self.feedback.iter_mut().for_each(StateFeedback::reset);
    }

    /// The ground-station failsafe: no heartbeat for `FS_GCS_TO` once one was seen.
    fn check_gcs(&mut self, time_us: u64, events: &mut Events) {
        let fs = self.settings.failsafes;
        let Some(last) = self.gcs_last_us else {
            return;
        };
        if fs.gcs_timeout_us == 0
            || self.gcs_lost
            || !self.armed
            || time_us.saturating_sub(last) <= fs.gcs_timeout_us
        {
            return;
        }
        self.gcs_lost = true;
        events.push(Event::Failsafe(FailsafeKind::GcsLost, fs.gcs_action));
        self.fail_safe(fs.gcs_action, events);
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
    pub(super) fn board_fault(&mut self, kind: FailsafeKind, events: &mut Events) {
        let (slot, action) = match kind {
            FailsafeKind::TrackballJump => (1, FailsafeAction::Report),
            _ => (0, self.settings.failsafes.clock_action),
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
}
