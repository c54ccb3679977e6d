//! Commands in the log: each carried-out command in full, so `ballbot replay` can feed it to a
//! fresh core. A waypoint path (a ground station's mission or goto) is logged by name only:
//! its fields are private to the path, and a log with one cannot be replayed.

use hal::Plane;
use serde_json::{Value, json};

use crate::mode::{Command, Mode};
use crate::mpc::reference::Reference;
use crate::params::P;

fn plane_name(plane: Plane) -> &'static str {
    match plane {
        Plane::X => "x",
        Plane::Y => "y",
    }
}

/// The command as JSON: `{"kind": ..., fields}`.
pub fn to_json(command: &Command) -> Value {
    match *command {
        Command::Arm => json!({"kind": "arm"}),
        Command::Disarm => json!({"kind": "disarm"}),
        Command::SetMode(mode) => json!({"kind": "set_mode", "mode": mode.name()}),
        Command::SetParam(p, value) => {
            json!({"kind": "set_param", "name": p.spec().name, "value": value})
        }
        Command::SetPositionRef(plane, at) => {
            json!({"kind": "set_position_ref", "plane": plane_name(plane), "at": at})
        }
        Command::SetReference(reference) => reference_json(&reference),
        Command::FlyPath(_) => json!({"kind": "fly_path"}),
        Command::GcsHeartbeat => json!({"kind": "gcs_heartbeat"}),
        Command::Terminate => json!({"kind": "terminate"}),
    }
}

fn reference_json(reference: &Reference) -> Value {
    match *reference {
        Reference::Hold { at } => json!({"kind": "set_reference", "reference": "hold", "at": at}),
        Reference::SmoothStep {
            axis,
            from,
            distance,
            start,
            duration,
        } => json!({"kind": "set_reference", "reference": "smooth_step",
                    "axis": plane_name(axis), "from": from, "distance": distance,
                    "start": start, "duration": duration}),
        Reference::Waypoints(_) => json!({"kind": "set_reference", "reference": "waypoints"}),
        Reference::Circle {
            from,
            radius,
            period,
            start,
        } => json!({"kind": "set_reference", "reference": "circle", "from": from,
                    "radius": radius, "period": period, "start": start}),
        Reference::FigureEight {
            from,
            size,
            period,
            start,
        } => json!({"kind": "set_reference", "reference": "figure_eight", "from": from,
                    "size": size, "period": period, "start": start}),
    }
}

fn field<'a>(v: &'a Value, name: &str) -> Result<&'a Value, String> {
    v.get(name).ok_or_else(|| format!("no `{name}` in {v}"))
}

fn number(v: &Value, name: &str) -> Result<f64, String> {
    field(v, name)?
        .as_f64()
        .ok_or_else(|| format!("`{name}` is not a number in {v}"))
}

fn text<'a>(v: &'a Value, name: &str) -> Result<&'a str, String> {
    field(v, name)?
        .as_str()
        .ok_or_else(|| format!("`{name}` is not a string in {v}"))
}

fn point(v: &Value, name: &str) -> Result<[f64; 2], String> {
    let a = field(v, name)?
        .as_array()
        .filter(|a| a.len() == 2)
        .ok_or_else(|| format!("`{name}` is not a pair in {v}"))?;
    match (a[0].as_f64(), a[1].as_f64()) {
        (Some(x), Some(y)) => Ok([x, y]),
        _ => Err(format!("`{name}` is not a pair of numbers in {v}")),
    }
}

fn plane(v: &Value, name: &str) -> Result<Plane, String> {
    match text(v, name)? {
        "x" => Ok(Plane::X),
        "y" => Ok(Plane::Y),
        other => Err(format!("`{other}` is not a plane")),
    }
}

/// The command of its JSON.
///
/// # Errors
/// What is missing or wrong, or that the command was not logged in full (a waypoint path).
pub fn from_json(v: &Value) -> Result<Command, String> {
    Ok(match text(v, "kind")? {
        "arm" => Command::Arm,
        "disarm" => Command::Disarm,
        "set_mode" => {
            let name = text(v, "mode")?;
            let mode = Mode::ALL
                .into_iter()
                .find(|m| m.name() == name)
                .ok_or_else(|| format!("`{name}` is not a mode"))?;
            Command::SetMode(mode)
        }
        "set_param" => {
            let name = text(v, "name")?;
            let p = P::from_name(name).ok_or_else(|| format!("`{name}` is not a parameter"))?;
            Command::SetParam(p, number(v, "value")?)
        }
        "set_position_ref" => Command::SetPositionRef(plane(v, "plane")?, number(v, "at")?),
        "set_reference" => Command::SetReference(match text(v, "reference")? {
            "hold" => Reference::Hold {
                at: point(v, "at")?,
            },
            "smooth_step" => Reference::SmoothStep {
                axis: plane(v, "axis")?,
                from: point(v, "from")?,
                distance: number(v, "distance")?,
                start: number(v, "start")?,
                duration: number(v, "duration")?,
            },
            "circle" => Reference::Circle {
                from: point(v, "from")?,
                radius: number(v, "radius")?,
                period: number(v, "period")?,
                start: number(v, "start")?,
            },
            "figure_eight" => Reference::FigureEight {
                from: point(v, "from")?,
                size: number(v, "size")?,
                period: number(v, "period")?,
                start: number(v, "start")?,
            },
            other => return Err(format!("a `{other}` reference is not logged in full")),
        }),
        "gcs_heartbeat" => Command::GcsHeartbeat,
        "terminate" => Command::Terminate,
        other => return Err(format!("a `{other}` command is not logged in full")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_round_trip() {
        let commands = [
            Command::Arm,
            Command::Disarm,
            Command::SetMode(Mode::Track),
            Command::SetParam(P::LQR_R, 2.5e-4),
            Command::SetPositionRef(Plane::Y, 0.2),
            Command::SetReference(Reference::SmoothStep {
                axis: Plane::Y,
                from: [0.1, -0.2],
                distance: 0.2,
                start: 31.25,
                duration: 3.0,
            }),
            Command::SetReference(Reference::Circle {
                from: [0.0, 0.0],
                radius: 0.3,
                period: 20.0,
                start: 1.0,
            }),
            Command::Terminate,
        ];
        for command in commands {
            let text = to_json(&command).to_string();
            let back = from_json(&serde_json::from_str(&text).unwrap()).unwrap();
            assert_eq!(back, command, "{text}");
        }
    }
}
