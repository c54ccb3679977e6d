//! The vehicle functions a mission calls, registered on the sandboxed engine. Each checks its
//! arguments (an error names the function and the argument; the engine adds the line and
//! column), calls the [`Vehicle`], and journals what changed the vehicle. `missions/API.md`
//! documents each with an example.

use std::path::{Component, Path};
use std::sync::{Arc, Mutex};

use rhai::{Array, Dynamic, Engine, EvalAltResult, FnPtr, INT, Map, NativeCallContext, Position};

use crate::args::{Options, number_in, plane, positive, text};
use crate::budget::{Budget, Stop};
use crate::journal::{Journal, Step};
use crate::vehicle::{
    Excitation, Fits, Identified, PathSpec, PlaneModel, Recording, Vehicle, VehicleError,
    VehicleState,
};

/// Every vehicle function with the argument counts it takes (for `ballbot check`).
pub const FUNCTIONS: &[(&str, &[usize])] = &[
    ("arm", &[0]),
    ("disarm", &[0]),
    ("mode", &[1]),
    ("wait", &[1]),
    ("wait_until", &[2]),
    ("state", &[0]),
    ("param", &[1]),
    ("set_param", &[2]),
    ("excite", &[1]),
    ("identify", &[1]),
    ("use_model", &[1]),
    ("has_model", &[1]),
    ("smooth_step", &[1]),
    // Not `goto`: the engine reserves that word, so a script could never call it.
    ("go_to", &[3]),
    ("path", &[1, 2]),
    ("circle", &[1]),
    ("figure_eight", &[1]),
    ("track", &[1]),
    ("hold", &[1]),
    ("log", &[1]),
    ("save_model", &[1]),
];

/// The longest wait a mission may ask for, s (a day).
const LONGEST_WAIT: f64 = 86_400.0;

type Res<T> = Result<T, Box<EvalAltResult>>;

/// What the registered functions share.
pub(crate) struct Shared {
    pub vehicle: Mutex<Box<dyn Vehicle>>,
    pub budget: Arc<Budget>,
    pub journal: Journal,
}

/// An argument error; the engine fills in the call's position.
fn bad(message: String) -> Box<EvalAltResult> {
    EvalAltResult::ErrorRuntime(message.into(), Position::NONE).into()
}

/// Whether a call lets vehicle time pass (and so starts the operation budget again).
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// Waits on the vehicle (a tick or more); journaled when `changes`.
    Waits { changes: bool },
    /// Answers at once, in the same instant of vehicle time; journaled when `changes`.
    Instant { changes: bool },
}

impl Shared {
    fn vehicle(&self) -> std::sync::MutexGuard<'_, Box<dyn Vehicle>> {
        self.vehicle.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Calls the vehicle for `function`, journals it, and turns its errors into the script's.
    fn call<T>(
        &self,
        ctx: &NativeCallContext,
        function: &str,
        call: &str,
        kind: Kind,
        f: impl FnOnce(&mut dyn Vehicle) -> Result<T, VehicleError>,
    ) -> Res<T> {
        let position = ctx.call_position();
        let line = position.line().unwrap_or(0);
        self.journal.begin(line, call);
        let (result, before, time) = {
            let mut vehicle = self.vehicle();
            let before = vehicle.state().time;
            let result = f(vehicle.as_mut());
            (result, before, vehicle.state().time)
        };
        let changes = match kind {
            // The budget starts again only when vehicle time moved: a call refused at once, or
            // a wait already due, lets no time pass, so a loop of them is still an endless loop.
            Kind::Waits { changes } => {
                if time > before {
                    self.budget.vehicle_called();
                }
                changes
            }
            Kind::Instant { changes } => changes,
        };
        if changes || matches!(result, Err(VehicleError::Aborted(_))) {
            self.journal.record(Step {
                time,
                line,
                call: call.to_string(),
                outcome: match &result {
                    Ok(_) => "ok".to_string(),
                    Err(e) => e.to_string(),
                },
            });
        }
        result.map_err(|e| match e {
            VehicleError::Aborted(why) => {
                self.budget.stop(Stop::Aborted(why.clone()));
                EvalAltResult::ErrorTerminated(Dynamic::from(why), position).into()
            }
            VehicleError::Refused(why) => {
                EvalAltResult::ErrorRuntime(format!("{function}: {why}").into(), position).into()
            }
        })
    }
}

/// The state as the script's map: `#{time, mode, armed, x: #{tilt, rate, position, velocity,
/// reference}, y: #{...}}`.
pub fn state_map(state: &VehicleState) -> Map {
    let mut map = Map::new();
    map.insert("time".into(), Dynamic::from_float(state.time));
    map.insert("mode".into(), Dynamic::from(state.mode.clone()));
    map.insert("armed".into(), Dynamic::from_bool(state.armed));
    for (name, plane) in ["x", "y"].into_iter().zip(&state.planes) {
        let mut p = Map::new();
        p.insert("tilt".into(), Dynamic::from_float(plane.tilt));
        p.insert("rate".into(), Dynamic::from_float(plane.rate));
        p.insert("position".into(), Dynamic::from_float(plane.position));
        p.insert("velocity".into(), Dynamic::from_float(plane.velocity));
        p.insert("reference".into(), Dynamic::from_float(plane.reference));
        map.insert(name.into(), Dynamic::from_map(p));
    }
    map
}

fn fits_map(fits: Option<Fits>) -> Dynamic {
    match fits {
        None => Dynamic::UNIT,
        Some(f) => {
            let mut m = Map::new();
            m.insert("tilt".into(), Dynamic::from_float(f.tilt));
            m.insert("speed".into(), Dynamic::from_float(f.speed));
            m.insert("rate".into(), Dynamic::from_float(f.rate));
            Dynamic::from_map(m)
        }
    }
}

fn plane_model_map(model: &PlaneModel) -> Dynamic {
    let mut m = Map::new();
    m.insert("plane".into(), Dynamic::from(model.plane.clone()));
    m.insert(
        "p".into(),
        match model.p {
            Some(p) => Dynamic::from_array(p.iter().map(|v| Dynamic::from_float(*v)).collect()),
            None => Dynamic::UNIT,
        },
    );
    m.insert("fit".into(), fits_map(model.fit));
    m.insert("fit_truth".into(), fits_map(model.fit_truth));
    m.insert("accepted".into(), Dynamic::from_bool(model.accepted));
    m.insert("reason".into(), Dynamic::from(model.reason.clone()));
    Dynamic::from_map(m)
}

fn plane_of(id: &Identified, name: &str) -> Dynamic {
    id.planes
        .iter()
        .find(|p| p.plane == name)
        .map_or(Dynamic::UNIT, plane_model_map)
}

/// A file the mission may write: a plain `.toml` file name in the working directory (no
/// folder, no `..`, not a link), so a script cannot overwrite anything but parameter files.
fn file_name(function: &str, value: &Dynamic) -> Result<std::path::PathBuf, String> {
    let name = text(function, "file", value)?;
    let path = Path::new(&name);
    let plain = path.components().count() == 1
        && path.components().all(|c| matches!(c, Component::Normal(_)));
    if !plain || !name.ends_with(".toml") || name.starts_with('.') {
        return Err(format!(
            "{function}: `file` must be a plain file name ending in .toml (written in the \
             working directory), not \"{name}\""
        ));
    }
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(format!("{function}: `{name}` is a link: refused"));
    }
    Ok(path.to_path_buf())
}

fn points(function: &str, value: &Dynamic) -> Result<Vec<[f64; 2]>, String> {
    let Some(items) = value.read_lock::<Array>().map(|a| a.clone()) else {
        return Err(format!(
            "{function}: `points` must be an array of [x, y] pairs, not {}",
            value.type_name()
        ));
    };
    items
        .iter()
        .enumerate()
        .map(|(i, item)| {
            let pair = item.read_lock::<Array>().map(|a| a.clone());
            match pair.as_deref() {
                Some([x, y]) => Ok([
                    crate::args::number(function, &format!("points[{i}][0]"), x)?,
                    crate::args::number(function, &format!("points[{i}][1]"), y)?,
                ]),
                _ => Err(format!(
                    "{function}: `points[{i}]` must be an [x, y] pair in metres, not {item}"
                )),
            }
        })
        .collect()
}

/// Registers the vehicle functions and the script-visible types.
pub(crate) fn register(engine: &mut Engine, shared: &Arc<Shared>) {
    register_types(engine);
    let waits = Kind::Waits { changes: true };

    let s = shared.clone();
    engine.register_fn("arm", move |ctx: NativeCallContext| -> Res<()> {
        s.call(&ctx, "arm", "arm()", waits, |v| v.arm())
    });
    let s = shared.clone();
    engine.register_fn("disarm", move |ctx: NativeCallContext| -> Res<()> {
        s.call(&ctx, "disarm", "disarm()", waits, |v| v.disarm())
    });
    let s = shared.clone();
    engine.register_fn(
        "mode",
        move |ctx: NativeCallContext, name: Dynamic| -> Res<()> {
            let name = text("mode", "name", &name).map_err(bad)?.to_uppercase();
            let call = format!("mode(\"{name}\")");
            s.call(&ctx, "mode", &call, waits, |v| v.set_mode(&name))
        },
    );
    for function in ["wait", "hold"] {
        let s = shared.clone();
        engine.register_fn(
            function,
            move |ctx: NativeCallContext, seconds: Dynamic| -> Res<()> {
                let seconds = positive(function, "seconds", &seconds, LONGEST_WAIT).map_err(bad)?;
                let call = format!("{function}({seconds})");
                let kind = Kind::Waits { changes: false };
                s.call(&ctx, function, &call, kind, |v| v.wait(seconds))
            },
        );
    }
    let s = shared.clone();
    engine.register_fn(
        "wait_until",
        move |ctx: NativeCallContext, condition: Dynamic, timeout: Dynamic| -> Res<bool> {
            // Taken as any value, so that `wait_until(s.time > 1, 5)` is told what is wrong
            // rather than that no such function exists.
            let Some(condition) = condition.clone().try_cast::<FnPtr>() else {
                return Err(bad(format!(
                    "wait_until: `condition` must be a function of the state such as \
                     |s| s.time > 10.0, not {}",
                    condition.type_name()
                )));
            };
            let timeout = positive("wait_until", "timeout", &timeout, LONGEST_WAIT).map_err(bad)?;
            let mut state = s.vehicle().state();
            let deadline = state.time + timeout;
            let call = format!("wait_until(..., {timeout})");
            loop {
                let held: bool = condition
                    .call_within_context(&ctx, (Dynamic::from_map(state_map(&state)),))
                    .map_err(|e| {
                        // An abort or a limit inside the condition stays what it is: not
                        // catchable by the script's try/catch.
                        if e.is_catchable() {
                            bad(format!("wait_until: the condition failed: {e}"))
                        } else {
                            e
                        }
                    })?;
                if held {
                    return Ok(true);
                }
                let kind = Kind::Waits { changes: false };
                match s.call(&ctx, "wait_until", &call, kind, |v| v.next_tick(deadline))? {
                    Some(next) => state = next,
                    None => return Ok(false),
                }
            }
        },
    );
    let s = shared.clone();
    engine.register_fn("state", move || -> Map { state_map(&s.vehicle().state()) });
    let s = shared.clone();
    engine.register_fn(
        "param",
        move |ctx: NativeCallContext, name: Dynamic| -> Res<f64> {
            let name = text("param", "name", &name).map_err(bad)?;
            let call = format!("param(\"{name}\")");
            let kind = Kind::Instant { changes: false };
            s.call(&ctx, "param", &call, kind, |v| v.param(&name))
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "set_param",
        move |ctx: NativeCallContext, name: Dynamic, value: Dynamic| -> Res<()> {
            let name = text("set_param", "name", &name).map_err(bad)?;
            let value = crate::args::number("set_param", "value", &value).map_err(bad)?;
            let call = format!("set_param(\"{name}\", {value})");
            s.call(&ctx, "set_param", &call, waits, |v| {
                v.set_param(&name, value)
            })
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "excite",
        move |ctx: NativeCallContext, spec: Dynamic| -> Res<Recording> {
            let excitation = excitation(&spec).map_err(bad)?;
            let call = format!("excite({spec})");
            s.call(&ctx, "excite", &call, waits, |v| v.excite(&excitation))
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "identify",
        move |ctx: NativeCallContext, recording: Dynamic| -> Res<Identified> {
            let Some(recording) = recording.clone().try_cast::<Recording>() else {
                return Err(bad(format!(
                    "identify: `recording` must be what excite() returned, not {}",
                    recording.type_name()
                )));
            };
            s.call(&ctx, "identify", "identify(...)", waits, |v| {
                v.identify(&recording)
            })
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "use_model",
        move |ctx: NativeCallContext, result: Dynamic| -> Res<()> {
            let Some(identified) = result.clone().try_cast::<Identified>() else {
                return Err(bad(format!(
                    "use_model: `result` must be what identify() returned, not {}",
                    result.type_name()
                )));
            };
            let kind = Kind::Instant { changes: true };
            s.call(&ctx, "use_model", "use_model(...)", kind, |v| {
                v.use_model(&identified)
            })
        },
    );
    let s = shared.clone();
    engine.register_fn("has_model", move |name: Dynamic| -> Res<bool> {
        let name = plane("has_model", "plane", &name).map_err(bad)?;
        Ok(s.vehicle().has_model(&name))
    });
    register_paths(engine, shared);
    let s = shared.clone();
    engine.register_fn("log", move |ctx: NativeCallContext, value: Dynamic| {
        log_value(&s, &ctx, &value);
    });
    // The standard library's `log(x)` is the logarithm of a float, and a function of the exact
    // type wins over one of any type: without this, `log(state().time)` logs nothing.
    let s = shared.clone();
    engine.register_fn("log", move |ctx: NativeCallContext, value: f64| {
        log_value(&s, &ctx, &Dynamic::from_float(value));
    });
    let s = shared.clone();
    engine.on_print(move |text| s.vehicle().log(text));
    // `debug` goes to the log too, not to the autopilot's standard output.
    let s = shared.clone();
    engine.on_debug(move |text, _source, _position| s.vehicle().log(text));
    let s = shared.clone();
    engine.register_fn(
        "save_model",
        move |ctx: NativeCallContext, file: Dynamic| -> Res<String> {
            let path = file_name("save_model", &file).map_err(bad)?;
            let call = format!("save_model(\"{}\")", path.display());
            let kind = Kind::Instant { changes: true };
            s.call(&ctx, "save_model", &call, kind, |v| v.save_model(&path))
        },
    );
}

/// Logs a value as `print` shows it (a recording or an identification by its own
/// `to_string`).
fn log_value(s: &Shared, ctx: &NativeCallContext, value: &Dynamic) {
    let text = match value.clone().into_immutable_string() {
        Ok(text) => text.to_string(),
        Err(_) => ctx
            .call_native_fn::<rhai::ImmutableString>("to_string", (value.clone(),))
            .map_or_else(|_| value.to_string(), |text| text.to_string()),
    };
    s.vehicle().log(&text);
}

fn excitation(spec: &Dynamic) -> Result<Excitation, String> {
    let function = "excite";
    let (planes, options) = if spec.is_string() {
        (text(function, "plane", spec)?, None)
    } else {
        let options = Options::new(function, spec, &["plane", "alpha", "periods", "lead"])?;
        let planes = text(function, "plane", options.required("plane")?)?;
        (planes, Some(options))
    };
    let planes = match planes.as_str() {
        "x" => [true, false],
        "y" => [false, true],
        "both" => [true, true],
        other => {
            return Err(format!(
                "{function}: `plane` must be \"x\", \"y\" or \"both\", not \"{other}\""
            ));
        }
    };
    let (alpha, periods, lead) = match &options {
        Some(o) => (
            o.number_in("alpha", 0.0, 100.0)?,
            o.number_in("periods", 2.0, 20.0)?,
            o.number_in("lead", 0.0, 60.0)?,
        ),
        None => (None, None, None),
    };
    Ok(Excitation {
        planes,
        alpha,
        periods,
        lead,
    })
}

fn follow(s: &Shared, ctx: &NativeCallContext, call: &str, path: PathSpec) -> Res<()> {
    let function = call.split('(').next().unwrap_or(call);
    s.call(ctx, function, call, Kind::Waits { changes: true }, |v| {
        v.follow(&path)
    })
}

fn path_call(
    s: &Shared,
    ctx: &NativeCallContext,
    list: &Dynamic,
    options: Option<&Dynamic>,
) -> Res<()> {
    let f = "path";
    let points = points(f, list).map_err(bad)?;
    let (speed, dwell) = match options {
        Some(options) => {
            let o = Options::new(f, options, &["speed", "dwell"]).map_err(bad)?;
            let speed = o
                .get("speed")
                .map(|v| positive(f, "speed", v, 10.0))
                .transpose()
                .map_err(bad)?;
            let dwell = o.number_in("dwell", 0.0, 3600.0).map_err(bad)?;
            (speed, dwell.unwrap_or(0.0))
        }
        None => (None, 0.0),
    };
    let call = match options {
        Some(o) => format!("path({list}, {o})"),
        None => format!("path({list})"),
    };
    follow(
        s,
        ctx,
        &call,
        PathSpec::Waypoints {
            points,
            speed,
            dwell,
        },
    )
}

fn register_paths(engine: &mut Engine, shared: &Arc<Shared>) {
    let s = shared.clone();
    engine.register_fn(
        "smooth_step",
        move |ctx: NativeCallContext, spec: Dynamic| -> Res<()> {
            let f = "smooth_step";
            let o = Options::new(f, &spec, &["axis", "distance", "duration"]).map_err(bad)?;
            let axis = plane(f, "axis", o.required("axis").map_err(bad)?).map_err(bad)?;
            let distance = number_in(
                f,
                "distance",
                o.required("distance").map_err(bad)?,
                -5.0,
                5.0,
            )
            .map_err(bad)?;
            let duration = match o.get("duration") {
                Some(d) => positive(f, "duration", d, 3600.0).map_err(bad)?,
                None => 3.0,
            };
            follow(
                &s,
                &ctx,
                &format!("smooth_step({spec})"),
                PathSpec::SmoothStep {
                    axis,
                    distance,
                    duration,
                },
            )
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "go_to",
        move |ctx: NativeCallContext, x: Dynamic, y: Dynamic, speed: Dynamic| -> Res<()> {
            let f = "go_to";
            let point = [
                crate::args::number(f, "x", &x).map_err(bad)?,
                crate::args::number(f, "y", &y).map_err(bad)?,
            ];
            let speed = positive(f, "speed", &speed, 10.0).map_err(bad)?;
            let call = format!("go_to({x}, {y}, {speed})");
            follow(
                &s,
                &ctx,
                &call,
                PathSpec::Waypoints {
                    points: vec![point],
                    speed: Some(speed),
                    dwell: 0.0,
                },
            )
        },
    );
    let s = shared.clone();
    engine.register_fn("path", move |ctx: NativeCallContext, list: Dynamic| {
        path_call(&s, &ctx, &list, None)
    });
    let s = shared.clone();
    engine.register_fn(
        "path",
        move |ctx: NativeCallContext, list: Dynamic, options: Dynamic| {
            path_call(&s, &ctx, &list, Some(&options))
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "circle",
        move |ctx: NativeCallContext, spec: Dynamic| -> Res<()> {
            let f = "circle";
            let o = Options::new(f, &spec, &["radius", "period"]).map_err(bad)?;
            let radius =
                positive(f, "radius", o.required("radius").map_err(bad)?, 50.0).map_err(bad)?;
            let period =
                positive(f, "period", o.required("period").map_err(bad)?, 3600.0).map_err(bad)?;
            let call = format!("circle({spec})");
            follow(&s, &ctx, &call, PathSpec::Circle { radius, period })
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "figure_eight",
        move |ctx: NativeCallContext, spec: Dynamic| -> Res<()> {
            let f = "figure_eight";
            let o = Options::new(f, &spec, &["size", "period"]).map_err(bad)?;
            let size = positive(f, "size", o.required("size").map_err(bad)?, 50.0).map_err(bad)?;
            let period =
                positive(f, "period", o.required("period").map_err(bad)?, 3600.0).map_err(bad)?;
            let call = format!("figure_eight({spec})");
            follow(&s, &ctx, &call, PathSpec::FigureEight { size, period })
        },
    );
    let s = shared.clone();
    engine.register_fn(
        "track",
        move |ctx: NativeCallContext, spec: Dynamic| -> Res<()> {
            let spec = text("track", "spec", &spec).map_err(bad)?;
            let call = format!("track(\"{spec}\")");
            follow(&s, &ctx, &call, PathSpec::Track(spec))
        },
    );
}

fn register_types(engine: &mut Engine) {
    engine
        .register_type_with_name::<Recording>("Recording")
        .register_get("planes", |r: &mut Recording| -> Array {
            r.planes.iter().map(|p| Dynamic::from(p.clone())).collect()
        })
        .register_get("samples", |r: &mut Recording| r.samples as INT)
        .register_get("seconds", |r: &mut Recording| r.seconds)
        .register_get("ended", |r: &mut Recording| r.ended)
        .register_fn("to_string", |r: &mut Recording| {
            format!(
                "recording of {} ({} samples, {:.1} s)",
                r.planes.join(" and "),
                r.samples,
                r.seconds
            )
        });
    engine
        .register_type_with_name::<Identified>("Identified")
        .register_get("accepted", |r: &mut Identified| r.accepted())
        .register_get("reason", |r: &mut Identified| r.reason())
        .register_get("x", |r: &mut Identified| plane_of(r, "x"))
        .register_get("y", |r: &mut Identified| plane_of(r, "y"))
        .register_get("planes", |r: &mut Identified| -> Array {
            r.planes.iter().map(plane_model_map).collect()
        })
        .register_fn("to_string", |r: &mut Identified| {
            format!(
                "identification ({}): {}",
                if r.accepted() { "accepted" } else { "refused" },
                r.reason()
            )
        });
}
