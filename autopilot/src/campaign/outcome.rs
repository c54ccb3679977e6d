//! What one plant's run came to: its identification against its own linearization, its 20 cm
//! step, and each way it failed, with the reason.

use std::collections::BTreeMap;

use hal::PlantParams;
use serde::Serialize;

use super::draw::DrawnPlant;
use super::goal::{self, Explanation, Miss, NoiseCheck};
use crate::identify::Fits;
use crate::report::{IdentificationEntry, Report};

/// The y plane's identification (the paper mission identifies y).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentificationResult {
    /// The identified `p1..p8`.
    pub p: [f64; 8],
    /// `100 (p - truth) / truth` per parameter, percent.
    pub error_percent: [f64; 8],
    /// The error allowed per parameter, percent (docs/identification.md, "The goal").
    pub allowed_percent: [f64; 8],
    /// Validation fits, percent.
    pub fit_percent: Fits,
    /// The plant's own linearization's fits on the same data, percent.
    pub fit_truth_percent: Option<Fits>,
    /// Whether the model passed the quality gate.
    pub accepted: bool,
    /// Why (or why not).
    pub reason: String,
    /// LM iterations.
    pub iterations: usize,
    /// The parameters outside the goal.
    pub misses: Vec<Miss>,
    /// Every parameter within the goal and the model accepted.
    pub within_goal: bool,
    /// The same plant with other noise seeds, when this run missed the goal at the ceiling.
    pub noise_check: Option<NoiseCheck>,
    /// Why a missed goal says nothing against the method, when the numbers support it.
    pub explanation: Option<Explanation>,
}

impl IdentificationResult {
    /// An accepted model that missed the goal with fits at the noise ceiling: flying the plant
    /// with other noise seeds tells noise from bias.
    pub fn needs_noise_check(&self) -> bool {
        self.accepted
            && !self.misses.is_empty()
            && self
                .fit_truth_percent
                .is_some_and(|t| goal::at_ceiling(&self.fit_percent, &t))
    }

    /// Takes the other seeds' errors (`None`: no identification) and explains the miss by the
    /// noise if they support it.
    pub fn check_noise(&mut self, seeds: Vec<u64>, others: Vec<Option<[f64; 8]>>) {
        let check = NoiseCheck::of(&self.error_percent, seeds, others, &self.allowed_percent);
        if let Some(t) = self.fit_truth_percent {
            self.explanation =
                goal::explain_by_noise(&self.fit_percent, &t, &check, &self.allowed_percent);
        }
        self.noise_check = Some(check);
    }
}

/// The 20 cm smooth step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResult {
    /// From the start of the transition until within 1 cm for good, s (`None`: never).
    pub settle_s: Option<f64>,
    /// Past the target, percent of the distance.
    pub overshoot_percent: Option<f64>,
    /// Largest |tilt| while tracking, deg.
    pub max_abs_tilt_deg: f64,
    /// RMS distance to the reference, m.
    pub rms_error_m: f64,
    /// Settled within 1 cm in at most [`goal::SETTLE_GOAL_S`].
    pub within_goal: bool,
}

/// One plant of the campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlantOutcome {
    /// Its place, from 0.
    pub index: usize,
    /// The seed of its sensor noise.
    pub seed: u64,
    /// The factor of each scaled field.
    pub factors: BTreeMap<&'static str, f64>,
    /// Values kept physical when drawn.
    pub notes: Vec<String>,
    /// The plant, every value.
    pub plant: PlantParams,
    /// The plant file written for it, if any.
    pub plant_file: Option<String>,
    /// The command that runs this plant alone (the same run, the same motor commands).
    pub reproduce: String,
    /// Its own linearization's `p1..p8` (y plane).
    pub truth_p: Option<[f64; 8]>,
    /// Its identification.
    pub identification: Option<IdentificationResult>,
    /// Its 20 cm step.
    pub step: Option<StepResult>,
    /// Whether it fell.
    pub fallen: bool,
    /// Mode at the end.
    pub final_mode: Option<String>,
    /// `completed`, `failed` or `aborted` (the mission), or `not run`.
    pub mission_end: String,
    /// Largest |tilt| over the run after its first 2 s (IDENTIFY's included), deg.
    pub max_abs_tilt_deg: Option<f64>,
    /// Hash of every motor command (determinism).
    pub motor_command_hash: Option<String>,
    /// Vehicle time, s.
    pub sim_seconds: f64,
    /// Each way this plant failed the acceptance, with the reason (empty: it passed).
    pub failures: Vec<String>,
    /// Wall time of its run, s (the one field that differs between two campaigns).
    pub wall_seconds: f64,
}

impl PlantOutcome {
    /// A plant whose run did not happen or did not finish (an error, a panic).
    pub fn not_run(
        drawn: &DrawnPlant,
        reproduce: String,
        file: Option<String>,
        why: String,
    ) -> Self {
        Self {
            index: drawn.index,
            seed: drawn.seed,
            factors: drawn.factors.clone(),
            notes: drawn.notes.clone(),
            plant: drawn.plant.clone(),
            plant_file: file,
            reproduce,
            truth_p: None,
            identification: None,
            step: None,
            fallen: false,
            final_mode: None,
            mission_end: "not run".to_string(),
            max_abs_tilt_deg: None,
            motor_command_hash: None,
            sim_seconds: 0.0,
            failures: vec![why],
            wall_seconds: 0.0,
        }
    }

    /// The outcome of a finished run, judged; `fit_min` is `ID_FIT_MIN`.
    pub fn of_run(
        drawn: &DrawnPlant,
        reproduce: String,
        file: Option<String>,
        report: &Report,
        fit_min: f64,
    ) -> Self {
        let mut out = Self::not_run(drawn, reproduce, file, String::new());
        out.failures.clear();
        out.truth_p = report.truth.as_ref().and_then(|t| t.get("y")).map(|t| t.p);
        out.fallen = report.fallen;
        out.final_mode = Some(report.final_mode.clone());
        out.max_abs_tilt_deg = Some(report.balance.max_abs_tilt_deg);
        out.motor_command_hash = Some(report.motor_command_hash.clone());
        out.sim_seconds = report.vehicle_seconds;
        out.mission_end = report
            .mission_run
            .as_ref()
            .map_or("none".to_string(), |m| m.end.clone());
        if report.fallen {
            let when = report.failsafes.first().map_or(String::new(), |f| {
                format!(" ({} at {:.2} s: {})", f.kind, f.t, f.action)
            });
            out.failures.push(format!("fell{when}"));
        }
        if let Some(m) = &report.mission_run
            && m.end != "completed"
        {
            let at = match (m.line, m.column) {
                (Some(l), Some(c)) if l > 0 => format!(" at line {l}, column {c}"),
                _ => String::new(),
            };
            out.failures.push(format!(
                "mission {}{at}: {}",
                m.end,
                m.reason.as_deref().unwrap_or("no reason given")
            ));
        }
        for failure in &report.identification_failures {
            out.failures
                .push(format!("identification worker: {failure}"));
        }
        match report.identification.iter().find(|e| e.plane() == "y") {
            None => out.failures.push("y was not identified".to_string()),
            Some(IdentificationEntry::Failed(f)) => out
                .failures
                .push(format!("identification failed: {}", f.reason)),
            Some(IdentificationEntry::Identified(id)) => match out.truth_p {
                None => out.failures.push("no truth to judge p against".to_string()),
                Some(truth) => out.identification = Some(judge(id, &truth, fit_min)),
            },
        }
        let step = report
            .tracking
            .iter()
            .find(|t| t.kind == "smooth-step" && t.axis.as_deref() == Some("y"));
        match step {
            None => out.failures.push("no step in y was tracked".to_string()),
            Some(t) => {
                let within_goal = t.settle_s.is_some_and(|s| s <= goal::SETTLE_GOAL_S);
                if !within_goal {
                    out.failures.push(match t.settle_s {
                        Some(s) => format!(
                            "the step settled within 1 cm after {s:.2} s (goal {} s)",
                            goal::SETTLE_GOAL_S
                        ),
                        None => "the step never settled within 1 cm".to_string(),
                    });
                }
                out.step = Some(StepResult {
                    settle_s: t.settle_s,
                    overshoot_percent: t.overshoot_percent,
                    max_abs_tilt_deg: t.max_abs_tilt_deg,
                    rms_error_m: t.rms_error_m,
                    within_goal,
                });
            }
        }
        out
    }

    /// Adds the identification's failure, if it missed the goal unexplained: called once any
    /// noise check is in.
    pub fn conclude(&mut self) {
        if let Some(id) = &self.identification
            && !id.within_goal
            && id.explanation.is_none()
        {
            self.failures.insert(0, unexplained(id));
        }
    }

    /// Whether the plant passed: identified within the goal (or its miss explained) and its
    /// step settled in time.
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// An identification against the plant's own `p`.
fn judge(
    id: &crate::identify::Identification,
    truth: &[f64; 8],
    fit_min: f64,
) -> IdentificationResult {
    let misses = goal::misses(&id.p, truth);
    let within_goal = misses.is_empty() && id.accepted;
    // A refused model is explained here; an accepted one's miss needs the other seeds.
    let explanation = if id.accepted {
        None
    } else {
        id.fit_truth_percent
            .and_then(|t| goal::explain_refusal(&id.fit_percent, &t, fit_min))
    };
    IdentificationResult {
        p: id.p,
        error_percent: goal::errors_percent(&id.p, truth),
        allowed_percent: goal::tolerances(truth).map(|t| 100.0 * t),
        fit_percent: id.fit_percent,
        fit_truth_percent: id.fit_truth_percent,
        accepted: id.accepted,
        reason: id.reason.clone(),
        iterations: id.iterations,
        misses,
        within_goal,
        noise_check: None,
        explanation,
    }
}

/// The failure line of a missed goal the fits do not explain.
fn unexplained(r: &IdentificationResult) -> String {
    let mut parts: Vec<String> = r
        .misses
        .iter()
        .map(|m| {
            format!(
                "{} {:+.1} % (allowed {:.0} %)",
                m.parameter, m.error_percent, m.allowed_percent
            )
        })
        .collect();
    if !r.accepted {
        parts.push(format!("model refused: {}", r.reason));
    }
    let fits = match r.fit_truth_percent {
        Some(t) => format!(
            "fits {:.1} / {:.1} / {:.1} % against the truth's {:.1} / {:.1} / {:.1} %",
            r.fit_percent.tilt,
            r.fit_percent.pos_rate,
            r.fit_percent.tilt_rate,
            t.tilt,
            t.pos_rate,
            t.tilt_rate
        ),
        None => "no truth's fits to compare".to_string(),
    };
    let seeds = match &r.noise_check {
        Some(c) => format!(
            "; over {} noise seeds the mean errors are {}",
            c.runs,
            (0..8)
                .map(|k| format!("p{} {:+.1} %", k + 1, c.mean_error_percent[k]))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        None => String::new(),
    };
    format!(
        "identification outside the goal, not explained by the noise: {}; {fits}{seeds}",
        parts.join(", ")
    )
}
