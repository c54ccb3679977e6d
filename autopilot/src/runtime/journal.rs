//! The mission's journal as the hub's clients see it (the log's `/mission`): each new step,
//! then the mission's end, published once.

use std::sync::Arc;

use missions::{Journal, MissionEnd};

use crate::hub::{Hub, RunEvent, Sample};

/// What of a mission's journal has gone to the hub.
#[derive(Debug, Default)]
pub(super) struct JournalFeed {
    journal: Option<Journal>,
    /// Steps of the journal published so far.
    published: usize,
    /// Whether the end is published.
    end_published: bool,
}

impl JournalFeed {
    /// A feed of `journal`'s steps.
    pub(super) fn new(journal: Journal) -> Self {
        Self {
            journal: Some(journal),
            ..Self::default()
        }
    }

    /// The journal's steps since the last call, and the end once it came, to the hub. A step is
    /// journaled before the mission's next call, so in lockstep a step shows at the tick where
    /// the mission went on: the same tick for the same seed.
    pub(super) fn publish(
        &mut self,
        hub: Option<&Hub>,
        end: Option<&(f64, MissionEnd)>,
        time_us: u64,
    ) {
        let (Some(hub), Some(journal)) = (hub, &self.journal) else {
            return;
        };
        if journal.len() > self.published {
            for step in journal.steps_from(self.published) {
                self.published += 1;
                hub.publish(&Sample::Event(RunEvent::MissionStep {
                    t_us: time_us,
                    step: Arc::new(step),
                }));
            }
        }
        if let Some((_, end)) = end.filter(|_| !self.end_published) {
            self.end_published = true;
            hub.publish(&Sample::Event(RunEvent::MissionEnded {
                t_us: time_us,
                end: end.to_string().into(),
            }));
        }
    }
}
