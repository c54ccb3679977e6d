//! The log's channels: topic names and schemas, and what each sample of the run becomes on
//! them. Every message is JSON (message encoding `json`); its times are vehicle time.

use serde::Serialize;
use serde_json::Value;

use super::schema;
use crate::hub::TickSample;
use crate::mode::Mode;
use crate::params::Params;

/// A channel of ours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// Every sensor frame, as received.
    Sensors,
    /// The x plane's conditioned state.
    StateX,
    /// The y plane's conditioned state.
    StateY,
    /// The controllers' output and the motor command.
    Control,
    /// Mode changes with the reason.
    Mode,
    /// Failsafes.
    Failsafe,
    /// The multisine during IDENTIFY.
    Excitation,
    /// MPC solves.
    Mpc,
    /// TRACK's reference.
    Reference,
    /// Parameters: all at the start, each change after.
    Params,
    /// Commands carried out or refused.
    Commands,
    /// Identification results.
    Identification,
    /// Events and tracing messages as `foxglove.Log`.
    Log,
    /// The end of the run.
    Run,
    /// Models installed before the run.
    Model,
    /// The mission's steps and its end.
    Mission,
}

impl Topic {
    /// Every topic, in channel-id order.
    pub const ALL: [Topic; 16] = [
        Topic::Sensors,
        Topic::StateX,
        Topic::StateY,
        Topic::Control,
        Topic::Mode,
        Topic::Failsafe,
        Topic::Excitation,
        Topic::Mpc,
        Topic::Reference,
        Topic::Params,
        Topic::Commands,
        Topic::Identification,
        Topic::Log,
        Topic::Run,
        Topic::Model,
        Topic::Mission,
    ];

    /// The topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Sensors => "/sensors",
            Topic::StateX => "/state/x",
            Topic::StateY => "/state/y",
            Topic::Control => "/control",
            Topic::Mode => "/mode",
            Topic::Failsafe => "/failsafe",
            Topic::Excitation => "/excitation",
            Topic::Mpc => "/mpc",
            Topic::Reference => "/reference",
            Topic::Params => "/params",
            Topic::Commands => "/commands",
            Topic::Identification => "/identification",
            Topic::Log => "/log",
            Topic::Run => "/run",
            Topic::Model => "/model",
            Topic::Mission => "/mission",
        }
    }

    /// The topic of a name.
    pub fn of_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The JSON schema.
    pub fn schema(self) -> Value {
        match self {
            Topic::Sensors => schema::sensors(),
            Topic::StateX | Topic::StateY => schema::state(),
            Topic::Control => schema::control(),
            Topic::Mode => schema::mode(),
            Topic::Failsafe => schema::failsafe(),
            Topic::Excitation => schema::excitation(),
            Topic::Mpc => schema::mpc(),
            Topic::Reference => schema::reference(),
            Topic::Params => schema::params(),
            Topic::Commands => schema::command(),
            Topic::Identification => schema::identification(),
            Topic::Log => schema::foxglove_log(),
            Topic::Run => schema::run_end(),
            Topic::Model => schema::model(),
            Topic::Mission => schema::mission(),
        }
    }

    /// The schema's name (its title).
    pub fn schema_name(self) -> String {
        self.schema()["title"]
            .as_str()
            .unwrap_or("ballbot")
            .to_string()
    }
}

/// `/sensors`.
#[derive(Debug, Serialize)]
pub(crate) struct SensorsMsg {
    pub(crate) time_us: u64,
    pub(crate) tilt: [f64; 2],
    pub(crate) tilt_rate: [f64; 2],
    pub(crate) yaw_rate: f64,
    pub(crate) trackball: [i32; 2],
    pub(crate) status: u16,
}

impl SensorsMsg {
    /// The frame of a tick.
    pub fn of(tick: &TickSample) -> Self {
        let f = &tick.frame;
        Self {
            time_us: f.time_us,
            tilt: f.tilt,
            tilt_rate: f.tilt_rate,
            yaw_rate: f.yaw_rate,
            trackball: f.trackball,
            status: f.status.0,
        }
    }
}

/// `/state/x`, `/state/y`.
#[derive(Debug, Serialize)]
pub(crate) struct StateMsg {
    pub(crate) time_us: u64,
    pub(crate) pos: f64,
    pub(crate) tilt: f64,
    pub(crate) pos_rate: f64,
    pub(crate) tilt_rate: f64,
    pub(crate) tilt_deg: f64,
}

impl StateMsg {
    /// Plane `i`'s state in a tick.
    pub fn of(tick: &TickSample, i: usize) -> Self {
        let s = tick.telemetry.states[i];
        Self {
            time_us: tick.telemetry.time_us,
            pos: s[0],
            tilt: s[1],
            pos_rate: s[2],
            tilt_rate: s[3],
            tilt_deg: s[1].to_degrees(),
        }
    }
}

/// `/control`.
#[derive(Debug, Serialize)]
pub(crate) struct ControlMsg {
    pub(crate) time_us: u64,
    pub(crate) mode: &'static str,
    pub(crate) armed: bool,
    pub(crate) u: [f64; 2],
    pub(crate) u_lqr: [f64; 2],
    pub(crate) u_mpc_raw: [f64; 2],
    pub(crate) u_mpc_filtered: [f64; 2],
    pub(crate) u_yaw: f64,
    pub(crate) speed_ref: [f64; 2],
    pub(crate) motor: [f64; 3],
    pub(crate) motor_enable: bool,
}

impl ControlMsg {
    /// A tick's commands.
    pub fn of(tick: &TickSample) -> Self {
        let t = &tick.telemetry;
        Self {
            time_us: t.time_us,
            mode: t.mode.name(),
            armed: t.armed,
            u: t.planar,
            u_lqr: [
                t.planar[0] - t.mpc_filtered[0],
                t.planar[1] - t.mpc_filtered[1],
            ],
            u_mpc_raw: t.mpc_raw,
            u_mpc_filtered: t.mpc_filtered,
            u_yaw: t.yaw_command,
            speed_ref: t.speed_ref,
            motor: tick.motor.step_rate,
            motor_enable: tick.motor.enable,
        }
    }
}

/// `/mode`.
#[derive(Debug, Serialize)]
pub(crate) struct ModeMsg {
    pub(crate) time_us: u64,
    pub(crate) from: &'static str,
    pub(crate) to: &'static str,
    pub(crate) reason: String,
}

/// `/failsafe`.
#[derive(Debug, Serialize)]
pub(crate) struct FailsafeMsg {
    pub(crate) time_us: u64,
    pub(crate) kind: &'static str,
    pub(crate) action: &'static str,
}

/// `/excitation`.
#[derive(Debug, Serialize)]
pub(crate) struct ExcitationMsg {
    pub(crate) time_us: u64,
    pub(crate) d: [f64; 2],
    pub(crate) recording: bool,
}

/// `/mpc`.
#[derive(Debug, Serialize)]
pub(crate) struct MpcMsg<'a> {
    pub(crate) time_us: u64,
    pub(crate) plane: &'static str,
    pub(crate) status: &'static str,
    pub(crate) solver: String,
    pub(crate) u0: f64,
    pub(crate) z0: [f64; 5],
    /// The MPC's step, s.
    pub(crate) dt: f32,
    /// The predicted position over the horizon, local frame, m.
    pub(crate) predicted: &'a [f32],
    /// The wall time of the tick that solved (both planes), us; null where the log must repeat.
    pub(crate) tick_us: Option<f32>,
}

/// `/reference`.
#[derive(Debug, Serialize)]
pub(crate) struct ReferenceMsg {
    pub(crate) time_us: u64,
    pub(crate) reference: [f64; 2],
    pub(crate) position_ref: [f64; 2],
    pub(crate) position: [f64; 2],
}

impl ReferenceMsg {
    /// A tick's reference.
    pub fn of(tick: &TickSample) -> Self {
        let t = &tick.telemetry;
        Self {
            time_us: t.time_us,
            reference: t.reference,
            position_ref: t.hold_position,
            position: [t.states[0][0], t.states[1][0]],
        }
    }
}

/// `/params`.
#[derive(Debug, Serialize)]
pub(crate) struct ParamsMsg {
    pub(crate) time_us: u64,
    pub(crate) values: serde_json::Map<String, Value>,
    pub(crate) initial: bool,
}

impl ParamsMsg {
    /// Every parameter.
    pub fn all(time_us: u64, params: &Params) -> Self {
        let values = crate::params::ALL
            .iter()
            .map(|p| (p.spec().name.to_string(), Value::from(params.get(*p))))
            .collect();
        Self {
            time_us,
            values,
            initial: true,
        }
    }
}

/// `/commands`.
#[derive(Debug, Serialize)]
pub(crate) struct CommandMsg {
    pub(crate) time_us: u64,
    pub(crate) name: &'static str,
    pub(crate) accepted: bool,
    pub(crate) reason: &'static str,
    pub(crate) command: Value,
}

/// `/identification`.
#[derive(Debug, Serialize)]
pub(crate) struct IdentificationMsg {
    pub(crate) time_us: u64,
    pub(crate) plane: String,
    pub(crate) accepted: bool,
    pub(crate) reason: String,
    pub(crate) p: Option<[f64; 8]>,
    pub(crate) fit_percent: Option<Value>,
    pub(crate) result: Value,
}

impl IdentificationMsg {
    /// One plane's outcome. The identification's wall times (`seconds`, `fit_seconds`) are
    /// left out: the log holds vehicle time only, so two seeded runs give the same file.
    pub fn of(time_us: u64, outcome: &crate::runtime::IdentifyOutcome) -> Self {
        let entry = crate::report::IdentificationEntry::of(outcome);
        let mut result = serde_json::to_value(&entry).unwrap_or(Value::Null);
        if let Some(map) = result.as_object_mut() {
            map.remove("seconds");
            map.remove("fit_seconds");
        }
        Self {
            time_us,
            plane: entry.plane().to_string(),
            accepted: entry.accepted(),
            reason: entry.reason().to_string(),
            p: entry.p(),
            fit_percent: entry.fits().and_then(|f| serde_json::to_value(f).ok()),
            result,
        }
    }
}

/// `/log` (`foxglove.Log`).
#[derive(Debug, Serialize)]
pub(crate) struct LogMsg {
    pub(crate) timestamp: Timestamp,
    pub(crate) level: u8,
    pub(crate) message: String,
    pub(crate) name: &'static str,
    pub(crate) file: String,
    pub(crate) line: u32,
}

/// Foxglove's `time`.
#[derive(Debug, Serialize)]
pub(crate) struct Timestamp {
    pub(crate) sec: u64,
    pub(crate) nsec: u32,
}

impl Timestamp {
    /// Of microseconds.
    pub fn of_us(us: u64) -> Self {
        Self {
            sec: us / 1_000_000,
            nsec: (us % 1_000_000) as u32 * 1000,
        }
    }
}

/// `foxglove.LogLevel` numbers.
pub mod level {
    /// DEBUG.
    pub const DEBUG: u8 = 1;
    /// INFO.
    pub const INFO: u8 = 2;
    /// WARNING.
    pub const WARNING: u8 = 3;
    /// ERROR.
    pub const ERROR: u8 = 4;
}

impl LogMsg {
    /// A message of the run at vehicle time `time_us`.
    pub fn new(time_us: u64, level: u8, message: String) -> Self {
        Self {
            timestamp: Timestamp::of_us(time_us),
            level,
            message,
            name: "ballbot",
            file: String::new(),
            line: 0,
        }
    }
}

/// `/run`.
#[derive(Debug, Serialize)]
pub(crate) struct RunEndMsg {
    pub(crate) time_us: u64,
    pub(crate) final_mode: &'static str,
}

impl RunEndMsg {
    /// The end, in `mode`.
    pub fn new(time_us: u64, mode: Mode) -> Self {
        Self {
            time_us,
            final_mode: mode.name(),
        }
    }
}

/// `/model`.
#[derive(Debug, Serialize)]
pub(crate) struct ModelMsg {
    pub(crate) time_us: u64,
    pub(crate) plane: &'static str,
    pub(crate) source: &'static str,
    pub(crate) p: [f64; 8],
}

/// `/mission`: a step (a call that changed the vehicle) or the end.
#[derive(Debug, Serialize)]
pub(crate) struct MissionMsg<'a> {
    pub(crate) time_us: u64,
    /// `step` or `end`.
    pub(crate) kind: &'static str,
    /// The mission's time when the call returned, s (a step).
    pub(crate) time: Option<f64>,
    /// The script's line (a step).
    pub(crate) line: Option<usize>,
    /// The call as written (a step).
    pub(crate) call: Option<&'a str>,
    /// A step's `ok` or what went wrong; how the mission ended.
    pub(crate) outcome: &'a str,
}
