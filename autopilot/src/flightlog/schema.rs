//! The JSON schemas of the log's channels (schema encoding `jsonschema`): one per topic, written
//! into the file so Foxglove and any reader know each field without this program.

use serde_json::{Value, json};

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn integer(description: &str) -> Value {
    json!({ "type": "integer", "description": description })
}

fn boolean(description: &str) -> Value {
    json!({ "type": "boolean", "description": description })
}

fn string(description: &str) -> Value {
    json!({ "type": "string", "description": description })
}

fn numbers(n: usize, description: &str) -> Value {
    json!({
        "type": "array", "items": { "type": "number" },
        "minItems": n, "maxItems": n, "description": description
    })
}

/// An object of exactly these fields (each required, no others).
fn object(title: &str, fields: &[(&str, Value)]) -> Value {
    let properties: serde_json::Map<String, Value> = fields
        .iter()
        .map(|(name, schema)| ((*name).to_string(), schema.clone()))
        .collect();
    let required: Vec<&str> = fields.iter().map(|(name, _)| *name).collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": false
    })
}

fn time() -> (&'static str, Value) {
    ("time_us", integer("vehicle time (the board's clock), us"))
}

/// `/sensors`: a sensor frame as received.
pub fn sensors() -> Value {
    object(
        "ballbot.Sensors",
        &[
            time(),
            ("tilt", numbers(2, "tilt of the x and y planes, rad")),
            (
                "tilt_rate",
                numbers(2, "tilt rate of the x and y planes, rad/s"),
            ),
            ("yaw_rate", number("yaw rate, rad/s")),
            (
                "trackball",
                json!({"type": "array", "items": {"type": "integer"}, "minItems": 2,
                       "maxItems": 2, "description": "cumulative trackball counts x, y"}),
            ),
            (
                "status",
                integer(
                    "flags: 1 IMU ok, 2 trackball ok, 4 motors on, 8 held, 16 fallen, 32 motor timeout",
                ),
            ),
        ],
    )
}

/// `/state/x`, `/state/y`: a plane's conditioned state.
pub fn state() -> Value {
    object(
        "ballbot.PlanarState",
        &[
            time(),
            ("pos", number("ball position, m")),
            ("tilt", number("body tilt, rad")),
            ("pos_rate", number("ball speed, m/s")),
            ("tilt_rate", number("tilt rate, rad/s")),
            ("tilt_deg", number("body tilt, deg")),
        ],
    )
}

/// `/control`: what the controllers commanded.
pub fn control() -> Value {
    object(
        "ballbot.Control",
        &[
            time(),
            ("mode", string("the mode")),
            ("armed", boolean("armed")),
            (
                "u",
                numbers(
                    2,
                    "planar command x, y (feedback plus the filtered MPC input), steps/s",
                ),
            ),
            (
                "u_lqr",
                numbers(2, "planar command without the MPC input, steps/s"),
            ),
            (
                "u_mpc_raw",
                numbers(2, "MPC input as solved (held between solves), steps/s"),
            ),
            (
                "u_mpc_filtered",
                numbers(2, "MPC input after the Butterworth low-pass, steps/s"),
            ),
            ("u_yaw", number("yaw command, steps/s")),
            (
                "speed_ref",
                numbers(2, "double loop speed reference x, y, m/s"),
            ),
            ("motor", numbers(3, "motor step rates 1..3, steps/s")),
            ("motor_enable", boolean("the drivers are powered")),
        ],
    )
}

/// `/mode`: a mode change and why.
pub fn mode() -> Value {
    object(
        "ballbot.ModeChange",
        &[
            time(),
            ("from", string("mode before")),
            ("to", string("mode after")),
            ("reason", string("the command or failsafe that changed it")),
        ],
    )
}

/// `/failsafe`: a failsafe that fired.
pub fn failsafe() -> Value {
    object(
        "ballbot.Failsafe",
        &[
            time(),
            ("kind", string("what fired")),
            ("action", string("what it did")),
        ],
    )
}

/// `/excitation`: the multisine `d` during IDENTIFY.
pub fn excitation() -> Value {
    object(
        "ballbot.Excitation",
        &[
            time(),
            (
                "d",
                numbers(2, "excitation added to the speed error x, y, m/s"),
            ),
            ("recording", boolean("IDENTIFY records this tick")),
        ],
    )
}

/// `/mpc`: one plane's MPC solve.
pub fn mpc() -> Value {
    object(
        "ballbot.MpcSolve",
        &[
            time(),
            ("plane", string("x or y")),
            ("status", string("ok or failed")),
            (
                "solver",
                string("Unconstrained, LeastDistance, GoldfarbIdnani, Clarabel or Failed"),
            ),
            ("u0", number("the first input, steps/s")),
            (
                "z0",
                numbers(
                    5,
                    "predictor state [pos - hold, tilt, pos', tilt', u_prev] (the state \
                     estimate with MPC_EST > 0)",
                ),
            ),
            ("dt", number("the MPC's step, s")),
            (
                "predicted",
                json!({"type": "array", "items": {"type": "number"}, "minItems": 1,
                       "description": "the predicted position over the horizon (local frame, \
                       m): entry k at (k + 1) dt after time_us"}),
            ),
            (
                "tick_us",
                json!({"type": ["number", "null"], "description":
                       "wall time of the tick that solved (both planes), us; null in a log \
                       that must repeat for its seed (SITL at --speed max)"}),
            ),
        ],
    )
}

/// `/reference`: the position reference.
pub fn reference() -> Value {
    object(
        "ballbot.Reference",
        &[
            time(),
            (
                "reference",
                numbers(2, "TRACK's position reference x, y, m"),
            ),
            ("position_ref", numbers(2, "the position LQR holds x, y, m")),
            ("position", numbers(2, "the ball position x, y, m")),
        ],
    )
}

/// `/params`: every parameter at the start, then each change.
pub fn params() -> Value {
    object(
        "ballbot.Parameters",
        &[
            time(),
            (
                "values",
                json!({"type": "object", "additionalProperties": {"type": "number"},
                       "description": "parameter name to value"}),
            ),
            (
                "initial",
                boolean("all parameters at the start (else the changed ones)"),
            ),
        ],
    )
}

/// `/commands`: a command the core carried out or refused.
pub fn command() -> Value {
    object(
        "ballbot.Command",
        &[
            time(),
            ("name", string("what the command is")),
            ("accepted", boolean("carried out")),
            (
                "reason",
                string("why it was refused (empty when carried out)"),
            ),
            (
                "command",
                json!({"type": "object", "description":
                       "the command in full (for replay): {kind, ...its fields}"}),
            ),
        ],
    )
}

/// `/identification`: one plane's identification result.
pub fn identification() -> Value {
    object(
        "ballbot.Identification",
        &[
            time(),
            ("plane", string("x or y")),
            ("accepted", boolean("the model passed the quality gate")),
            ("reason", string("why (or why not)")),
            (
                "p",
                json!({"type": ["array", "null"], "items": {"type": "number"},
                       "description": "p1..p8 (null when no model came out)"}),
            ),
            (
                "fit_percent",
                json!({"type": ["object", "null"], "description":
                       "validation fits {tilt, pos_rate, tilt_rate}, %"}),
            ),
            (
                "result",
                json!({"type": "object", "description":
                       "the whole result, as in the run report's identification entry"}),
            ),
        ],
    )
}

/// `/log`: Foxglove's `foxglove.Log`.
pub fn foxglove_log() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "foxglove.Log",
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object", "title": "time", "description": "Timestamp of the log message",
                "properties": {
                    "sec": {"type": "integer", "minimum": 0},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}
                },
                "required": ["sec", "nsec"]
            },
            "level": {
                "title": "foxglove.LogLevel", "description": "Log level",
                "oneOf": [
                    {"title": "UNKNOWN", "const": 0}, {"title": "DEBUG", "const": 1},
                    {"title": "INFO", "const": 2}, {"title": "WARNING", "const": 3},
                    {"title": "ERROR", "const": 4}, {"title": "FATAL", "const": 5}
                ]
            },
            "message": {"type": "string", "description": "Log message"},
            "name": {"type": "string", "description": "Process or node name"},
            "file": {"type": "string", "description": "Filename"},
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"}
        },
        "required": ["timestamp", "level", "message", "name", "file", "line"]
    })
}

/// `/run`: the end of the run.
pub fn run_end() -> Value {
    object(
        "ballbot.RunEnd",
        &[time(), ("final_mode", string("the mode at the end"))],
    )
}

/// `/model`: a model installed before the run (identified ones are on `/identification`).
pub fn model() -> Value {
    object(
        "ballbot.Model",
        &[
            time(),
            ("plane", string("x or y")),
            ("source", string("params, truth or identified")),
            ("p", numbers(8, "p1..p8")),
        ],
    )
}

/// `/mission`: the mission's steps and its end.
pub fn mission() -> Value {
    object(
        "ballbot.MissionStep",
        &[
            time(),
            (
                "kind",
                json!({"enum": ["step", "end"], "description":
                "a call that changed the vehicle, or the mission's end"}),
            ),
            (
                "time",
                json!({"type": ["number", "null"], "description":
                "the mission's time when the call returned, s (null at the end)"}),
            ),
            (
                "line",
                json!({"type": ["integer", "null"], "description":
                "the script's line of the call (null at the end)"}),
            ),
            (
                "call",
                json!({"type": ["string", "null"], "description":
                "the call as written, such as mode(\"LQR\") (null at the end)"}),
            ),
            (
                "outcome",
                string(
                    "a step's ok or what went wrong; at the end: completed, \
                failed at line L, column C: why, or aborted: why",
                ),
            ),
        ],
    )
}
