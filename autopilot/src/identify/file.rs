//! The experiment file: an [`Experiment`] as JSON, checked ([`super::file_checks`]) when read.

use std::path::Path;

use super::experiment::Experiment;
use super::file_checks::InvalidField;

/// Reading and writing an experiment as a file.
pub trait ExperimentFile: Sized {
    /// Writes it as JSON.
    ///
    /// # Errors
    /// [`ExperimentFileError::Io`].
    fn save(&self, path: &Path) -> Result<(), ExperimentFileError>;

    /// Reads one and checks it ([`super::file_checks::validate`]).
    ///
    /// # Errors
    /// [`ExperimentFileError`] naming the file (and, for a field identification cannot use,
    /// the field, its value and what is allowed).
    fn load(path: &Path) -> Result<Self, ExperimentFileError>;

    /// Parses and checks the JSON of one (the file's path left empty in the error).
    ///
    /// # Errors
    /// [`ExperimentFileError::Format`] or [`ExperimentFileError::Invalid`].
    fn from_json(text: &str) -> Result<Self, ExperimentFileError>;
}

/// Why an experiment file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentFileError {
    /// Reading or writing.
    #[error("experiment file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// Not an experiment.
    #[error("experiment file {path} is not an IDENTIFY recording: {message}")]
    Format {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// An experiment, but one identification cannot use.
    #[error("experiment file {path} is refused: {invalid}")]
    Invalid {
        /// The file.
        path: String,
        /// The field and why.
        invalid: InvalidField,
    },
}

impl ExperimentFile for Experiment {
    fn save(&self, path: &Path) -> Result<(), ExperimentFileError> {
        let json = serde_json::to_string(self).expect("an experiment serializes");
        std::fs::write(path, json).map_err(|source| ExperimentFileError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    fn load(path: &Path) -> Result<Self, ExperimentFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ExperimentFileError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_json(&text).map_err(|e| match e {
            ExperimentFileError::Format { message, .. } => ExperimentFileError::Format {
                path: path.display().to_string(),
                message,
            },
            ExperimentFileError::Invalid { invalid, .. } => ExperimentFileError::Invalid {
                path: path.display().to_string(),
                invalid,
            },
            io => io,
        })
    }

    fn from_json(text: &str) -> Result<Self, ExperimentFileError> {
        let experiment: Self =
            serde_json::from_str(text).map_err(|e| ExperimentFileError::Format {
                path: String::new(),
                message: e.to_string(),
            })?;
        super::file_checks::validate(&experiment).map_err(|invalid| {
            ExperimentFileError::Invalid {
                path: String::new(),
                invalid,
            }
        })?;
        Ok(experiment)
    }
}
