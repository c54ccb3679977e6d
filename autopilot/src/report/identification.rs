//! The report's `identification` entries: an identification that ran (whether its model was
//! accepted or not), or the reason none came out.

use serde::Serialize;

use crate::identify::{Fits, Identification};
use crate::runtime::IdentifyOutcome;

/// One plane's `identification` entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum IdentificationEntry {
    /// The identification, its fits and whether the model passed the quality gate.
    Identified(Box<Identification>),
    /// No model came out.
    Failed(IdentificationFailure),
}

/// A plane on which identification produced no model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentificationFailure {
    /// "x" or "y".
    pub plane: String,
    /// Always false (the same key as an identification's, so scripts read both alike).
    pub accepted: bool,
    /// Why no model came out.
    pub reason: String,
}

impl IdentificationEntry {
    /// The entry of one plane's outcome.
    pub fn of(outcome: &IdentifyOutcome) -> Self {
        match &outcome.result {
            Ok(id) => Self::Identified(Box::new(id.clone())),
            Err(e) => Self::Failed(IdentificationFailure {
                plane: outcome.plane.clone(),
                accepted: false,
                reason: e.to_string(),
            }),
        }
    }

    /// "x" or "y".
    pub fn plane(&self) -> &str {
        match self {
            Self::Identified(id) => &id.plane,
            Self::Failed(f) => &f.plane,
        }
    }

    /// Whether a model was accepted.
    pub fn accepted(&self) -> bool {
        match self {
            Self::Identified(id) => id.accepted,
            Self::Failed(f) => f.accepted,
        }
    }

    /// Why (or why not).
    pub fn reason(&self) -> &str {
        match self {
            Self::Identified(id) => &id.reason,
            Self::Failed(f) => &f.reason,
        }
    }

    /// The validation fits, when the identification ran.
    pub fn fits(&self) -> Option<Fits> {
        match self {
            Self::Identified(id) => Some(id.fit_percent),
            Self::Failed(_) => None,
        }
    }

    /// The predicted standard deviations of `p1..p8`, when the identification gave them.
    pub fn p_sigma(&self) -> Option<[f64; 8]> {
        match self {
            Self::Identified(id) => id.p_sigma,
            Self::Failed(_) => None,
        }
    }

    /// The identified `p1..p8`, when the identification ran.
    pub fn p(&self) -> Option<[f64; 8]> {
        match self {
            Self::Identified(id) => Some(id.p),
            Self::Failed(_) => None,
        }
    }
}

/// The report's `identification` entries, one per outcome.
pub fn identification_entries(outcomes: &[IdentifyOutcome]) -> Vec<IdentificationEntry> {
    outcomes.iter().map(IdentificationEntry::of).collect()
}
