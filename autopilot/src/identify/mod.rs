//! Identification in the autopilot: the algorithm is `ballbot-control`'s
//! ([`ballbot_control::identify`], re-exported here); this module adds what a product needs
//! around it: the experiment file and its checks, the figures and the Markdown summary.

pub use ballbot_control::identify::*;

pub mod excitation;
pub mod file;
pub mod file_checks;
pub mod plots;
pub mod summary;

pub use file::{ExperimentFile, ExperimentFileError};
pub use plots::write_plots;
