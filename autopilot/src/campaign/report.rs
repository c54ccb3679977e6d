//! The campaign's report: every plant's outcome, the spread across plants, and the same as a
//! terminal table and as Markdown.

use serde::Serialize;

use super::goal;
use super::outcome::PlantOutcome;

/// How the campaign was set up.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignSetup {
    /// The command that runs this campaign again.
    pub command: String,
    /// The base plant file (`default`: hal/plants/default.toml).
    pub base_plant: String,
    /// The parameter file, if any.
    pub params: Option<String>,
    /// Plants drawn.
    pub plants: usize,
    /// Relative spread of each factor.
    pub spread: f64,
    /// How each factor is drawn.
    pub distribution: String,
    /// The campaign's seed.
    pub seed: u64,
    /// The plant-file fields that are scaled.
    pub scaled: Vec<&'static str>,
    /// The mission each plant flies.
    pub mission: String,
    /// The goal: p3, p6 and the large A entries, percent.
    pub goal_main_percent: f64,
    /// The goal: the small A entries, percent.
    pub goal_small_percent: f64,
    /// The goal: the step settled within 1 cm, s.
    pub goal_settle_s: f64,
    /// A fit this close to the truth's is at the noise ceiling, points.
    pub ceiling_margin: f64,
    /// `ID_FIT_MIN`, percent.
    pub id_fit_min: f64,
}

/// Median and largest of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// Largest.
    pub max: f64,
}

impl Spread {
    /// Of `values` (`None` when there are none).
    pub fn of(mut values: Vec<f64>) -> Option<Self> {
        values.retain(|v| v.is_finite());
        if values.is_empty() {
            return None;
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let median = if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        };
        Some(Self {
            median,
            max: values[n - 1],
        })
    }
}

/// The spread across plants.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignSummary {
    /// Plants run.
    pub plants: usize,
    /// Plants that passed (identified within the goal or explained, step within the goal).
    pub passed: usize,
    /// Identified within the goal.
    pub within_goal: usize,
    /// Outside the goal, explained by the noise.
    pub explained: usize,
    /// Models accepted.
    pub accepted: usize,
    /// Steps settled within the goal.
    pub settled: usize,
    /// Plants that fell.
    pub fell: usize,
    /// Plants with a failure.
    pub failed: usize,
    /// |error| of each p across plants, percent.
    pub abs_error_percent: Vec<Option<Spread>>,
    /// Settling time, s.
    pub settle_s: Option<Spread>,
    /// Overshoot, percent.
    pub overshoot_percent: Option<Spread>,
    /// Largest tilt while tracking, deg.
    pub step_max_tilt_deg: Option<Spread>,
    /// Largest tilt over the run, deg.
    pub max_abs_tilt_deg: Option<Spread>,
    /// Shortfall of the worst fit below the truth's, points.
    pub fit_gap: Option<Spread>,
}

/// Wall-clock figures: the only part of the report that differs between two runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignTiming {
    /// Worker threads.
    pub jobs: usize,
    /// The whole campaign, s.
    pub wall_seconds: f64,
    /// Per plant's run, s.
    pub per_plant_seconds: Option<Spread>,
    /// Mean per plant's run, s.
    pub mean_plant_seconds: f64,
}

/// The campaign's report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignReport {
    /// Format version.
    pub version: u32,
    /// The setup.
    pub setup: CampaignSetup,
    /// Every plant, in order.
    pub plants: Vec<PlantOutcome>,
    /// The spread across plants.
    pub summary: CampaignSummary,
    /// Wall-clock figures.
    pub timing: CampaignTiming,
}

impl CampaignSummary {
    /// Of the plants' outcomes.
    pub fn of(plants: &[PlantOutcome]) -> Self {
        let ids: Vec<_> = plants
            .iter()
            .filter_map(|p| p.identification.as_ref())
            .collect();
        let steps: Vec<_> = plants.iter().filter_map(|p| p.step.as_ref()).collect();
        let count = |f: &dyn Fn(&PlantOutcome) -> bool| plants.iter().filter(|p| f(p)).count();
        Self {
            plants: plants.len(),
            passed: count(&|p| p.passed()),
            within_goal: ids.iter().filter(|i| i.within_goal).count(),
            explained: ids
                .iter()
                .filter(|i| !i.within_goal && i.explanation.is_some())
                .count(),
            accepted: ids.iter().filter(|i| i.accepted).count(),
            settled: steps.iter().filter(|s| s.within_goal).count(),
            fell: count(&|p| p.fallen),
            failed: count(&|p| !p.passed()),
            abs_error_percent: (0..8)
                .map(|k| Spread::of(ids.iter().map(|i| i.error_percent[k].abs()).collect()))
                .collect(),
            settle_s: Spread::of(steps.iter().filter_map(|s| s.settle_s).collect()),
            overshoot_percent: Spread::of(
                steps.iter().filter_map(|s| s.overshoot_percent).collect(),
            ),
            step_max_tilt_deg: Spread::of(steps.iter().map(|s| s.max_abs_tilt_deg).collect()),
            max_abs_tilt_deg: Spread::of(
                plants.iter().filter_map(|p| p.max_abs_tilt_deg).collect(),
            ),
            fit_gap: Spread::of(
                ids.iter()
                    .filter_map(|i| Some(goal::fit_gap(&i.fit_percent, &i.fit_truth_percent?)))
                    .collect(),
            ),
        }
    }
}

fn opt(x: Option<f64>, decimals: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("-".to_string(), |v| format!("{v:.decimals$}"))
}

/// One plant's cells: index, seed, the 8 errors, fits (truth's), accepted, settle, overshoot,
/// step tilt, rms, wall, verdict.
fn row(p: &PlantOutcome) -> Vec<String> {
    let id = p.identification.as_ref();
    let mut cells = vec![format!("{:02}", p.index), p.seed.to_string()];
    for k in 0..8 {
        cells.push(id.map_or("-".to_string(), |i| {
            let mark = if i
                .misses
                .iter()
                .any(|m| m.parameter == format!("p{}", k + 1))
            {
                "*"
            } else {
                ""
            };
            format!("{:+.1}{mark}", i.error_percent[k])
        }));
    }
    cells.push(id.map_or("-".to_string(), |i| {
        let f = i.fit_percent;
        let t = i.fit_truth_percent.map_or("-".to_string(), |t| {
            format!("{:.1}/{:.1}/{:.1}", t.tilt, t.pos_rate, t.tilt_rate)
        });
        format!("{:.1}/{:.1}/{:.1} ({t})", f.tilt, f.pos_rate, f.tilt_rate)
    }));
    cells.push(id.map_or("-".to_string(), |i| {
        if i.accepted { "yes" } else { "no" }.to_string()
    }));
    let s = p.step.as_ref();
    cells.push(opt(s.and_then(|s| s.settle_s), 2));
    cells.push(opt(s.and_then(|s| s.overshoot_percent), 1));
    cells.push(opt(s.map(|s| s.max_abs_tilt_deg), 2));
    cells.push(opt(s.map(|s| 100.0 * s.rms_error_m), 2));
    cells.push(format!("{:.2}", p.wall_seconds));
    cells.push(verdict(p));
    cells
}

/// `ok`, `ok (explained)` or the failures.
fn verdict(p: &PlantOutcome) -> String {
    if !p.passed() {
        return format!("FAIL: {}", p.failures.join("; "));
    }
    match p
        .identification
        .as_ref()
        .and_then(|i| i.explanation.as_ref())
    {
        Some(e) => format!("ok, outside the goal: {}", e.text()),
        None => "ok".to_string(),
    }
}

const HEADER: [&str; 18] = [
    "plant",
    "seed",
    "p1 %",
    "p2 %",
    "p3 %",
    "p4 %",
    "p5 %",
    "p6 %",
    "p7 %",
    "p8 %",
    "fits tilt/pos'/tilt' (truth's)",
    "accepted",
    "settle s",
    "overshoot %",
    "step tilt deg",
    "rms cm",
    "wall s",
    "verdict",
];

/// The summary rows: median and max |error| per p.
fn summary_rows(s: &CampaignSummary) -> [Vec<String>; 2] {
    let cells = |pick: fn(&Spread) -> f64, name: &str| {
        let mut cells = vec![name.to_string(), String::new()];
        cells.extend(
            s.abs_error_percent
                .iter()
                .map(|e| opt(e.map(|e| pick(&e)), 1)),
        );
        cells.push(String::new());
        cells.push(String::new());
        cells.push(opt(s.settle_s.map(|e| pick(&e)), 2));
        cells.push(opt(s.overshoot_percent.map(|e| pick(&e)), 1));
        cells.push(opt(s.step_max_tilt_deg.map(|e| pick(&e)), 2));
        cells.push(String::new());
        cells.push(String::new());
        cells.push(String::new());
        cells
    };
    [
        cells(|e| e.median, "median |e|"),
        cells(|e| e.max, "max |e|"),
    ]
}

impl CampaignReport {
    /// The counts, one line.
    pub fn counts_line(&self) -> String {
        let s = &self.summary;
        format!(
            "{} plants: {} passed, {} failed; identified within the goal {}, outside it but \
             explained by the noise {}, models accepted {}; step within 1 cm in {} s: {}; fell: {}",
            s.plants,
            s.passed,
            s.failed,
            s.within_goal,
            s.explained,
            s.accepted,
            goal::SETTLE_GOAL_S,
            s.settled,
            s.fell
        )
    }

    /// The timing, one line.
    pub fn timing_line(&self) -> String {
        let t = &self.timing;
        format!(
            "wall time {:.2} s on {} jobs; per plant mean {:.2} s, median {} s, max {} s",
            t.wall_seconds,
            t.jobs,
            t.mean_plant_seconds,
            opt(t.per_plant_seconds.map(|s| s.median), 2),
            opt(t.per_plant_seconds.map(|s| s.max), 2),
        )
    }

    /// The terminal table: one row per plant, the summary rows, the counts.
    pub fn table(&self) -> String {
        let mut rows: Vec<Vec<String>> = vec![HEADER.iter().map(|h| h.to_string()).collect()];
        rows.extend(self.plants.iter().map(row));
        rows.extend(summary_rows(&self.summary));
        let widths: Vec<usize> = (0..HEADER.len() - 1)
            .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
            .collect();
        let mut out = format!(
            "ballbot campaign: {} plants around {}, spread {} ({}), seed {}; p error against \
             each plant's own linearization (* outside the goal)\n",
            self.setup.plants,
            self.setup.base_plant,
            self.setup.spread,
            self.setup.distribution,
            self.setup.seed
        );
        for r in &rows {
            let mut line = String::new();
            for (c, cell) in r.iter().enumerate() {
                if c < widths.len() {
                    line.push_str(&format!("{cell:>w$}  ", w = widths[c]));
                } else {
                    line.push_str(cell);
                }
            }
            out.push_str(line.trim_end());
            out.push('\n');
        }
        out.push_str(&self.counts_line());
        out.push('\n');
        out.push_str(&self.timing_line());
        out.push('\n');
        out
    }

    /// The report as Markdown: the setup, the table, the counts, how to run each plant alone.
    pub fn markdown(&self) -> String {
        let s = &self.setup;
        let mut out = format!(
            "# ballbot campaign\n\n`{}`\n\n{} plants around `{}`: each of {} scaled by its own \
             factor, {} in [1 - {}, 1 + {}], seed {}. Each plant flies `{}` (identify y, LQR, the \
             20 cm step) in SITL; p errors are against the plant's own linearization; `*` marks \
             a parameter outside the goal ({} %, {} % for an A entry under a tenth of its row's \
             largest).\n\n",
            s.command,
            s.plants,
            s.base_plant,
            s.scaled
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", "),
            s.distribution,
            s.spread,
            s.spread,
            s.seed,
            s.mission,
            s.goal_main_percent,
            s.goal_small_percent,
        );
        out.push_str(&format!("| {} |\n", HEADER.join(" | ")));
        out.push_str(&format!("|{}\n", "---|".repeat(HEADER.len())));
        let escape = |c: &String| c.replace('|', "\\|");
        for p in &self.plants {
            let cells: Vec<String> = row(p).iter().map(escape).collect();
            out.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        for r in summary_rows(&self.summary) {
            let mut cells: Vec<String> = r.iter().map(escape).collect();
            cells[0] = format!("**{}**", cells[0]);
            out.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        out.push_str(&format!(
            "\n{}.\n\n{}.\n\n## Each plant alone\n\n",
            self.counts_line(),
            self.timing_line()
        ));
        for p in &self.plants {
            out.push_str(&format!("- {:02}: `{}`\n", p.index, p.reproduce));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_the_middle_two() {
        let s = Spread::of(vec![4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!((s.median, s.max), (2.5, 4.0));
        let s = Spread::of(vec![5.0, f64::NAN, 1.0, 3.0]).unwrap();
        assert_eq!((s.median, s.max), (3.0, 5.0));
        assert_eq!(Spread::of(vec![]), None);
    }
}
