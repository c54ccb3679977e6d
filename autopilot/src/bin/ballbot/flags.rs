//! The flags `ballbot sitl` and `ballbot run` share, and the parsers of their values.

use std::path::PathBuf;

use anyhow::{Context, Result};
use autopilot::gcs::GcsOptions;
use autopilot::mission::shortcuts::Shortcut;
use autopilot::sitl::TrackSpec;
use clap::ValueEnum;

/// What `--balance` holds with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BalanceWith {
    /// The paper's double loop (state feedback and PID).
    Pid,
    /// LQR from a model.
    Lqr,
}

/// The planes `--identify` excites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IdentifyPlanes {
    /// The x plane.
    X,
    /// The y plane (the paper's).
    Y,
    /// Both at once, on lines that do not collide.
    Both,
}

/// A run's parameter file, its report, its ground-station links and its flight log.
#[derive(Debug, clap::Args)]
pub struct RunFlags {
    /// Parameter file (TOML, NAME = value).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Write the JSON run report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Ground-station endpoint, repeatable: udpout:HOST:PORT, udpin:HOST:PORT,
    /// tcpin:HOST:PORT or serial:DEV:BAUD (a telemetry radio); `none` for none.
    #[arg(long, default_value = "udpout:127.0.0.1:14550")]
    pub gcs: Vec<String>,
    /// MAVLink 2 signing key for the ground-station links: a file of 64 hex digits. Unsigned
    /// messages other than HEARTBEAT and RADIO_STATUS are then dropped and counted.
    #[arg(long)]
    pub gcs_key: Option<PathBuf>,
    /// Write the flight log (MCAP) to this file, or `none`; by default a file in LOG_DIR
    /// (environment, default `logs/`) named by the start time and the mission.
    #[arg(long)]
    pub log: Option<String>,
    /// Serve the run's channels over the Foxglove WebSocket protocol on ADDRESS
    /// (default 127.0.0.1:8765): Foxglove shows the robot while it runs.
    #[arg(long, num_args = 0..=1, default_missing_value = autopilot::flightlog::live::DEFAULT_ADDRESS)]
    pub live: Option<String>,
}

impl RunFlags {
    /// The ground-station endpoints of `--gcs` and `--gcs-key`, with the parameter file.
    pub fn gcs_options(&self) -> Result<GcsOptions> {
        let endpoints = if self.gcs.iter().any(|g| g == "none") {
            if self.gcs.len() > 1 {
                anyhow::bail!("--gcs none cannot be combined with other --gcs endpoints");
            }
            Vec::new()
        } else {
            self.gcs
                .iter()
                .map(|g| {
                    g.parse::<link::Address>()
                        .with_context(|| format!("--gcs {g}"))
                })
                .collect::<Result<Vec<_>>>()?
        };
        let key = self
            .gcs_key
            .as_ref()
            .map(|path| link::SigningKey::load(path))
            .transpose()
            .context("--gcs-key")?;
        Ok(GcsOptions {
            endpoints,
            key,
            param_file: self.params.clone(),
        })
    }

    /// The log file of a run: `--log PATH | none`, else a file in `LOG_DIR` (default `logs/`).
    pub fn log_path(&self, mission: &str) -> Option<PathBuf> {
        let dir = std::env::var("LOG_DIR").ok();
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        autopilot::flightlog::LogTarget::of(self.log.as_deref(), dir.as_deref()).path(mission, now)
    }
}

/// The built-in mission the shortcut flags ask for, if any.
pub fn shortcut_of(
    balance: Option<BalanceWith>,
    identify: Option<IdentifyPlanes>,
    track: Option<(TrackSpec, String)>,
) -> Option<Shortcut> {
    match (balance, identify, track) {
        (Some(b), _, _) => Some(Shortcut::Balance {
            lqr: b == BalanceWith::Lqr,
        }),
        (None, Some(IdentifyPlanes::X), _) => Some(Shortcut::Identify([true, false])),
        (None, Some(IdentifyPlanes::Y), _) => Some(Shortcut::Identify([false, true])),
        (None, Some(IdentifyPlanes::Both), _) => Some(Shortcut::Identify([true, true])),
        (None, None, Some((_, text))) => Some(Shortcut::Track(text)),
        (None, None, None) => None,
    }
}

/// A positive, finite number of seconds (`--duration`).
pub fn seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 && s <= 1e9 => Ok(s),
        _ => Err(format!(
            "`{text}` is not a duration: give seconds above 0, e.g. 60"
        )),
    }
}

/// A path spec with its text (the mission gets the text).
/// The path is checked against the reference's own limits here, before anything runs.
pub fn track_arg(text: &str) -> Result<(TrackSpec, String), String> {
    let spec = text.parse::<TrackSpec>()?;
    if let Some(problem) = spec.reference(0.0).problem() {
        return Err(format!("`{text}`: {problem}"));
    }
    Ok((spec, text.to_string()))
}
