//! `ballbot replay`: a log's sensor frames and commands fed through a fresh control core with
//! the logged parameters and models, and its motor commands compared with the logged ones,
//! message for message. Identified models are installed when the log says they were, and a
//! redesign follows a weight change as in the run, so a replay of a SITL log goes through
//! IDENTIFY, LQR and TRACK exactly as the run did.
//!
//! What a log does not hold cannot be replayed: ground-station heartbeats (only the `FS_GCS_TO`
//! failsafe reads them), the frames that never came (the hal-timeout path) and waypoint paths
//! (logged by name only). A log with a waypoint path is refused, not replayed wrongly.

use std::collections::BTreeMap;

use hal::{MotorCommand, Plane, SensorFrame, SensorStatus};
use serde_json::Value;

use crate::flightlog::{FlightLog, LogError, command};
use crate::mode::{Command, Event};
use crate::runtime::{design_plane, redesign};
use crate::{Core, ModelSource, Params, PlanarModel, TickOutput};

/// The first motor command that differs.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// Vehicle time, s.
    pub t: f64,
    /// Which tick (from 0).
    pub tick: usize,
    /// The logged command.
    pub logged: MotorCommand,
    /// The replay's.
    pub replayed: MotorCommand,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Ticks replayed (sensor frames).
    pub ticks: usize,
    /// Motor commands compared.
    pub compared: usize,
    /// Commands fed to the core.
    pub commands: usize,
    /// Models installed from the log (before the run and identified).
    pub models: usize,
    /// The first difference, if any.
    pub first_difference: Option<Difference>,
}

impl ReplayReport {
    /// Whether every motor command matched.
    pub fn matches(&self) -> bool {
        self.first_difference.is_none() && self.compared == self.ticks
    }

    /// Why the replay does not match the log, one sentence; none when it matches.
    pub fn mismatch(&self) -> Option<String> {
        match &self.first_difference {
            None if self.matches() => None,
            None => Some(format!(
                "{} ticks have no logged motor command to compare",
                self.ticks - self.compared
            )),
            Some(d) => Some(format!(
                "the motor commands differ first at {:.3} s (tick {}): logged {:?} enable {}, replayed {:?} enable {}",
                d.t,
                d.tick,
                d.logged.step_rate,
                d.logged.enable,
                d.replayed.step_rate,
                d.replayed.enable
            )),
        }
    }
}

/// What was replayed and compared, one line.
impl std::fmt::Display for ReplayReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ticks replayed, {} commands fed, {} models installed, {} motor commands compared",
            self.ticks, self.commands, self.models, self.compared
        )
    }
}

fn bad(log: &FlightLog, what: String) -> LogError {
    LogError::Format {
        path: log.path.clone(),
        what,
    }
}

fn numbers<const N: usize>(v: &Value, key: &str) -> Option<[f64; N]> {
    let a = v.get(key)?.as_array()?;
    if a.len() != N {
        return None;
    }
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    Some(out)
}

fn time_us(v: &Value) -> Option<u64> {
    v.get("time_us")?.as_u64()
}

fn frame_of(v: &Value) -> Option<SensorFrame> {
    let trackball = v.get("trackball")?.as_array()?;
    if trackball.len() != 2 {
        return None;
    }
    Some(SensorFrame {
        time_us: time_us(v)?,
        tilt: numbers(v, "tilt")?,
        tilt_rate: numbers(v, "tilt_rate")?,
        yaw_rate: v.get("yaw_rate")?.as_f64()?,
        trackball: [
            i32::try_from(trackball[0].as_i64()?).ok()?,
            i32::try_from(trackball[1].as_i64()?).ok()?,
        ],
        status: SensorStatus(u16::try_from(v.get("status")?.as_u64()?).ok()?),
    })
}

fn source_of(name: &str) -> Option<ModelSource> {
    [
        ModelSource::Params,
        ModelSource::Truth,
        ModelSource::Identified,
    ]
    .into_iter()
    .find(|s| s.name() == name)
}

/// The logged parameters at the start.
fn initial_params(log: &FlightLog) -> Result<Params, LogError> {
    let (_, first) = log
        .topic_json("/params")?
        .into_iter()
        .find(|(_, m)| m.get("initial").and_then(Value::as_bool) == Some(true))
        .ok_or_else(|| bad(log, "no initial /params message: cannot replay".into()))?;
    let mut params = Params::default();
    let values = first
        .get("values")
        .and_then(Value::as_object)
        .ok_or_else(|| bad(log, "the initial /params message has no values".into()))?;
    for (name, value) in values {
        let value = value
            .as_f64()
            .ok_or_else(|| bad(log, format!("parameter {name} is not a number")))?;
        params
            .set_by_name(name, value)
            .map_err(|e| bad(log, format!("parameter {name}: {e}")))?;
    }
    Ok(params)
}

/// Logged items keyed by vehicle time, in file order.
type ByTime<T> = BTreeMap<u64, Vec<T>>;

fn by_time<T>(
    log: &FlightLog,
    topic: &str,
    mut parse: impl FnMut(&Value) -> Result<Option<T>, String>,
) -> Result<ByTime<T>, LogError> {
    let mut out: ByTime<T> = BTreeMap::new();
    for (t, m) in log.topic_json(topic)? {
        let at = time_us(&m)
            .ok_or_else(|| bad(log, format!("a {topic} message at {t:.3} s has no time_us")))?;
        if let Some(item) = parse(&m).map_err(|e| bad(log, format!("{topic} at {t:.3} s: {e}")))? {
            out.entry(at).or_default().push(item);
        }
    }
    Ok(out)
}

fn plane_of(v: &Value) -> Result<Plane, String> {
    v.get("plane")
        .and_then(Value::as_str)
        .and_then(|p| p.parse().ok())
        .ok_or_else(|| "no plane".to_string())
}

/// Replays a log.
///
/// # Errors
/// [`LogError`] naming the file when it lacks what a replay needs (the initial parameters,
/// whole sensor frames and motor commands) or holds a command it did not log in full.
pub fn replay(log: &FlightLog) -> Result<ReplayReport, LogError> {
    replay_with(log, |_, _| {})
}

/// Replays a log, handing each tick's core and output to `observe` (before an identified
/// model of that tick is installed, as in the run).
///
/// # Errors
/// As [`replay`].
pub fn replay_with(
    log: &FlightLog,
    mut observe: impl FnMut(&Core, &TickOutput),
) -> Result<ReplayReport, LogError> {
    let mut core = Core::new(initial_params(log)?);
    let commands = by_time(log, "/commands", |m| {
        m.get("command").map(command::from_json).transpose()
    })?;
    let models = by_time(log, "/model", |m| {
        let source = m
            .get("source")
            .and_then(Value::as_str)
            .and_then(source_of)
            .ok_or("no model source")?;
        let p = numbers::<8>(m, "p").ok_or("no p")?;
        Ok(Some((plane_of(m)?, source, p)))
    })?;
    let identified = by_time(log, "/identification", |m| {
        if m.get("accepted").and_then(Value::as_bool) != Some(true) {
            return Ok(None);
        }
        let p = numbers::<8>(m, "p").ok_or("an accepted model without p")?;
        Ok(Some((plane_of(m)?, ModelSource::Identified, p)))
    })?;
    let motors = by_time(log, "/control", |m| {
        let step_rate = numbers::<3>(m, "motor").ok_or("no motor")?;
        let enable = m
            .get("motor_enable")
            .and_then(Value::as_bool)
            .ok_or("no motor_enable")?;
        Ok(Some((step_rate, enable)))
    })?;
    let mut report = ReplayReport {
        ticks: 0,
        compared: 0,
        commands: 0,
        models: 0,
        first_difference: None,
    };
    let install = |core: &mut Core, list: Option<&Vec<(Plane, ModelSource, [f64; 8])>>| {
        let mut n = 0;
        for (plane, source, p) in list.into_iter().flatten() {
            if design_plane(core, *plane, &PlanarModel::new(*p), *source).is_ok() {
                n += 1;
            }
        }
        n
    };
    let mut first = true;
    let mut tick_commands: Vec<Command> = Vec::with_capacity(32);
    for (t, m) in log.topic_json("/sensors")? {
        let frame = frame_of(&m).ok_or_else(|| {
            bad(
                log,
                format!("a /sensors message at {t:.3} s is not a whole frame"),
            )
        })?;
        if first {
            first = false;
            report.models += install(&mut core, models.get(&frame.time_us));
        }
        tick_commands.clear();
        tick_commands.extend(commands.get(&frame.time_us).into_iter().flatten());
        report.commands += tick_commands.len();
        let out = core.tick(&frame, &tick_commands);
        observe(&core, &out);
        if out.events.iter().any(|e| *e == Event::RedesignNeeded) {
            redesign(&mut core);
        }
        if let Some(logged) = motors.get(&frame.time_us).and_then(|list| list.first()) {
            report.compared += 1;
            let logged = MotorCommand {
                time_us: frame.time_us,
                step_rate: logged.0,
                enable: logged.1,
            };
            if report.first_difference.is_none() && logged != out.motor {
                report.first_difference = Some(Difference {
                    t,
                    tick: report.ticks,
                    logged,
                    replayed: out.motor,
                });
            }
        }
        report.models += install(&mut core, identified.get(&frame.time_us));
        report.ticks += 1;
    }
    Ok(report)
}
