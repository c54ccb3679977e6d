//! The operation budget between two vehicle calls, and the flags that say why a script was
//! stopped (shared by the engine's progress callback and the vehicle functions).

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// How a run stands.
#[derive(Debug, Default)]
pub struct Budget {
    /// Operations done so far (as the engine last reported).
    done: AtomicU64,
    /// Operations done when the last vehicle call returned.
    at_last_call: AtomicU64,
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
    /// The engine's progress report: whether the limit is exceeded.
    pub fn progress(&self, operations: u64, limit: u64) -> bool {
        self.done.store(operations, Ordering::Relaxed);
        let since = operations.saturating_sub(self.at_last_call.load(Ordering::Relaxed));
        if since > limit {
            self.stop(Stop::Operations(limit));
            true
        } else {
            false
        }
    }

    /// A vehicle call returned: the budget starts again.
    pub fn vehicle_called(&self) {
        self.at_last_call
            .store(self.done.load(Ordering::Relaxed), Ordering::Relaxed);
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
        assert!(!budget.progress(90, 100));
        budget.vehicle_called();
        assert!(!budget.progress(180, 100));
        assert!(budget.progress(191, 100));
        assert_eq!(budget.stopped(), Some(Stop::Operations(100)));
    }
}
