//! `ballbot log info`: what a log holds, in a few lines: the run, its duration, the channels
//! with their message counts and rates, the mode timeline, failsafes, identification results and
//! the commands that made up the mission.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde_json::Value;

use super::{FlightLog, LogError};

fn text(v: &Value, key: &str) -> String {
    v.get(key)
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_string()
}

/// The summary of a log.
///
/// # Errors
/// [`LogError`] when one of our messages is not JSON.
pub fn summary(log: &FlightLog) -> Result<String, LogError> {
    let mut out = String::new();
    let _ = writeln!(out, "{} ({} bytes)", log.path.display(), log.bytes);
    if let Some(why) = &log.torn {
        let _ = writeln!(
            out,
            "  not finished: it ends in a torn record ({why}); every whole chunk before it is \
             read. `ballbot log recover` rewrites it as a finished file."
        );
    } else if !log.finished {
        let _ = writeln!(out, "  not finished (no summary section at its end)");
    }
    if let Some(run) = log.metadata.get("run") {
        let fields: Vec<String> = run.iter().map(|(k, v)| format!("{k} {v}")).collect();
        let _ = writeln!(out, "  run: {}", fields.join(", "));
    }
    let (first, last) = log.span().unwrap_or((0.0, 0.0));
    let duration = last - first;
    let _ = writeln!(
        out,
        "  vehicle time {first:.3} s to {last:.3} s: {duration:.3} s, {} messages",
        log.messages.len()
    );
    let mut counts: BTreeMap<&str, (u64, &str, &str)> = BTreeMap::new();
    for m in &log.messages {
        let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        counts
            .entry(m.topic())
            .or_insert((0, schema, &m.channel.message_encoding))
            .0 += 1;
    }
    let _ = writeln!(out, "  channels:");
    for (topic, (n, schema, encoding)) in &counts {
        let rate = if duration > 0.0 {
            *n as f64 / duration
        } else {
            0.0
        };
        let _ = writeln!(
            out,
            "    {topic:<16} {n:>8} messages {rate:>8.1} /s  {encoding} {schema}"
        );
    }
    let _ = writeln!(out, "  modes:");
    for (t, m) in log.topic_json("/mode")? {
        let reason = text(&m, "reason");
        let _ = writeln!(
            out,
            "    {t:>9.3} s  {} -> {}{}",
            text(&m, "from"),
            text(&m, "to"),
            if reason.is_empty() {
                String::new()
            } else {
                format!("  ({reason})")
            }
        );
    }
    let failsafes = log.topic_json("/failsafe")?;
    let _ = writeln!(
        out,
        "  failsafes: {}",
        if failsafes.is_empty() { "none" } else { "" }
    );
    for (t, m) in failsafes {
        let _ = writeln!(
            out,
            "    {t:>9.3} s  {}: {}",
            text(&m, "kind"),
            text(&m, "action")
        );
    }
    let ids = log.topic_json("/identification")?;
    let _ = writeln!(
        out,
        "  identification: {}",
        if ids.is_empty() { "none" } else { "" }
    );
    for (t, m) in ids {
        let accepted = m.get("accepted").and_then(Value::as_bool).unwrap_or(false);
        let p = m
            .get("p")
            .and_then(Value::as_array)
            .map(|p| {
                p.iter()
                    .map(|v| format!("{:.4}", v.as_f64().unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
                    .join(", ")
            })
            .unwrap_or_else(|| "none".into());
        let fits = m
            .get("fit_percent")
            .filter(|f| f.is_object())
            .map(|f| {
                let get = |k: &str| f.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
                format!(
                    "fits {:.1} / {:.1} / {:.1} %",
                    get("tilt"),
                    get("pos_rate"),
                    get("tilt_rate")
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "    {t:>9.3} s  {}: {} {fits}, p = [{p}]",
            text(&m, "plane"),
            if accepted { "accepted" } else { "refused" },
        );
    }
    let steps = log.topic_json("/mission")?;
    if !steps.is_empty() {
        let _ = writeln!(out, "  mission steps:");
    }
    for (t, m) in steps {
        match m.get("line").and_then(Value::as_u64) {
            Some(line) => {
                let _ = writeln!(
                    out,
                    "    {t:>9.3} s  line {line}: {}  {}",
                    text(&m, "call"),
                    text(&m, "outcome")
                );
            }
            None => {
                let _ = writeln!(out, "    {t:>9.3} s  the mission {}", text(&m, "outcome"));
            }
        }
    }
    let commands = log.topic_json("/commands")?;
    let _ = writeln!(out, "  commands carried out:");
    for (t, m) in commands {
        if m.get("accepted").and_then(Value::as_bool) == Some(true) {
            let detail = m.get("command").map(Value::to_string).unwrap_or_default();
            let _ = writeln!(out, "    {t:>9.3} s  {}  {detail}", text(&m, "name"));
        }
    }
    Ok(out)
}
