//! The vehicle's clock: the board's clock made monotone and free of jumps.
//!
//! Vehicle time starts at the board time of the first frame (so on a sound board the two are
//! equal, and a run's log and command hash do not change). Each later frame advances it by the
//! board's own step when that step is sane: forward, and at most `FS_CLK_JUMP` frame periods.
//! A board clock that goes back (a board that rebooted) or jumps further forward advances
//! vehicle time by one nominal frame period instead, and is a clock fault. So nothing that runs
//! on vehicle time (the schedule, IDENTIFY's multisine, TRACK's reference, the ground-station
//! streams) ever sees time go back, and a jump never makes every command due at once. A frame
//! repeated with the same time (the lockstep emulator says its frame again after a stall) does
//! not advance vehicle time and is no fault; nor is the first frame after frames were lost,
//! whose step is the silence (which the runtime's frame timeout has already acted on).

/// What a frame's board time did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockStep {
    /// The first frame.
    First,
    /// A sane step forward: vehicle time advanced by it.
    Steady {
        /// The step, us.
        step_us: u64,
    },
    /// The same time as the last frame (a frame said again).
    Repeated,
    /// The first frame after frames were lost.
    Resumed,
    /// The board clock went back.
    Back {
        /// How far, us.
        by_us: u64,
    },
    /// The board clock jumped forward by more than the limit.
    Jump {
        /// The step, us.
        step_us: u64,
    },
}

impl ClockStep {
    /// Whether it is a clock fault.
    pub fn is_fault(self) -> bool {
        matches!(self, ClockStep::Back { .. } | ClockStep::Jump { .. })
    }
}

/// The vehicle's clock.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VehicleClock {
    last_board_us: Option<u64>,
    now_us: u64,
    lost: bool,
}

impl VehicleClock {
    /// The vehicle time a frame at `board_us` would get, and what its board time did, without
    /// taking the frame. `period_us` is the nominal frame period, `jump_us` the largest sane
    /// step.
    pub fn peek(&self, board_us: u64, period_us: u64, jump_us: u64) -> (u64, ClockStep) {
        let Some(last) = self.last_board_us else {
            return (board_us, ClockStep::First);
        };
        let next = self.now_us.saturating_add(period_us);
        if board_us < last {
            return (
                next,
                ClockStep::Back {
                    by_us: last - board_us,
                },
            );
        }
        let step_us = board_us - last;
        if step_us == 0 {
            (self.now_us, ClockStep::Repeated)
        } else if self.lost {
            (next, ClockStep::Resumed)
        } else if step_us > jump_us {
            (next, ClockStep::Jump { step_us })
        } else {
            (
                self.now_us.saturating_add(step_us),
                ClockStep::Steady { step_us },
            )
        }
    }

    /// Takes a frame at `board_us`: its vehicle time and what its board time did.
    pub fn take(&mut self, board_us: u64, period_us: u64, jump_us: u64) -> (u64, ClockStep) {
        let (now, step) = self.peek(board_us, period_us, jump_us);
        self.last_board_us = Some(board_us);
        self.now_us = now;
        self.lost = false;
        (now, step)
    }

    /// Frames were lost: the next frame's step is the silence, not a jump.
    pub fn frames_lost(&mut self) {
        self.lost = true;
    }

    /// Vehicle time of the last frame, us.
    pub fn now_us(&self) -> u64 {
        self.now_us
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 5_000;
    const JUMP: u64 = 10 * P;

    fn clock_at(board_us: u64) -> VehicleClock {
        let mut c = VehicleClock::default();
        c.take(board_us, P, JUMP);
        c
    }

    #[test]
    fn a_sound_board_clock_is_vehicle_time() {
        let mut c = clock_at(1_000_000);
        for k in 1..100 {
            let (now, step) = c.take(1_000_000 + k * P, P, JUMP);
            assert_eq!(now, 1_000_000 + k * P);
            assert_eq!(step, ClockStep::Steady { step_us: P });
        }
        // A late frame within the limit is still time that passed.
        assert_eq!(
            c.take(1_000_000 + 99 * P + 8 * P, P, JUMP).0,
            1_000_000 + 107 * P
        );
    }

    #[test]
    fn a_clock_that_goes_back_advances_vehicle_time_by_one_period_and_goes_on_from_there() {
        let mut c = clock_at(10_000_000);
        let (now, step) = c.take(1_000, P, JUMP);
        assert_eq!(now, 10_000_000 + P);
        assert_eq!(step, ClockStep::Back { by_us: 9_999_000 });
        let (now, step) = c.take(1_000 + P, P, JUMP);
        assert_eq!(
            (now, step),
            (10_000_000 + 2 * P, ClockStep::Steady { step_us: P })
        );
    }

    #[test]
    fn a_jump_forward_advances_vehicle_time_by_one_period() {
        let mut c = clock_at(0);
        let (now, step) = c.take(3_600_000_000, P, JUMP);
        assert_eq!(now, P);
        assert!(step.is_fault());
        let (now, _) = c.take(u64::MAX, P, JUMP);
        assert_eq!(now, 2 * P, "no overflow at the end of the clock");
    }

    #[test]
    fn a_repeated_frame_and_the_frame_after_a_silence_are_no_fault() {
        let mut c = clock_at(1_000);
        assert_eq!(c.take(1_000, P, JUMP), (1_000, ClockStep::Repeated));
        c.frames_lost();
        assert_eq!(c.take(2_001_000, P, JUMP), (1_000 + P, ClockStep::Resumed));
        // Back after a silence is still back (the board rebooted meanwhile).
        c.frames_lost();
        assert!(matches!(c.take(0, P, JUMP).1, ClockStep::Back { .. }));
    }

    #[test]
    fn peeking_takes_nothing() {
        let c = clock_at(1_000);
        assert_eq!(c.peek(1_000 + P, P, JUMP).0, 1_000 + P);
        assert_eq!(c.now_us(), 1_000);
    }
}
