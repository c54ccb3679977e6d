//! Shared fixtures for the workspace's integration tests.

pub mod fuzz;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use autopilot::runtime::{RunConfig, RunSummary, Scheduled, Speed, install_model, run};
use autopilot::{Command, Core, Mode, ModelSource, Params, PlanarModel};
use hal::{Board, Emulator, EmulatorReport, FrameFaults, MavlinkBoard, Pacing, Plant, PlantParams};
use link::SerialTransport;

/// Both ends of a real pseudo-terminal pair: (the microcontroller's end, the autopilot's end).
pub fn pty_pair() -> (SerialTransport, SerialTransport) {
    let (master, slave) = serialport::TTYPort::pair().expect("a pseudo-terminal pair");
    (
        SerialTransport::from_port(Box::new(master)),
        SerialTransport::from_port(Box::new(slave)),
    )
}

/// The default plant, held at a tilt (deg) until armed.
pub fn plant_at(tilt_deg: [f64; 2], seed: u64) -> Plant {
    let mut params = PlantParams::default();
    params.sim.hold_tilt_deg = tilt_deg;
    Plant::new(params, seed)
}

/// The plant's own linearization as the paper's model.
pub fn truth_model(plant: &Plant) -> PlanarModel {
    let lin = plant.linearize();
    PlanarModel::from_ab(&lin.a, &lin.b)
}

/// A core with default parameters for the default plant.
pub fn core() -> Core {
    Core::new(Params::default())
}

/// A core with LQR designed on a model in both planes.
pub fn lqr_core(model: PlanarModel) -> Core {
    let mut core = core();
    install_model(&mut core, [model, model], ModelSource::Truth).expect("an LQR design");
    core
}

/// Arm at 0.2 s, then switch to `mode` (BALANCE: nothing more).
pub fn hold_in(mode: Mode, duration: f64) -> RunConfig {
    let mut schedule = vec![Scheduled {
        t: 0.2,
        command: Command::Arm,
    }];
    if mode != Mode::Balance {
        schedule.push(Scheduled {
            t: 0.25,
            command: Command::SetMode(mode),
        });
    }
    RunConfig {
        duration,
        speed: Speed::Max,
        schedule,
        stop_on_fall: true,
        settle: 2.0,
        give_up_after: Some(Duration::from_secs(2)),
        identify: Default::default(),
        export_qps: None,
        interrupt: None,
    }
}

/// The emulated microcontroller running in a thread.
pub struct EmulatorThread {
    stop: Arc<AtomicBool>,
    handle: JoinHandle<(EmulatorReport, Plant)>,
}

impl EmulatorThread {
    /// Starts the emulator of `plant` on its end of a link.
    pub fn start(plant: Plant, transport: SerialTransport, pacing: Pacing) -> Self {
        Self::with_faults(plant, transport, pacing, FrameFaults::none())
    }

    /// Starts the emulator of `plant` with faults in its frames.
    pub fn with_faults(
        plant: Plant,
        transport: SerialTransport,
        pacing: Pacing,
        faults: FrameFaults,
    ) -> Self {
        Self::with_setup(plant, transport, pacing, move |e| e.set_faults(faults))
    }

    /// Starts the emulator of `plant`, set up by `setup` (faults, noise) first.
    pub fn with_setup(
        plant: Plant,
        transport: SerialTransport,
        pacing: Pacing,
        setup: impl FnOnce(&mut Emulator) + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || {
            let mut emulator = Emulator::new(plant, Box::new(transport), pacing);
            setup(&mut emulator);
            let report = emulator.run(&flag, None).expect("the emulator runs");
            (report, emulator.plant().clone())
        });
        Self { stop, handle }
    }

    /// Stops it and returns its report and plant.
    pub fn finish(self) -> (EmulatorReport, Plant) {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.join().expect("the emulator thread")
    }
}

/// Runs a core against the emulated microcontroller over a real pty, in lockstep.
pub fn run_over_pty(
    plant: Plant,
    core: &mut Core,
    config: &RunConfig,
) -> (RunSummary, EmulatorReport, Plant) {
    run_over_pty_with_faults(plant, core, config, FrameFaults::none())
}

/// [`run_over_pty`] with faults in the emulator's frames.
pub fn run_over_pty_with_faults(
    plant: Plant,
    core: &mut Core,
    config: &RunConfig,
    faults: FrameFaults,
) -> (RunSummary, EmulatorReport, Plant) {
    let (board_end, autopilot_end) = pty_pair();
    let emulator = EmulatorThread::with_faults(
        plant,
        board_end,
        Pacing::Lockstep {
            stall: Duration::from_millis(50),
        },
        faults,
    );
    let mut board = MavlinkBoard::new(Box::new(autopilot_end), Duration::from_millis(500));
    let summary = run(&mut board, core, config, None, |_, _| {}).expect("the run");
    let (report, plant) = emulator.finish();
    (summary, report, plant)
}

/// Runs a core against a board in-process.
pub fn run_in_process(board: &mut dyn Board, core: &mut Core, config: &RunConfig) -> RunSummary {
    run(board, core, config, None, |_, _| {}).expect("the run")
}
