//! A faulty board: a clock that goes back mid-run (the emulated microcontroller told to, over a
//! real pty), a clock that jumps forward, trackball counts that jump (the in-process simulated
//! board). The robot keeps balancing, the configured action is taken, the report says what
//! happened, nothing panics and the schedule never fires at once.
//!
//! GIVEN the default plant and the LQR on its linearization, WHEN the board's frames carry the
//! fault, THEN the run goes on in vehicle time with the fault counted and reported.

use autopilot::runtime::Scheduled;
use autopilot::{Command, Event, FailsafeAction, FailsafeKind, Mode};
use hal::{FrameFaults, SimBoard};
use tests::{hold_in, lqr_core, plant_at, run_over_pty_with_faults, truth_model};

const TILT: [f64; 2] = [2.0, -1.0];

fn faults(specs: &[&str]) -> FrameFaults {
    let mut f = FrameFaults::none();
    for s in specs {
        f.add_spec(s).unwrap();
    }
    f
}

#[test]
fn a_board_whose_clock_goes_back_mid_run_keeps_balancing_and_the_report_says_so() {
    // GIVEN the emulator, whose clock goes back 2.5 s at 3 s (as a reboot would)
    let plant = plant_at(TILT, 21);
    let mut core = lqr_core(truth_model(&plant));
    // WHEN the autopilot holds in LQR for 8 s of vehicle time
    let (summary, emulator, plant) = run_over_pty_with_faults(
        plant,
        &mut core,
        &hold_in(Mode::Lqr, 8.0),
        faults(&["clock:3:-2500"]),
    );
    // THEN the clock failsafe, hold (already LQR), the robot up, the whole 8 s run
    let kinds: Vec<_> = summary
        .failsafes
        .iter()
        .map(|f| (f.kind, f.action))
        .collect();
    assert_eq!(kinds, [(FailsafeKind::ClockBack, FailsafeAction::Hold)]);
    assert!(
        (2.9..3.1).contains(&summary.failsafes[0].t),
        "{:?}",
        summary.failsafes
    );
    assert!(!plant.fallen() && !summary.fallen);
    assert!(
        summary.vehicle_seconds >= 7.99,
        "ran {} s",
        summary.vehicle_seconds
    );
    assert!(
        emulator.settled_max_tilt_deg < 1.0,
        "{}",
        emulator.settled_max_tilt_deg
    );
    assert_eq!(summary.final_mode, Mode::Lqr);
    // AND the report carries the event and the count
    let report = autopilot::report::Report::of_run(&summary, &core, 21, "test", "pty");
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["board_faults"]["clock_back"], 1);
    assert_eq!(json["failsafes"][0]["kind"], "clock_back");
}

#[test]
fn a_clock_that_jumps_forward_never_fires_the_schedule_at_once() {
    // GIVEN the in-process board, whose clock jumps 1000 s ahead at 3 s, and a command
    // scheduled at 6 s of vehicle time
    let plant = plant_at(TILT, 22);
    let mut core = lqr_core(truth_model(&plant));
    let mut board = SimBoard::new(plant);
    board.set_faults(faults(&["clock:3:1000000"]));
    let mut config = hold_in(Mode::Lqr, 10.0);
    config.schedule.push(Scheduled {
        t: 6.0,
        command: Command::SetMode(Mode::Balance),
    });
    // WHEN the run goes 10 s
    let mut first_us = None;
    let mut balance_at = None;
    let summary = autopilot::runtime::run(&mut board, &mut core, &config, None, |out, _| {
        let t0 = *first_us.get_or_insert(out.telemetry.time_us);
        for e in out.events.iter() {
            if let Event::ModeChanged {
                to: Mode::Balance,
                from: Mode::Lqr,
            } = e
            {
                balance_at = Some((out.telemetry.time_us - t0) as f64 * 1e-6);
            }
        }
    })
    .expect("the run");
    // THEN the jump is reported and the command ran at 6 s, not at the jump; the run lasted
    // its 10 s of vehicle time (not ended by a clock 1000 s on)
    let kinds: Vec<_> = summary
        .failsafes
        .iter()
        .map(|f| (f.kind, f.action))
        .collect();
    assert_eq!(kinds, [(FailsafeKind::ClockJump, FailsafeAction::Hold)]);
    let at = balance_at.expect("BALANCE entered");
    assert!((5.99..6.02).contains(&at), "entered at {at} s");
    assert!(
        summary.vehicle_seconds >= 9.99,
        "ran {} s",
        summary.vehicle_seconds
    );
    assert!(!summary.fallen);
    assert_eq!(core.board_faults().clock_jump, 1);
}

#[test]
fn a_trackball_that_jumps_three_metres_is_no_position_step() {
    // GIVEN the in-process board, whose x counts jump by 50000 (3.2 m) at 3 s
    let plant = plant_at(TILT, 23);
    let mut core = lqr_core(truth_model(&plant));
    let mut board = SimBoard::new(plant);
    board.set_faults(faults(&["trackball:3:50000:0"]));
    // WHEN LQR holds position for 8 s
    let summary = tests::run_in_process(&mut board, &mut core, &hold_in(Mode::Lqr, 8.0));
    // THEN flagged once, and the ball did not chase a 3 m step
    assert_eq!(core.board_faults().trackball_jump, 1);
    assert!(
        summary
            .failsafes
            .iter()
            .any(|f| f.kind == FailsafeKind::TrackballJump && f.action == FailsafeAction::Report)
    );
    assert!(!summary.fallen);
    assert!(
        summary.max_abs_position[0] < 0.05,
        "moved {} m",
        summary.max_abs_position[0]
    );
    assert!(summary.tilt_deg.max_abs() < 1.0);
}
