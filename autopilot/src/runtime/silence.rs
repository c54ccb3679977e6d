//! The watch on the board going silent: when no frame has come, the user is told once a
//! second, and a run that gives up after a silence ends.

use std::time::{Duration, Instant};

/// Tells the user, once a second, that the board is silent.
pub(super) struct SilenceWatch {
    last_frame_at: Instant,
    last_warned: Option<Instant>,
}

impl SilenceWatch {
    pub(super) fn new() -> Self {
        Self {
            last_frame_at: Instant::now(),
            last_warned: None,
        }
    }

    /// A frame came.
    pub(super) fn frame(&mut self) {
        self.last_frame_at = Instant::now();
        self.last_warned = None;
    }

    /// No frame came in time: a warning, unless one went out less than a second ago.
    pub(super) fn silent(&mut self, any_frame_yet: bool) {
        if self
            .last_warned
            .is_none_or(|at| at.elapsed() >= Duration::from_secs(1))
        {
            let silent_s = self.last_frame_at.elapsed().as_secs_f64();
            if any_frame_yet {
                tracing::warn!(silent_s, "the board has stopped sending frames");
            } else {
                tracing::warn!(silent_s, "no sensor frame from the board yet");
            }
            self.last_warned = Some(Instant::now());
        }
    }

    /// Whether the board has been silent for `limit` or longer.
    pub(super) fn for_longer_than(&self, limit: Duration) -> bool {
        self.last_frame_at.elapsed() >= limit
    }
}
