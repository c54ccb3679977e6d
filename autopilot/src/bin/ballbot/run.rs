//! `ballbot run`: the autopilot against a board (the robot's microcontroller or the emulated
//! one).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use autopilot::Params;
use autopilot::mission::shortcuts::Shortcut;
use autopilot::robot::RobotOptions;
use autopilot::sitl::{MissionChoice, TrackSpec};

use crate::ctrl_c::on_ctrl_c;
use crate::flags::{BalanceWith, IdentifyPlanes, RunFlags, seconds, shortcut_of, track_arg};
use crate::outcome::{print_run, run_result, save_model_file};

/// `ballbot run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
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
    #[command(flatten)]
    run: RunFlags,
}

/// Runs against the board, prints and writes the outputs; fails if the mission or a helper
/// thread did.
pub fn run(args: RunArgs) -> Result<ExitCode> {
    let gcs = args.run.gcs_options()?;
    let address: link::Address = args.hal.parse()?;
    let params = match &args.run.params {
        Some(path) => Params::load(path)?,
        None => Params::default(),
    };
    let mission = match args.mission {
        Some(path) => MissionChoice::File(path),
        None if args.pipeline => MissionChoice::Shortcut(Shortcut::Paper),
        None => shortcut_of(args.balance, args.identify, args.track)
            .map_or(MissionChoice::Idle, MissionChoice::Shortcut),
    };
    if mission != MissionChoice::Idle && args.save_model.is_none() {
        tracing::info!(
            "an identified model is not kept: --save-model FILE keeps it for the next run"
        );
    }
    eprintln!(
        "ballbot: {} on the board at {address} (Ctrl-C ends the run)",
        mission.name()
    );
    let log = args.run.log_path(&mission.name());
    let done = autopilot::robot::run_robot(RobotOptions {
        address,
        mission,
        params,
        duration: args.duration,
        experiment: args.experiment,
        interrupt: Some(on_ctrl_c()?),
        gcs,
        log,
        live: args.run.live,
    })?;
    print_run(
        &done.links,
        done.log.as_ref(),
        &done.report,
        args.run.report.as_deref(),
    )?;
    println!(
        "  link: {} frames, {} bad frames, {} bytes skipped, {} sensor frames from another sender ignored",
        done.link.frames,
        done.link.bad_frames(),
        done.link.skipped_bytes,
        done.link.foreign
    );
    if let Some(path) = &args.save_model {
        save_model_file(path, &done.params, &done.summary.identifications)?;
    }
    run_result(done.mission.as_ref(), &done.report.thread_failures)?;
    Ok(ExitCode::SUCCESS)
}
