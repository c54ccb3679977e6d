//! The core against a faulty board: a clock that goes back or jumps, trackball counts that
//! jump. Each test reads GIVEN / WHEN / THEN.

use hal::{Plant, PlantParams, SensorFrame, SensorStatus};

use super::{Core, TickOutput};
use crate::design::ModelSource;
use crate::mode::{Command, Event, FailsafeAction, FailsafeKind, Mode, Outcome};
use crate::model::PlanarModel;
use crate::params::{P, Params};
use crate::runtime::install_model;

const TICK_US: u64 = 5000;

struct Board {
    core: Core,
    frame: SensorFrame,
}

impl Board {
    fn new(params: Params) -> Self {
        Self {
            core: Core::new(params),
            frame: SensorFrame {
                time_us: 7_000_000,
                status: SensorStatus(SensorStatus::IMU_OK | SensorStatus::TRACKBALL_OK),
                ..SensorFrame::default()
            },
        }
    }

    fn with_model(mut self) -> Self {
        let truth = Plant::new(PlantParams::default(), 1).linearize();
        let m = PlanarModel::from_ab(&truth.a, &truth.b);
        install_model(&mut self.core, [m, m], ModelSource::Truth).expect("the truth designs");
        self
    }

    fn tick(&mut self, commands: &[Command]) -> TickOutput {
        self.frame.time_us = self.frame.time_us.wrapping_add(TICK_US);
        self.core.tick(&self.frame, commands)
    }

    fn ticks(&mut self, n: usize) -> Vec<TickOutput> {
        (0..n).map(|_| self.tick(&[])).collect()
    }

    fn armed_in(mut self, mode: Mode) -> Self {
        let mut outcomes = [Outcome::Accepted; 1];
        self.frame.time_us += TICK_US;
        self.core
            .tick_with(&self.frame, &[Command::Arm], &mut outcomes);
        assert_eq!(outcomes[0], Outcome::Accepted);
        if mode != Mode::Balance {
            self.frame.time_us += TICK_US;
            self.core
                .tick_with(&self.frame, &[Command::SetMode(mode)], &mut outcomes);
            assert_eq!(outcomes[0], Outcome::Accepted);
        }
        self
    }
}

fn failsafes(outputs: &[TickOutput]) -> Vec<(FailsafeKind, FailsafeAction)> {
    outputs
        .iter()
        .flat_map(|o| o.events.iter())
        .filter_map(|e| match e {
            Event::Failsafe(kind, action) => Some((*kind, *action)),
            _ => None,
        })
        .collect()
}

fn with(settings: &[(P, f64)]) -> Params {
    let mut params = Params::default();
    for &(p, v) in settings {
        params.set(p, v).unwrap();
    }
    params
}

#[test]
fn a_board_that_reboots_in_track_holds_in_lqr_and_vehicle_time_goes_on() {
    // GIVEN a core tracking
    let mut board = Board::new(Params::default())
        .with_model()
        .armed_in(Mode::Track);
    let before = board.ticks(10);
    let t_before = before.last().unwrap().telemetry.time_us;
    // WHEN the board's clock restarts from zero (it rebooted)
    board.frame.time_us = 0;
    let out = board.ticks(5);
    // THEN the clock failsafe with FS_CLK_ACT = 1: hold in LQR; vehicle time never goes back
    // and advances by one period; the motor commands still answer the board's own time
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::ClockBack, FailsafeAction::Hold)]
    );
    assert_eq!(board.core.mode(), Mode::Lqr);
    assert!(board.core.armed());
    for (k, o) in out.iter().enumerate() {
        assert_eq!(o.telemetry.time_us, t_before + (k as u64 + 1) * TICK_US);
        assert_eq!(o.motor.time_us, (k as u64 + 1) * TICK_US);
        assert!(o.motor.enable && o.motor.step_rate.iter().all(|r| r.is_finite()));
    }
    assert_eq!(board.core.board_faults().clock_back, 1);
}

#[test]
fn a_clock_that_jumps_an_hour_advances_vehicle_time_by_one_period() {
    // GIVEN a core balancing, FS_CLK_ACT = 0 (report only)
    let mut board = Board::new(with(&[(P::FS_CLK_ACT, 0.0)])).armed_in(Mode::Balance);
    let t0 = board.ticks(1)[0].telemetry.time_us;
    // WHEN the board's clock jumps an hour ahead
    board.frame.time_us += 3_600_000_000;
    let out = board.ticks(3);
    // THEN reported, BALANCE goes on, and vehicle time went on one period a frame
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::ClockJump, FailsafeAction::Report)]
    );
    assert_eq!(board.core.mode(), Mode::Balance);
    let times: Vec<u64> = out.iter().map(|o| o.telemetry.time_us).collect();
    assert_eq!(times, [t0 + TICK_US, t0 + 2 * TICK_US, t0 + 3 * TICK_US]);
    assert!(out.iter().all(|o| o.telemetry.dt == 0.005));
}

#[test]
fn fs_clk_act_2_disarms_and_a_disarmed_core_only_reports() {
    // GIVEN an armed core with FS_CLK_ACT = 2
    let mut board = Board::new(with(&[(P::FS_CLK_ACT, 2.0)])).armed_in(Mode::Balance);
    // WHEN the clock goes back
    board.frame.time_us -= 1_000_000;
    let out = board.ticks(1);
    // THEN disarmed
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::ClockBack, FailsafeAction::Disarm)]
    );
    assert!(!board.core.armed() && !out[0].motor.enable);
    // AND WHEN, disarmed, it goes back again a while later
    board.ticks(300);
    board.frame.time_us -= 1_000_000;
    // THEN only reported
    assert_eq!(
        failsafes(&board.ticks(1)),
        [(FailsafeKind::ClockBack, FailsafeAction::Report)]
    );
}

#[test]
fn a_clock_that_keeps_failing_is_counted_every_frame_and_reported_once() {
    // GIVEN a disarmed core
    let mut board = Board::new(Params::default());
    board.ticks(2);
    // WHEN 100 frames in a row carry a clock that goes back
    let mut out = Vec::new();
    for _ in 0..100 {
        board.frame.time_us -= 2 * TICK_US;
        out.push(board.core.tick(&board.frame, &[]));
    }
    // THEN one event, 100 counted, no panic
    assert_eq!(failsafes(&out).len(), 1);
    assert_eq!(board.core.board_faults().clock_back, 100);
}

#[test]
fn a_clock_at_its_end_or_at_zero_is_no_panic() {
    // GIVEN a core whose first frame is at the end of the board's clock
    let mut board = Board::new(Params::default());
    board.frame.time_us = u64::MAX - TICK_US;
    board.ticks(3);
    // THEN (it wrapped to the start) a clock back, counted, no panic
    assert_eq!(board.core.board_faults().clock_back, 1);
}

#[test]
fn a_frame_said_twice_is_no_fault() {
    // GIVEN a core balancing
    let mut board = Board::new(Params::default()).armed_in(Mode::Balance);
    board.ticks(3);
    // WHEN the same frame comes again (the lockstep emulator after a stall)
    let again = board.core.tick(&board.frame, &[]);
    // THEN no event, vehicle time unchanged
    assert!(failsafes(&[again]).is_empty());
    assert_eq!(again.telemetry.time_us, board.core.clock.now_us());
}

#[test]
fn a_trackball_that_jumps_is_flagged_and_not_a_position_step() {
    // GIVEN a core balancing, still
    let mut board = Board::new(Params::default()).armed_in(Mode::Balance);
    board.ticks(5);
    let pos = board.core.states()[1][0];
    // WHEN the y counts jump by 100000 (2.5 m of surface in one frame: 500 m/s)
    board.frame.trackball[1] = board.frame.trackball[1].wrapping_add(100_000);
    let out = board.ticks(2);
    // THEN flagged once, counted, and the position did not move
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::TrackballJump, FailsafeAction::Report)]
    );
    assert_eq!(board.core.board_faults().trackball_jump, 1);
    assert!((board.core.states()[1][0] - pos).abs() < 1e-9);
    assert!(board.core.states()[1][2].abs() < 1e-9, "no speed either");
    assert_eq!(board.core.mode(), Mode::Balance);
    // AND a counter that wraps around i32 is motion, not a jump
    board.frame.trackball[0] = i32::MAX;
    board.ticks(1);
    let before = board.core.board_faults().trackball_jump;
    board.frame.trackball[0] = i32::MIN;
    board.ticks(1);
    assert_eq!(
        board.core.board_faults().trackball_jump,
        before,
        "a wrap of one count"
    );
}
