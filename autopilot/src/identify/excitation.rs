//! IDENTIFY's excitation: the multisine of each excited plane, built from plain settings, and
//! where a running excitation is at a moment (leading in, recording, done).

use super::multisine::{self, Multisine, Phases};

/// How IDENTIFY excites the planes (`ID_ALPHA`, `ID_PLANES`, `ID_PERIODS`, `ID_LEAD_S`,
/// `ID_DESIGN`, `ID_PHASES`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExcitationSettings {
    /// The multisine's overall scale alpha.
    pub alpha: f64,
    /// Excited planes (x, y).
    pub planes: [bool; 2],
    /// Recording length, s.
    pub length: f64,
    /// Excitation before the recording starts, s.
    pub lead_in: f64,
    /// The designed amplitudes ([`multisine::DESIGNED_AMPLITUDES`]) instead of the paper's.
    pub designed: bool,
    /// How the lines' phases are chosen.
    pub phases: Phases,
}

/// A running IDENTIFY: which planes, their multisines, and when it started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excitation {
    /// Excited planes (x, y).
    pub planes: [bool; 2],
    /// The multisine of each plane.
    pub multisine: [Multisine; 2],
    /// Frame time at the start, us.
    pub start_us: u64,
    /// Excitation before the recording starts, s.
    pub lead_in: f64,
    /// Recording length, s.
    pub length: f64,
}

/// Where a running excitation is at a moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExcitationAt {
    /// Still exciting: the excitation `d` of each plane, m/s, and whether it is recorded.
    Running {
        /// The excitation of each plane, m/s.
        d: [f64; 2],
        /// Past the lead-in: the tick is recorded.
        recording: bool,
    },
    /// The recording is complete.
    Done,
}

impl Excitation {
    /// The excitation that starts at `start_us` with `settings`.
    pub fn start(settings: &ExcitationSettings, start_us: u64) -> Self {
        let s = settings;
        let excited = |i: usize, offset| {
            let m = Multisine::paper(s.alpha, offset, s.phases);
            let m = if s.designed {
                m.with_amplitudes(multisine::DESIGNED_AMPLITUDES)
            } else {
                m
            };
            m.scaled_if(s.planes[i])
        };
        // Both planes at once: x on lines one bin above y's, so they never collide.
        let both = s.planes[0] && s.planes[1];
        Self {
            planes: s.planes,
            multisine: [excited(0, u32::from(both)), excited(1, 0)],
            start_us,
            lead_in: s.lead_in,
            length: s.length,
        }
    }

    /// Where the excitation is at frame time `time_us`.
    pub fn at(&self, time_us: u64) -> ExcitationAt {
        let t = time_us.saturating_sub(self.start_us) as f64 * 1e-6;
        if t >= self.lead_in + self.length - 1e-9 {
            ExcitationAt::Done
        } else {
            ExcitationAt::Running {
                d: [self.multisine[0].value(t), self.multisine[1].value(t)],
                recording: t >= self.lead_in - 1e-9,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(planes: [bool; 2]) -> ExcitationSettings {
        ExcitationSettings {
            alpha: 1.0,
            planes,
            length: 200.0,
            lead_in: 5.0,
            designed: false,
            phases: Phases::Schroeder,
        }
    }

    #[test]
    fn an_excitation_leads_in_then_records_then_is_done() {
        // GIVEN an excitation of x alone started at 1 s, 5 s of lead-in and 200 s recorded
        let ex = Excitation::start(&settings([true, false]), 1_000_000);
        // WHEN it is asked at 2 s, 7 s and 206 s
        let at = |s: u64| ex.at(s * 1_000_000);
        // THEN it excites x only, records after the lead-in and ends after the recording
        let ExcitationAt::Running { d, recording } = at(2) else {
            panic!("running at 2 s");
        };
        assert!(d[0] != 0.0 && d[1] == 0.0 && !recording);
        assert!(matches!(
            at(7),
            ExcitationAt::Running {
                recording: true,
                ..
            }
        ));
        assert_eq!(at(206), ExcitationAt::Done);
    }

    #[test]
    fn both_planes_at_once_use_lines_one_bin_apart() {
        // GIVEN both planes excited
        let ex = Excitation::start(&settings([true, true]), 0);
        // THEN x's lines sit one bin above y's
        let [x, y] = ex.multisine.map(|m| m.bins());
        assert_eq!(x, y.map(|b| b + 1));
    }
}
