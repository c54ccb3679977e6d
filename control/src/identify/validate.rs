//! Validation: the model's pure simulation of both periods from the estimated initial state,
//! the paper's fit per channel on the second period, and the response at the excited lines.

use super::check::Plan;
use super::closed_loop::{self, Outputs, Segment, measured, simulate};
use super::experiment::{Experiment, PlaneRecord};
use super::simulation_error::Problem;
use super::spectrum;
use super::{Fits, Identification, LineCheck};

/// The validation period's outputs simulated from an initial state and offset.
pub(super) struct Validation<'a> {
    pub plan: &'a Plan,
    pub record: &'a PlaneRecord,
}

impl Validation<'_> {
    /// The validation period's outputs of `p` from `x0` and `offset` (a pure simulation of both
    /// periods), the first sample at which the command limit clipped, and whether all outputs
    /// were finite.
    pub fn simulate(
        &self,
        p: &[f64; 8],
        x0: &[f64; 3],
        offset: f64,
    ) -> (Vec<Outputs>, Option<usize>, bool) {
        let plan = self.plan;
        let whole = plan.whole();
        let v = plan.validation.start - whole.start;
        let mut out = vec![[0.0; 3]; plan.validation.len];
        let mut finite = true;
        let clipped = closed_loop::simulate_each(
            p,
            &[(*x0, offset)],
            self.record,
            &plan.controller,
            plan.ts,
            plan.radius,
            whole,
            |i, [o]| {
                finite &= o.iter().all(|v| v.is_finite());
                if i >= v {
                    out[i - v] = o;
                }
            },
        );
        (out, clipped, finite)
    }

    /// The initial state and offset with `p` held, and the validation's simulation from them,
    /// which (from the estimation segment's first sample on) is the held step's check: the step
    /// is the answer if the limit clipped nothing in the estimation segment (where the step
    /// fits), at the guess or at the step, and the outputs are finite; a clip after it is the
    /// validation's business. Else the damped fit.
    pub fn held_and_simulated(
        &self,
        problem: &mut Problem<'_>,
        p: &[f64; 8],
        guess: [f64; 4],
    ) -> Option<([f64; 4], Vec<Outputs>)> {
        let (step, clipped) = problem.held_step(p, guess)?;
        let (simulated, first_clip, finite) =
            self.simulate(p, &[step[0], step[1], step[2]], step[3]);
        if !clipped && finite && first_clip.is_none_or(|i| i >= self.plan.estimation.len) {
            return Some((step, simulated));
        }
        let held = problem.held_fit(p, guess)?;
        Some((
            held,
            self.simulate(p, &[held[0], held[1], held[2]], held[3]).0,
        ))
    }

    /// The record's states over the validation period.
    pub fn measured(&self) -> &[[f64; 4]] {
        let v = self.plan.validation;
        &self.record.x[v.start..v.start + v.len]
    }
}

/// The fit `100 (1 - |m - s| / |m - mean m|)` of each output, `measured` the record's states
/// (tilt, pos', tilt' the outputs) and `simulated` the model's outputs over the same samples.
pub(super) fn fits(measured: &[[f64; 4]], simulated: &[Outputs]) -> Fits {
    let n = measured.len() as f64;
    let mut mean = [0.0; 3];
    for m in measured {
        for c in 0..3 {
            mean[c] += m[c + 1];
        }
    }
    let mean = mean.map(|sum| sum / n);
    let (mut err, mut var) = ([0.0; 3], [0.0; 3]);
    for (m, s) in measured.iter().zip(simulated) {
        for c in 0..3 {
            err[c] += (m[c + 1] - s[c]).powi(2);
            var[c] += (m[c + 1] - mean[c]).powi(2);
        }
    }
    let fit = |c: usize| 100.0 * (1.0 - (err[c] / var[c].max(1e-300)).sqrt());
    Fits {
        tilt: fit(0),
        pos_rate: fit(1),
        tilt_rate: fit(2),
    }
}

/// The measured and the model's response to `d` at each excited line of the validation period.
pub(super) fn line_checks(
    record: &PlaneRecord,
    simulated_validation: &[Outputs],
    seg: Segment,
    bins: &[usize; 5],
    hz: &[f64; 5],
) -> Vec<LineCheck> {
    let n = seg.len;
    let dft = spectrum::BinDft::at(n, bins);
    let x = &record.x[seg.start..seg.start + n];
    let (d, tilt) = dft.pair(
        record.d[seg.start..seg.start + n].iter().copied(),
        x.iter().map(|s| s[1]),
    );
    let (speed, rate) = dft.pair(x.iter().map(|s| s[2]), x.iter().map(|s| s[3]));
    let sim = &simulated_validation[..n];
    let (sim_tilt, sim_speed) = dft.pair(sim.iter().map(|s| s[0]), sim.iter().map(|s| s[1]));
    let (sim_rate, _) = dft.pair(sim.iter().map(|s| s[2]), std::iter::repeat(0.0));
    // The values are in the order of `bins`.
    hz.iter()
        .enumerate()
        .map(|(i, &f)| LineCheck {
            hz: f,
            measured: [tilt[i], speed[i], rate[i]].map(|v| (v / d[i]).norm()),
            model: [sim_tilt[i], sim_speed[i], sim_rate[i]].map(|v| (v / d[i]).norm()),
        })
        .collect()
}

/// The validation period's measured and simulated outputs of an identification (for plots).
pub fn validation_outputs(
    experiment: &Experiment,
    record: &PlaneRecord,
    id: &Identification,
) -> Option<(Vec<Outputs>, Vec<Outputs>)> {
    let controller = record.controller?;
    let n = (experiment.period / experiment.ts).round() as usize;
    if record.len() < 2 * n {
        return None;
    }
    let whole = Segment {
        start: 1,
        len: 2 * n - 1,
    };
    let mut simulated = vec![[0.0; 3]; whole.len];
    simulate(
        &id.p,
        &id.initial_state,
        id.tilt_offset,
        record,
        &controller,
        experiment.ts,
        experiment.ball_radius,
        whole,
        &mut simulated,
    );
    let measured = measured(record, whole);
    let v = n - 1;
    Some((measured[v..].to_vec(), simulated[v..].to_vec()))
}
