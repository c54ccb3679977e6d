//! What the two dual active-set solvers share around their iterations: whether a solve starts
//! from the previous solve's active set, and how many iterations a solve may take.

use super::active_set::ActiveSetError;

/// Warm start and iteration budget of an active-set solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WarmStart {
    enabled: bool,
    has_previous: bool,
    max_iterations: usize,
}

impl WarmStart {
    /// Warm starts on, at most `max_iterations` per solve.
    pub fn new(max_iterations: usize) -> Self {
        Self {
            enabled: true,
            has_previous: false,
            max_iterations,
        }
    }

    /// Turns warm starts on or off (the next solve starts afresh either way).
    pub fn set_enabled(&mut self, on: bool) {
        self.enabled = on;
        self.has_previous = false;
    }

    /// At most `limit` iterations per solve.
    pub fn set_iteration_limit(&mut self, limit: usize) {
        self.max_iterations = limit.max(1);
    }

    /// The next solve starts afresh.
    pub fn forget(&mut self) {
        self.has_previous = false;
    }

    /// At a solve's start: whether it may start from the previous active set.
    pub fn begin(&mut self) -> bool {
        let warm = self.enabled && self.has_previous;
        self.has_previous = false;
        warm
    }

    /// At a solve's end: a solved one leaves its active set for the next.
    pub fn end<T>(&mut self, found: Result<T, ActiveSetError>) -> Result<T, ActiveSetError> {
        self.has_previous = found.is_ok();
        found
    }

    /// Whether `iterations` is past the budget.
    ///
    /// # Errors
    /// [`ActiveSetError::IterationLimit`] when it is.
    pub fn check(&self, iterations: usize) -> Result<(), ActiveSetError> {
        if iterations > self.max_iterations {
            Err(ActiveSetError::IterationLimit(self.max_iterations))
        } else {
            Ok(())
        }
    }
}
