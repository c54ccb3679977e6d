//! The IDENTIFY periods of a flight log, as the experiments `ballbot identify` takes: the log
//! is replayed through a fresh core (which reproduces the run tick for tick) and each IDENTIFY
//! recording is taken as the run's recorder took it, with the parameters in force when it
//! ended. Identifying them gives the run's `p`.

use super::{FlightLog, LogError};
use crate::identify::experiment::Experiment;
use crate::mode::Event;
use crate::params::Params;
use crate::replay::replay_with;
use crate::runtime::Identifier;

/// One IDENTIFY period of a log.
#[derive(Debug, Clone)]
pub struct Period {
    /// Vehicle time when its recording ended, s.
    pub t: f64,
    /// The recording.
    pub experiment: Experiment,
    /// The parameters at its end.
    pub params: Params,
}

/// Every IDENTIFY period of the log, in order.
///
/// # Errors
/// [`LogError`] as for a replay, or when the log has no IDENTIFY recording.
pub fn identify_periods(log: &FlightLog) -> Result<Vec<Period>, LogError> {
    let mut identifier = Identifier::default();
    let mut periods = Vec::new();
    let mut first_us = None;
    replay_with(log, |core, out| {
        let t_us = out.telemetry.time_us;
        let start = *first_us.get_or_insert(t_us);
        identifier.record(core, out);
        if out.events.iter().any(|e| *e == Event::IdentifyDone)
            && let Some(experiment) = identifier.take_recording()
        {
            periods.push(Period {
                t: t_us.saturating_sub(start) as f64 * 1e-6,
                experiment,
                params: core.params().clone(),
            });
        }
    })?;
    if periods.is_empty() {
        return Err(LogError::Format {
            path: log.path.clone(),
            what: "no complete IDENTIFY recording in this log: nothing to identify".into(),
        });
    }
    Ok(periods)
}

/// The identification figures of the log's last IDENTIFY period (measured against simulated on
/// the validation data, and the excited lines), PNG and SVG, identified again from the replayed
/// recording with the parameters it ran with; the files written.
///
/// # Errors
/// [`LogError`] as for [`identify_periods`], or when a figure cannot be drawn.
pub fn write_identification_figures(
    log: &FlightLog,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, LogError> {
    let Some(period) = identify_periods(log)?.pop() else {
        return Ok(Vec::new());
    };
    let settings =
        <crate::identify::IdentifySettings as crate::FromParams>::from_params(&period.params);
    let mut written = Vec::new();
    for record in &period.experiment.planes {
        let Ok(id) =
            crate::identify::identify_plane(&period.experiment, record, &settings, None, None)
        else {
            continue;
        };
        for ext in ["png", "svg"] {
            let files = crate::identify::write_plots(dir, ext, &period.experiment, record, &id)
                .map_err(|e| LogError::Format {
                    path: dir.to_path_buf(),
                    what: e.to_string(),
                })?;
            written.extend(files);
        }
    }
    Ok(written)
}
