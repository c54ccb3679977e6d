//! Commands at vehicle times, for tests and tools that drive a run directly (missions sequence the
//! runs users start).

use crate::mode::Command;

/// A command at a vehicle time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scheduled {
    /// Seconds after the first frame.
    pub t: f64,
    /// The command.
    pub command: Command,
}

/// A schedule being played: the commands come out in order once their time has come.
#[derive(Debug)]
pub struct Schedule<'a> {
    items: &'a [Scheduled],
    next: usize,
}

impl<'a> Schedule<'a> {
    /// Plays `items` (sorted by time).
    pub fn new(items: &'a [Scheduled]) -> Self {
        Self { items, next: 0 }
    }

    /// Appends the commands due at `t` (s after the first frame) to `out`.
    pub fn due(&mut self, t: f64, out: &mut Vec<Command>) {
        while let Some(item) = self.items.get(self.next)
            && item.t <= t + 1e-9
        {
            out.push(item.command);
            self.next += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_come_out_once_when_due() {
        let items = [
            Scheduled {
                t: 0.0,
                command: Command::Arm,
            },
            Scheduled {
                t: 1.0,
                command: Command::Disarm,
            },
        ];
        let mut schedule = Schedule::new(&items);
        let mut out = Vec::new();
        schedule.due(0.5, &mut out);
        assert_eq!(out, [Command::Arm]);
        out.clear();
        schedule.due(0.5, &mut out);
        assert!(out.is_empty());
        schedule.due(1.0, &mut out);
        assert_eq!(out, [Command::Disarm]);
    }
}
