//! Flight logs in MCAP: the recorder the runtime feeds, the channels and their JSON schemas,
//! and the review tools (`ballbot log info | export | recover`).
//!
//! Every message is JSON with a JSON schema (Foxglove opens the file as it is); log time and
//! publish time are vehicle time (the board's clock, in ns).

pub mod channels;
pub mod command;
pub mod experiments;
pub mod export;
pub mod info;
pub mod live;
pub mod plot;
pub mod reader;
pub mod recorder;
pub mod recover;
pub mod schema;
pub mod trace;
mod worker;

use std::path::{Path, PathBuf};

pub use channels::Topic;
pub use reader::{FlightLog, LoggedMessage};
pub use recorder::{Recorder, RecorderReport, RecorderSettings};

/// What went wrong with a log file; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read or written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The MCAP library refused it (with the cause it gives, such as the I/O error).
    #[error("{}: {}", path.display(), with_cause(error))]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        error: mcap::McapError,
    },
    /// The file is not what it should be.
    #[error("{}: {what}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// An MCAP error with the error under it ("I/O error from writing": which one).
fn with_cause(error: &mcap::McapError) -> String {
    match std::error::Error::source(error) {
        Some(cause) => format!("{error}: {cause}"),
        None => error.to_string(),
    }
}

/// Where a run's log goes (`--log PATH | none`, else a file in `LOG_DIR`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LogTarget {
    /// No log.
    None,
    /// This file.
    File(PathBuf),
    /// A file in this folder, named by the start time and the mission.
    Dir(PathBuf),
}

impl LogTarget {
    /// The folder of logs when nothing says otherwise.
    pub const DEFAULT_DIR: &'static str = "logs";

    /// Of `--log` (`none`, a path, or absent) and the `LOG_DIR` environment variable.
    pub fn of(flag: Option<&str>, log_dir: Option<&str>) -> Self {
        match flag {
            Some("none") => Self::None,
            Some(path) => Self::File(PathBuf::from(path)),
            None => Self::Dir(PathBuf::from(
                log_dir
                    .filter(|d| !d.is_empty())
                    .unwrap_or(Self::DEFAULT_DIR),
            )),
        }
    }

    /// The file to write for a run of `mission` started at `unix_seconds`, if any.
    pub fn path(&self, mission: &str, unix_seconds: u64) -> Option<PathBuf> {
        match self {
            Self::None => None,
            Self::File(path) => Some(path.clone()),
            Self::Dir(dir) => Some(dir.join(file_name(mission, unix_seconds))),
        }
    }
}

/// `20261216T042654Z-identify-y.mcap`: the UTC start time and the mission (its characters
/// other than letters and digits become `-`).
pub fn file_name(mission: &str, unix_seconds: u64) -> String {
    let mission: String = mission
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    let mission = mission.trim_matches('-');
    format!(
        "{}-{}.mcap",
        utc_stamp(unix_seconds),
        if mission.is_empty() { "run" } else { mission }
    )
}

/// `YYYYMMDDTHHMMSSZ` of seconds since 1970 (the civil calendar, proleptic Gregorian).
pub fn utc_stamp(unix_seconds: u64) -> String {
    let days = (unix_seconds / 86_400) as i64;
    let secs = unix_seconds % 86_400;
    // Howard Hinnant's days-to-civil.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        secs / 3600,
        secs % 3600 / 60,
        secs % 60
    )
}

/// Reads a whole file, naming it in the error.
fn read_file(path: &Path) -> Result<Vec<u8>, LogError> {
    std::fs::read(path).map_err(|error| LogError::Io {
        path: path.to_path_buf(),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_named_by_utc_start_and_mission() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(1_798_000_000), "20261223T042640Z");
        assert_eq!(
            file_name("identify y", 951_782_400),
            "20000229T000000Z-identify-y.mcap"
        );
        assert_eq!(
            LogTarget::of(None, None).path("pipeline", 0),
            Some(PathBuf::from("logs/19700101T000000Z-pipeline.mcap"))
        );
        assert_eq!(LogTarget::of(Some("none"), Some("x")).path("a", 0), None);
    }
}
