//! The failsafes against hand-made sensor frames: the tilt limit, termination, gaps in the
//! frames, non-finite frames and the ground station's loss. Each test reads GIVEN / WHEN / THEN.

use super::TickOutput;
use super::tests::{Rig, failsafes, has, params};
use crate::mode::{Command, Event, FailsafeAction, FailsafeKind, Mode, Outcome};
use crate::params::P;

// Failsafes.

#[test]
fn tilting_past_the_limit_latches_fallen_until_disarmed() {
    // GIVEN a core balancing
    let mut rig = Rig::new().armed();
    // WHEN the body tilts past FS_TILT_DEG = 20
    rig.frame.tilt = [25f64.to_radians(), 0.0];
    let out = rig.idle(1);
    // THEN FALLEN, motors off
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::TiltLimit, FailsafeAction::MotorsOff)]
    );
    assert_eq!(rig.core.mode(), Mode::Fallen);
    assert!(!out[0].motor.enable);
    // AND upright again it stays FALLEN and off, refusing other modes
    rig.frame.tilt = [0.0; 2];
    for o in rig.idle(3) {
        assert!(!o.motor.enable);
        assert_eq!(o.motor.step_rate, [0.0; 3]);
    }
    assert_eq!(
        rig.send(Command::SetMode(Mode::Balance)),
        Outcome::NotNow("FALLEN is latched: disarm first")
    );
    assert_eq!(rig.core.mode(), Mode::Fallen);
    // AND a disarm ends it
    assert_eq!(rig.send(Command::Disarm), Outcome::Accepted);
    assert_eq!(rig.core.mode(), Mode::Idle);
}

#[test]
fn idle_ends_a_fallen_latch_as_a_disarm_does() {
    // GIVEN a core that fell
    let mut rig = Rig::new().armed();
    rig.frame.tilt = [25f64.to_radians(), 0.0];
    rig.idle(1);
    rig.frame.tilt = [0.0; 2];
    // WHEN asked for IDLE (a disarm)
    // THEN accepted and disarmed
    assert_eq!(rig.send(Command::SetMode(Mode::Idle)), Outcome::Accepted);
    assert!(!rig.core.armed());
    assert_eq!(rig.core.mode(), Mode::Idle);
}

#[test]
fn terminate_latches_fallen_with_the_motors_off() {
    // GIVEN a core balancing
    let mut rig = Rig::new().armed();
    // WHEN a flight termination arrives
    let (out, outcomes) = rig.tick(&[Command::Terminate]);
    // THEN FALLEN, motors off, still armed until disarmed
    assert_eq!(outcomes, [Outcome::Accepted]);
    assert_eq!(
        failsafes(&[out]),
        [(FailsafeKind::Terminated, FailsafeAction::MotorsOff)]
    );
    assert_eq!(rig.core.mode(), Mode::Fallen);
    assert!(!out.motor.enable);
    assert!(rig.core.armed());
    assert!(rig.idle(2).iter().all(|o| !o.motor.enable));
}

#[test]
fn a_gap_in_the_frames_past_fs_clk_jump_is_a_clock_jump() {
    // GIVEN a core balancing
    let mut rig = Rig::new().armed();
    // WHEN the next frame's clock is 60 ms on (FS_CLK_JUMP = 10 frames: 50 ms). Frames that
    // really stop are the runtime's frame timeout (FS_HAL_TO_MS), which disarms.
    rig.frame.time_us += 60_000;
    let out = rig.idle(1);
    // THEN the clock failsafe with FS_CLK_ACT (hold: BALANCE without a model), still armed
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::ClockJump, FailsafeAction::Hold)]
    );
    assert!(rig.core.armed());
    assert!(out[0].motor.enable);
    assert_eq!(out[0].telemetry.dt, 0.005, "the nominal period");
}

#[test]
fn a_gap_within_the_timeout_does_not_disarm() {
    // GIVEN a core balancing
    let mut rig = Rig::new().armed();
    // WHEN the next frame comes 40 ms late
    rig.frame.time_us += 40_000;
    let out = rig.idle(1);
    // THEN it goes on
    assert!(failsafes(&out).is_empty());
    assert!(rig.core.armed());
}

#[test]
fn a_non_finite_frame_sends_zero_and_refuses_its_commands() {
    // GIVEN a core balancing
    let mut rig = Rig::new().armed();
    // WHEN a frame with a NaN tilt rate comes with two commands
    rig.frame.tilt_rate = [f64::NAN, 0.0];
    let commands = [Command::SetMode(Mode::Identify), Command::GcsHeartbeat];
    let (out, outcomes) = rig.tick(&commands);
    // THEN the motors get zero, both commands are refused (not dropped), the failsafe reported;
    // the heartbeat's refusal is no event (one would come every second from every station)
    let why = "the sensor frame was not finite: try again";
    assert_eq!(out.motor.step_rate, [0.0; 3]);
    assert_eq!(outcomes, [Outcome::NotNow(why); 2]);
    assert!(has(&out, Event::Refused(commands[0], why)));
    assert!(!has(&out, Event::Refused(Command::GcsHeartbeat, why)));
    assert_eq!(
        failsafes(&[out]),
        [(FailsafeKind::NonFiniteInput, FailsafeAction::ZeroCommand)]
    );
    assert_eq!(rig.core.mode(), Mode::Balance);
}

#[test]
fn non_finite_frames_for_fs_nan_ticks_disarm() {
    // GIVEN a core balancing, FS_NAN_TICKS = 3
    let mut rig = Rig::with(params(&[(P::FS_NAN_TICKS, 3.0)])).armed();
    // WHEN three frames in a row are not finite
    rig.frame.yaw_rate = f64::INFINITY;
    let out = rig.idle(3);
    // THEN zero commands, then disarmed on the third
    assert_eq!(
        failsafes(&out),
        [
            (FailsafeKind::NonFiniteInput, FailsafeAction::ZeroCommand),
            (FailsafeKind::NonFiniteInput, FailsafeAction::Disarm),
        ]
    );
    assert!(!rig.core.armed());
}

// The ground-station failsafe.

/// A core with `FS_GCS_TO = 1` s and this action that saw a heartbeat this tick.
fn heard_from_ground_station(action: f64, model: bool) -> Rig {
    let rig = Rig::with(params(&[(P::FS_GCS_TO, 1.0), (P::FS_GCS_ACT, action)]));
    let mut rig = if model { rig.with_model() } else { rig };
    rig = rig.armed();
    assert_eq!(rig.send(Command::GcsHeartbeat), Outcome::Accepted);
    rig
}

/// Ticks for one second after the heartbeat (nothing fires), then one more tick.
fn one_second_and_a_tick(rig: &mut Rig) -> Vec<TickOutput> {
    let quiet = rig.idle(200);
    assert!(failsafes(&quiet).is_empty(), "{:?}", failsafes(&quiet));
    rig.idle(1)
}

#[test]
fn ground_station_loss_with_report_only_reports_once() {
    // GIVEN FS_GCS_ACT = 0 and a heartbeat heard, in BALANCE
    let mut rig = heard_from_ground_station(0.0, false);
    // WHEN none follows for 1 s and a tick
    let out = one_second_and_a_tick(&mut rig);
    // THEN reported, the mode kept, and not again
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::GcsLost, FailsafeAction::Report)]
    );
    assert_eq!(rig.core.mode(), Mode::Balance);
    assert!(failsafes(&rig.idle(400)).is_empty());
}

#[test]
fn ground_station_loss_holds_in_lqr_with_a_model() {
    // GIVEN FS_GCS_ACT = 1, a model, a heartbeat heard, in BALANCE
    let mut rig = heard_from_ground_station(1.0, true);
    // WHEN none follows for 1 s and a tick
    let out = one_second_and_a_tick(&mut rig);
    // THEN it holds in LQR
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::GcsLost, FailsafeAction::Hold)]
    );
    assert_eq!(rig.core.mode(), Mode::Lqr);
    assert!(failsafes(&rig.idle(400)).is_empty());
}

#[test]
fn ground_station_loss_holds_in_balance_without_a_model() {
    // GIVEN FS_GCS_ACT = 1, no model, IDENTIFY running after a heartbeat
    let mut rig = heard_from_ground_station(1.0, false);
    assert_eq!(
        rig.send(Command::SetMode(Mode::Identify)),
        Outcome::Accepted
    );
    // WHEN none follows for 1 s and a tick (the tick above counted)
    let quiet = rig.idle(199);
    assert!(failsafes(&quiet).is_empty());
    let out = rig.idle(1);
    // THEN it holds in BALANCE
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::GcsLost, FailsafeAction::Hold)]
    );
    assert_eq!(rig.core.mode(), Mode::Balance);
}

#[test]
fn ground_station_loss_can_disarm() {
    // GIVEN FS_GCS_ACT = 2 and a heartbeat heard
    let mut rig = heard_from_ground_station(2.0, false);
    // WHEN none follows for 1 s and a tick
    let out = one_second_and_a_tick(&mut rig);
    // THEN disarmed
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::GcsLost, FailsafeAction::Disarm)]
    );
    assert!(!rig.core.armed());
    assert!(!out[0].motor.enable);
}

#[test]
fn no_ground_station_failsafe_without_a_heartbeat_ever_seen() {
    // GIVEN FS_GCS_TO = 1 and no heartbeat ever
    let mut rig = Rig::with(params(&[(P::FS_GCS_TO, 1.0), (P::FS_GCS_ACT, 2.0)])).armed();
    // WHEN two seconds pass
    // THEN nothing fires
    assert!(failsafes(&rig.idle(400)).is_empty());
    assert!(rig.core.armed());
}

#[test]
fn no_ground_station_failsafe_when_it_is_off() {
    // GIVEN FS_GCS_TO = 0 and a heartbeat heard
    let mut rig = Rig::with(params(&[(P::FS_GCS_TO, 0.0), (P::FS_GCS_ACT, 2.0)])).armed();
    rig.send(Command::GcsHeartbeat);
    // WHEN two seconds pass
    // THEN nothing fires
    assert!(failsafes(&rig.idle(400)).is_empty());
    assert!(rig.core.armed());
}

#[test]
fn a_new_heartbeat_rearms_the_ground_station_failsafe() {
    // GIVEN the failsafe fired once (report only)
    let mut rig = heard_from_ground_station(0.0, false);
    one_second_and_a_tick(&mut rig);
    // WHEN a heartbeat comes back and then stops again
    assert_eq!(rig.send(Command::GcsHeartbeat), Outcome::Accepted);
    let out = one_second_and_a_tick(&mut rig);
    // THEN it fires again
    assert_eq!(
        failsafes(&out),
        [(FailsafeKind::GcsLost, FailsafeAction::Report)]
    );
}

#[test]
fn heartbeats_keep_the_ground_station_failsafe_quiet() {
    // GIVEN FS_GCS_TO = 1 and heartbeats every half second
    let mut rig = heard_from_ground_station(2.0, false);
    // WHEN three seconds pass
    for _ in 0..6 {
        assert!(failsafes(&rig.idle(99)).is_empty());
        rig.send(Command::GcsHeartbeat);
    }
    // THEN nothing fired
    assert!(rig.core.armed());
}
