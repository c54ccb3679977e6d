//! Closed loop: the real controllers against the simulated plant, in-process (lockstep) and
//! through the emulated microcontroller over a real pty.
//!
//! GIVEN the default plant held at 3 deg, WHEN the autopilot arms and holds, THEN it stays up
//! with |tilt| < 1 deg after the first 2 s (true tilt from the plant).

use autopilot::Mode;
use hal::{Board, Plane, SimBoard};
use tests::{hold_in, lqr_core, plant_at, run_in_process, run_over_pty, truth_model};

const TILT: [f64; 2] = [3.0, -2.0];

#[test]
fn state_feedback_from_the_plants_linearization_balances_30_s_in_process() {
    let plant = plant_at(TILT, 11);
    let mut core = lqr_core(truth_model(&plant));
    let mut board = SimBoard::new(plant);
    let summary = run_in_process(&mut board, &mut core, &hold_in(Mode::Lqr, 30.0));
    assert!(!summary.fallen);
    assert!(summary.sim_seconds >= 29.9, "ran {} s", summary.sim_seconds);
    assert!(
        summary.tilt_deg.max_abs() < 1.0,
        "max tilt {}",
        summary.tilt_deg.max_abs()
    );
}

#[test]
fn state_feedback_balances_30_s_through_the_emulated_microcontroller() {
    let plant = plant_at(TILT, 12);
    let mut core = lqr_core(truth_model(&plant));
    let (summary, emulator, plant) = run_over_pty(plant, &mut core, &hold_in(Mode::Lqr, 30.0));
    assert!(!plant.fallen() && !summary.fallen);
    assert!(summary.sim_seconds >= 29.9, "ran {} s", summary.sim_seconds);
    assert!(
        emulator.settled_max_tilt_deg < 1.0,
        "max tilt {}",
        emulator.settled_max_tilt_deg
    );
    assert_eq!(emulator.link.bad_frames(), 0);
}

#[test]
fn balance_holds_120_s_in_process() {
    let plant = plant_at(TILT, 13);
    let mut core = tests::core();
    let mut board = SimBoard::new(plant);
    let summary = run_in_process(&mut board, &mut core, &hold_in(Mode::Balance, 120.0));
    assert!(!summary.fallen);
    assert!(summary.sim_seconds >= 119.9);
    assert_eq!(summary.final_mode, Mode::Balance);
    assert!(
        summary.tilt_deg.max_abs() < 1.0,
        "max tilt {}",
        summary.tilt_deg.max_abs()
    );
}

#[test]
fn balance_holds_120_s_through_the_emulated_microcontroller() {
    let plant = plant_at(TILT, 14);
    let mut core = tests::core();
    let (summary, emulator, plant) = run_over_pty(plant, &mut core, &hold_in(Mode::Balance, 120.0));
    assert!(!plant.fallen());
    assert!(summary.sim_seconds >= 119.9);
    assert!(
        emulator.settled_max_tilt_deg < 1.0,
        "max tilt {}",
        emulator.settled_max_tilt_deg
    );
}

#[test]
fn lqr_holds_120_s_with_bounded_drift_in_process() {
    let plant = plant_at(TILT, 15);
    let mut core = lqr_core(truth_model(&plant));
    let mut board = SimBoard::new(plant);
    let summary = run_in_process(&mut board, &mut core, &hold_in(Mode::Lqr, 120.0));
    assert!(!summary.fallen);
    assert_eq!(summary.final_mode, Mode::Lqr);
    assert!(
        summary.tilt_deg.max_abs() < 1.0,
        "max tilt {}",
        summary.tilt_deg.max_abs()
    );
    let plant = board.plant().unwrap();
    for plane in Plane::BOTH {
        let drift = summary.max_abs_position[plane.index()];
        assert!(drift < 0.10, "{} drift {drift} m", plane.name());
        assert!(
            plant.position(plane).abs() < 0.10,
            "{} ended at {} m",
            plane.name(),
            plant.position(plane)
        );
    }
}

#[test]
fn lqr_holds_120_s_through_the_emulated_microcontroller() {
    let plant = plant_at(TILT, 16);
    let mut core = lqr_core(truth_model(&plant));
    let (summary, emulator, plant) = run_over_pty(plant, &mut core, &hold_in(Mode::Lqr, 120.0));
    assert!(!plant.fallen());
    assert!(
        emulator.settled_max_tilt_deg < 1.0,
        "max tilt {}",
        emulator.settled_max_tilt_deg
    );
    for plane in Plane::BOTH {
        assert!(summary.max_abs_position[plane.index()] < 0.10);
    }
}
