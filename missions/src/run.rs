//! A mission: loaded and compiled (syntax errors with line and column before anything runs),
//! checked, and run against a vehicle to its end: completed, failed (with the line and
//! column), or aborted (with the reason).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rhai::{AST, Dynamic, EvalAltResult, Map, Scope};

use crate::api::{Shared, register};
use crate::budget::{Budget, Stop};
use crate::check::{Problem, check};
use crate::journal::Journal;
use crate::limits::Limits;
use crate::sandbox::{engine, folder_of};
use crate::vehicle::Vehicle;

/// Why a mission cannot run.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The file cannot be read.
    #[error("cannot read the mission {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The script does not parse.
    #[error("{name}:{line}:{column}: {message}")]
    Syntax {
        /// The mission.
        name: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A call the check refuses (the first; `ballbot check` lists them all).
    #[error("{name}:{}:{}: {}", .problem.line, .problem.column, .problem.message)]
    Check {
        /// The mission.
        name: String,
        /// The problem.
        problem: Problem,
    },
}

/// How a mission ended.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionEnd {
    /// It ran to its end.
    Completed,
    /// A runtime error (a refused call, a bad argument, a limit) stopped it.
    Failed {
        /// What went wrong.
        message: String,
        /// Line, from 1 (0: unknown).
        line: usize,
        /// Column, from 1 (0: unknown).
        column: usize,
    },
    /// The ground station or a failsafe took over.
    Aborted(String),
}

impl std::fmt::Display for MissionEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MissionEnd::Completed => write!(f, "completed"),
            MissionEnd::Failed {
                message,
                line,
                column,
            } => write!(f, "failed at line {line}, column {column}: {message}"),
            MissionEnd::Aborted(why) => write!(f, "aborted: {why}"),
        }
    }
}

/// A compiled mission.
#[derive(Debug, Clone)]
pub struct Mission {
    name: String,
    folder: Option<PathBuf>,
    limits: Limits,
    ast: AST,
}

impl Mission {
    /// Reads and compiles a mission file; it imports from its own folder.
    ///
    /// # Errors
    /// [`MissionError::Read`], [`MissionError::Syntax`], [`MissionError::Check`].
    pub fn load(path: &Path, limits: Limits) -> Result<Self, MissionError> {
        let source = std::fs::read_to_string(path).map_err(|source| MissionError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(
            &path.display().to_string(),
            &source,
            Some(&folder_of(path)),
            limits,
        )
    }

    /// Compiles a mission from its text (`folder`: where its imports are; `None` for a
    /// built-in one) and checks its calls.
    ///
    /// # Errors
    /// [`MissionError::Syntax`], [`MissionError::Check`].
    pub fn parse(
        name: &str,
        source: &str,
        folder: Option<&Path>,
        limits: Limits,
    ) -> Result<Self, MissionError> {
        let mission = Self::compile(name, source, folder, limits)?;
        if let Some(problem) = mission.problems().into_iter().next() {
            return Err(MissionError::Check {
                name: name.to_string(),
                problem,
            });
        }
        Ok(mission)
    }

    /// Every problem of a mission's text: its syntax error, or each call the check refuses.
    pub fn problems_of(name: &str, source: &str, limits: Limits) -> Vec<Problem> {
        match Self::compile(name, source, None, limits) {
            Ok(mission) => mission.problems(),
            Err(MissionError::Syntax {
                line,
                column,
                message,
                ..
            }) => vec![Problem {
                line,
                column,
                message,
            }],
            Err(e) => vec![Problem {
                line: 0,
                column: 0,
                message: e.to_string(),
            }],
        }
    }

    /// Compiles a mission from its text without checking its calls, for listing every
    /// problem with [`Mission::problems`] (what `ballbot check` reports). Run only a mission
    /// that [`Mission::parse`] or [`Mission::load`] returned.
    ///
    /// # Errors
    /// [`MissionError::Syntax`].
    pub fn compile(
        name: &str,
        source: &str,
        folder: Option<&Path>,
        limits: Limits,
    ) -> Result<Self, MissionError> {
        let mut engine = engine(&limits, folder, Arc::new(Budget::default()));
        // A name that is no variable (a call cut short, a typo) is an error here, with its
        // place, not a failure at run time after arming; `args` is the one the run provides.
        engine.set_strict_variables(true);
        // A variable, not a constant: the optimizer would put this empty map in its place.
        let mut scope = Scope::new();
        scope.push("args", Dynamic::from_map(Map::new()));
        let mut ast = engine.compile_with_scope(&scope, source).map_err(|e| {
            let position = e.position();
            MissionError::Syntax {
                name: name.to_string(),
                line: position.line().unwrap_or(0),
                column: position.position().unwrap_or(0),
                message: e.err_type().to_string(),
            }
        })?;
        ast.set_source(name);
        Ok(Self {
            name: name.to_string(),
            folder: folder.map(Path::to_path_buf),
            limits,
            ast,
        })
    }

    /// Its name (the file, or the built-in mission's name).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Every call the check refuses, in the order they appear (none for a mission that
    /// [`Mission::parse`] returned; see [`Mission::compile`]).
    pub fn problems(&self) -> Vec<Problem> {
        let mut engine = engine(&self.limits, self.folder.as_deref(), Arc::default());
        register(&mut engine, &Arc::new(dummy_shared()));
        check(&engine, &self.ast)
    }

    /// Runs the mission against `vehicle` to its end, with `args` as the script's `args` map.
    /// The journal records what it did as it goes.
    pub fn run(&self, vehicle: Box<dyn Vehicle>, args: Map, journal: &Journal) -> MissionEnd {
        let budget = Arc::new(Budget::default());
        let mut engine = engine(&self.limits, self.folder.as_deref(), budget.clone());
        let shared = Arc::new(Shared {
            vehicle: Mutex::new(vehicle),
            budget: budget.clone(),
            journal: journal.clone(),
        });
        register(&mut engine, &shared);
        let mut scope = Scope::new();
        scope.push_constant("args", Dynamic::from_map(args));
        match engine.run_ast_with_scope(&mut scope, &self.ast) {
            Ok(()) => match shared.vehicle.lock().ok().and_then(|v| v.aborted()) {
                Some(why) => MissionEnd::Aborted(why),
                None => MissionEnd::Completed,
            },
            Err(error) => self.ended_by(*error, budget.stopped()),
        }
    }

    fn ended_by(&self, error: EvalAltResult, stopped: Option<Stop>) -> MissionEnd {
        let position = innermost_position(&error);
        let (line, column) = (
            position.line().unwrap_or(0),
            position.position().unwrap_or(0),
        );
        match stopped {
            Some(Stop::Aborted(why)) => MissionEnd::Aborted(why),
            Some(Stop::Operations(limit)) => MissionEnd::Failed {
                message: format!(
                    "the mission computed {limit} operations without waiting on the vehicle \
                     (MIS_OPS; an endless loop without a wait?)"
                ),
                line,
                column,
            },
            None => MissionEnd::Failed {
                message: message_of(&error),
                line,
                column,
            },
        }
    }
}

/// The position where an error arose (inside the function it arose in, if any).
fn innermost_position(error: &EvalAltResult) -> rhai::Position {
    match error {
        EvalAltResult::ErrorInFunctionCall(_, _, inner, pos)
        | EvalAltResult::ErrorInModule(_, inner, pos) => {
            let p = innermost_position(inner);
            if p.is_none() { *pos } else { p }
        }
        other => other.position(),
    }
}

/// An error's message without its position (which the report gives apart).
fn message_of(error: &EvalAltResult) -> String {
    match error {
        EvalAltResult::ErrorInFunctionCall(name, _, inner, _) => {
            format!("in function `{name}`: {}", message_of(inner))
        }
        EvalAltResult::ErrorInModule(name, inner, _) => {
            format!("in module `{name}`: {}", message_of(inner))
        }
        EvalAltResult::ErrorRuntime(value, _) => value.to_string(),
        other => {
            let text = other.to_string();
            match text.rfind(" (line ") {
                Some(at) if text.ends_with(')') => text[..at].to_string(),
                _ => text,
            }
        }
    }
}

/// A vehicle for registering the functions when only their names matter (the check).
fn dummy_shared() -> Shared {
    Shared {
        vehicle: Mutex::new(Box::new(crate::vehicle::NoVehicle)),
        budget: Arc::default(),
        journal: Journal::default(),
    }
}
