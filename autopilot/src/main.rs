//! `ballbot`: the ballbot autopilot's command line.

// Index loops over planes and matrix entries read like the maths they implement.
#![allow(clippy::needless_range_loop)]

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use autopilot::FromParams;
use autopilot::Params;
use autopilot::identify::experiment::Experiment;
use autopilot::identify::{ExperimentFile, IdentifySettings, identify_plane};
use autopilot::mission::shortcuts::Shortcut;
use autopilot::report::Report;
use autopilot::runtime::Speed;
use autopilot::sitl::{MissionChoice, SitlOptions, TrackSpec};
use clap::{Parser, Subcommand, ValueEnum};

/// The ballbot autopilot.
#[derive(Debug, Parser)]
#[command(name = "ballbot", version, about)]
struct Cli {
    /// More log output (-v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BalanceWith {
    /// The paper's double loop (state feedback and PID).
    Pid,
    /// LQR from a model.
    Lqr,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum IdentifyPlanes {
    /// The x plane.
    X,
    /// The y plane (the paper's).
    Y,
    /// Both at once, on lines that do not collide.
    Both,
}

#[derive(Debug, Subcommand)]
// Holds a `TrackSpec` inline; parsed once.
#[allow(clippy::large_enum_variant)]
enum Cmd {
    /// Software in the loop: the autopilot against the simulated plant. With no mission and
    /// no shortcut flag it runs the paper's pipeline (missions/paper.rhai, built in).
    Sitl {
        /// Run this mission script (rhai; see missions/API.md).
        #[arg(long, conflicts_with_all = ["idle", "balance", "identify", "track"])]
        mission: Option<PathBuf>,
        /// No mission: stay disarmed and wait for commands.
        #[arg(long, conflicts_with_all = ["balance", "identify", "track"])]
        idle: bool,
        /// Arm and hold in BALANCE (pid) or in LQR (lqr).
        #[arg(long, value_enum, conflicts_with = "identify")]
        balance: Option<BalanceWith>,
        /// Balance, excite x, y or both, identify, switch to LQR if accepted, hold 30 s.
        #[arg(long, value_enum)]
        identify: Option<IdentifyPlanes>,
        /// Write IDENTIFY's recording to this file (for `ballbot identify`).
        #[arg(long)]
        experiment: Option<PathBuf>,
        /// Balance, identify, LQR, then TRACK: smooth-step:AXIS:METRES[:SECONDS] (a 3 s transition by default), square:SIDE_M:SPEED_M_S,
        /// waypoints:SPEED_M_S:DWELL_S:X,Y[:X,Y...] (metres from where TRACK starts),
        /// circle:RADIUS_M:PERIOD_S, figure-eight:SIZE_M:PERIOD_S or hold.
        #[arg(long, conflicts_with_all = ["balance", "identify"], value_parser = track_arg)]
        track: Option<(TrackSpec, String)>,
        /// Write every QP the MPC solved to this JSON file (for bench/mpc_osqp.py).
        #[arg(long)]
        export_qps: Option<PathBuf>,
        /// Vehicle seconds to run.
        #[arg(long)]
        #[arg(value_parser = seconds)]
        duration: Option<f64>,
        /// Seed of the simulated sensor noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// max, or a factor of real time (1.0 is real time). Default: max, or 1.0 with --idle.
        #[arg(long)]
        speed: Option<Speed>,
        /// Plant file (TOML); see hal/plants/default.toml.
        #[arg(long)]
        plant: Option<PathBuf>,
        /// Parameter file (TOML, NAME = value).
        #[arg(long)]
        params: Option<PathBuf>,
        /// Tilt at which the simulated hand holds the body before arming, deg (x,y).
        #[arg(long, value_delimiter = ',', num_args = 1..=2)]
        initial_tilt: Option<Vec<f64>>,
        /// Write the JSON run report here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// After an accepted identification, write the parameters with the model (MDL_USE = 1,
        /// MDL_*) to this file: `--params FILE` then skips identifying that plane.
        #[arg(long)]
        save_model: Option<PathBuf>,
        /// Ground-station endpoint, repeatable: udpout:HOST:PORT, udpin:HOST:PORT,
        /// tcpin:HOST:PORT or serial:DEV:BAUD (a telemetry radio); `none` for none.
        #[arg(long, default_value = "udpout:127.0.0.1:14550")]
        gcs: Vec<String>,
        /// MAVLink 2 signing key for the ground-station links: a file of 64 hex digits. Unsigned
        /// messages other than HEARTBEAT and RADIO_STATUS are then dropped and counted.
        #[arg(long)]
        gcs_key: Option<PathBuf>,
        /// Write the flight log (MCAP) to this file, or `none`; by default a file in LOG_DIR
        /// (environment, default `logs/`) named by the start time and the mission.
        #[arg(long)]
        log: Option<String>,
        /// Serve the run's channels over the Foxglove WebSocket protocol on ADDRESS
        /// (default 127.0.0.1:8765): Foxglove shows the robot while it runs.
        #[arg(long, num_args = 0..=1, default_missing_value = autopilot::flightlog::live::DEFAULT_ADDRESS)]
        live: Option<String>,
    },
    /// Run against a board: the robot's microcontroller or the emulated one. With no mission
    /// and no shortcut flag it stays disarmed.
    Run {
        /// The board: serial:/dev/ttyACM0:921600 or udp:HOST:PORT.
        #[arg(long)]
        hal: String,
        /// Run this mission script (rhai; see missions/API.md).
        #[arg(long, conflicts_with_all = ["balance", "identify", "track", "pipeline"])]
        mission: Option<PathBuf>,
        /// Arm and hold in BALANCE (pid) or in LQR (lqr, needs MDL_USE and the MDL_* model).
        #[arg(long, value_enum, conflicts_with_all = ["identify", "track", "pipeline"])]
        balance: Option<BalanceWith>,
        /// Balance, excite x, y or both, identify, switch to LQR if accepted, hold 30 s.
        #[arg(long, value_enum, conflicts_with_all = ["track", "pipeline"])]
        identify: Option<IdentifyPlanes>,
        /// Balance, identify the planes the path needs (unless --params has their model), LQR,
        /// then TRACK the path (the forms of `ballbot sitl --track`).
        #[arg(long, conflicts_with = "pipeline", value_parser = track_arg)]
        track: Option<(TrackSpec, String)>,
        /// The paper's pipeline: balance, identify y, LQR, TRACK a 20 cm smooth step in y.
        #[arg(long)]
        pipeline: bool,
        /// Write IDENTIFY's recording to this file (for `ballbot identify`).
        #[arg(long)]
        experiment: Option<PathBuf>,
        /// After an accepted identification, write the parameters with the model to this file.
        #[arg(long)]
        save_model: Option<PathBuf>,
        /// Seconds to run (until Ctrl-C if absent: the run then disarms, writes its report and
        /// saves the model).
        #[arg(long)]
        #[arg(value_parser = seconds)]
        duration: Option<f64>,
        /// Parameter file (TOML, NAME = value).
        #[arg(long)]
        params: Option<PathBuf>,
        /// Write the JSON run report here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Ground-station endpoint, repeatable: udpout:HOST:PORT, udpin:HOST:PORT,
        /// tcpin:HOST:PORT or serial:DEV:BAUD (a telemetry radio); `none` for none.
        #[arg(long, default_value = "udpout:127.0.0.1:14550")]
        gcs: Vec<String>,
        /// MAVLink 2 signing key for the ground-station links: a file of 64 hex digits. Unsigned
        /// messages other than HEARTBEAT and RADIO_STATUS are then dropped and counted.
        #[arg(long)]
        gcs_key: Option<PathBuf>,
        /// Write the flight log (MCAP) to this file, or `none`; by default a file in LOG_DIR
        /// (environment, default `logs/`) named by the start time and the mission.
        #[arg(long)]
        log: Option<String>,
        /// Serve the run's channels over the Foxglove WebSocket protocol on ADDRESS
        /// (default 127.0.0.1:8765): Foxglove shows the robot while it runs.
        #[arg(long, num_args = 0..=1, default_missing_value = autopilot::flightlog::live::DEFAULT_ADDRESS)]
        live: Option<String>,
    },
    /// Identify the model again, offline, from a recorded IDENTIFY run (the experiment file
    /// `ballbot sitl --identify y --experiment FILE` or an IDENTIFY on the robot wrote).
    Identify {
        /// The experiment file.
        experiment: PathBuf,
        /// Only this plane (x or y).
        #[arg(long, value_parser = ["x", "y"])]
        plane: Option<String>,
        /// Write identification.json and identification.md here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Parameter file (LQR weights, ID_FIT_MIN).
        #[arg(long)]
        params: Option<PathBuf>,
        /// Write the parameters with the accepted model(s) to this file (of the last period
        /// identified, for a flight log).
        #[arg(long)]
        save_model: Option<PathBuf>,
        /// A flight log: only its K-th IDENTIFY period (1 is the first; all by default).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        period: Option<u32>,
    },
    /// Check a mission script without running it: its syntax, and every function it calls
    /// with its number of arguments (errors with line and column; exit status 1).
    Check {
        /// The mission file.
        mission: PathBuf,
    },
    /// Review a flight log (MCAP): info, export, recover.
    Log {
        #[command(subcommand)]
        action: LogCmd,
    },
    /// Feed a log's sensor frames and commands through a fresh core with the logged
    /// parameters and models, and check that its motor commands match the log's, one by one.
    Replay {
        /// The log (MCAP).
        file: PathBuf,
    },
    /// The paper's pipeline on many plants drawn around a plant file, in parallel: each
    /// plant's identification against its own linearization, its 20 cm step, the spread
    /// (a table, campaign.json, campaign.md, errors.png/svg). Exit status 1 if a plant failed.
    Campaign(autopilot::campaign::cli::CampaignArgs),
    /// List the parameters (name, value, range, unit, description).
    Params {
        /// Read values from this file first.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Write every parameter to this TOML file.
        #[arg(long)]
        save: Option<PathBuf>,
    },
}

#[derive(Debug, Subcommand)]
enum LogCmd {
    /// Duration, channels with message counts and rates, the mode timeline, failsafes,
    /// identification results and the mission.
    Info {
        /// The log.
        file: PathBuf,
    },
    /// One channel as JSON lines (or CSV), to standard output or a file.
    Export {
        /// The log.
        file: PathBuf,
        /// The channel, e.g. /state/y.
        #[arg(long)]
        topic: String,
        /// CSV (nested fields flattened) instead of JSON lines.
        #[arg(long)]
        csv: bool,
        /// Write here instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The paper's figures as PNG and SVG: y and its reference with the settling band, the
    /// x-y path, u_mpc raw and filtered, the tilt, and the identification fit.
    Plot {
        /// The log.
        file: PathBuf,
        /// The folder to write them in.
        #[arg(long)]
        out: PathBuf,
    },
    /// Rewrite a log that was never finished (killed, power lost) as a finished MCAP file,
    /// keeping every whole chunk.
    Recover {
        /// The log.
        file: PathBuf,
        /// The file to write (default: NAME.recovered.mcap beside it).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Whether a file is a flight log (MCAP) rather than an experiment (JSON).
fn is_flight_log(path: &std::path::Path) -> bool {
    use std::io::Read;
    let mut magic = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok_and(|()| magic == *b"\x89MCAP0\r\n")
}

/// The log file of a run: `--log PATH | none`, else a file in `LOG_DIR` (default `logs/`).
fn log_path(flag: Option<&str>, mission: &str) -> Option<PathBuf> {
    let dir = std::env::var("LOG_DIR").ok();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    autopilot::flightlog::LogTarget::of(flag, dir.as_deref()).path(mission, now)
}

/// What the recorder wrote, one line.
fn print_log(log: Option<&autopilot::flightlog::RecorderReport>) {
    if let Some(l) = log {
        println!(
            "  log: {} ({} messages, {:.1} MB, {} chunks, {} samples dropped, recorder CPU {:.2} s)",
            l.path.display(),
            l.messages,
            l.bytes as f64 / 1e6,
            l.chunks,
            l.dropped,
            l.cpu_seconds
        );
    }
}

/// `ballbot identify FILE`: an experiment file, or every IDENTIFY period of a flight log (each
/// with the parameters it ran with), identified and reported.
fn identify_command(
    experiment: &Path,
    plane: Option<String>,
    out: Option<PathBuf>,
    params: Option<PathBuf>,
    save_model: Option<PathBuf>,
    period: Option<u32>,
) -> Result<()> {
    let given = params.as_ref().map(|path| Params::load(path)).transpose()?;
    // (heading, data, parameters, output folder) of each experiment to identify.
    let mut sources = Vec::new();
    if is_flight_log(experiment) {
        let log = autopilot::flightlog::FlightLog::open(experiment)?;
        let periods = autopilot::flightlog::experiments::identify_periods(&log)?;
        let n = periods.len();
        if let Some(k) = period
            && k as usize > n
        {
            anyhow::bail!(
                "{}: --period {k}, but the log has {n} IDENTIFY period(s)",
                experiment.display()
            );
        }
        println!("{}: {n} IDENTIFY period(s)", experiment.display());
        for (i, p) in periods.into_iter().enumerate() {
            if period.is_some_and(|k| k as usize != i + 1) {
                continue;
            }
            let heading = format!("IDENTIFY period {} of {n}, ended at {:.3} s", i + 1, p.t);
            let dir = out.as_ref().map(|d| {
                if n > 1 {
                    d.join(format!("period-{}", i + 1))
                } else {
                    d.clone()
                }
            });
            sources.push((
                Some(heading),
                p.experiment,
                given.clone().unwrap_or(p.params),
                dir,
            ));
        }
    } else {
        if period.is_some() {
            anyhow::bail!(
                "--period is for a flight log; {} is an experiment file",
                experiment.display()
            );
        }
        let data = Experiment::load(experiment)?;
        sources.push((None, data, given.unwrap_or_default(), out));
    }
    let any_has_plane = plane.as_ref().is_none_or(|name| {
        sources
            .iter()
            .any(|s| s.1.planes.iter().any(|r| &r.plane == name))
    });
    if !any_has_plane {
        let have: Vec<_> = sources
            .iter()
            .flat_map(|s| s.1.planes.iter().map(|r| r.plane.as_str()))
            .collect();
        anyhow::bail!(
            "the experiment has no plane `{}` (it has {have:?})",
            plane.unwrap_or_default()
        );
    }
    let mut last_outcomes = None;
    for (heading, data, params, dir) in &sources {
        let records: Vec<_> = data
            .planes
            .iter()
            .filter(|r| plane.as_ref().is_none_or(|p| &r.plane == p))
            .collect();
        if records.is_empty() {
            continue;
        }
        if let Some(heading) = heading {
            println!("\n## {heading}\n");
        }
        let settings = IdentifySettings::from_params(params);
        let results: Vec<_> = records
            .iter()
            .map(|record| {
                let result = identify_plane(data, record, &settings, None, None);
                (record.plane.clone(), result)
            })
            .collect();
        let markdown = autopilot::identify::summary::markdown(&results, None);
        print!("{markdown}");
        let outcomes: Vec<_> = results
            .into_iter()
            .map(|(plane, result)| autopilot::runtime::IdentifyOutcome { plane, result })
            .collect();
        if let Some(dir) = dir {
            write_identification(dir, data, &markdown, &outcomes)?;
        }
        // `--save-model` keeps the last identification with an accepted model.
        let accepted = outcomes
            .iter()
            .any(|o| o.result.as_ref().is_ok_and(|id| id.accepted));
        if accepted || last_outcomes.is_none() {
            last_outcomes = Some((params, outcomes));
        }
    }
    if let (Some(path), Some((params, outcomes))) = (&save_model, &last_outcomes) {
        save_model_file(path, params, outcomes)?;
    }
    Ok(())
}

/// `identification.json`, `identification.md` and the figures of one identification in `dir`.
fn write_identification(
    dir: &Path,
    data: &Experiment,
    markdown: &str,
    outcomes: &[autopilot::runtime::IdentifyOutcome],
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let json = serde_json::to_string_pretty(&autopilot::report::identification_entries(outcomes))?;
    std::fs::write(dir.join("identification.json"), json)?;
    std::fs::write(dir.join("identification.md"), markdown)?;
    for outcome in outcomes {
        if let Ok(id) = &outcome.result
            && let Some(record) = data.planes.iter().find(|r| r.plane == outcome.plane)
        {
            for ext in ["png", "svg"] {
                autopilot::identify::write_plots(dir, ext, data, record, id)?;
            }
        }
    }
    println!("written to {}", dir.display());
    Ok(())
}

/// `ballbot log ...`.
fn log_command(action: LogCmd) -> Result<()> {
    use autopilot::flightlog::{FlightLog, export, info, recover};
    match action {
        LogCmd::Info { file } => print!("{}", info::summary(&FlightLog::open(&file)?)?),
        LogCmd::Export {
            file,
            topic,
            csv,
            out,
        } => {
            let log = FlightLog::open(&file)?;
            match &out {
                Some(path) => {
                    let mut w = std::io::BufWriter::new(
                        std::fs::File::create(path)
                            .with_context(|| format!("cannot create {}", path.display()))?,
                    );
                    let n = export::export(&log, &topic, csv, &mut w)?;
                    std::io::Write::flush(&mut w)?;
                    eprintln!("{n} messages written to {}", path.display());
                }
                None => {
                    let mut w = std::io::BufWriter::new(std::io::stdout().lock());
                    export::export(&log, &topic, csv, &mut w)?;
                    std::io::Write::flush(&mut w)?;
                }
            }
        }
        LogCmd::Plot { file, out } => {
            let log = FlightLog::open(&file)?;
            let mut written = autopilot::flightlog::plot::write_figures(&log, &out)?;
            let has_identify = log.topic("/excitation").next().is_some();
            if has_identify {
                written.extend(
                    autopilot::flightlog::experiments::write_identification_figures(&log, &out)?,
                );
            }
            for path in &written {
                println!("{}", path.display());
            }
        }
        LogCmd::Recover { file, out } => {
            let out = out.unwrap_or_else(|| recover::default_output(&file));
            let done = recover::recover(&file, &out)?;
            println!(
                "{}: {} messages from {:.3} s to {:.3} s written to {}{}",
                file.display(),
                done.messages,
                done.span.0,
                done.span.1,
                done.path.display(),
                done.torn.map_or(String::new(), |t| format!(
                    " (the input stopped at a torn record: {t})"
                ))
            );
        }
    }
    Ok(())
}

fn init_tracing(verbose: u8) {
    use tracing_subscriber::Layer;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let level = match verbose {
        0 => tracing::Level::WARN,
        1 => tracing::Level::INFO,
        2 => tracing::Level::DEBUG,
        _ => tracing::Level::TRACE,
    };
    // The terminal at the level asked for; the flight log's /log takes warnings and worse.
    let terminal = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(tracing_subscriber::filter::LevelFilter::from_level(level));
    tracing_subscriber::registry()
        .with(terminal)
        .with(autopilot::flightlog::trace::LogLayer {
            max_level: tracing::Level::WARN,
        })
        .init();
}

fn write_report(report: &Report, path: Option<&PathBuf>) -> Result<()> {
    print!("{}", report.summary_text());
    if let Some(path) = path {
        let json = serde_json::to_string_pretty(report)?;
        std::fs::write(path, json)
            .with_context(|| format!("cannot write the report to {}", path.display()))?;
        let markdown = path.with_extension("md");
        std::fs::write(&markdown, report.markdown())
            .with_context(|| format!("cannot write the report to {}", markdown.display()))?;
        println!(
            "  report written to {} and {}",
            path.display(),
            markdown.display()
        );
    }
    Ok(())
}

/// A flag Ctrl-C sets: the run then ends at its next frame as its duration would (disarmed, the
/// report written, the model saved). A second Ctrl-C exits at once.
fn on_ctrl_c() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    let seen = flag.clone();
    ctrlc::set_handler(move || {
        if seen.swap(true, Ordering::Relaxed) {
            std::process::exit(130);
        }
        eprintln!("ballbot: interrupted: disarming and ending the run (Ctrl-C again to quit now)");
    })
    .context("cannot install the Ctrl-C handler")?;
    Ok(flag)
}

/// A positive, finite number of seconds (`--duration`).
fn seconds(text: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 && s <= 1e9 => Ok(s),
        _ => Err(format!(
            "`{text}` is not a duration: give seconds above 0, e.g. 60"
        )),
    }
}

/// What each ground-station link counted, one line each.
fn print_links(links: &[autopilot::gcs::LinkReport]) {
    for l in links {
        println!(
            "  ground station {}: {} frames in, {} bad, {} unsigned dropped, {} messages out",
            l.address, l.frames, l.bad_frames, l.unsigned_dropped, l.sent
        );
    }
}

/// The ground-station endpoints of `--gcs` and `--gcs-key`.
fn gcs_options(
    gcs: &[String],
    key: Option<&PathBuf>,
    param_file: Option<&PathBuf>,
) -> Result<autopilot::gcs::GcsOptions> {
    let endpoints = if gcs.iter().any(|g| g == "none") {
        if gcs.len() > 1 {
            anyhow::bail!("--gcs none cannot be combined with other --gcs endpoints");
        }
        Vec::new()
    } else {
        gcs.iter()
            .map(|g| {
                g.parse::<link::Address>()
                    .with_context(|| format!("--gcs {g}"))
            })
            .collect::<Result<Vec<_>>>()?
    };
    let key = key
        .map(|path| link::SigningKey::load(path))
        .transpose()
        .context("--gcs-key")?;
    Ok(autopilot::gcs::GcsOptions {
        endpoints,
        key,
        param_file: param_file.cloned(),
    })
}

/// The built-in mission the shortcut flags ask for, if any.
fn shortcut_of(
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

/// A path spec with its text (the mission gets the text).
/// The path is checked against the reference's own limits here, before anything runs.
fn track_arg(text: &str) -> std::result::Result<(TrackSpec, String), String> {
    let spec = text.parse::<TrackSpec>()?;
    if let Some(problem) = spec.reference(0.0).problem() {
        return Err(format!("`{text}`: {problem}"));
    }
    Ok((spec, text.to_string()))
}

/// How a mission ended, as the command's result: a failure is an error (after the report).
/// A helper thread that failed (the recorder, a ground-station link, ...) fails the command
/// once the run is over and its report written: the robot went on, but without it.
fn threads_result(failures: &[autopilot::report::ThreadFailureEntry]) -> Result<()> {
    match failures {
        [] => Ok(()),
        [f, rest @ ..] => anyhow::bail!(
            "at {:.3} s the {} thread failed: {}{}",
            f.t,
            f.thread,
            f.message,
            if rest.is_empty() {
                String::new()
            } else {
                format!(" ({} more in the report's thread_failures)", rest.len())
            }
        ),
    }
}

fn mission_result(mission: Option<&autopilot::mission::MissionReport>) -> Result<()> {
    match mission.map(|m| &m.end) {
        Some(missions::MissionEnd::Failed {
            message,
            line,
            column,
        }) => anyhow::bail!("the mission failed at line {line}, column {column}: {message}"),
        Some(missions::MissionEnd::Aborted(why)) => {
            eprintln!("ballbot: the mission was aborted: {why}");
            Ok(())
        }
        _ => Ok(()),
    }
}

/// `--save-model`: the parameters with the accepted models, or why there are none.
fn save_model_file(
    path: &std::path::Path,
    params: &Params,
    outcomes: &[autopilot::runtime::IdentifyOutcome],
) -> Result<()> {
    let saved = autopilot::saved_model::save_identified(path, params, outcomes)
        .with_context(|| format!("--save-model {}", path.display()))?;
    let names: Vec<_> = saved.iter().map(|p| p.name()).collect();
    println!(
        "  model of {} saved to {} (MDL_USE = 1): run with --params {} to use it",
        names.join(" and "),
        path.display(),
        path.display()
    );
    Ok(())
}

/// `ballbot campaign`: runs it, prints the table, writes the report; fails if a plant did.
fn campaign_command(args: &autopilot::campaign::cli::CampaignArgs) -> Result<()> {
    let options = args.options();
    let report = autopilot::campaign::run_campaign(&options, |line| eprintln!("{line}"))?;
    print!("{}", report.table());
    for path in autopilot::campaign::write_report(&report, &options.out)? {
        println!("  written: {}", path.display());
    }
    if report.summary.failed > 0 {
        anyhow::bail!(
            "{} of {} plants failed (the verdict column says why)",
            report.summary.failed,
            report.summary.plants
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    autopilot::identify::spectrum::detect_cpu_features();
    let cli = Cli::parse();
    init_tracing(cli.verbose);
    match cli.command {
        Cmd::Sitl {
            mission,
            idle,
            balance,
            identify,
            experiment,
            track,
            export_qps,
            duration,
            seed,
            speed,
            plant,
            params,
            initial_tilt,
            report,
            save_model,
            gcs,
            gcs_key,
            log,
            live,
        } => {
            let gcs = gcs_options(&gcs, gcs_key.as_ref(), params.as_ref())?;
            let speed = speed.unwrap_or(if idle { Speed::Factor(1.0) } else { Speed::Max });
            let mission = match (mission, idle) {
                (Some(path), _) => MissionChoice::File(path),
                (None, true) => MissionChoice::Idle,
                (None, false) => MissionChoice::Shortcut(
                    shortcut_of(balance, identify, track).unwrap_or(Shortcut::Paper),
                ),
            };
            let initial_tilt_deg = initial_tilt.map(|v| [v[0], v.get(1).copied().unwrap_or(0.0)]);
            let mission_name = mission.name();
            let options = SitlOptions {
                mission,
                seed,
                speed,
                duration,
                plant,
                params,
                initial_tilt_deg,
                experiment,
                export_qps,
                interrupt: Some(on_ctrl_c()?),
                gcs,
                log: log_path(log.as_deref(), &mission_name),
                live,
            };
            let done = autopilot::sitl::run_sitl_full(&options)?;
            print_links(&done.links);
            print_log(done.log.as_ref());
            let report_data = &done.report;
            write_report(report_data, report.as_ref())?;
            if let Some(path) = &save_model {
                save_model_file(path, &done.params, &done.identifications)?;
            }
            if report_data.fallen {
                anyhow::bail!("the robot fell");
            }
            mission_result(done.mission.as_ref())?;
            threads_result(&done.report.thread_failures)?;
        }
        Cmd::Run {
            hal,
            mission,
            balance,
            identify,
            track,
            pipeline,
            experiment,
            save_model,
            duration,
            params,
            report,
            gcs,
            gcs_key,
            log,
            live,
        } => {
            let gcs = gcs_options(&gcs, gcs_key.as_ref(), params.as_ref())?;
            let address: link::Address = hal.parse()?;
            let params = match &params {
                Some(path) => Params::load(path)?,
                None => Params::default(),
            };
            let mission = match mission {
                Some(path) => MissionChoice::File(path),
                None if pipeline => MissionChoice::Shortcut(Shortcut::Paper),
                None => shortcut_of(balance, identify, track)
                    .map_or(MissionChoice::Idle, MissionChoice::Shortcut),
            };
            if mission != MissionChoice::Idle && save_model.is_none() {
                tracing::info!(
                    "an identified model is not kept: --save-model FILE keeps it for the next run"
                );
            }
            eprintln!(
                "ballbot: {} on the board at {address} (Ctrl-C ends the run)",
                mission.name()
            );
            let log = log_path(log.as_deref(), &mission.name());
            let done = autopilot::robot::run_robot(autopilot::robot::RobotOptions {
                address,
                mission,
                params,
                duration,
                experiment,
                interrupt: Some(on_ctrl_c()?),
                gcs,
                log,
                live,
            })?;
            print_links(&done.links);
            print_log(done.log.as_ref());
            write_report(&done.report, report.as_ref())?;
            println!(
                "  link: {} frames, {} bad frames, {} bytes skipped, {} sensor frames from another sender ignored",
                done.link.frames,
                done.link.bad_frames(),
                done.link.skipped_bytes,
                done.link.foreign
            );
            if let Some(path) = &save_model {
                save_model_file(path, &done.params, &done.summary.identifications)?;
            }
            mission_result(done.mission.as_ref())?;
            threads_result(&done.report.thread_failures)?;
        }
        Cmd::Check { mission } => {
            let limits = autopilot::mission::limits(&Params::default());
            match missions::Mission::load(&mission, limits) {
                Err(missions::MissionError::Check { name, .. }) => {
                    // Every problem, not only the first.
                    let text = std::fs::read_to_string(&mission)?;
                    let problems = missions::Mission::problems_of(&name, &text, limits);
                    for p in &problems {
                        eprintln!("{name}:{}:{}: {}", p.line, p.column, p.message);
                    }
                    std::process::exit(1);
                }
                Err(e) => {
                    eprintln!("{e}");
                    std::process::exit(1);
                }
                Ok(m) => println!("{}: ok", m.name()),
            }
        }
        Cmd::Identify {
            experiment,
            plane,
            out,
            params,
            save_model,
            period,
        } => identify_command(&experiment, plane, out, params, save_model, period)?,
        Cmd::Log { action } => log_command(action)?,
        Cmd::Replay { file } => {
            let log = autopilot::flightlog::FlightLog::open(&file)?;
            let done = autopilot::replay::replay(&log)?;
            println!(
                "{}: {} ticks replayed, {} commands fed, {} models installed, {} motor commands compared",
                file.display(),
                done.ticks,
                done.commands,
                done.models,
                done.compared
            );
            match &done.first_difference {
                None if done.matches() => println!("  every motor command matches the log"),
                None => anyhow::bail!(
                    "{}: {} ticks have no logged motor command to compare",
                    file.display(),
                    done.ticks - done.compared
                ),
                Some(d) => anyhow::bail!(
                    "{}: the motor commands differ first at {:.3} s (tick {}): logged {:?} enable {}, replayed {:?} enable {}",
                    file.display(),
                    d.t,
                    d.tick,
                    d.logged.step_rate,
                    d.logged.enable,
                    d.replayed.step_rate,
                    d.replayed.enable
                ),
            }
        }
        Cmd::Campaign(args) => campaign_command(&args)?,
        Cmd::Params { params, save } => {
            let values = match &params {
                Some(path) => Params::load(path)?,
                None => Params::default(),
            };
            print!("{}", values.table());
            if let Some(path) = save {
                values.save(&path)?;
                println!("saved to {}", path.display());
            }
        }
    }
    Ok(())
}
