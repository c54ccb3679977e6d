//! What the campaign holds each plant to (docs/identification.md, "The goal"): its identified
//! `p1..p8` against its own linearization, and the 20 cm step; and, where a plant misses the
//! identification goal, the explanation the numbers support, if any.

use serde::Serialize;

use crate::identify::Fits;

/// Relative error allowed on `p3`, `p6` (the input gains) and on an `A` entry at least a tenth
/// of the largest in its row.
pub const GOAL_MAIN: f64 = 0.05;
/// Relative error allowed on an `A` entry under a tenth of the largest in its row (it barely
/// shapes the response, so the data say little about it).
pub const GOAL_SMALL: f64 = 0.15;
/// The step must be within 1 cm for good this long after its transition starts, s.
pub const SETTLE_GOAL_S: f64 = 5.0;
/// A model's fit counts as at the noise ceiling when it is at most this many points below the
/// true model's fit on the same data.
pub const CEILING_MARGIN: f64 = 1.0;

/// The `p` indices of `A`'s rows 3 and 4 (`p1, p2, p7` and `p4, p5, p8`).
const ROWS: [[usize; 3]; 2] = [[0, 1, 6], [3, 4, 7]];

/// The error allowed on each `p`, judged on the truth's own sizes.
pub fn tolerances(truth: &[f64; 8]) -> [f64; 8] {
    let mut tol = [GOAL_MAIN; 8];
    for row in ROWS {
        let largest = row.iter().map(|&i| truth[i].abs()).fold(0.0, f64::max);
        for i in row {
            if truth[i].abs() < largest / 10.0 {
                tol[i] = GOAL_SMALL;
            }
        }
    }
    tol
}

/// Relative error of each `p`, percent: `100 (p - truth) / truth` (positive: larger in
/// magnitude than the truth, as docs/identification.md's tables give it).
pub fn errors_percent(p: &[f64; 8], truth: &[f64; 8]) -> [f64; 8] {
    std::array::from_fn(|i| 100.0 * (p[i] - truth[i]) / truth[i])
}

/// One parameter outside its tolerance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Miss {
    /// `p1`..`p8`.
    pub parameter: String,
    /// Its error, percent.
    pub error_percent: f64,
    /// What was allowed, percent.
    pub allowed_percent: f64,
}

/// The parameters outside the goal.
pub fn misses(p: &[f64; 8], truth: &[f64; 8]) -> Vec<Miss> {
    let errors = errors_percent(p, truth);
    tolerances(truth)
        .iter()
        .enumerate()
        .filter(|&(i, tol)| errors[i].abs() > 100.0 * tol || !errors[i].is_finite())
        .map(|(i, tol)| Miss {
            parameter: format!("p{}", i + 1),
            error_percent: errors[i],
            allowed_percent: 100.0 * tol,
        })
        .collect()
}

/// How many other sensor-noise seeds a plant that missed the goal is flown again with.
pub const NOISE_SEEDS: u64 = 4;
/// Of those, how many must identify for their mean to count.
pub const NOISE_SEEDS_NEEDED: usize = 3;

/// The same plant flown again with other sensor-noise seeds (its seed + 1 ..= + [`NOISE_SEEDS`]):
/// noise moves the error from seed to seed, a bias of the method stays.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseCheck {
    /// The other seeds.
    pub seeds: Vec<u64>,
    /// Each one's error per parameter, percent (`None`: that run gave no identification).
    pub error_percent: Vec<Option<[f64; 8]>>,
    /// The mean error over this plant's run and the others that identified, percent.
    pub mean_error_percent: [f64; 8],
    /// Runs in the mean.
    pub runs: usize,
    /// Every parameter's mean within its tolerance, over at least [`NOISE_SEEDS_NEEDED`] + 1
    /// runs.
    pub mean_within_goal: bool,
}

impl NoiseCheck {
    /// Of this run's errors and the other seeds' (`allowed`: the tolerances, percent).
    pub fn of(
        own: &[f64; 8],
        seeds: Vec<u64>,
        others: Vec<Option<[f64; 8]>>,
        allowed: &[f64; 8],
    ) -> Self {
        let all: Vec<&[f64; 8]> = std::iter::once(own)
            .chain(others.iter().flatten())
            .collect();
        let mean: [f64; 8] =
            std::array::from_fn(|k| all.iter().map(|e| e[k]).sum::<f64>() / all.len() as f64);
        let enough = all.len() > NOISE_SEEDS_NEEDED;
        Self {
            seeds,
            runs: all.len(),
            mean_within_goal: enough && (0..8).all(|k| mean[k].abs() <= allowed[k]),
            mean_error_percent: mean,
            error_percent: others,
        }
    }
}

/// Why a plant that missed the identification goal still says nothing against the method.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Explanation {
    /// The model fits the validation data as well as the plant's own linearization (every
    /// channel within [`CEILING_MARGIN`] points of it, or above), and the same plant flown with
    /// other noise seeds has a mean error within the goal: the miss is this run's noise.
    Noise {
        /// The largest shortfall of a fit below the truth's, points (negative: above it).
        worst_gap: f64,
        /// Runs in the mean (this one and the other seeds that identified).
        runs: usize,
        /// The largest |mean error| relative to its tolerance (at most 1).
        worst_mean_ratio: f64,
    },
    /// The model was refused for a fit under `ID_FIT_MIN`, and the plant's own linearization
    /// fits that channel under the threshold too: the noise caps the fit below the gate.
    CeilingBelowThreshold {
        /// The channel.
        channel: String,
        /// The truth's fit there, percent.
        truth_fit: f64,
        /// `ID_FIT_MIN`, percent.
        threshold: f64,
    },
}

impl Explanation {
    /// One line for the tables.
    pub fn text(&self) -> String {
        match self {
            Self::Noise {
                worst_gap,
                runs,
                worst_mean_ratio,
            } => format!(
                "noise: fits at most {worst_gap:.2} points under the truth's, and over {runs} \
                 noise seeds the mean error is within the goal (worst at {:.0} % of its \
                 tolerance)",
                100.0 * worst_mean_ratio
            ),
            Self::CeilingBelowThreshold {
                channel,
                truth_fit,
                threshold,
            } => format!(
                "the truth itself fits {channel} only {truth_fit:.1} % (< ID_FIT_MIN \
                 {threshold:.0} %): noise caps the fit below the gate"
            ),
        }
    }
}

fn channels(f: &Fits) -> [(&'static str, f64); 3] {
    [
        ("tilt", f.tilt),
        ("pos_rate", f.pos_rate),
        ("tilt_rate", f.tilt_rate),
    ]
}

/// The largest shortfall of a fit below the truth's, points.
pub fn fit_gap(fits: &Fits, truth_fits: &Fits) -> f64 {
    channels(fits)
        .iter()
        .zip(&channels(truth_fits))
        .map(|(o, t)| t.1 - o.1)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Whether an accepted model's fits are at the noise ceiling (worth flying other seeds).
pub fn at_ceiling(fits: &Fits, truth_fits: &Fits) -> bool {
    fit_gap(fits, truth_fits) <= CEILING_MARGIN
}

/// The noise explanation of an accepted model's miss, if the fits and the other seeds
/// support it.
pub fn explain_by_noise(
    fits: &Fits,
    truth_fits: &Fits,
    check: &NoiseCheck,
    allowed: &[f64; 8],
) -> Option<Explanation> {
    let worst_gap = fit_gap(fits, truth_fits);
    let worst_mean_ratio = (0..8)
        .map(|k| check.mean_error_percent[k].abs() / allowed[k])
        .fold(0.0, f64::max);
    (worst_gap <= CEILING_MARGIN && check.mean_within_goal).then_some(Explanation::Noise {
        worst_gap,
        runs: check.runs,
        worst_mean_ratio,
    })
}

/// The explanation of a refused model, if the truth fails the same threshold.
pub fn explain_refusal(fits: &Fits, truth_fits: &Fits, threshold: f64) -> Option<Explanation> {
    channels(fits)
        .iter()
        .zip(&channels(truth_fits))
        .find(|(o, t)| o.1 < threshold && t.1 < threshold)
        .map(|(_, t)| Explanation::CeilingBelowThreshold {
            channel: t.0.to_string(),
            truth_fit: t.1,
            threshold,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRUTH: [f64; 8] = [-12.0, -0.5, 0.002, 60.0, 3.0, -0.01, 0.05, -2.0];

    #[test]
    fn small_entries_of_a_row_get_the_wider_tolerance() {
        let tol = tolerances(&TRUTH);
        // Row 3: p1 = -12 is the largest; p2 = -0.5 and p7 = 0.05 are under a tenth.
        assert_eq!(tol[0], GOAL_MAIN);
        assert_eq!(tol[1], GOAL_SMALL);
        assert_eq!(tol[6], GOAL_SMALL);
        // Row 4: p4 = 60; p5 = 3 and p8 = -2 are under a tenth.
        assert_eq!(tol[3], GOAL_MAIN);
        assert_eq!(tol[4], GOAL_SMALL);
        // The input gains always 5 %.
        assert_eq!(tol[2], GOAL_MAIN);
        assert_eq!(tol[5], GOAL_MAIN);
    }

    #[test]
    fn a_parameter_past_its_tolerance_is_a_miss_and_one_within_is_not() {
        let mut p = TRUTH;
        p[0] *= 1.049;
        p[1] *= 0.86;
        assert!(misses(&p, &TRUTH).is_empty());
        p[0] = TRUTH[0] * 1.06;
        p[2] = TRUTH[2] * 0.9;
        let m = misses(&p, &TRUTH);
        assert_eq!(
            m.iter().map(|m| m.parameter.as_str()).collect::<Vec<_>>(),
            ["p1", "p3"]
        );
        assert!((m[0].error_percent - 6.0).abs() < 1e-9);
        // Smaller in magnitude than the truth: negative.
        assert!((m[1].error_percent + 10.0).abs() < 1e-9);
    }

    const FITS: Fits = Fits {
        tilt: 96.0,
        pos_rate: 88.0,
        tilt_rate: 95.0,
    };

    #[test]
    fn noise_explains_a_miss_only_at_the_ceiling_and_with_a_mean_within_the_goal() {
        let allowed = [5.0; 8];
        let own = [6.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let scatter = |e: f64| Some([e, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let noisy = NoiseCheck::of(
            &own,
            vec![2, 3, 4, 5],
            vec![scatter(-3.0), scatter(1.0), scatter(-4.0), None],
            &allowed,
        );
        assert_eq!(noisy.runs, 4);
        assert!(noisy.mean_within_goal);
        assert_eq!(noisy.mean_error_percent[0], 0.0);
        let close = Fits {
            pos_rate: 87.5,
            ..FITS
        };
        match explain_by_noise(&close, &FITS, &noisy, &allowed) {
            Some(Explanation::Noise {
                worst_gap, runs, ..
            }) => {
                assert!((worst_gap - 0.5).abs() < 1e-9);
                assert_eq!(runs, 4);
            }
            other => panic!("{other:?}"),
        }
        let worse = Fits {
            pos_rate: 80.0,
            ..FITS
        };
        assert_eq!(explain_by_noise(&worse, &FITS, &noisy, &allowed), None);
        // A bias: every seed misses the same way.
        let biased = NoiseCheck::of(&own, vec![2, 3, 4, 5], vec![scatter(6.5); 4], &allowed);
        assert!(!biased.mean_within_goal);
        assert_eq!(explain_by_noise(&close, &FITS, &biased, &allowed), None);
        // Too few other runs identified.
        let few = NoiseCheck::of(
            &own,
            vec![2, 3, 4, 5],
            vec![scatter(-6.0), None, None, None],
            &allowed,
        );
        assert!(!few.mean_within_goal);
    }

    #[test]
    fn a_refusal_is_explained_only_by_a_truth_under_the_same_threshold() {
        let truth = Fits {
            tilt: 90.0,
            pos_rate: 35.0,
            tilt_rate: 80.0,
        };
        let ours = Fits {
            pos_rate: 34.0,
            ..truth
        };
        let e = explain_refusal(&ours, &truth, 40.0).unwrap();
        assert!(
            e.text().contains("pos_rate") && e.text().contains("35.0"),
            "{}",
            e.text()
        );
        let good_truth = Fits {
            pos_rate: 60.0,
            ..truth
        };
        assert_eq!(explain_refusal(&ours, &good_truth, 40.0), None);
    }
}
