//! Failsafes: tilt past the limit, sensor frames that stop, non-finite numbers in a frame.

use std::time::{Duration, Instant};

use autopilot::runtime::{RunConfig, Scheduled, Speed, run};
use autopilot::{Command, FailsafeKind, Mode, Telemetry};
use hal::dialect::MavMessage;
use hal::plant::TrueState;
use hal::{Board, BoardError, MavlinkBoard, MotorCommand, SensorFrame, SimBoard, wire};
use link::{FrameReader, FrameWriter, Transport};
use tests::{hold_in, plant_at, pty_pair};

/// Steps a core against a board by hand, one tick per call.
struct Rig {
    board: SimBoard,
    core: autopilot::Core,
}

impl Rig {
    fn new() -> Self {
        Self {
            board: SimBoard::new(plant_at([0.0, 0.0], 3)),
            core: tests::core(),
        }
    }

    fn tick(&mut self, commands: &[Command]) -> (MotorCommand, Telemetry, Vec<autopilot::Event>) {
        let frame = self.board.read_frame().unwrap();
        let out = self.core.tick(&frame, commands);
        self.board.write_command(&out.motor).unwrap();
        (
            out.motor,
            out.telemetry,
            out.events.iter().copied().collect(),
        )
    }
}

#[test]
fn tilt_past_the_limit_stops_the_motors_and_latches_fallen() {
    let mut rig = Rig::new();
    for k in 0..600 {
        rig.tick(if k == 40 { &[Command::Arm] } else { &[] });
    }
    assert_eq!(rig.core.mode(), Mode::Balance);
    // GIVEN a balancing robot, WHEN it is knocked past FS_TILT_DEG (20 deg)...
    let mut state: TrueState = *rig.board.plant().unwrap().state();
    state.planes[0][1] = 22f64.to_radians();
    state.planes[0][3] = 1.0;
    rig.board.plant_mut().set_state(state);
    let (motor, telemetry, events) = rig.tick(&[]);
    // ...THEN the motors are off from that tick and the mode is FALLEN.
    assert!(events.contains(&autopilot::Event::Failsafe(
        FailsafeKind::TiltLimit,
        autopilot::FailsafeAction::MotorsOff
    )));
    assert_eq!(telemetry.mode, Mode::Fallen);
    assert!(!motor.enable && motor.step_rate == [0.0; 3]);
    for _ in 0..200 {
        let (motor, _, _) = rig.tick(&[Command::SetMode(Mode::Balance)]);
        assert!(
            !motor.enable && motor.step_rate == [0.0; 3],
            "latched: {motor:?}"
        );
    }
    assert_eq!(rig.core.mode(), Mode::Fallen);
    // Disarm, and (the hand has picked it up) arm again.
    rig.tick(&[Command::Disarm]);
    assert_eq!(rig.core.mode(), Mode::Idle);
    for _ in 0..100 {
        rig.tick(&[]);
    }
    rig.tick(&[Command::Arm]);
    assert_eq!(rig.core.mode(), Mode::Balance);
    for _ in 0..1000 {
        rig.tick(&[]);
    }
    assert_eq!(
        rig.core.mode(),
        Mode::Balance,
        "balances again after re-arming"
    );
}

/// A board that replaces some frames' tilt with NaN and records every command.
struct NanBoard {
    inner: SimBoard,
    frames: u64,
    burst: std::ops::Range<u64>,
    commands: Vec<MotorCommand>,
}

impl Board for NanBoard {
    fn read_frame(&mut self) -> Result<SensorFrame, BoardError> {
        let mut frame = self.inner.read_frame()?;
        self.frames += 1;
        if self.frames.is_multiple_of(37) || self.burst.contains(&self.frames) {
            frame.tilt[self.frames as usize % 2] = f64::NAN;
            frame.tilt_rate[1] = f64::INFINITY;
        }
        Ok(frame)
    }

    fn write_command(&mut self, command: &MotorCommand) -> Result<(), BoardError> {
        self.commands.push(*command);
        self.inner.write_command(command)
    }

    fn plant(&self) -> Option<&hal::Plant> {
        self.inner.plant()
    }
}

#[test]
fn a_nan_in_a_sensor_frame_never_reaches_a_motor() {
    let mut board = NanBoard {
        inner: SimBoard::new(plant_at([2.0, 0.0], 4)),
        frames: 0,
        burst: 4000..4100,
        commands: Vec::new(),
    };
    let mut core = tests::core();
    let summary = run(
        &mut board,
        &mut core,
        &hold_in(Mode::Balance, 30.0),
        None,
        |_, _| {},
    )
    .unwrap();
    assert!(
        board
            .commands
            .iter()
            .all(|c| c.step_rate.iter().all(|r| r.is_finite()))
    );
    // Lone bad frames cost one zero command each and the robot stays up until the burst,
    // which disarms it (FS_NAN_TICKS).
    assert!(!board.plant().unwrap().fallen());
    let kinds: Vec<_> = summary
        .failsafes
        .iter()
        .map(|f| (f.kind, f.action))
        .collect();
    assert!(
        kinds.contains(&(
            FailsafeKind::NonFiniteInput,
            autopilot::FailsafeAction::Disarm
        )),
        "{kinds:?}"
    );
    let disarm_at = summary
        .failsafes
        .iter()
        .find(|f| f.action == autopilot::FailsafeAction::Disarm)
        .unwrap()
        .t;
    assert!(
        (disarm_at - 4019.0 / 200.0).abs() < 0.02,
        "disarmed at {disarm_at}"
    );
    assert_eq!(summary.final_mode, Mode::Idle);
}

/// The frame timeout `ballbot run` uses: FS_HAL_TO_MS.
fn hal_timeout() -> Duration {
    Duration::from_secs_f64(autopilot::Params::default().get(autopilot::P::FS_HAL_TO_MS) / 1000.0)
}

#[test]
fn motors_stop_within_50_ms_when_sensor_frames_stop() {
    let (mut board_end, autopilot_end) = pty_pair();
    let autopilot = std::thread::spawn(move || {
        let mut board = MavlinkBoard::new(Box::new(autopilot_end), hal_timeout());
        let mut core = tests::core();
        let config = RunConfig {
            duration: 100.0,
            speed: Speed::Max,
            schedule: vec![Scheduled {
                t: 0.2,
                command: Command::Arm,
            }],
            stop_on_fall: false,
            settle: 2.0,
            give_up_after: Some(Duration::from_millis(500)),
            identify: Default::default(),
            export_qps: None,
            interrupt: None,
        };
        let summary = run(&mut board, &mut core, &config, None, |_, _| {}).unwrap();
        (summary, board)
    });
    // Play the microcontroller by hand: 2 s of lockstep frames, then silence.
    let mut plant = plant_at([0.0, 0.0], 5);
    let mut reader = FrameReader::<MavMessage>::new();
    let mut writer = FrameWriter::new(1, 158);
    let mut buf = [0u8; 1024];
    let mut next_reply = |reader: &mut FrameReader<MavMessage>,
                          board_end: &mut link::SerialTransport| {
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        loop {
            while let Some(r) = reader.next_message() {
                if let MavMessage::BALLBOT_MOTOR(data) = r.message {
                    return wire::motor_command(&data);
                }
            }
            assert!(
                std::time::Instant::now() < deadline,
                "the autopilot sent no motor command within 5 s of a sensor frame"
            );
            let n = board_end
                .recv(&mut buf, Duration::from_millis(200))
                .unwrap();
            reader.push(&buf[..n]);
        }
    };
    let mut last = MotorCommand::default();
    for _ in 0..400 {
        let frame = plant.frame();
        board_end
            .send(writer.encode(&wire::sensor_message(&frame)))
            .unwrap();
        last = next_reply(&mut reader, &mut board_end);
        plant.command(&last);
        plant.step();
    }
    assert!(last.enable, "balancing when the frames stop");
    let silent_from = Instant::now();
    let stop = next_reply(&mut reader, &mut board_end);
    let elapsed = silent_from.elapsed();
    assert!(!stop.enable && stop.step_rate == [0.0; 3], "{stop:?}");
    assert!(
        elapsed < hal_timeout() + Duration::from_millis(50),
        "stop after {elapsed:?}"
    );
    let (summary, _) = autopilot.join().unwrap();
    assert!(
        summary
            .failsafes
            .iter()
            .any(|f| f.kind == FailsafeKind::HalTimeout)
    );
    assert_eq!(summary.final_mode, Mode::Idle);
}
