//! TRACK: the dual-mode MPC on the LQR loop, against the simulated plant, with the model the
//! pipeline identified (the track mission identifies first) or the plant's own linearization.

use autopilot::mission::shortcuts::Shortcut;
use autopilot::mpc::metrics::TrackingReport;
use autopilot::mpc::reference::Reference;
use autopilot::runtime::{RunConfig, Scheduled, run};
use autopilot::sitl::{MissionChoice, SitlOptions, TrackSpec, run_sitl};
use autopilot::{Command, Mode, P};
use hal::{Board, MotorCommand, Plane, SensorFrame, SimBoard};

/// `ballbot sitl --track SPEC --seed SEED`: the track mission.
fn track(spec: &str, seed: u64) -> (TrackingReport, autopilot::report::Report) {
    let options = SitlOptions {
        mission: MissionChoice::Shortcut(Shortcut::Track(spec.to_string())),
        seed,
        ..SitlOptions::default()
    };
    let report = run_sitl(&options).unwrap();
    assert!(!report.fallen, "fell");
    assert_eq!(report.final_mode, "TRACK");
    assert!(
        report.identification.iter().all(|i| i.accepted()),
        "{:?}",
        report.identification
    );
    let tracking = report.tracking[0].clone();
    (tracking, report)
}

#[test]
fn a_20_cm_smooth_step_settles_within_1_cm_in_5_s() {
    let (t, report) = track("smooth-step:y:0.2", 1);
    let settle = t.settle_s.expect("settled");
    assert!(settle <= 5.0, "settled after {settle} s");
    assert!(
        t.overshoot_percent.unwrap() <= 10.0,
        "overshoot {:?}",
        t.overshoot_percent
    );
    assert!(t.max_abs_tilt_deg <= 3.0, "tilt {}", t.max_abs_tilt_deg);
    assert!(
        t.max_speed_mps <= 0.15 + 0.03,
        "speed {} (noise included)",
        t.max_speed_mps
    );
    let mpc = report.mpc.unwrap();
    assert_eq!(mpc.failures, 0);
}

#[test]
fn holding_position_for_60_s_drifts_under_1_cm_rms() {
    let (t, _) = track("hold", 2);
    assert!(t.rms_error_m < 0.01, "rms {}", t.rms_error_m);
}

#[test]
fn an_irregular_waypoint_path_is_followed_and_held_at_its_end() {
    // A zigzag with a diagonal leg and a leg back: both planes move at once on the diagonals.
    let (t, _) = track("waypoints:0.1:1:0.5,0:0.8,0.4:0.2,0.6", 4);
    assert_eq!(t.kind, "waypoints");
    assert!((t.distance_m - (0.5 + 0.5 + 0.6f64.hypot(0.2))).abs() < 1e-9);
    assert!(t.rms_error_m < 0.03, "rms cross-track {}", t.rms_error_m);
    assert!(t.max_speed_mps < 0.15 + 0.03, "speed {}", t.max_speed_mps);
    // Held at the last waypoint: the run ends 20 s after the path's end.
    let off = t.final_error_m.expect("samples");
    assert!(off < 0.01, "{off} m from the last waypoint");
}

#[test]
fn a_1_m_square_at_10_cm_s_keeps_the_cross_track_error_under_3_cm_rms() {
    let (t, _) = track("square:1.0:0.1", 3);
    assert!(t.rms_error_m < 0.03, "rms cross-track {}", t.rms_error_m);
}

fn truth_track(
    reference: Reference,
    seconds: f64,
    fail: bool,
) -> (autopilot::runtime::RunSummary, Vec<MotorCommand>) {
    let (summary, commands, _) = truth_track_observed(reference, seconds, fail);
    (summary, commands)
}

/// As `truth_track`, with every tick's telemetry.
fn truth_track_observed(
    reference: Reference,
    seconds: f64,
    fail: bool,
) -> (
    autopilot::runtime::RunSummary,
    Vec<MotorCommand>,
    Vec<autopilot::Telemetry>,
) {
    struct Recording {
        inner: SimBoard,
        commands: Vec<MotorCommand>,
    }
    impl Board for Recording {
        fn read_frame(&mut self) -> Result<SensorFrame, hal::BoardError> {
            self.inner.read_frame()
        }
        fn write_command(&mut self, c: &MotorCommand) -> Result<(), hal::BoardError> {
            self.commands.push(*c);
            self.inner.write_command(c)
        }
        fn plant(&self) -> Option<&hal::Plant> {
            self.inner.plant()
        }
    }
    let plant = tests::plant_at([0.0, 0.0], 5);
    let mut core = tests::lqr_core(tests::truth_model(&plant));
    core.force_mpc_failure(fail);
    let mut board = Recording {
        inner: SimBoard::new(plant),
        commands: Vec::new(),
    };
    let config = RunConfig {
        schedule: vec![
            // References followed as given: these runs are about the MPC itself, its bounds
            // included (slowed to the bound, a fast step would not make them bind).
            Scheduled {
                t: 0.1,
                command: Command::SetParam(P::MPC_REF_SPEED, 0.0),
            },
            Scheduled {
                t: 0.2,
                command: Command::Arm,
            },
            Scheduled {
                t: 0.25,
                command: Command::SetMode(Mode::Lqr),
            },
            Scheduled {
                t: 2.0,
                command: Command::SetMode(Mode::Track),
            },
            Scheduled {
                t: 2.0,
                command: Command::SetReference(reference),
            },
        ],
        ..tests::hold_in(Mode::Balance, seconds)
    };
    let mut telemetry = Vec::new();
    let summary = run(&mut board, &mut core, &config, None, |out, _| {
        telemetry.push(out.telemetry)
    })
    .unwrap();
    (summary, board.commands, telemetry)
}

#[test]
fn the_raw_and_the_filtered_mpc_input_are_both_in_the_telemetry() {
    let step = step_from_3_s(Plane::Y, 0.2, 3.0);
    let (_, _, telemetry) = truth_track_observed(step, 12.0, false);
    let tracking: Vec<_> = telemetry.iter().filter(|t| t.mode == Mode::Track).collect();
    assert!(tracking.len() > 1000);
    // Outside TRACK both are zero.
    assert!(
        telemetry
            .iter()
            .filter(|t| t.mode != Mode::Track)
            .all(|t| t.mpc_raw == [0.0; 2] && t.mpc_filtered == [0.0; 2])
    );
    let raw: Vec<f64> = tracking.iter().map(|t| t.mpc_raw[1]).collect();
    let filtered: Vec<f64> = tracking.iter().map(|t| t.mpc_filtered[1]).collect();
    // The raw input is held for 20 ticks and jumps; the filtered one is smooth (1 Hz) and lags.
    let jump = |v: &[f64]| {
        v.windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max)
    };
    let peak = raw.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak > 1.0, "the step needs the MPC: peak {peak}");
    assert!(
        jump(&filtered) < 0.1 * jump(&raw),
        "{} vs {}",
        jump(&filtered),
        jump(&raw)
    );
    assert!(
        filtered
            .iter()
            .zip(&raw)
            .any(|(f, r)| (f - r).abs() > 0.1 * peak)
    );
}

#[test]
fn a_failing_solver_falls_back_to_the_lqr_without_a_bad_command() {
    let step = step_from_3_s(Plane::X, 0.2, 3.0);
    let (summary, commands) = truth_track(step, 20.0, true);
    assert!(!summary.fallen);
    assert!(summary.mpc_counts.solves > 100);
    assert_eq!(summary.mpc_counts.failures, summary.mpc_counts.solves);
    assert!(
        commands
            .iter()
            .all(|c| c.step_rate.iter().all(|r| r.is_finite()))
    );
    // The failed solves hold where they began (where TRACK started): the step is not followed.
    let t = summary.tracking.last().expect("tracked");
    assert!(t.settle_s.is_none());
}

#[test]
fn a_step_that_needs_the_bounds_is_solved_by_the_constrained_qp() {
    // 1 m in 1 s asks for far more than 15 cm/s: the bounds shape the motion.
    let step = step_from_3_s(Plane::Y, 1.0, 1.0);
    let (summary, _) = truth_track(step, 30.0, false);
    assert!(!summary.fallen);
    assert!(
        summary.mpc_counts.constrained > 0,
        "{:?}",
        summary.mpc_counts
    );
    // The active-set method solves every one of them within its budget; clarabel is not needed.
    assert_eq!(summary.mpc_counts.clarabel, 0, "{:?}", summary.mpc_counts);
    assert_eq!(summary.mpc_counts.failures, 0);
    let t = summary.tracking.last().expect("tracked");
    assert!(t.settle_s.is_some(), "reaches the target: {t:?}");
    assert!(t.max_abs_tilt_deg < 5.0, "tilt {}", t.max_abs_tilt_deg);
}

#[test]
fn bad_track_specs_are_refused_with_the_forms_that_work() {
    for (text, needle) in [
        ("smooth-step:z:0.2", "plane"),
        ("smooth-step:y:1:0", "duration"),
        ("smooth-step:y:1:1:1", "is not a track"),
        ("square:1:-0.1", "speed"),
        ("square:1:5", "at most 2 m/s"),
        ("waypoints:0.1:1", "at least one waypoint"),
        ("waypoints:0.1:1:0.5,0:0.5", "waypoint 2 is `0.5`"),
        ("waypoints:0.1:-1:0.5,0", "dwell"),
        ("waypoints:0.1:1:500,0", "within 100 m"),
        ("zigzag", "is not a track"),
    ] {
        let err = text.parse::<TrackSpec>().unwrap_err();
        assert!(err.contains(needle), "{text}: {err}");
    }
    assert_eq!(
        "smooth-step:y:0.2".parse::<TrackSpec>().unwrap(),
        TrackSpec::SmoothStep(Plane::Y, 0.2, 3.0)
    );
    assert_eq!(
        "smooth-step:y:1.0:1".parse::<TrackSpec>().unwrap(),
        TrackSpec::SmoothStep(Plane::Y, 1.0, 1.0)
    );
}

#[test]
fn a_reference_is_refused_outside_track_and_when_it_is_not_a_path() {
    use autopilot::Event;
    let plant = tests::plant_at([0.0; 2], 6);
    let mut core = tests::lqr_core(tests::truth_model(&plant));
    let mut board = SimBoard::new(plant);
    let step = step_from_3_s(Plane::Y, 0.2, 3.0);
    let mut tick = |core: &mut autopilot::Core, commands: &[Command]| {
        let frame = board.read_frame().unwrap();
        let out = core.tick(&frame, commands);
        board.write_command(&out.motor).unwrap();
        out.events
            .iter()
            .find_map(|e| match e {
                Event::Refused(_, why) => Some(why.to_string()),
                _ => None,
            })
            .unwrap_or_default()
    };
    for _ in 0..40 {
        tick(&mut core, &[]);
    }
    assert_eq!(
        tick(&mut core, &[Command::Arm, Command::SetMode(Mode::Lqr)]),
        ""
    );
    let why = tick(&mut core, &[Command::SetReference(step)]);
    assert!(why.contains("switch to TRACK first"), "{why}");
    assert_eq!(tick(&mut core, &[Command::SetMode(Mode::Track)]), "");
    assert_eq!(core.reference(), Reference::Hold { at: [0.0; 2] });
    let bad = [
        (step_from_3_s(Plane::Y, f64::NAN, 3.0), "finite"),
        (step_from_3_s(Plane::Y, 0.2, 0.0), "more than 0 s"),
        (
            Reference::Circle {
                from: [0.0; 2],
                radius: -1.0,
                period: 30.0,
                start: 0.0,
            },
            "above 0",
        ),
        (
            Reference::Hold {
                at: [f64::INFINITY, 0.0],
            },
            "finite",
        ),
    ];
    for (reference, needle) in bad {
        let why = tick(&mut core, &[Command::SetReference(reference)]);
        assert!(why.contains(needle), "{reference:?}: {why}");
        assert_eq!(core.reference(), Reference::Hold { at: [0.0; 2] }, "kept");
    }
    assert_eq!(tick(&mut core, &[Command::SetReference(step)]), "");
    assert_eq!(core.reference(), step);
}

/// The paper's smooth step along `axis` from the TRACK origin, its transition starting at 3 s.
fn step_from_3_s(axis: Plane, distance: f64, duration: f64) -> Reference {
    Reference::SmoothStep {
        axis,
        from: [0.0; 2],
        distance,
        start: 3.0,
        duration,
    }
}
