//! The commands of a tick: gathered from the run itself, the schedule, the mission and the
//! hub's clients, carried out by the core in that order, and answered after the tick.

use std::time::Instant;

use crossbeam_channel::Sender;

use crate::hub::{Hub, REQUESTS_PER_TICK};
use crate::mode::{Command, Outcome};

use super::Schedule;

/// The commands of one tick and where their outcomes go (reused from tick to tick).
pub(super) struct Inbox {
    /// The tick's commands, in the order the core carries them out.
    pub(super) commands: Vec<Command>,
    replies: Vec<Option<Sender<Outcome>>>,
    /// The outcome of each command, filled by the core.
    pub(super) outcomes: Vec<Outcome>,
    /// Commands the run itself queued for the next tick (the mode after an identification).
    pub(super) queued: Vec<Command>,
    /// Where the mission's commands are in `commands`, and where the hub's clients' start.
    pub(super) mission: std::ops::Range<usize>,
    /// The hub's clients' commands and outcomes of this tick (for the mission's takeover check).
    pub(super) others: Vec<(Command, Outcome)>,
}

impl Inbox {
    pub(super) fn new() -> Self {
        let n = 2 * REQUESTS_PER_TICK;
        Self {
            commands: Vec::with_capacity(n),
            replies: Vec::with_capacity(n),
            outcomes: Vec::with_capacity(n),
            queued: Vec::with_capacity(8),
            mission: 0..0,
            others: Vec::with_capacity(n),
        }
    }

    /// Gathers what is due: the run's own commands, the schedule's, the mission's, then the
    /// hub's clients'.
    pub(super) fn gather(
        &mut self,
        t: f64,
        schedule: &mut Schedule<'_>,
        mission: &[Command],
        hub: Option<&Hub>,
    ) {
        self.commands.clear();
        self.replies.clear();
        self.commands.append(&mut self.queued);
        schedule.due(t, &mut self.commands);
        let from = self.commands.len();
        self.commands.extend_from_slice(mission);
        self.mission = from..self.commands.len();
        self.replies.resize(self.commands.len(), None);
        if let Some(hub) = hub {
            let now = Instant::now();
            for _ in 0..REQUESTS_PER_TICK {
                let Some(request) = hub.next_request() else {
                    break;
                };
                if now > request.expires {
                    request.refuse("came too late (the control loop was busy): nothing was done");
                    continue;
                }
                self.commands.push(request.command);
                self.replies.push(request.reply);
            }
        }
        self.outcomes.clear();
        self.outcomes
            .resize(self.commands.len(), Outcome::NotNow("not carried out"));
    }

    /// The hub's clients' commands of this tick with their outcomes.
    pub(super) fn collect_others(&mut self) {
        self.others.clear();
        let from = self.mission.end;
        self.others.extend(
            self.commands[from..]
                .iter()
                .copied()
                .zip(self.outcomes[from..].iter().copied()),
        );
    }

    /// Answers every client that asked (never blocks: a reply channel has room for one).
    pub(super) fn answer(&mut self) {
        for (reply, outcome) in self.replies.iter_mut().zip(&self.outcomes) {
            if let Some(tx) = reply.take() {
                let _ = tx.try_send(*outcome);
            }
        }
    }
}

/// Answers every waiting request with a refusal.
pub(super) fn refuse_requests(hub: Option<&Hub>, why: &'static str) {
    let Some(hub) = hub else {
        return;
    };
    while let Some(request) = hub.next_request() {
        request.refuse(why);
    }
}
