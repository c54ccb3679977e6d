//! `ballbot`: the ballbot autopilot's command line. Each subcommand parses its flags in a file
//! of its own and calls the library; this file holds the subcommands and the dispatch.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod campaign;
mod check;
mod ctrl_c;
mod flags;
mod identify;
mod log;
mod outcome;
mod params;
mod replay;
mod run;
mod sitl;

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

#[derive(Debug, Subcommand)]
// Holds a `TrackSpec` inline; parsed once.
#[allow(clippy::large_enum_variant)]
enum Cmd {
    /// Software in the loop: the autopilot against the simulated plant. With no mission and
    /// no shortcut flag it runs the paper's pipeline (missions/paper.rhai, built in).
    Sitl(sitl::SitlArgs),
    /// Run against a board: the robot's microcontroller or the emulated one. With no mission
    /// and no shortcut flag it stays disarmed.
    Run(run::RunArgs),
    /// Identify the model again, offline, from a recorded IDENTIFY run (the experiment file
    /// `ballbot sitl --identify y --experiment FILE` or an IDENTIFY on the robot wrote).
    Identify(identify::IdentifyArgs),
    /// Check a mission script without running it: its syntax, and every function it calls
    /// with its number of arguments (errors with line and column; exit status 1).
    Check(check::CheckArgs),
    /// Review a flight log (MCAP): info, export, plot, recover.
    Log {
        #[command(subcommand)]
        action: log::LogCmd,
    },
    /// Feed a log's sensor frames and commands through a fresh core with the logged
    /// parameters and models, and check that its motor commands match the log's, one by one.
    Replay(replay::ReplayArgs),
    /// The paper's pipeline on many plants drawn around a plant file, in parallel: each
    /// plant's identification against its own linearization, its 20 cm step, the spread
    /// (a table, campaign.json, campaign.md, errors.png/svg). Exit status 1 if a plant failed.
    Campaign(campaign::CampaignArgs),
    /// List the parameters (name, value, range, unit, description).
    Params(params::ParamsArgs),
}

/// The terminal at the level `-v` asks for; the flight log's /log takes warnings and worse.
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

fn main() -> Result<ExitCode> {
    autopilot::identify::spectrum::detect_cpu_features();
    let cli = Cli::parse();
    init_tracing(cli.verbose);
    match cli.command {
        Cmd::Sitl(args) => sitl::sitl(args),
        Cmd::Run(args) => run::run(args),
        Cmd::Identify(args) => identify::identify(args),
        Cmd::Check(args) => check::check(&args),
        Cmd::Log { action } => log::log(action),
        Cmd::Replay(args) => replay::replay(&args),
        Cmd::Campaign(args) => campaign::campaign(&args),
        Cmd::Params(args) => params::params(args),
    }
}
