//! What a ground station asked and what it is answered: commands (carried out by the core
//! through the hub, or here), the replies that come back, PARAM_SET, the parameter file and the
//! messages a REQUEST_MESSAGE asks for.

use std::time::Instant;

use link::common::{MavMessage, MavResult, MavSeverity};
use link::gcs::CommandRequest;

use super::super::commands::{Context, Plan, plan, result_of};
use super::super::mission::Progress;
use super::super::params::ParamMirror;
use super::super::vehicle;
use super::{
    ANSWER_WITHIN, AUTOPILOT_VERSION, AVAILABLE_MODES, AVAILABLE_MODES_MONITOR, Endpoint, Pending,
    Waiting, unix_us,
};
use crate::mode::{Command, Outcome};
use crate::{P, Params};

impl Endpoint {
    pub(super) fn param_set(&mut self, index: usize, value: f64) {
        let Some(p) = ParamMirror::param(index) else {
            return;
        };
        // A limit that a float32 cannot hold exactly arrives rounded: take it as the limit.
        let spec = p.spec();
        let value = [spec.min, spec.max]
            .into_iter()
            .find(|limit| *limit as f32 == value as f32)
            .unwrap_or(value);
        if let Err(why) = self.mirror.check(p, value) {
            self.refuse_param(p, &why);
            return;
        }
        match self.client.commander.send(Command::SetParam(p, value)) {
            Ok(reply) => self.pending.push(Pending {
                waiting: Waiting::ParamSet(p, value),
                replies: vec![reply],
                outcomes: vec![None],
                deadline: Instant::now() + ANSWER_WITHIN,
            }),
            Err(e) => self.refuse_param(p, &format!("{}: {e}", p.spec().name)),
        }
    }

    pub(super) fn refuse_param(&mut self, p: P, why: &str) {
        if let Some(value) = self
            .params
            .value_message(&self.mirror, ParamMirror::index(p))
        {
            self.out.push(value);
        }
        self.text(MavSeverity::MAV_SEVERITY_WARNING, why);
    }

    pub(super) fn command(&mut self, request: CommandRequest, now: Instant) {
        let speed = self.mirror.values().get(P::MIS_SPEED);
        let mission = self
            .mission_path
            .as_ref()
            .map(|m| m.from_item(self.mission.current()).path(self.here(), speed));
        let plan = plan(
            &request,
            Context {
                mission: mission.as_ref(),
            },
        );
        let starts_mission =
            matches!(&plan, Plan::Core(c) if c.iter().any(|c| matches!(c, Command::FlyPath(_))));
        let result = match plan {
            Plan::Core(commands) => {
                let mut replies = Vec::with_capacity(commands.len());
                for command in commands {
                    match self.client.commander.send(command) {
                        Ok(reply) => replies.push(reply),
                        Err(e) => {
                            return self.ack(
                                &request,
                                MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                                Some(&e.to_string()),
                                now,
                            );
                        }
                    }
                }
                if starts_mission {
                    let start = self.mission.current();
                    self.progress = self.mission_path.as_ref().map(|m| {
                        Progress::new(m.from_item(start), self.mirror.values().get(P::MIS_ACC_RAD))
                    });
                }
                let n = replies.len();
                self.pending.push(Pending {
                    waiting: Waiting::Command(request),
                    replies,
                    outcomes: vec![None; n],
                    deadline: now + ANSWER_WITHIN,
                });
                return;
            }
            Plan::SetInterval(id, us) => match self.streams.set_interval(id, us) {
                Ok(()) => (MavResult::MAV_RESULT_ACCEPTED, None),
                Err(e) => (MavResult::MAV_RESULT_DENIED, Some(e.to_string())),
            },
            Plan::GetInterval(id) => match self.streams.message_interval(id) {
                Some(m) => {
                    self.out.push(m);
                    (MavResult::MAV_RESULT_ACCEPTED, None)
                }
                None => (
                    MavResult::MAV_RESULT_DENIED,
                    Some(format!("message {id} is not streamed")),
                ),
            },
            Plan::RequestMessage(id, index) => {
                if self.one_message(id, index) {
                    (MavResult::MAV_RESULT_ACCEPTED, None)
                } else {
                    (
                        MavResult::MAV_RESULT_DENIED,
                        Some(format!("message {id} cannot be requested")),
                    )
                }
            }
            Plan::SaveParams => self.save_params(),
            Plan::LoadParams => self.load_params(&request, now),
            Plan::Answer(result, why) => (result, why),
        };
        if matches!(result.0, MavResult::MAV_RESULT_IN_PROGRESS) {
            return;
        }
        self.ack(&request, result.0, result.1.as_deref(), now);
    }

    pub(super) fn ack(
        &mut self,
        request: &CommandRequest,
        result: MavResult,
        why: Option<&str>,
        now: Instant,
    ) {
        if let Some(why) = why {
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("{:?}: {why}", request.command).trim_start_matches("MAV_CMD_"),
            );
        }
        let ack = request.ack(result);
        self.dedup.record(request, ack.clone(), now);
        self.out.push(ack);
    }

    /// Sends message `id` once; whether we have it.
    pub(super) fn one_message(&mut self, id: u32, index: u8) -> bool {
        match id {
            AUTOPILOT_VERSION => self.out.push(vehicle::autopilot_version()),
            AVAILABLE_MODES if index == 0 => {
                for i in 1..=vehicle::MODES.len() as u8 {
                    self.out.extend(vehicle::available_mode(i));
                }
            }
            AVAILABLE_MODES => match vehicle::available_mode(index) {
                Some(m) => self.out.push(m),
                None => return false,
            },
            AVAILABLE_MODES_MONITOR => self.out.push(MavMessage::AVAILABLE_MODES_MONITOR(
                link::common::AVAILABLE_MODES_MONITOR_DATA { seq: 0 },
            )),
            // PARAM_VALUE, MISSION_CURRENT and the streams.
            _ => match self.build(id) {
                Some(m) => self.out.push(m),
                None => return false,
            },
        }
        true
    }

    /// A streamed message built now.
    pub(super) fn build(&self, id: u32) -> Option<MavMessage> {
        match id {
            0 => Some(self.vehicle.heartbeat()),
            1 => Some(self.vehicle.sys_status(&self.report)),
            2 => Some(self.vehicle.system_time(unix_us())),
            30 => self.vehicle.attitude(),
            32 => self.vehicle.local_position(),
            42 => Some(self.mission.mission_current(self.mission_state())),
            436 => Some(self.vehicle.current_mode()),
            _ => None,
        }
    }

    pub(super) fn save_params(&mut self) -> (MavResult, Option<String>) {
        let Some(path) = &self.param_file else {
            return (
                MavResult::MAV_RESULT_DENIED,
                Some("no parameter file: start with --params FILE".into()),
            );
        };
        match self.mirror.values().save(path) {
            Ok(()) => {
                let text = format!("parameters saved to {}", path.display());
                self.text(MavSeverity::MAV_SEVERITY_INFO, &text);
                (MavResult::MAV_RESULT_ACCEPTED, None)
            }
            Err(e) => (MavResult::MAV_RESULT_FAILED, Some(e.to_string())),
        }
    }

    pub(super) fn load_params(
        &mut self,
        request: &CommandRequest,
        now: Instant,
    ) -> (MavResult, Option<String>) {
        let Some(path) = self.param_file.clone() else {
            return (
                MavResult::MAV_RESULT_DENIED,
                Some("no parameter file: start with --params FILE".into()),
            );
        };
        let loaded = match Params::load(&path) {
            Ok(p) => p,
            Err(e) => return (MavResult::MAV_RESULT_FAILED, Some(e.to_string())),
        };
        let mut replies = Vec::new();
        // One at a time, each judged by the rules between parameters: in an order that keeps
        // them (the core carries the commands out in the order sent).
        for p in super::super::params::change_order(self.mirror.values(), &loaded) {
            let value = loaded.get(p);
            match self.client.commander.send(Command::SetParam(p, value)) {
                Ok(reply) => replies.push(reply),
                Err(e) => {
                    return (
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                        Some(e.to_string()),
                    );
                }
            }
        }
        let n = replies.len();
        self.pending.push(Pending {
            waiting: Waiting::Command(request.clone()),
            replies,
            outcomes: vec![None; n],
            deadline: now + ANSWER_WITHIN,
        });
        (MavResult::MAV_RESULT_IN_PROGRESS, None)
    }

    pub(super) fn answer_pending(&mut self, now: Instant) {
        let mut i = 0;
        while i < self.pending.len() {
            let pending = &mut self.pending[i];
            for (reply, slot) in pending.replies.iter().zip(pending.outcomes.iter_mut()) {
                if slot.is_none()
                    && let Ok(outcome) = reply.try_recv()
                {
                    *slot = Some(outcome);
                }
            }
            let done = pending.outcomes.iter().all(Option::is_some);
            if !done && now < pending.deadline {
                i += 1;
                continue;
            }
            let pending = self.pending.remove(i);
            let outcomes: Vec<Outcome> = pending
                .outcomes
                .iter()
                .map(|o| o.unwrap_or(Outcome::NotNow("the control loop did not answer")))
                .collect();
            let (result, why) = result_of(&outcomes);
            match pending.waiting {
                // A refusal's reason went out already, as the core's event.
                Waiting::Command(request) => self.ack(&request, result, None, now),
                Waiting::ParamSet(p, value) => match why {
                    Some(why) => self.refuse_param(p, &format!("{}: {why}", p.spec().name)),
                    None => {
                        // The echo: once, whether or not the event came first.
                        self.mirror.accepted(p, value);
                        if let Some(m) = self
                            .params
                            .value_message(&self.mirror, ParamMirror::index(p))
                        {
                            self.out.push(m);
                        }
                    }
                },
            }
        }
    }
}
