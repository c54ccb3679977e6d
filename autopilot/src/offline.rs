//! The offline identification (`ballbot identify FILE`): an experiment file, or every IDENTIFY
//! period of a flight log with the parameters it ran with, identified again away from the robot.
//!
//! [`sources`] reads the file (an MCAP flight log or a JSON experiment) into the experiments to
//! identify, each with the folder its results go to; [`identify`] identifies them and says which
//! one `--save-model` keeps. Printing and writing the results is the caller's.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::FromParams;
use crate::Params;
use crate::flightlog::experiments::identify_periods;
use crate::flightlog::{FlightLog, LogError};
use crate::identify::ExperimentFileError;
use crate::identify::experiment::Experiment;
use crate::identify::{ExperimentFile, IdentifySettings, identify_plane, summary};
use crate::runtime::IdentifyOutcome;

/// Why a file could not be identified offline.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    /// The flight log could not be read or replayed.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The experiment file could not be read.
    #[error(transparent)]
    Experiment(#[from] ExperimentFileError),
    /// A period past the log's last IDENTIFY period was asked for.
    #[error("{}: --period {asked}, but the log has {periods} IDENTIFY period(s)", file.display())]
    NoSuchPeriod {
        /// The flight log.
        file: PathBuf,
        /// The period asked for (1 is the first).
        asked: u32,
        /// How many the log has.
        periods: usize,
    },
    /// A period was asked of an experiment file, which has one recording.
    #[error("--period is for a flight log; {} is an experiment file", file.display())]
    PeriodOfExperiment {
        /// The experiment file.
        file: PathBuf,
    },
    /// No experiment holds the plane asked for.
    #[error("the experiment has no plane `{plane}` (it has {have:?})")]
    NoSuchPlane {
        /// The plane asked for.
        plane: String,
        /// The planes the experiments have.
        have: Vec<String>,
    },
}

/// One experiment to identify.
#[derive(Debug, Clone)]
pub struct Source {
    /// Its heading in the summary (a flight log's period), none for an experiment file.
    pub heading: Option<String>,
    /// The recording.
    pub experiment: Experiment,
    /// The parameters it is identified with.
    pub params: Params,
    /// The folder its results go to, if asked for.
    pub out: Option<PathBuf>,
}

/// What a file holds to identify.
#[derive(Debug, Clone)]
pub struct Sources {
    /// How many IDENTIFY periods the file has, if it is a flight log.
    pub periods: Option<usize>,
    /// The experiments to identify, in order.
    pub sources: Vec<Source>,
}

/// One experiment identified.
#[derive(Debug, Clone)]
pub struct Identified {
    /// What was identified.
    pub source: Source,
    /// The summary of its planes (Markdown).
    pub markdown: String,
    /// Each plane's identification.
    pub outcomes: Vec<IdentifyOutcome>,
}

/// The identifications of a file's experiments.
#[derive(Debug, Clone)]
pub struct OfflineIdentification {
    /// Each experiment that has a plane asked for, identified, in order.
    pub identified: Vec<Identified>,
    /// Which of them `--save-model` keeps: the last with an accepted model, else the first.
    pub kept: Option<usize>,
}

impl OfflineIdentification {
    /// The identification `--save-model` keeps, if any ran.
    pub fn kept(&self) -> Option<&Identified> {
        self.kept.map(|i| &self.identified[i])
    }
}

/// Whether a file is a flight log (MCAP) rather than an experiment (JSON).
fn is_flight_log(path: &Path) -> bool {
    let mut magic = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|()| magic == *b"\x89MCAP0\r\n")
}

/// The experiments of `file`: a flight log's IDENTIFY periods (only the `period`-th if given,
/// 1 the first), each with `params` or else the parameters it ran with and a folder
/// `period-K` under `out` when the log has more than one; or an experiment file with `params`
/// (default ones if none) and `out`.
///
/// # Errors
/// [`OfflineError`] when the file cannot be read, or the period does not fit the file.
pub fn sources(
    file: &Path,
    params: Option<Params>,
    period: Option<u32>,
    out: Option<&Path>,
) -> Result<Sources, OfflineError> {
    if !is_flight_log(file) {
        if period.is_some() {
            return Err(OfflineError::PeriodOfExperiment {
                file: file.to_path_buf(),
            });
        }
        let experiment = Experiment::load(file)?;
        let source = Source {
            heading: None,
            experiment,
            params: params.unwrap_or_default(),
            out: out.map(Path::to_path_buf),
        };
        return Ok(Sources {
            periods: None,
            sources: vec![source],
        });
    }
    let periods = identify_periods(&FlightLog::open(file)?)?;
    let n = periods.len();
    if let Some(k) = period
        && k as usize > n
    {
        return Err(OfflineError::NoSuchPeriod {
            file: file.to_path_buf(),
            asked: k,
            periods: n,
        });
    }
    let sources = periods
        .into_iter()
        .enumerate()
        .filter(|(i, _)| period.is_none_or(|k| k as usize == i + 1))
        .map(|(i, p)| Source {
            heading: Some(format!(
                "IDENTIFY period {} of {n}, ended at {:.3} s",
                i + 1,
                p.t
            )),
            experiment: p.experiment,
            params: params.clone().unwrap_or(p.params),
            out: out.map(|d| {
                if n > 1 {
                    d.join(format!("period-{}", i + 1))
                } else {
                    d.to_path_buf()
                }
            }),
        })
        .collect();
    Ok(Sources {
        periods: Some(n),
        sources,
    })
}

/// Identifies every plane of every source (only `plane` if given); a source without that plane
/// is left out.
///
/// # Errors
/// [`OfflineError::NoSuchPlane`] when no source has `plane`.
pub fn identify(
    sources: Sources,
    plane: Option<&str>,
) -> Result<OfflineIdentification, OfflineError> {
    let has = |source: &Source| {
        source
            .experiment
            .planes
            .iter()
            .any(|r| plane.is_none_or(|p| r.plane == p))
    };
    if let Some(plane) = plane
        && !sources.sources.iter().any(has)
    {
        let have = sources
            .sources
            .iter()
            .flat_map(|s| s.experiment.planes.iter().map(|r| r.plane.clone()))
            .collect();
        return Err(OfflineError::NoSuchPlane {
            plane: plane.to_string(),
            have,
        });
    }
    let identified: Vec<_> = sources
        .sources
        .into_iter()
        .filter(has)
        .map(|source| identify_source(source, plane))
        .collect();
    let accepted = |i: &Identified| {
        i.outcomes
            .iter()
            .any(|o| o.result.as_ref().is_ok_and(|id| id.accepted))
    };
    let kept = identified
        .iter()
        .rposition(accepted)
        .or((!identified.is_empty()).then_some(0));
    Ok(OfflineIdentification { identified, kept })
}

/// One source's planes (only `plane` if given) identified and summarised.
fn identify_source(source: Source, plane: Option<&str>) -> Identified {
    let settings = IdentifySettings::from_params(&source.params);
    let results: Vec<_> = source
        .experiment
        .planes
        .iter()
        .filter(|r| plane.is_none_or(|p| r.plane == p))
        .map(|record| {
            let result = identify_plane(&source.experiment, record, &settings, None, None);
            (record.plane.clone(), result)
        })
        .collect();
    let markdown = summary::markdown(&results, None);
    let outcomes = results
        .into_iter()
        .map(|(plane, result)| IdentifyOutcome { plane, result })
        .collect();
    Identified {
        source,
        markdown,
        outcomes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_period_of_an_experiment_file_is_refused_naming_the_file() {
        let err = sources(Path::new("/nonexistent/run.json"), None, Some(1), None).unwrap_err();
        assert_eq!(
            err.to_string(),
            "--period is for a flight log; /nonexistent/run.json is an experiment file"
        );
    }

    #[test]
    fn no_sources_keep_no_model() {
        let none = Sources {
            periods: Some(0),
            sources: Vec::new(),
        };
        let done = identify(none, None).unwrap();
        assert!(done.identified.is_empty() && done.kept().is_none());
    }
}
