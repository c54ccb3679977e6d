//! What the vehicle says: the hub's samples and events become telemetry, STATUSTEXT,
//! PARAM_VALUE and mission progress; mission transfers, gotos and SETUP_SIGNING.

use link::SigningKey;
use link::common::{MavSeverity, MissionState};
use link::gcs::{MissionEvent, MissionServer};

use super::super::mission::{Progress, mission_path};
use super::super::params::ParamMirror;
use super::{Endpoint, Waiting};
use crate::hub::{RunEvent, Sample};
use crate::mode::{Command, Event};
use crate::mpc::waypoints::WaypointPath;
use crate::{Mode, P};

impl Endpoint {
    pub(super) fn mission_event(&mut self, event: MissionEvent) {
        match event {
            MissionEvent::Accepted(n) => {
                self.mission_path = mission_path(self.mission.items()).ok();
                self.progress = None;
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("mission of {n} items accepted"),
                );
            }
            MissionEvent::Rejected(result) => {
                let why = self
                    .mission
                    .refusal()
                    .map_or_else(|| format!("{result:?}"), str::to_string);
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("mission refused: {why}"),
                );
            }
            MissionEvent::UploadAborted => {
                self.text(MavSeverity::MAV_SEVERITY_WARNING, "mission upload given up")
            }
            MissionEvent::Cleared => {
                self.mission_path = None;
                self.progress = None;
            }
            MissionEvent::CurrentSet(seq) => {
                // While the mission is flown, going to another item flies from there on (the
                // next MISSION_START starts there too).
                if self.progress.is_some()
                    && self.vehicle.mode() == Mode::Track
                    && let Some(mission) = &self.mission_path
                {
                    let rest = mission.from_item(seq);
                    let speed = self.mirror.values().get(P::MIS_SPEED);
                    match rest.path(self.here(), speed) {
                        Ok(path) => {
                            let _ = self.client.commander.notify(Command::FlyPath(path));
                            let radius = self.mirror.values().get(P::MIS_ACC_RAD);
                            self.progress = Some(Progress::new(rest, radius));
                        }
                        Err(e) => self.text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("mission item {seq}: {e}"),
                        ),
                    }
                }
                let state = self.mission_state();
                self.out.push(self.mission.mission_current(state));
            }
            MissionEvent::InvalidCurrent(seq) => self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("the mission has no item {seq}"),
            ),
        }
    }

    pub(super) fn mission_state(&self) -> MissionState {
        match (&self.mission_path, &self.progress) {
            (None, _) => MissionState::MISSION_STATE_NO_MISSION,
            (Some(_), None) => MissionState::MISSION_STATE_NOT_STARTED,
            (Some(_), Some(p)) if p.complete() => MissionState::MISSION_STATE_COMPLETE,
            (Some(_), Some(_)) => MissionState::MISSION_STATE_ACTIVE,
        }
    }

    pub(super) fn goto(&mut self, target: &link::common::SET_POSITION_TARGET_LOCAL_NED_DATA) {
        use link::common::{MavFrame, PositionTargetTypemask};
        let ignore = PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE;
        if target.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED
            || target.type_mask.intersects(ignore)
        {
            return self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "goto: a LOCAL_NED position target only",
            );
        }
        if self.vehicle.mode() != Mode::Track {
            return self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "goto: switch to TRACK first",
            );
        }
        let speed = self.mirror.values().get(P::MIS_SPEED);
        let point = [f64::from(target.x), f64::from(target.y)];
        match WaypointPath::new(self.here(), &[point], speed, 0.0, 0.0) {
            Ok(path) => {
                self.progress = None;
                // A refusal comes back as an event (and a STATUSTEXT).
                let _ = self.client.commander.notify(Command::FlyPath(path));
            }
            Err(e) => self.text(MavSeverity::MAV_SEVERITY_WARNING, &format!("goto: {e}")),
        }
    }

    pub(super) fn setup_signing(&mut self, secret: [u8; 32]) {
        if !self.secure {
            return self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "SETUP_SIGNING refused: not a secure link",
            );
        }
        // An all-zero key turns signing off.
        let key = (secret != [0; 32]).then(|| SigningKey::from_bytes(secret));
        let on = key.is_some();
        self.key = key.clone();
        self.reader.set_signing(key.clone());
        self.writer.set_signing(key, self.link_id);
        self.text(
            MavSeverity::MAV_SEVERITY_INFO,
            if on { "signing on" } else { "signing off" },
        );
    }

    /// Takes the hub's samples; whether the run has ended.
    pub(super) fn take_samples(&mut self) -> bool {
        loop {
            let sample = match self.client.samples.try_recv() {
                Ok(sample) => sample,
                Err(crossbeam_channel::TryRecvError::Empty) => return false,
                Err(crossbeam_channel::TryRecvError::Disconnected) => return true,
            };
            match sample {
                Sample::Tick(tick) => {
                    if let Some(clock) = &self.wire_clock {
                        clock.set(tick.telemetry.time_us);
                    }
                    self.vehicle.update(&tick);
                    self.follow_mission();
                }
                Sample::Event(RunEvent::Core { event, .. }) => self.core_event(event),
                Sample::Event(RunEvent::Identified(outcomes)) => {
                    for outcome in outcomes.iter() {
                        let text = outcome.summary();
                        self.text(MavSeverity::MAV_SEVERITY_INFO, &text);
                        if let Ok(id) = &outcome.result
                            && !id.accepted
                        {
                            let why = id.reason.clone();
                            self.text(MavSeverity::MAV_SEVERITY_WARNING, &why);
                        }
                    }
                }
                Sample::Event(RunEvent::IdentificationFailed(why)) => {
                    self.text(MavSeverity::MAV_SEVERITY_ERROR, &why)
                }
                Sample::Event(RunEvent::ThreadFailed(failure)) => {
                    self.text(MavSeverity::MAV_SEVERITY_CRITICAL, &failure.to_string())
                }
                Sample::Event(RunEvent::MissionLog(text)) => {
                    self.text(MavSeverity::MAV_SEVERITY_INFO, &text)
                }
                // A step is the ground station's to follow in the heartbeat and the mode.
                Sample::Event(RunEvent::MissionStep { .. }) => {}
                Sample::Event(RunEvent::MissionEnded { end, .. }) => {
                    let severity = if end.starts_with("completed") {
                        MavSeverity::MAV_SEVERITY_INFO
                    } else {
                        MavSeverity::MAV_SEVERITY_WARNING
                    };
                    self.text(severity, &format!("mission {end}"));
                }
                Sample::Event(RunEvent::Ended(_)) => return true,
            }
        }
    }

    pub(super) fn core_event(&mut self, event: Event) {
        match event {
            Event::ModeChanged { to, .. } => {
                // Ground stations wait for the armed flag and the mode in the heartbeat.
                self.out.push(self.vehicle.heartbeat_as(to));
                self.out.push(self.vehicle.current_mode_as(to));
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("mode {}", to.name()),
                );
                if to != Mode::Track {
                    self.progress = None;
                }
            }
            Event::Failsafe(kind, action) => {
                let severity = if action == crate::FailsafeAction::Report {
                    MavSeverity::MAV_SEVERITY_WARNING
                } else {
                    MavSeverity::MAV_SEVERITY_CRITICAL
                };
                self.text(
                    severity,
                    &format!("failsafe {}: {}", kind.name(), action.name()),
                );
            }
            Event::Refused(command, why) => self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("{} refused: {why}", command.name()),
            ),
            Event::ReferenceSlowed(slowed) => {
                self.text(MavSeverity::MAV_SEVERITY_WARNING, &slowed.text())
            }
            Event::Accepted(Command::SetParam(p, value))
                if self.mirror.values().get(p) != value =>
            {
                self.mirror.accepted(p, value);
                // Set by someone else: say so. Our own set is echoed once, with its reply.
                let ours = self
                    .pending
                    .iter()
                    .any(|w| matches!(w.waiting, Waiting::ParamSet(q, _) if q == p));
                if !ours
                    && let Some(m) = self
                        .params
                        .value_message(&self.mirror, ParamMirror::index(p))
                {
                    self.out.push(m);
                }
            }
            _ => {}
        }
    }

    pub(super) fn follow_mission(&mut self) {
        let Some(progress) = &mut self.progress else {
            return;
        };
        let Some(tick) = self.vehicle.last else {
            return;
        };
        if tick.telemetry.mode != Mode::Track {
            return;
        }
        let here = [tick.telemetry.states[0][0], tick.telemetry.states[1][0]];
        let reached = progress.update(here, usize::from(tick.telemetry.waypoints_reached));
        if reached.is_empty() {
            return;
        }
        for (seq, _distance) in reached {
            self.out.push(MissionServer::item_reached(seq));
        }
        let seq = progress.current_seq();
        let complete = progress.complete();
        self.mission.set_current(seq);
        let state = self.mission_state();
        self.out.push(self.mission.mission_current(state));
        if complete {
            // Done: the next MISSION_START flies it from the first item again.
            self.mission.set_current(0);
        }
    }
}
