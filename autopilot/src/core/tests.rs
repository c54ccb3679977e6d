//! The core against hand-made sensor frames: arming, the commander's replies, the mode guards,
//! the parameters and TRACK's reference (the failsafes: `failsafe_tests.rs`). Each test reads
//! GIVEN / WHEN / THEN.

use hal::{Plant, PlantParams, SensorFrame, SensorStatus};

use super::{Core, TickOutput};
use crate::design::ModelSource;
use crate::mode::{Command, Event, FailsafeAction, FailsafeKind, Mode, Outcome};
use crate::model::PlanarModel;
use crate::mpc::reference::Reference;
use crate::mpc::waypoints::WaypointPath;
use crate::params::{P, Params};
use crate::runtime::install_model;

/// Frame period at the default `LOOP_HZ`, us.
const TICK_US: u64 = 5000;

/// What a test drives: a core, the frame it sends next (time advancing one tick per frame).
pub(super) struct Rig {
    pub(super) core: Core,
    pub(super) frame: SensorFrame,
}

impl Rig {
    /// A disarmed core with default parameters, upright and still.
    pub(super) fn new() -> Self {
        Self::with(Params::default())
    }

    /// A disarmed core with these parameters.
    pub(super) fn with(params: Params) -> Self {
        Self {
            core: Core::new(params),
            frame: SensorFrame {
                time_us: 0,
                tilt: [0.0; 2],
                tilt_rate: [0.0; 2],
                yaw_rate: 0.0,
                trackball: [0; 2],
                status: SensorStatus(SensorStatus::IMU_OK | SensorStatus::TRACKBALL_OK),
            },
        }
    }

    /// The simulated plant's linearization installed in both planes (LQR and MPC).
    pub(super) fn with_model(mut self) -> Self {
        let truth = Plant::new(PlantParams::default(), 1).linearize();
        let m = PlanarModel::from_ab(&truth.a, &truth.b);
        install_model(&mut self.core, [m, m], ModelSource::Truth).expect("the truth designs");
        self
    }

    /// One tick with these commands; the outcome of each.
    pub(super) fn tick(&mut self, commands: &[Command]) -> (TickOutput, Vec<Outcome>) {
        self.frame.time_us += TICK_US;
        let mut outcomes = vec![Outcome::NotNow("no outcome written"); commands.len()];
        let out = self.core.tick_with(&self.frame, commands, &mut outcomes);
        (out, outcomes)
    }

    /// The outcome of one command sent alone.
    pub(super) fn send(&mut self, command: Command) -> Outcome {
        self.tick(&[command]).1[0]
    }

    /// Ticks without commands.
    pub(super) fn idle(&mut self, ticks: usize) -> Vec<TickOutput> {
        (0..ticks).map(|_| self.tick(&[]).0).collect()
    }

    /// Armed, in BALANCE.
    pub(super) fn armed(mut self) -> Self {
        assert_eq!(self.send(Command::Arm), Outcome::Accepted);
        self
    }

    /// Armed, in `mode`.
    pub(super) fn armed_in(self, mode: Mode) -> Self {
        let mut rig = self.armed();
        if mode != Mode::Balance {
            assert_eq!(rig.send(Command::SetMode(mode)), Outcome::Accepted);
        }
        rig
    }
}

pub(super) fn params(settings: &[(P, f64)]) -> Params {
    let mut params = Params::default();
    for &(p, value) in settings {
        params.set(p, value).expect("in range");
    }
    params
}

pub(super) fn failsafes(outputs: &[TickOutput]) -> Vec<(FailsafeKind, FailsafeAction)> {
    outputs
        .iter()
        .flat_map(|o| o.events.iter())
        .filter_map(|e| match e {
            Event::Failsafe(kind, action) => Some((*kind, *action)),
            _ => None,
        })
        .collect()
}

pub(super) fn has(out: &TickOutput, event: Event) -> bool {
    out.events.iter().any(|e| *e == event)
}

// Arming.

#[test]
fn arming_is_refused_while_tilted_past_arm_tilt() {
    // GIVEN a body tilted 6 deg, past ARM_TILT_DEG = 5
    let mut rig = Rig::new();
    rig.frame.tilt = [0.0, 6f64.to_radians()];
    // WHEN arming
    let outcome = rig.send(Command::Arm);
    // THEN not now, saying why, and still disarmed
    assert_eq!(
        outcome,
        Outcome::NotNow("the body is not near upright (see ARM_TILT_DEG)")
    );
    assert!(!rig.core.armed());
    assert_eq!(rig.core.mode(), Mode::Idle);
}

#[test]
fn arming_is_refused_without_a_valid_imu_sample() {
    // GIVEN a frame whose IMU flag is missing
    let mut rig = Rig::new();
    rig.frame.status = SensorStatus(SensorStatus::TRACKBALL_OK);
    // WHEN arming
    // THEN not now
    assert_eq!(
        rig.send(Command::Arm),
        Outcome::NotNow("the IMU reports no valid sample")
    );
    assert!(!rig.core.armed());
}

#[test]
fn arming_enters_balance_and_reports_the_mode_change() {
    // GIVEN an upright, disarmed core
    let mut rig = Rig::new();
    // WHEN arming
    let (out, outcomes) = rig.tick(&[Command::Arm]);
    // THEN armed in BALANCE, the change reported, the motors enabled
    assert_eq!(outcomes, [Outcome::Accepted]);
    assert!(rig.core.armed());
    assert_eq!(rig.core.mode(), Mode::Balance);
    assert!(has(
        &out,
        Event::ModeChanged {
            from: Mode::Idle,
            to: Mode::Balance
        }
    ));
    assert!(out.motor.enable);
}

#[test]
fn the_motors_are_disabled_while_disarmed() {
    // GIVEN a disarmed core
    let mut rig = Rig::new();
    // WHEN it ticks
    let out = rig.idle(3);
    // THEN the motor command is off and zero
    for o in out {
        assert!(!o.motor.enable);
        assert_eq!(o.motor.step_rate, [0.0; 3]);
    }
}

// The commander.

#[test]
fn each_command_of_a_tick_gets_its_own_outcome_in_order() {
    // GIVEN a disarmed core without a model
    let mut rig = Rig::new();
    // WHEN four commands arrive in one tick
    let commands = [
        Command::Arm,
        Command::SetMode(Mode::Lqr),
        Command::SetMode(Mode::Identify),
        Command::Disarm,
    ];
    let (out, outcomes) = rig.tick(&commands);
    // THEN each has its outcome, in order, and one accepted or refused event
    assert_eq!(
        outcomes,
        [
            Outcome::Accepted,
            Outcome::NotNow("LQR needs an accepted model"),
            Outcome::Accepted,
            Outcome::Accepted,
        ]
    );
    let replies: Vec<Command> = out
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Accepted(c) | Event::Refused(c, _) => Some(*c),
            _ => None,
        })
        .collect();
    assert_eq!(replies, commands);
    assert_eq!(out.events.dropped(), 0);
    assert!(!rig.core.armed());
}

#[test]
fn identify_starts_only_from_balance() {
    // GIVEN a core holding in LQR
    let mut rig = Rig::new().with_model().armed_in(Mode::Lqr);
    // WHEN asked for IDENTIFY
    // THEN not now
    assert_eq!(
        rig.send(Command::SetMode(Mode::Identify)),
        Outcome::NotNow("IDENTIFY starts from BALANCE")
    );
    assert_eq!(rig.core.mode(), Mode::Lqr);
}

#[test]
fn identify_from_balance_starts_the_excitation() {
    // GIVEN a core in BALANCE
    let mut rig = Rig::new().armed();
    // WHEN asked for IDENTIFY
    // THEN it starts, with the excitation of this tick
    assert_eq!(
        rig.send(Command::SetMode(Mode::Identify)),
        Outcome::Accepted
    );
    assert_eq!(rig.core.mode(), Mode::Identify);
    assert_eq!(
        rig.core.excitation().map(|e| e.start_us),
        Some(rig.frame.time_us)
    );
}

#[test]
fn lqr_and_track_need_a_model() {
    // GIVEN a core in BALANCE without a model
    let mut rig = Rig::new().armed();
    // WHEN asked for LQR or TRACK
    // THEN not now
    assert_eq!(
        rig.send(Command::SetMode(Mode::Lqr)),
        Outcome::NotNow("LQR needs an accepted model")
    );
    assert_eq!(
        rig.send(Command::SetMode(Mode::Track)),
        Outcome::NotNow("TRACK needs an accepted model")
    );
    assert_eq!(rig.core.mode(), Mode::Balance);
}

#[test]
fn fallen_cannot_be_commanded() {
    // GIVEN an armed core
    let mut rig = Rig::new().armed();
    // WHEN asked for FALLEN
    // THEN denied
    assert_eq!(
        rig.send(Command::SetMode(Mode::Fallen)),
        Outcome::Denied("FALLEN is entered by the failsafe only")
    );
}

#[test]
fn no_mode_but_idle_is_entered_while_disarmed() {
    // GIVEN a disarmed core with a model
    let mut rig = Rig::new().with_model();
    // WHEN asked for any mode but IDLE
    // THEN not now: arm first
    for mode in [
        Mode::Balance,
        Mode::Identify,
        Mode::Lqr,
        Mode::Track,
        Mode::Fallen,
    ] {
        assert_eq!(
            rig.send(Command::SetMode(mode)),
            Outcome::NotNow("arm first"),
            "{mode:?}"
        );
    }
    assert_eq!(rig.send(Command::SetMode(Mode::Idle)), Outcome::Accepted);
}

#[test]
fn idle_disarms() {
    // GIVEN an armed core
    let mut rig = Rig::new().armed();
    // WHEN asked for IDLE
    let (out, outcomes) = rig.tick(&[Command::SetMode(Mode::Idle)]);
    // THEN accepted and disarmed, the motors off
    assert_eq!(outcomes, [Outcome::Accepted]);
    assert!(!rig.core.armed());
    assert_eq!(rig.core.mode(), Mode::Idle);
    assert!(!out.motor.enable);
}

#[test]
fn a_reference_outside_track_is_not_now() {
    // GIVEN a core holding in LQR
    let mut rig = Rig::new().with_model().armed_in(Mode::Lqr);
    // WHEN a reference arrives
    // THEN not now
    let outcome = rig.send(Command::SetReference(Reference::Hold { at: [0.1, 0.0] }));
    assert!(matches!(outcome, Outcome::NotNow(_)), "{outcome:?}");
}

#[test]
fn a_reference_too_fast_for_the_bounds_is_slowed_or_refused_and_says_so() {
    // GIVEN a core in TRACK (MPC_SPEED_MAX 0.15, MPC_REF_SPEED 0.9, MPC_REF_ACC 0.1)
    let mut rig = Rig::new().with_model().armed_in(Mode::Track);
    let circle = |radius, period| Reference::Circle {
        from: [0.0; 2],
        radius,
        period,
        start: 10.0,
    };
    let slowed = |out: &TickOutput| {
        out.events.iter().find_map(|e| match e {
            Event::ReferenceSlowed(s) => Some(*s),
            _ => None,
        })
    };
    // WHEN a circle asks 0.314 m/s of an axis
    let (out, outcomes) = rig.tick(&[Command::SetReference(circle(0.5, 10.0))]);
    // THEN it is followed 0.314 / 0.135 times slower, with the event
    assert_eq!(outcomes, [Outcome::Accepted]);
    let s = slowed(&out).expect("the event");
    let factor = std::f64::consts::PI * 0.1 / 0.135;
    assert!((s.factor - factor).abs() < 1e-9, "{s:?}");
    assert_eq!(
        rig.core.reference(),
        circle(0.5, 10.0).slowed(factor).unwrap()
    );
    assert_eq!(s.text(), "path slowed 2.33x: asks 0.314 m/s, allows 0.135");
    // WHEN one would have to be slowed more than 50 times
    let outcome = rig.send(Command::SetReference(circle(50.0, 0.5)));
    // THEN it is refused with the reason, and the slowed circle goes on
    assert_eq!(
        outcome,
        Outcome::Denied("the reference would have to be slowed over 50 times for the MPC's bounds")
    );
    assert_eq!(
        rig.core.reference(),
        circle(0.5, 10.0).slowed(factor).unwrap()
    );
    // WHEN references are followed as given (the paper's) and one is too fast
    assert_eq!(
        rig.send(Command::SetParam(P::MPC_REF_SPEED, 0.0)),
        Outcome::Accepted
    );
    assert_eq!(
        rig.send(Command::SetParam(P::MPC_REF_ACC, 0.0)),
        Outcome::Accepted
    );
    let (out, _) = rig.tick(&[Command::SetReference(circle(50.0, 0.5))]);
    // THEN it is kept as given and the event says the bound holds it back, in one STATUSTEXT
    assert_eq!(rig.core.reference(), circle(50.0, 0.5));
    let s = slowed(&out).expect("the event");
    assert_eq!(s.factor, 1.0);
    assert_eq!(s.text(), "path asks 628.3 m/s: MPC holds it to 0.150");
    for (asked, factor) in [(1.5e8, 1.0), (1.5e8, 49.99), (99.99, 12.5)] {
        for allowed in [0.01, 9.9999, 10.0] {
            let t = crate::mode::Slowed {
                asked_mps: asked,
                asked_mps2: asked,
                allowed_mps: allowed,
                allowed_mps2: allowed,
                factor,
            }
            .text();
            assert!(t.len() <= 50, "{t}: {} characters", t.len());
        }
    }
}

// Parameters.

#[test]
fn a_parameter_out_of_range_is_denied() {
    // GIVEN a core
    let mut rig = Rig::new();
    // WHEN ARM_TILT_DEG is set past its range
    // THEN denied, the value kept
    assert_eq!(
        rig.send(Command::SetParam(P::ARM_TILT_DEG, 100.0)),
        Outcome::Denied("value out of the parameter's range")
    );
    assert_eq!(rig.core.params().get(P::ARM_TILT_DEG), 5.0);
}

#[test]
fn a_parameter_that_breaks_a_rule_with_another_is_denied_by_the_rule() {
    // GIVEN a core at LOOP_HZ = 100 (a mission's set_param or a PARAM_SET)
    let mut rig = Rig::new();
    assert_eq!(
        rig.send(Command::SetParam(P::MPC_LPF_HZ, 20.0)),
        Outcome::Accepted
    );
    assert_eq!(
        rig.send(Command::SetParam(P::LOOP_HZ, 100.0)),
        Outcome::Accepted
    );
    // WHEN the MPC filter is set to the Nyquist rate, each value in its range
    // THEN denied with the rule naming both, the old value kept
    assert_eq!(
        rig.send(Command::SetParam(P::MPC_LPF_HZ, 50.0)),
        Outcome::Denied("MPC_LPF_HZ must be at most LOOP_HZ / 4")
    );
    assert_eq!(rig.core.params().get(P::MPC_LPF_HZ), 20.0);
}

#[test]
fn the_wheel_geometry_is_not_changed_while_armed() {
    // GIVEN an armed core
    let mut rig = Rig::new().armed();
    // WHEN WHEEL_LAT_DEG is set
    // THEN not now, the value kept
    assert_eq!(
        rig.send(Command::SetParam(P::WHEEL_LAT_DEG, 40.0)),
        Outcome::NotNow("the wheel geometry can only change while disarmed")
    );
    assert_eq!(rig.core.params().get(P::WHEEL_LAT_DEG), 45.0);
}

#[test]
fn a_design_parameter_change_asks_for_a_redesign() {
    // GIVEN a core
    let mut rig = Rig::new();
    // WHEN an LQR weight changes
    let (out, outcomes) = rig.tick(&[Command::SetParam(P::LQR_R, 1e-3)]);
    // THEN accepted, and a redesign is asked for
    assert_eq!(outcomes, [Outcome::Accepted]);
    assert!(has(&out, Event::RedesignNeeded));
}

#[test]
fn a_parameter_that_shapes_no_design_asks_for_no_redesign() {
    // GIVEN a core
    let mut rig = Rig::new();
    // WHEN the arming tilt changes
    let (out, _) = rig.tick(&[Command::SetParam(P::ARM_TILT_DEG, 3.0)]);
    // THEN no redesign
    assert!(!has(&out, Event::RedesignNeeded));
}

// TRACK.

#[test]
fn a_path_from_lqr_enters_track_and_its_reference_moves_along_it() {
    // GIVEN a core holding in LQR with a model, at the origin
    let mut rig = Rig::new().with_model().armed_in(Mode::Lqr);
    // WHEN a path of two 10 cm legs at 0.1 m/s arrives
    let path =
        WaypointPath::new([0.0; 2], &[[0.1, 0.0], [0.1, 0.1]], 0.1, 0.0, 0.0).expect("a path");
    let (out, outcomes) = rig.tick(&[Command::FlyPath(path)]);
    // THEN TRACK, starting where the ball is
    assert_eq!(outcomes, [Outcome::Accepted]);
    assert_eq!(rig.core.mode(), Mode::Track);
    assert!(has(
        &out,
        Event::ModeChanged {
            from: Mode::Lqr,
            to: Mode::Track
        }
    ));
    assert_eq!(out.telemetry.waypoints_reached, 0);
    // AND after the 1 s lead (TRACK_LEAD) the reference moves toward the first waypoint (each
    // leg 1.4 s: 0.4 s speeding up and slowing down at 0.25 m/s^2), then reaches both
    let lead = rig.idle(200);
    let still = lead.last().expect("ticks").telemetry.reference;
    assert!(still[0].abs() < 1e-9 && still[1].abs() < 1e-9, "{still:?}");
    let half = rig.idle(140);
    let reference = half.last().expect("ticks").telemetry.reference;
    assert!(
        (reference[0] - 0.05).abs() < 0.002 && reference[1].abs() < 1e-9,
        "{reference:?}"
    );
    assert!(
        half.windows(2)
            .all(|w| { w[1].telemetry.reference[0] >= w[0].telemetry.reference[0] })
    );
    assert_eq!(half.last().expect("ticks").telemetry.waypoints_reached, 0);
    let first = rig.idle(141);
    assert_eq!(first.last().expect("ticks").telemetry.waypoints_reached, 1);
    let second = rig.idle(300);
    let end = second.last().expect("ticks").telemetry;
    assert_eq!(end.waypoints_reached, 2);
    assert!((end.reference[0] - 0.1).abs() < 1e-9 && (end.reference[1] - 0.1).abs() < 1e-9);
    assert_eq!(rig.core.mode(), Mode::Track);
}

#[test]
fn a_path_without_a_model_is_not_now() {
    // GIVEN a core in BALANCE without a model
    let mut rig = Rig::new().armed();
    // WHEN a path arrives
    let path = WaypointPath::new([0.0; 2], &[[0.1, 0.0]], 0.1, 0.0, 0.0).expect("a path");
    // THEN not now, still in BALANCE
    assert_eq!(
        rig.send(Command::FlyPath(path)),
        Outcome::NotNow("TRACK needs an accepted model")
    );
    assert_eq!(rig.core.mode(), Mode::Balance);
}
