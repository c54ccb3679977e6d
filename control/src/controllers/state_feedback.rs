//! LQR mode: `u = -K (x - x_ref)` with, when the gain was designed on the model with one
//! sample of input delay, a fifth entry on the previous command.

/// What the state feedback did last.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StateFeedbackStatus {
    /// The command.
    pub output: f64,
}

/// State feedback for one plane.
#[derive(Debug, Clone, Default)]
pub struct StateFeedback {
    previous: f64,
    status: StateFeedbackStatus,
}

impl StateFeedback {
    /// Starts afresh (a mode entered). The delay state stays what was last sent: a mode change
    /// does not change the command the motors are running.
    pub fn reset(&mut self) {
        self.status = StateFeedbackStatus::default();
    }

    /// One step on the state error; `k[4]` weighs the previous command (zero for a design
    /// without the delay state).
    pub fn update(&mut self, k: &[f64; 5], error: &[f64; 4], feedforward: f64) -> f64 {
        let u = -(k[0] * error[0]
            + k[1] * error[1]
            + k[2] * error[2]
            + k[3] * error[3]
            + k[4] * self.previous)
            + feedforward;
        self.previous = u;
        self.status = StateFeedbackStatus { output: u };
        u
    }

    /// Tells the loop what was really sent (after limits), the delay state's true value.
    pub fn sent(&mut self, u: f64) {
        self.previous = u;
    }

    /// The previous command (the delay state).
    pub fn previous(&self) -> f64 {
        self.previous
    }

    /// For logging.
    pub fn status(&self) -> StateFeedbackStatus {
        self.status
    }
}
