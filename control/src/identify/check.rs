//! The first step: a record long enough for two excitation periods, excited in both, with the
//! loop and the excitation it ran; the segments the later steps read.

use super::closed_loop::Segment;
use super::experiment::{Experiment, LoopRecord, MultisineRecord, PlaneRecord};
use super::simulation_error::{Problem, std_dev};
use super::{IdentifyError, IdentifySettings};

/// What the later steps read of a record that passed the check.
pub(super) struct Plan {
    /// Sample period, s.
    pub ts: f64,
    /// The ball's radius the conditioning used, m.
    pub radius: f64,
    /// Samples in one excitation period.
    pub period_samples: usize,
    /// Samples used: two periods.
    pub need: usize,
    /// The first period less its first sample (which gives the controller's state before it).
    pub estimation: Segment,
    /// The second period.
    pub validation: Segment,
    /// The loop as it ran.
    pub controller: LoopRecord,
    /// The excitation as it ran.
    pub multisine: MultisineRecord,
}

impl Plan {
    /// Checks `record` of `experiment`.
    ///
    /// # Errors
    /// [`IdentifyError`] for too little data, no excitation or no loop recorded.
    pub fn check(experiment: &Experiment, record: &PlaneRecord) -> Result<Self, IdentifyError> {
        let ts = experiment.ts;
        let period_samples = (experiment.period / ts).round() as usize;
        let need = 2 * period_samples;
        // Every series the later steps read, as long as the shortest of them.
        let have = [
            record.d.len(),
            record.x.len(),
            record.u.len(),
            record.error.len(),
            record.integral.len(),
        ]
        .into_iter()
        .min()
        .unwrap_or(0);
        if have < need || period_samples < 100 {
            return Err(IdentifyError::TooLittleData {
                have,
                need,
                period: experiment.period,
            });
        }
        let controller = record.controller.ok_or(IdentifyError::NoController)?;
        let multisine = record
            .multisine
            .ok_or(IdentifyError::NoExcitation("recorded"))?;
        // The first sample gives the controller's state before the segment.
        let estimation = Segment {
            start: 1,
            len: period_samples - 1,
        };
        let validation = Segment {
            start: period_samples,
            len: period_samples,
        };
        for (name, seg) in [("estimation", estimation), ("validation", validation)] {
            let rms = std_dev(record.d[seg.start..seg.start + seg.len].iter().copied());
            if rms < 1e-6 {
                return Err(IdentifyError::NoExcitation(name));
            }
        }
        Ok(Self {
            ts,
            radius: experiment.ball_radius,
            period_samples,
            need,
            estimation,
            validation,
            controller,
            multisine,
        })
    }

    /// Both periods from the estimation segment's first sample.
    pub fn whole(&self) -> Segment {
        Segment {
            start: 1,
            len: self.need - 1,
        }
    }

    /// The record's states over the estimation segment.
    pub fn estimation_states<'a>(&self, record: &'a PlaneRecord) -> &'a [[f64; 4]] {
        &record.x[self.estimation.start..self.estimation.start + self.estimation.len]
    }

    /// The simulation-error problem of the estimation segment.
    pub fn problem<'a>(&self, record: &'a PlaneRecord, settings: &IdentifySettings) -> Problem<'a> {
        let measured = self.estimation_states(record);
        let scale = [1, 2, 3].map(|c| std_dev(measured.iter().map(|m| m[c])).max(1e-9));
        Problem {
            record,
            controller: self.controller,
            ts: self.ts,
            radius: self.radius,
            estimation: self.estimation,
            skip: ((settings.skip_seconds / self.ts) as usize).min(self.period_samples / 2),
            measured,
            scale,
            scratch: vec![[0.0; 3]; self.period_samples],
        }
    }
}
