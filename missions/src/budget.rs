//! The operation budget between two vehicle calls, and the flags that say why a script was
//! stopped (shared by the engine's progress callback and the vehicle functions).
//!
//! The engine reports each operation it does. The budget counts those reports rather than
//! reading the engine's running total: a function the script hands to a vehicle function (a
//! `wait_until` condition) runs on a copy of the engine's state whose total starts again from
//! the caller's, so the total can go back, and a budget measured on it grew with every tick.

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// How a run stands.
#[derive(Debug, Default)]
pub struct Budget {
    /// Operations since the last vehicle call returned.
    since_call: AtomicU64,
    /// Why the script was stopped from outside the script's own errors, if it was.
    stopped: Mutex<Option<Stop>>,
}

/// Why the runtime stopped a script.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// The operation limit between two vehicle calls.
    Operations(u64),
    /// The ground station or a failsafe took over, with the reason.
    Aborted(String),
}

impl Budget {
    /// The engine did one more operation: whether the limit is exceeded.
    pub fn progress(&self, limit: u64) -> bool {
        let since = self.since_call.fetch_add(1, Ordering::Relaxed) + 1;
        if since > limit {
            self.stop(Stop::Operations(limit));
            true
        } else {
            false
        }
    }

    /// A vehicle call returned: the budget starts again.
    pub fn vehicle_called(&self) {
        self.since_call.store(0, Ordering::Relaxed);
    }

    /// Records why the script stops (the first reason wins).
    pub fn stop(&self, stop: Stop) {
        let mut stopped = self.stopped.lock().unwrap_or_else(|e| e.into_inner());
        stopped.get_or_insert(stop);
    }

    /// Why the script was stopped, if it was.
    pub fn stopped(&self) -> Option<Stop> {
        self.stopped
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_budget_counts_from_the_last_vehicle_call() {
        let budget = Budget::default();
        for _ in 0..90 {
            assert!(!budget.progress(100));
        }
        budget.vehicle_called();
        for _ in 0..100 {
            assert!(!budget.progress(100));
        }
        assert_eq!(budget.stopped(), None);
        assert!(budget.progress(100));
        assert_eq!(budget.stopped(), Some(Stop::Operations(100)));
    }
}
