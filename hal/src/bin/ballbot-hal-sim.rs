//! `ballbot-hal-sim`: the emulated microcontroller. It runs the simulated plant in real time (or
//! in lockstep) behind the HAL dialect on a pseudo-terminal or a UDP port, so the autopilot can
//! run against it as a separate process: `ballbot run --hal serial:PTY:921600`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;
use hal::{Emulator, FrameFaults, Pacing, Plant, PlantParams};
use link::{Address, SerialTransport, Transport, UdpTransport};
use serialport::SerialPort;

/// The emulated ballbot microcontroller.
#[derive(Debug, Parser)]
#[command(name = "ballbot-hal-sim", version, about)]
struct Cli {
    /// Create a pseudo-terminal pair and print the path the autopilot should open.
    #[arg(long, conflicts_with = "udp")]
    pty: bool,
    /// Listen on a UDP address instead (e.g. 127.0.0.1:14600); the autopilot connects with
    /// `--hal udp:127.0.0.1:14600`.
    #[arg(long)]
    udp: Option<String>,
    /// Step only when the autopilot has answered the last frame (reproducible, fast).
    #[arg(long)]
    lockstep: bool,
    /// Plant file (TOML); the shipped default plant if absent.
    #[arg(long)]
    plant: Option<PathBuf>,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Stop after this many seconds of simulated time.
    #[arg(long, value_parser = seconds)]
    duration: Option<f64>,
    /// Put a fault into the frames (repeatable): `clock:AT_S:SHIFT_MS` shifts the board's
    /// clock from AT_S seconds on (negative: back, as a reboot does),
    /// `trackball:AT_S:COUNTS_X:COUNTS_Y` offsets the trackball counts.
    #[arg(long = "fault", value_parser = fault)]
    faults: Vec<FrameFaults>,
}

/// One fault, as [`FrameFaults::add_spec`] reads it.
fn fault(text: &str) -> std::result::Result<FrameFaults, String> {
    let mut faults = FrameFaults::none();
    faults.add_spec(text)?;
    Ok(faults)
}

/// A positive, finite number of seconds.
fn seconds(text: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 && s <= 1e9 => Ok(s),
        _ => Err(format!(
            "`{text}` is not a duration: give seconds above 0, e.g. 25"
        )),
    }
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let params = match &cli.plant {
        Some(path) => PlantParams::load(path)?,
        None => PlantParams::default(),
    };
    let frames = cli
        .duration
        .map(|d| (d * f64::from(params.sim.frame_hz)).round() as u64);
    let plant = Plant::new(params, cli.seed);
    let transport: Box<dyn Transport> = if cli.pty {
        let (master, slave) =
            serialport::TTYPort::pair().context("cannot create a pseudo-terminal pair")?;
        let path = slave.name().context("the pseudo-terminal has no name")?;
        // The autopilot opens the slave by its path; ours must be closed (it is exclusive).
        drop(slave);
        println!("{path}");
        Box::new(SerialTransport::from_port(Box::new(master)))
    } else if let Some(udp) = &cli.udp {
        // The same parsing as every other address: `--udp HOST:PORT` is `udpin:HOST:PORT`.
        let address: Address = format!("udpin:{udp}")
            .parse()
            .with_context(|| format!("--udp {udp}: give HOST:PORT"))?;
        let transport = UdpTransport::open(&address)?;
        println!("udpin:{}", transport.local_addr()?);
        Box::new(transport)
    } else {
        bail!("say where to listen: --pty or --udp HOST:PORT");
    };
    use std::io::Write;
    std::io::stdout().flush()?;
    let pacing = if cli.lockstep {
        Pacing::Lockstep {
            stall: Duration::from_millis(100),
        }
    } else {
        Pacing::RealTime
    };
    let mut emulator = Emulator::new(plant, transport, pacing);
    let mut faults = FrameFaults::none();
    for f in cli.faults {
        faults.clock.extend(f.clock);
        faults.trackball.extend(f.trackball);
    }
    emulator.set_faults(faults);
    let stop = Arc::new(AtomicBool::new(false));
    let report = emulator.run(&stop, frames)?;
    eprintln!(
        "ballbot-hal-sim: {} frames sent ({} could not be: nobody on the link), {} commands, \
         {} frames unanswered in time, {} bad frames, fallen: {}",
        report.frames_sent,
        report.send_failures,
        report.commands,
        report.unanswered,
        report.link.bad_frames(),
        report.fallen
    );
    let latency = &report.answer_latency;
    if let (Some(p50), Some(p99)) = (latency.quantile_us(0.5), latency.quantile_us(0.99)) {
        eprintln!(
            "  answer latency (frame sent to command received): median {p50:.0} us, p99 {p99:.0} us, \
             max {:.0} us, {} of {} over 1 ms",
            latency.max_us(),
            latency.above_us(1000.0),
            latency.count()
        );
    }
    Ok(())
}
