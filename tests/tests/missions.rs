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

#[test]
fn a_ground_station_disarm_ends_a_wait_of_a_minute_within_one_tick() {
    // GIVEN a mission that arms and waits a minute, and a ground station that disarms the
    // robot once it sees 5 s of vehicle time
    let text = "wait(0.2);\narm();\nwait(60);\nlog(\"never\");\n";
    let mission = Mission::parse("wait.rhai", text, None, Limits::default()).unwrap();
    let mut core = Core::new(Params::default());
    let mut board = SimBoard::new(Plant::new(PlantParams::default(), 1));
    let mut hub = Hub::default();
    let station = hub.connect(100_000);
    let gcs = std::thread::spawn(move || {
        let mut sent = false;
        let mut disarmed_at = None;
        for sample in station.samples.iter() {
            match sample {
                Sample::Tick(tick) if !sent && tick.telemetry.time_us >= 5_000_000 => {
                    station.commander.notify(Command::Disarm).unwrap();
                    sent = true;
                }
                Sample::Event(RunEvent::Core {
                    t_us,
                    event: Event::Accepted(Command::Disarm),
                }) => disarmed_at = disarmed_at.or(Some(t_us as f64 * 1e-6)),
                Sample::Event(RunEvent::Ended(_)) => break,
                _ => {}
            }
        }
        disarmed_at
    });
    let (mission_run, mut port) = MissionRun::start(mission, Map::new(), true, [false; 2]);
    // WHEN the run goes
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
    let disarmed_at = gcs
        .join()
        .unwrap()
        .expect("the ground station's disarm was carried out");
    // THEN the mission was aborted, naming the ground station, at the disarm's tick
    let MissionEnd::Aborted(why) = &report.end else {
        panic!("expected an abort, got {:?}", report.end);
    };
    assert!(why.contains("ground station"), "{why}");
    let wait = report.steps.last().expect("the aborted wait is journaled");
    assert_eq!(wait.line, 3);
    assert!(
        (wait.time - disarmed_at).abs() <= TICK + 1e-9,
        "the wait ended at {} s, the disarm was at {disarmed_at} s",
        wait.time
    );
    assert!(disarmed_at < 60.0);
    // ...the robot stays as the ground station left it, and the run ends 5 s later
    assert!(!core.armed());
    assert!(summary.sim_seconds < disarmed_at + 5.0 + 3.0 * TICK);
    assert!(!report.steps.iter().any(|s| s.call.contains("never")));
}

#[test]
fn a_wait_resumes_at_the_tick_its_time_has_come_and_commands_go_out_in_it() {
    // GIVEN a mission that arms at 0.2 s and switches to IDENTIFY 1.8 s later
    let text = "wait(0.2);\narm();\nwait(1.8);\nmode(\"IDENTIFY\");\nwait(0.5);\n";
    let mission = Mission::parse("timing.rhai", text, None, Limits::default()).unwrap();
    let mut core = Core::new(Params::default());
    let mut board = SimBoard::new(Plant::new(PlantParams::default(), 1));
    let (mission_run, mut port) = MissionRun::start(mission, Map::new(), true, [false; 2]);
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
