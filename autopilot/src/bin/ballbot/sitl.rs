//! `ballbot sitl`: the autopilot against the simulated plant.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use autopilot::mission::shortcuts::Shortcut;
use autopilot::runtime::Speed;
use autopilot::sitl::{MissionChoice, SitlOptions, TrackSpec};

use crate::ctrl_c::on_ctrl_c;
use crate::flags::{BalanceWith, IdentifyPlanes, RunFlags, seconds, shortcut_of, track_arg};
use crate::outcome::{print_run, run_result, save_model_file};

/// `ballbot sitl`.
#[derive(Debug, clap::Args)]
pub struct SitlArgs {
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
    /// Tilt at which the simulated hand holds the body before arming, deg (x,y).
    #[arg(long, value_delimiter = ',', num_args = 1..=2)]
    initial_tilt: Option<Vec<f64>>,
    /// After an accepted identification, write the parameters with the model (MDL_USE = 1,
    /// MDL_*) to this file: `--params FILE` then skips identifying that plane.
    #[arg(long)]
    save_model: Option<PathBuf>,
    #[command(flatten)]
    run: RunFlags,
}

/// Runs SITL, prints and writes its outputs; fails if the robot fell, the mission failed or a
/// helper thread did.
pub fn sitl(args: SitlArgs) -> Result<ExitCode> {
    let gcs = args.run.gcs_options()?;
    let speed = args.speed.unwrap_or(if args.idle {
        Speed::Factor(1.0)
    } else {
        Speed::Max
    });
    let mission = match (args.mission, args.idle) {
        (Some(path), _) => MissionChoice::File(path),
        (None, true) => MissionChoice::Idle,
        (None, false) => MissionChoice::Shortcut(
            shortcut_of(args.balance, args.identify, args.track).unwrap_or(Shortcut::Paper),
        ),
    };
    let initial_tilt_deg = args
        .initial_tilt
        .map(|v| [v[0], v.get(1).copied().unwrap_or(0.0)]);
    let log = args.run.log_path(&mission.name());
    let options = SitlOptions {
        mission,
        seed: args.seed,
        speed,
        duration: args.duration,
        plant: args.plant,
        params: args.run.params,
        initial_tilt_deg,
        experiment: args.experiment,
        export_qps: args.export_qps,
        interrupt: Some(on_ctrl_c()?),
        gcs,
        log,
        live: args.run.live,
    };
    let done = autopilot::sitl::run_sitl_full(&options)?;
    print_run(
        &done.links,
        done.log.as_ref(),
        &done.report,
        args.run.report.as_deref(),
    )?;
    if let Some(path) = &args.save_model {
        save_model_file(path, &done.params, &done.identifications)?;
    }
    if done.report.fallen {
        anyhow::bail!("the robot fell");
    }
    run_result(done.mission.as_ref(), &done.report.thread_failures)?;
    Ok(ExitCode::SUCCESS)
}
