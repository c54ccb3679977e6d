//! The mode controllers: what entering a mode starts, IDENTIFY's excitation, and which
//! controller gives each plane its command (the double loop in BALANCE and IDENTIFY, the LQR
//! with TRACK's MPC on it in LQR and TRACK, nothing in IDLE and FALLEN) and the yaw damper.

use hal::SensorFrame;

use super::Core;
use crate::conditioning::PlanarStates;
use crate::control::{DoubleLoop, StateFeedback};
use crate::identify::excitation::ExcitationAt;
use crate::mode::{Event, Events, Mode};
use crate::mpc::tracking::PlaneLoop;

impl Core {
    /// Whether some plane has a model whose LQR stabilises it.
    pub(super) fn model_accepted(&self) -> bool {
        self.lqr.iter().any(|d| d.is_some_and(|d| d.stabilises()))
    }

    /// Whether every plane with an LQR has its MPC (a plane without an LQR keeps the double
    /// loop in LQR and TRACK).
    pub(super) fn mpc_ready(&self) -> bool {
        self.tracking
            .ready([self.lqr[0].is_some(), self.lqr[1].is_some()])
    }

    /// Switches to mode `to` (if it is not the mode already), starting its controllers.
    pub(super) fn set_mode(&mut self, to: Mode, events: &mut Events) {
        if self.mode == to {
            return;
        }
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
                self.hold[i] = self.last_states[i][0];
            }
        }
        if to == Mode::Track {
            let fc = self.settings.controllers.mpc_lowpass_hz;
            self.tracking
                .start(self.hold, fc, 1.0 / self.settings.period);
        }
        self.mode = to;
    }

    /// Disarms: IDLE, and the conditioner learns the gyro bias afresh.
    pub(super) fn disarm(&mut self, events: &mut Events) {
        self.set_mode(Mode::Idle, events);
        self.armed = false;
        self.conditioner.disarm();
    }

    /// IDENTIFY's excitation at frame time `time_us`; the end of the recording ends IDENTIFY.
    pub(super) fn advance_excitation(&mut self, time_us: u64, events: &mut Events) {
        self.last_d = [0.0; 2];
        self.recording = false;
        if self.mode != Mode::Identify {
            return;
        }
        let Some(excitation) = self.excitation else {
            return;
        };
        match excitation.at(time_us) {
            ExcitationAt::Done => {
                events.push(Event::IdentifyDone);
                self.set_mode(Mode::Balance, events);
            }
            ExcitationAt::Running { d, recording } => {
                self.last_d = d;
                self.recording = recording;
            }
        }
    }

    /// The mode's controllers: the planar commands and the yaw command, steps/s (not limited).
    pub(super) fn control(
        &mut self,
        frame: &SensorFrame,
        states: &PlanarStates,
        dt: f64,
    ) -> ([f64; 2], f64) {
        let gains = self.settings.controllers;
        let mut planar = [0.0; 2];
        match self.mode {
            Mode::Balance | Mode::Identify => {
                for i in 0..2 {
                    planar[i] =
                        self.balance[i].update(&gains.balance, &states[i], self.last_d[i], dt);
                }
            }
            Mode::Lqr | Mode::Track => planar = self.state_feedback(frame, states, dt),
            Mode::Idle | Mode::Fallen => {}
        }
        let yaw = if self.motors_enabled() {
            self.yaw.update(gains.yaw, frame.yaw_rate)
        } else {
            0.0
        };
        (planar, yaw)
    }

    /// LQR and TRACK: each plane's LQR on the error from the hold position, plus TRACK's MPC
    /// input; a plane without an LQR keeps the double loop.
    fn state_feedback(&mut self, frame: &SensorFrame, states: &PlanarStates, dt: f64) -> [f64; 2] {
        let gains = self.settings.controllers;
        // The state estimate runs in LQR too, so that TRACK starts from a settled one.
        let previous = [0, 1].map(|i| self.feedback[i].previous());
        self.tracking.observe(states, previous);
        let mpc_input = if self.mode == Mode::Track {
            self.track(frame.time_us, states)
        } else {
            [0.0; 2]
        };
        let mut planar = [0.0; 2];
        for i in 0..2 {
            if let Some(design) = &self.lqr[i] {
                // In TRACK with MPC_EST = 2 the LQR too acts on the estimated state.
                let estimated = (self.mode == Mode::Track && gains.lqr_on_estimate)
                    .then(|| self.tracking.estimate(i))
                    .flatten();
                let s = &estimated.unwrap_or(states[i]);
                let error = [s[0] - self.hold[i], s[1], s[2], s[3]];
                planar[i] = self.feedback[i].update(&design.k, &error, mpc_input[i]);
            } else {
                planar[i] = self.balance[i].update(&gains.balance, &states[i], 0.0, dt);
            }
        }
        planar
    }

    /// TRACK's MPC step (the inputs added to the LQR's commands).
    fn track(&mut self, time_us: u64, states: &PlanarStates) -> [f64; 2] {
        let loops = [0, 1].map(|i| PlaneLoop {
            active: self.lqr[i].is_some(),
            hold: self.hold[i],
            previous: self.feedback[i].previous(),
        });
        self.tracking
            .step(time_us, states, loops, self.settings.period)
    }
}
