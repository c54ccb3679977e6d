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
    assert!(
        summary.vehicle_seconds >= 29.9,
        "ran {} s",
        summary.vehicle_seconds
    );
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
    assert!(
        summary.vehicle_seconds >= 29.9,
        "ran {} s",
        summary.vehicle_seconds
    );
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
    assert!(summary.vehicle_seconds >= 119.9);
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
    assert!(summary.vehicle_seconds >= 119.9);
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

#[test]
fn the_wheel_latitude_parameter_sets_the_motor_distribution() {
    use autopilot::{Command, Event, P, Params};
    use hal::{Kinematics, PlantParams};
    // A robot whose wheels touch the ball at 30 deg of latitude, not the paper's 45.
    let mut plant_params = PlantParams::default();
    plant_params.wheel.latitude_deg = 30.0;
    plant_params.sim.hold_tilt_deg = TILT;
    let plant = hal::Plant::new(plant_params, 21);
    let mut params = Params::default();
    params.set(P::WHEEL_LAT_DEG, 30.0).unwrap();
    let mut core = autopilot::Core::new(params);
    autopilot::runtime::install_model(
        &mut core,
        [truth_model(&plant); 2],
        autopilot::ModelSource::Truth,
    )
    .unwrap();
    let mut board = SimBoard::new(plant);
    let (at_30, at_45) = (
        Kinematics::new(30f64.to_radians()),
        Kinematics::new(45f64.to_radians()),
    );
    let mut checked = 0;
    let summary = autopilot::runtime::run(
        &mut board,
        &mut core,
        &hold_in(Mode::Lqr, 20.0),
        None,
        |out, _| {
            if !out.telemetry.armed {
                return;
            }
            let planar = at_30.planar(out.motor.step_rate);
            let t = &out.telemetry;
            assert!(
                (planar.x - t.planar[0]).abs() < 1e-9 && (planar.y - t.planar[1]).abs() < 1e-9,
                "{planar:?} vs {:?}",
                t.planar
            );
            assert!((planar.yaw - t.yaw_command).abs() < 1e-9);
            if t.planar[0].abs() > 1.0 {
                // Read with the paper's geometry, the same motors mean another command.
                assert!((at_45.planar(out.motor.step_rate).x - t.planar[0]).abs() > 0.1);
                checked += 1;
            }
        },
    )
    .unwrap();
    assert!(checked > 100, "only {checked} ticks with a planar command");
    assert!(!summary.fallen && summary.tilt_deg.max_abs() < 1.0);
    // The run ended with a disarm. Armed, the geometry cannot change; disarmed, it can.
    assert!(!core.armed());
    let frame = board.read_frame().unwrap();
    let out = core.tick(&frame, &[Command::Arm]);
    assert!(core.armed(), "{:?}", out.events);
    board.write_command(&out.motor).unwrap();
    let frame = board.read_frame().unwrap();
    let out = core.tick(&frame, &[Command::SetParam(P::WHEEL_LAT_DEG, 45.0)]);
    assert!(
        out.events
            .iter()
            .any(|e| matches!(e, Event::Refused(_, why) if why.contains("disarmed"))),
        "{:?}",
        out.events
    );
    assert_eq!(core.params().get(P::WHEEL_LAT_DEG), 30.0);
    board.write_command(&out.motor).unwrap();
    let frame = board.read_frame().unwrap();
    core.tick(&frame, &[Command::Disarm]);
    let frame = board.read_frame().unwrap();
    core.tick(&frame, &[Command::SetParam(P::WHEEL_LAT_DEG, 45.0)]);
    assert_eq!(core.params().get(P::WHEEL_LAT_DEG), 45.0);
}
