//! What a mission did: each call that changed the vehicle (mode, excitation, identification,
//! path, parameter), with its vehicle time, the script's line and its outcome; and the step the
//! mission is on now, for a progress display.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// One call that changed the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Vehicle time when the call returned, s.
    pub time: f64,
    /// The script's line.
    pub line: usize,
    /// The call, as written (`mode("LQR")`).
    pub call: String,
    /// `ok`, or what went wrong.
    pub outcome: String,
}

/// The journal of a run, shared between the script's thread and whoever displays it.
#[derive(Debug, Clone, Default)]
pub struct Journal {
    inner: Arc<Mutex<Inner>>,
    /// How many steps: read every control tick without taking the lock.
    len: Arc<AtomicUsize>,
}

#[derive(Debug, Default)]
struct Inner {
    steps: Vec<Step>,
    current: String,
}

impl Journal {
    /// The step the mission is on (`line 12: wait(60)`).
    pub fn current(&self) -> String {
        self.lock().current.clone()
    }

    /// The calls so far.
    pub fn steps(&self) -> Vec<Step> {
        self.lock().steps.clone()
    }

    /// How many calls so far.
    pub fn len(&self) -> usize {
        self.len.load(Ordering::Acquire)
    }

    /// Whether no call has been journaled yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The calls from the `first`-th on.
    pub fn steps_from(&self, first: usize) -> Vec<Step> {
        self.lock()
            .steps
            .get(first..)
            .map(<[Step]>::to_vec)
            .unwrap_or_default()
    }

    pub(crate) fn begin(&self, line: usize, call: &str) {
        self.lock().current = format!("line {line}: {call}");
    }

    pub(crate) fn record(&self, step: Step) {
        let mut inner = self.lock();
        inner.steps.push(step);
        self.len.store(inner.steps.len(), Ordering::Release);
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}
