//! A mission in a run, through the library: the ground station wins (its mode change or disarm
//! aborts the running mission within one tick of vehicle time), and the mission's steps land at
//! the ticks its waits say.

use autopilot::hub::{Hub, RunEvent, Sample};
use autopilot::mission::MissionRun;
use autopilot::runtime::{IdentifyConfig, RunConfig, Speed, run_with_mission};
use autopilot::{Command, Core, Event, Params};
use hal::{Plant, PlantParams, SimBoard};
use missions::{Limits, Map, Mission, MissionEnd};

const TICK: f64 = 0.005;

fn config() -> RunConfig {
    RunConfig {
        duration: f64::INFINITY,
        speed: Speed::Max,
        schedule: Vec::new(),
        stop_on_fall: true,
        settle: 2.0,
        give_up_after: None,
        identify: IdentifyConfig::default(),
        export_qps: None,
        interrupt: None,
    }
}

/// What a ground-station takeover left: when its command was carried out, the mission's
/// report, the mode the run ended in, and the run's length.
struct Takeover {
    at: f64,
    report: autopilot::mission::MissionReport,
    final_mode: autopilot::Mode,
    sim_seconds: f64,
}

/// A mission that arms and waits a minute, and a ground station that sends `command` once it
/// sees 5 s of vehicle time.
fn ground_station_takes_over(command: Command) -> Takeover {
    let text = "wait(0.2);\narm();\nwait(60);\nlog(\"never\");\n";
    let mission = Mission::parse("wait.rhai", text, None, Limits::default()).unwrap();
    let mut core = Core::new(Params::default());
    let mut board = SimBoard::new(Plant::new(PlantParams::default(), 1));
    let mut hub = Hub::default();
    let station = hub.connect(100_000);
    let gcs = std::thread::spawn(move || {
        let mut sent = false;
        let mut carried_out = None;
        for sample in station.samples.iter() {
            match sample {
                Sample::Tick(tick) if !sent && tick.telemetry.time_us >= 5_000_000 => {
                    station.commander.notify(command).unwrap();
                    sent = true;
                }
                Sample::Event(RunEvent::Core {
                    t_us,
                    event: Event::Accepted(accepted),
                }) if accepted == command => {
                    carried_out = carried_out.or(Some(t_us as f64 * 1e-6));
                }
                Sample::Event(RunEvent::Ended(_)) => break,
                _ => {}
            }
        }
        carried_out
    });
    let (mission_run, mut port) =
        MissionRun::start(mission, Map::new(), true, [false; 2], &Default::default());
    let summary = run_with_mission(
        &mut board,
        &mut core,
        &config(),
        Some(&hub),
        Some(&mut port),
        |_, _| {},
    )
    .unwrap();
    drop(port);
    let report = mission_run.finish();
    drop(hub);
    let at = gcs
        .join()
        .unwrap()
        .expect("the ground station's command was carried out");
    Takeover {
        at,
        report,
        final_mode: summary.final_mode,
        sim_seconds: summary.vehicle_seconds,
    }
}

fn ends_the_wait_within_one_tick(command: Command, mode_after: autopilot::Mode) {
    // GIVEN a mission in a wait of a minute, WHEN a ground station takes over
    let Takeover {
        at,
        report,
        final_mode,
        sim_seconds,
    } = ground_station_takes_over(command);
    // THEN the mission was aborted, naming the ground station, at the command's tick
    let MissionEnd::Aborted(why) = &report.end else {
        panic!("expected an abort, got {:?}", report.end);
    };
    assert!(why.contains("ground station"), "{why}");
    let wait = report.steps.last().expect("the aborted wait is journaled");
    assert_eq!(wait.line, 3);
    assert!(
        (wait.time - at).abs() <= TICK + 1e-9,
        "the wait ended at {} s, the command was carried out at {at} s",
        wait.time
    );
    assert!(at < 60.0);
    // ...the robot stays as the ground station left it, and the run ends 5 s later
    assert_eq!(final_mode, mode_after);
    assert!(sim_seconds < at + 5.0 + 3.0 * TICK);
    assert!(!report.steps.iter().any(|s| s.call.contains("never")));
}

#[test]
fn a_ground_station_mode_change_ends_a_wait_of_a_minute_within_one_tick() {
    ends_the_wait_within_one_tick(
        Command::SetMode(autopilot::Mode::Identify),
        autopilot::Mode::Identify,
    );
}

#[test]
fn a_ground_station_disarm_ends_a_wait_of_a_minute_within_one_tick() {
    ends_the_wait_within_one_tick(Command::Disarm, autopilot::Mode::Idle);
}

#[test]
fn a_wait_resumes_at_the_tick_its_time_has_come_and_commands_go_out_in_it() {
    // GIVEN a mission that arms at 0.2 s and switches to IDENTIFY 1.8 s later
    let text = "wait(0.2);\narm();\nwait(1.8);\nmode(\"IDENTIFY\");\nwait(0.5);\n";
    let mission = Mission::parse("timing.rhai", text, None, Limits::default()).unwrap();
    let mut core = Core::new(Params::default());
    let mut board = SimBoard::new(Plant::new(PlantParams::default(), 1));
    let (mission_run, mut port) =
        MissionRun::start(mission, Map::new(), true, [false; 2], &Default::default());
    let mut modes = Vec::new();
    run_with_mission(
        &mut board,
        &mut core,
        &config(),
        None,
        Some(&mut port),
        |out, _| {
            if modes.last().map(|(_, m)| *m) != Some(out.telemetry.mode) {
                modes.push((out.telemetry.time_us, out.telemetry.mode));
            }
        },
    )
    .unwrap();
    drop(port);
    let report = mission_run.finish();
    assert_eq!(report.end, MissionEnd::Completed);
    // THEN BALANCE starts in the tick at 0.2 s and IDENTIFY in the tick at 2.0 s
    let names: Vec<(u64, &str)> = modes.iter().map(|(t, m)| (*t, m.name())).collect();
    assert_eq!(
        &names[..3],
        &[(0, "IDLE"), (200_000, "BALANCE"), (2_000_000, "IDENTIFY")],
        "{names:?}"
    );
}
