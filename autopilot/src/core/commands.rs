//! The commander: each command of a tick is carried out or refused with why (an [`Outcome`]),
//! and a mode is entered only when its entry rules ([`Core::can_enter`]) allow it.

use hal::{Kinematics, Plane, SensorFrame, SensorStatus};

use super::Core;
use super::gains::Settings;
use crate::identify::excitation::Excitation;
use crate::mode::{Command, Event, Events, FailsafeAction, FailsafeKind, Mode, Outcome, Slowed};
use crate::mpc::reference::Reference;
use crate::mpc::waypoints::WaypointPath;
use crate::params::P;

impl Core {
    /// Carries out the tick's commands in order: `outcomes[i]` is the outcome of `commands[i]`
    /// (as far as `outcomes` reaches).
    pub(super) fn carry_out_all(
        &mut self,
        commands: &[Command],
        outcomes: &mut [Outcome],
        frame: &SensorFrame,
        events: &mut Events,
    ) {
        for (i, command) in commands.iter().enumerate() {
            let outcome = self.handle(*command, frame, events);
            if let Some(slot) = outcomes.get_mut(i) {
                *slot = outcome;
            }
        }
    }

    /// Refuses every command of the tick for now with `why` (none is dropped).
    pub(super) fn refuse_all(
        commands: &[Command],
        outcomes: &mut [Outcome],
        why: &'static str,
        events: &mut Events,
    ) {
        for (i, command) in commands.iter().enumerate() {
            if *command != Command::GcsHeartbeat {
                events.push(Event::Refused(*command, why));
            }
            if let Some(slot) = outcomes.get_mut(i) {
                *slot = Outcome::NotNow(why);
            }
        }
    }

    /// Whether `mode` may be entered now, and why not.
    pub(super) fn can_enter(&self, mode: Mode) -> Result<(), Outcome> {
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

    /// One command, carried out or refused, with its event.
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
            Command::Arm => self.arm(frame, events)?,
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
                            Some(Excitation::start(&self.settings.excitation, frame.time_us));
                        self.set_mode(mode, events);
                    }
                    _ => self.set_mode(mode, events),
                }
            }
            Command::SetParam(p, value) => self.set_param(p, value, events)?,
            Command::SetReference(reference) => self.set_reference(reference, events)?,
            Command::FlyPath(path) => self.fly_path(&path, frame, events)?,
            Command::SetPositionRef(plane, pos) => self.set_hold(plane, pos)?,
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

    /// Arms into BALANCE if the IMU is sound and the body near upright.
    fn arm(&mut self, frame: &SensorFrame, events: &mut Events) -> Result<(), Outcome> {
        if self.armed {
            return Err(Outcome::Denied("already armed"));
        }
        if !frame.status.has(SensorStatus::IMU_OK) {
            return Err(Outcome::NotNow("the IMU reports no valid sample"));
        }
        let arm_tilt = self.settings.failsafes.arm_tilt;
        if frame.tilt.iter().any(|t| t.abs() > arm_tilt) {
            return Err(Outcome::NotNow(
                "the body is not near upright (see ARM_TILT_DEG)",
            ));
        }
        self.armed = true;
        self.conditioner.arm();
        self.last_states = *self.conditioner.states();
        self.set_mode(Mode::Balance, events);
        Ok(())
    }

    /// Sets a parameter if its range and the rules between parameters allow it, and rebuilds
    /// the settings.
    fn set_param(&mut self, p: P, value: f64, events: &mut Events) -> Result<(), Outcome> {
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
        self.settings = Settings::new(&self.params);
        if p == P::WHEEL_LAT_DEG {
            self.kinematics = Kinematics::new(value.to_radians());
        }
        if p.shapes_design() {
            events.push(Event::RedesignNeeded);
        }
        Ok(())
    }

    /// TRACK's reference, within the MPC's speed bound.
    fn set_reference(&mut self, reference: Reference, events: &mut Events) -> Result<(), Outcome> {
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
            .within_speed_bound(&self.settings.speed_bound)
            .map_err(Outcome::Denied)?;
        self.follow(reference, slowed, events);
        Ok(())
    }

    /// A waypoint path in the local frame, followed in TRACK (entered if need be).
    fn fly_path(
        &mut self,
        path: &WaypointPath,
        frame: &SensorFrame,
        events: &mut Events,
    ) -> Result<(), Outcome> {
        // TRACK measures its reference from where it started; a path in the local frame is
        // moved into that frame (entering TRACK here starts it at the ball).
        let ball = [self.last_states[0][0], self.last_states[1][0]];
        let origin = if self.mode == Mode::Track {
            self.tracking.origin()
        } else {
            ball
        };
        // The path leaves TRACK_LEAD after it was given, as every reference does: the MPC sees
        // it coming.
        let lead = crate::mpc::tracking::TRACK_LEAD;
        let relative = crate::mpc::tracking::relative_path(
            path,
            origin,
            ball,
            frame.time_us as f64 * 1e-6 + lead,
        )
        .map_err(|_| Outcome::Denied("the path is not one TRACK can follow"))?;
        if self.mode != Mode::Track {
            self.can_enter(Mode::Track)?;
        }
        let (reference, slowed) = Reference::Waypoints(relative)
            .within_speed_bound(&self.settings.speed_bound)
            .map_err(Outcome::Denied)?;
        if self.mode != Mode::Track {
            self.set_mode(Mode::Track, events);
        }
        self.follow(reference, slowed, events);
        Ok(())
    }

    /// Follows `reference` in TRACK, saying if it was slowed (after any mode change).
    fn follow(&mut self, reference: Reference, slowed: Option<Slowed>, events: &mut Events) {
        self.tracking.set_reference(reference);
        if let Some(slowed) = slowed {
            events.push(Event::ReferenceSlowed(slowed));
        }
    }

    /// The position the LQR holds in `plane`, m.
    fn set_hold(&mut self, plane: Plane, pos: f64) -> Result<(), Outcome> {
        if !pos.is_finite() {
            return Err(Outcome::Denied("the position reference must be finite"));
        }
        self.hold[plane.index()] = pos;
        Ok(())
    }
}
