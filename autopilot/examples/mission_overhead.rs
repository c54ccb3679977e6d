//! What the mission runtime costs: the paper's pipeline as the shipped mission
//! (`missions/paper.rhai`, what `ballbot sitl` runs) against the same pipeline as a fixed
//! schedule of core commands in vehicle time (how the runs were sequenced before missions), in
//! one process, alternating, at `--speed max` with no ground station.
//! `cargo run --release -p autopilot --example mission_overhead [RUNS]`.

use std::time::Instant;

use autopilot::identify::multisine::PERIOD;
use autopilot::mpc::reference::Reference;
use autopilot::runtime::{IdentifyConfig, RunConfig, Scheduled, Speed, run};
use autopilot::sitl::{SitlOptions, run_sitl_full};
use autopilot::{Command, Core, Mode, P, Params};
use hal::{Plane, Plant, PlantParams, SimBoard};

/// The pipeline as the schedule the built-in scenario was: arm at 0.2 s, IDENTIFY at 2.0 s, LQR
/// once the model is accepted, TRACK 2 s after the recording's end with the 20 cm step 1 s
/// later, 20 s of hold after it.
fn schedule_run(seed: u64) -> (f64, String) {
    let plant_params = PlantParams::default();
    let mut params = Params::default();
    params
        .set(P::WHEEL_LAT_DEG, plant_params.wheel.latitude_deg)
        .unwrap();
    let plant = Plant::new(plant_params, seed);
    let truth = plant.linearize().paper_parameters();
    let identify_end = 2.0 + params.get(P::ID_LEAD_S) + params.get(P::ID_PERIODS) * PERIOD;
    let track_at = identify_end + 2.0;
    let step = Reference::SmoothStep {
        axis: Plane::Y,
        from: [0.0; 2],
        distance: 0.2,
        start: track_at + 1.0,
        duration: 3.0,
    };
    let at = |t: f64, command: Command| Scheduled { t, command };
    let config = RunConfig {
        duration: track_at + 24.0,
        speed: Speed::Max,
        schedule: vec![
            at(0.2, Command::SetParam(P::ID_PLANES, 2.0)),
            at(0.2, Command::Arm),
            at(2.0, Command::SetMode(Mode::Identify)),
            at(track_at, Command::SetMode(Mode::Track)),
            at(track_at, Command::SetReference(step)),
        ],
        stop_on_fall: true,
        settle: 2.0,
        give_up_after: None,
        identify: IdentifyConfig {
            truth: Some(truth),
            then: Some(Mode::Lqr),
            experiment_path: None,
            wait: true,
        },
        export_qps: None,
        interrupt: None,
    };
    let mut core = Core::new(params);
    let mut board = SimBoard::new(plant);
    let began = Instant::now();
    let summary = run(&mut board, &mut core, &config, None, |_, _| {}).unwrap();
    assert_eq!(summary.final_mode, Mode::Track);
    (began.elapsed().as_secs_f64(), summary.motor_command_hash)
}

fn mission_run(seed: u64) -> (f64, String) {
    let options = SitlOptions {
        seed,
        ..SitlOptions::default()
    };
    let began = Instant::now();
    let done = run_sitl_full(&options).unwrap();
    assert_eq!(done.report.final_mode, "TRACK");
    (
        began.elapsed().as_secs_f64(),
        done.report.motor_command_hash,
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .map_or(7, |n| n.parse().expect("RUNS is a number"));
    let (mut mission, mut schedule) = (Vec::new(), Vec::new());
    for i in 0..runs {
        // Alternate, so a busy moment of the machine falls on both.
        let seed = 3;
        let (a, b) = if i % 2 == 0 {
            let m = mission_run(seed);
            (m, schedule_run(seed))
        } else {
            let s = schedule_run(seed);
            (mission_run(seed), s)
        };
        mission.push(a.0);
        schedule.push(b.0);
        if i == 0 {
            println!("motor command hash, mission:  {}", a.1);
            println!("motor command hash, schedule: {}", b.1);
        }
    }
    let (m, s) = (median(mission), median(schedule));
    println!(
        "paper pipeline, 233 s of vehicle time, {runs} runs each: mission {:.3} s ({:.0}x real \
         time), schedule {:.3} s ({:.0}x); mission / schedule = {:.3}",
        m,
        233.0 / m,
        s,
        233.0 / s,
        m / s
    );
}
