//! The report's account of a mission: how it ended and each call that changed the vehicle.

use serde::Serialize;

use crate::mission::MissionReport;
use missions::MissionEnd;

/// One call that changed the vehicle.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StepReport {
    /// Vehicle time when it returned, s.
    pub t: f64,
    /// The script's line.
    pub line: usize,
    /// The call.
    pub call: String,
    /// `ok`, or what went wrong.
    pub outcome: String,
}

/// How the mission went.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MissionOutcome {
    /// The mission file (or built-in mission).
    pub file: String,
    /// `completed`, `failed` or `aborted`.
    pub end: String,
    /// Why it failed or was aborted.
    pub reason: Option<String>,
    /// Where it failed: line, from 1.
    pub line: Option<usize>,
    /// Where it failed: column, from 1.
    pub column: Option<usize>,
    /// Each call that changed the vehicle.
    pub steps: Vec<StepReport>,
}

impl From<&MissionReport> for MissionOutcome {
    fn from(m: &MissionReport) -> Self {
        let (end, reason, line, column) = match &m.end {
            MissionEnd::Completed => ("completed", None, None, None),
            MissionEnd::Failed {
                message,
                line,
                column,
            } => ("failed", Some(message.clone()), Some(*line), Some(*column)),
            MissionEnd::Aborted(why) => ("aborted", Some(why.clone()), None, None),
        };
        Self {
            file: m.name.clone(),
            end: end.to_string(),
            reason,
            line,
            column,
            steps: m
                .steps
                .iter()
                .map(|s| StepReport {
                    t: s.time,
                    line: s.line,
                    call: s.call.clone(),
                    outcome: s.outcome.clone(),
                })
                .collect(),
        }
    }
}

impl MissionOutcome {
    /// The terminal's lines: the end, then the steps as a table.
    pub fn text(&self) -> String {
        let mut out = format!("  mission {}: {}", self.file, self.end);
        if let Some(why) = &self.reason {
            match (self.line, self.column) {
                (Some(l), Some(c)) if l > 0 => {
                    out.push_str(&format!(" at line {l}, column {c}: {why}"))
                }
                _ => out.push_str(&format!(": {why}")),
            }
        }
        out.push('\n');
        for s in &self.steps {
            out.push_str(&format!(
                "    {:>9.3} s  line {:>3}  {}  {}\n",
                s.t, s.line, s.call, s.outcome
            ));
        }
        out
    }

    /// The Markdown table of the steps.
    pub fn markdown(&self) -> String {
        let mut out = format!("## Mission `{}`: {}\n\n", self.file, self.end);
        if let Some(why) = &self.reason {
            match (self.line, self.column) {
                (Some(l), Some(c)) if l > 0 => {
                    out.push_str(&format!("At line {l}, column {c}: {why}\n\n"))
                }
                _ => out.push_str(&format!("{why}\n\n")),
            }
        }
        out.push_str("| t (s) | line | call | outcome |\n|---:|---:|---|---|\n");
        for s in &self.steps {
            out.push_str(&format!(
                "| {:.3} | {} | `{}` | {} |\n",
                s.t,
                s.line,
                s.call.replace('|', "\\|"),
                s.outcome.replace('|', "\\|")
            ));
        }
        out
    }
}
