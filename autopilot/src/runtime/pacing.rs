//! Pacing: a simulated run at `--speed K` waits so that vehicle time runs K times wall time.

use std::time::{Duration, Instant};

/// How fast a simulated run goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// As fast as the machine allows (lockstep boards only).
    Max,
    /// This many times real time.
    Factor(f64),
}

impl std::str::FromStr for Speed {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "max" {
            return Ok(Speed::Max);
        }
        match s.parse::<f64>() {
            Ok(k) if k.is_finite() && (1e-3..=1e6).contains(&k) => Ok(Speed::Factor(k)),
            _ => Err(format!(
                "`{s}` is not a speed: use max or a factor from 0.001 to 1e6, e.g. 1.0"
            )),
        }
    }
}

/// Keeps vehicle time in step with the wall clock.
#[derive(Debug)]
pub struct Pacer {
    start: Instant,
    speed: Speed,
}

impl Pacer {
    /// Starts pacing now.
    pub fn new(speed: Speed) -> Self {
        Self {
            start: Instant::now(),
            speed,
        }
    }

    /// Wall time since the start.
    pub fn elapsed(&self) -> Duration {
        self.start.elapsed()
    }

    /// Sleeps until vehicle time `t` (s) is due.
    pub fn wait_for(&self, t: f64) {
        if let Speed::Factor(k) = self.speed {
            let due = self.start + Duration::from_secs_f64((t / k).max(0.0));
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse_and_refuse_what_cannot_be_paced() {
        assert_eq!("max".parse::<Speed>(), Ok(Speed::Max));
        assert_eq!("2".parse::<Speed>(), Ok(Speed::Factor(2.0)));
        for bad in ["0", "-1", "nan", "1e-20", "fast"] {
            assert!(bad.parse::<Speed>().is_err(), "{bad}");
        }
    }
}
