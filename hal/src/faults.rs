//! Faults a simulated board can be told to put into its frames, to test what the autopilot does
//! with them: a clock that goes back (a board that rebooted) or jumps forward, and trackball
//! counts that jump (a glitched or reset counter). Each fault starts at a time of the plant's
//! own clock and holds from then on, as the real fault would.

use crate::SensorFrame;

/// The faults of a board's frames.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FrameFaults {
    /// From each `(at_us, shift_us)` on, the frame's clock reads `shift_us` off the plant's
    /// (the shifts add up; a negative one sends the clock back). A clock that would read below
    /// zero reads zero.
    pub clock: Vec<(u64, i64)>,
    /// From each `(at_us, counts)` on, the trackball counts read `counts` off (they add up).
    pub trackball: Vec<(u64, [i32; 2])>,
}

impl FrameFaults {
    /// No fault.
    pub fn none() -> Self {
        Self::default()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.clock.is_empty() && self.trackball.is_empty()
    }

    /// Puts the faults due at the frame's (plant) time into it.
    pub fn apply(&self, frame: &mut SensorFrame) {
        let t = frame.time_us;
        let shift: i128 = self
            .clock
            .iter()
            .filter(|(at, _)| t >= *at)
            .map(|(_, s)| i128::from(*s))
            .sum();
        frame.time_us = (i128::from(t) + shift).clamp(0, i128::from(u64::MAX)) as u64;
        for (at, counts) in &self.trackball {
            if t >= *at {
                for i in 0..2 {
                    frame.trackball[i] = frame.trackball[i].wrapping_add(counts[i]);
                }
            }
        }
    }

    /// Parses one fault as the emulator's command line gives it: `clock:AT_S:SHIFT_MS` (the
    /// clock shifted by SHIFT_MS, negative for back, from AT_S seconds on) or
    /// `trackball:AT_S:COUNTS_X:COUNTS_Y`.
    ///
    /// # Errors
    /// The spec and what was expected.
    pub fn add_spec(&mut self, spec: &str) -> Result<(), String> {
        let parts: Vec<&str> = spec.split(':').collect();
        let seconds = |s: &str| -> Result<u64, String> {
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() && (0.0..=1e6).contains(&v) => Ok((v * 1e6).round() as u64),
                _ => Err(format!(
                    "`{spec}`: `{s}` is not a time: seconds from 0 to 1e6"
                )),
            }
        };
        let int = |s: &str, what: &str| -> Result<i64, String> {
            s.parse::<i64>()
                .map_err(|_| format!("`{spec}`: `{s}` is not a whole number of {what}"))
        };
        match parts.as_slice() {
            ["clock", at, shift_ms] => {
                let ms = int(shift_ms, "milliseconds")?;
                let us = ms
                    .checked_mul(1000)
                    .filter(|us| us.unsigned_abs() <= 1_000_000_000_000)
                    .ok_or_else(|| format!("`{spec}`: a shift of at most 1e9 ms either way"))?;
                self.clock.push((seconds(at)?, us));
                Ok(())
            }
            ["trackball", at, x, y] => {
                let c = |s: &str| {
                    int(s, "counts").and_then(|v| {
                        i32::try_from(v)
                            .map_err(|_| format!("`{spec}`: `{s}` does not fit 32 bits"))
                    })
                };
                self.trackball.push((seconds(at)?, [c(x)?, c(y)?]));
                Ok(())
            }
            _ => Err(format!(
                "`{spec}` is not a fault: clock:AT_S:SHIFT_MS or trackball:AT_S:COUNTS_X:COUNTS_Y"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: u64) -> SensorFrame {
        SensorFrame {
            time_us: t,
            trackball: [10, -10],
            ..SensorFrame::default()
        }
    }

    #[test]
    fn a_clock_fault_holds_from_its_time_on_and_never_reads_below_zero() {
        let mut faults = FrameFaults::none();
        faults.add_spec("clock:2:-1500").unwrap();
        faults.add_spec("clock:3:-9000000").unwrap();
        let mut f = at(1_999_999);
        faults.apply(&mut f);
        assert_eq!(f.time_us, 1_999_999);
        let mut f = at(2_000_000);
        faults.apply(&mut f);
        assert_eq!(f.time_us, 500_000, "1.5 s back");
        let mut f = at(3_000_000);
        faults.apply(&mut f);
        assert_eq!(f.time_us, 0);
    }

    #[test]
    fn a_trackball_fault_offsets_the_counts_wrapping() {
        let mut faults = FrameFaults::none();
        faults.add_spec("trackball:1:2147483647:5").unwrap();
        let mut f = at(1_000_000);
        faults.apply(&mut f);
        assert_eq!(f.trackball, [10i32.wrapping_add(i32::MAX), -5]);
    }

    #[test]
    fn bad_specs_say_what_was_expected() {
        let mut faults = FrameFaults::none();
        for bad in [
            "clock:x:5",
            "clock:1",
            "clock:-1:5",
            "clock:1:1e3",
            "clock:1:99999999999999",
            "trackball:1:5",
            "trackball:1:5:99999999999",
            "wobble",
        ] {
            let err = faults.add_spec(bad).unwrap_err();
            assert!(err.contains(bad) || err.contains("not a fault"), "{err}");
        }
        assert!(faults.is_empty());
    }
}
