//! `ballbot log export`: one channel as JSON lines (each message as it is in the log) or CSV
//! (nested fields flattened: `tilt.0`, `fit_percent.tilt`), with the vehicle time first.

use std::io::Write;

use serde_json::Value;

use super::{FlightLog, LogError};

/// Writes every message of `topic` to `out`.
///
/// # Errors
/// [`LogError::Format`] when the log has no such topic (the error lists the topics it has) or a
/// message is not JSON; [`LogError::Io`] when `out` fails.
pub fn export(
    log: &FlightLog,
    topic: &str,
    csv: bool,
    out: &mut dyn Write,
) -> Result<usize, LogError> {
    let messages = log.topic_json(topic)?;
    if messages.is_empty() {
        let mut topics: Vec<&str> = log.messages.iter().map(|m| m.topic()).collect();
        topics.sort_unstable();
        topics.dedup();
        return Err(LogError::Format {
            path: log.path.clone(),
            what: format!(
                "no messages on `{topic}` (the log has {})",
                topics.join(", ")
            ),
        });
    }
    let io = |error| LogError::Io {
        path: "(output)".into(),
        error,
    };
    if !csv {
        for (_, m) in &messages {
            writeln!(out, "{m}").map_err(io)?;
        }
        return Ok(messages.len());
    }
    let rows: Vec<Vec<(String, String)>> = messages
        .iter()
        .map(|(t, m)| {
            let mut row = vec![("t_s".to_string(), format!("{t:.6}"))];
            flatten("", m, &mut row);
            row
        })
        .collect();
    let mut columns: Vec<String> = Vec::new();
    for row in &rows {
        for (key, _) in row {
            if !columns.contains(key) {
                columns.push(key.clone());
            }
        }
    }
    writeln!(
        out,
        "{}",
        columns
            .iter()
            .map(|c| quote(c))
            .collect::<Vec<_>>()
            .join(",")
    )
    .map_err(io)?;
    for row in &rows {
        let cells: Vec<String> = columns
            .iter()
            .map(|c| {
                row.iter()
                    .find(|(k, _)| k == c)
                    .map_or(String::new(), |(_, v)| quote(v))
            })
            .collect();
        writeln!(out, "{}", cells.join(",")).map_err(io)?;
    }
    Ok(rows.len())
}

fn flatten(prefix: &str, value: &Value, row: &mut Vec<(String, String)>) {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                flatten(&key(k), v, row);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                flatten(&key(&i.to_string()), v, row);
            }
        }
        Value::String(s) => row.push((prefix.to_string(), s.clone())),
        Value::Null => row.push((prefix.to_string(), String::new())),
        other => row.push((prefix.to_string(), other.to_string())),
    }
}

fn quote(cell: &str) -> String {
    if cell.contains([',', '"', '\n']) {
        format!("\"{}\"", cell.replace('"', "\"\""))
    } else {
        cell.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_fields_flatten_to_columns() {
        let mut row = Vec::new();
        let v: Value = serde_json::json!({"a": [1.5, 2], "b": {"c": "x,y"}, "d": null});
        flatten("", &v, &mut row);
        let keys: Vec<_> = row.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["a.0", "a.1", "b.c", "d"]);
        assert_eq!(quote("x,y"), "\"x,y\"");
    }
}
