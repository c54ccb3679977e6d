//! What the end of a run prints and writes (its links, log, report and model), and how its
//! mission's end becomes the command's result.

use std::path::Path;

use anyhow::{Context, Result};
use autopilot::Params;
use autopilot::flightlog::RecorderReport;
use autopilot::gcs::LinkReport;
use autopilot::mission::MissionReport;
use autopilot::report::{Report, ThreadFailureEntry};
use autopilot::runtime::IdentifyOutcome;

/// Prints what each ground-station link counted and what the recorder wrote, then the report's
/// summary, and writes the report (JSON, and Markdown beside it) to `path` if given.
pub fn print_run(
    links: &[LinkReport],
    log: Option<&RecorderReport>,
    report: &Report,
    path: Option<&Path>,
) -> Result<()> {
    for l in links {
        println!(
            "  ground station {}: {} frames in, {} bad, {} unsigned dropped, {} messages out",
            l.address, l.frames, l.bad_frames, l.unsigned_dropped, l.sent
        );
    }
    if let Some(l) = log {
        println!(
            "  log: {} ({} messages, {:.1} MB, {} chunks, {} samples dropped, recorder CPU {:.2} s)",
            l.path.display(),
            l.messages,
            l.bytes as f64 / 1e6,
            l.chunks,
            l.dropped,
            l.cpu_seconds
        );
    }
    write_report(report, path)
}

fn write_report(report: &Report, path: Option<&Path>) -> Result<()> {
    print!("{}", report.summary_text());
    if let Some(path) = path {
        let json = serde_json::to_string_pretty(report)?;
        std::fs::write(path, json)
            .with_context(|| format!("cannot write the report to {}", path.display()))?;
        let markdown = path.with_extension("md");
        std::fs::write(&markdown, report.markdown())
            .with_context(|| format!("cannot write the report to {}", markdown.display()))?;
        println!(
            "  report written to {} and {}",
            path.display(),
            markdown.display()
        );
    }
    Ok(())
}

/// `--save-model`: the parameters with the accepted models, or why there are none.
pub fn save_model_file(path: &Path, params: &Params, outcomes: &[IdentifyOutcome]) -> Result<()> {
    let saved = autopilot::saved_model::save_identified(path, params, outcomes)
        .with_context(|| format!("--save-model {}", path.display()))?;
    let names: Vec<_> = saved.iter().map(|p| p.name()).collect();
    println!(
        "  model of {} saved to {} (MDL_USE = 1): run with --params {} to use it",
        names.join(" and "),
        path.display(),
        path.display()
    );
    Ok(())
}

/// How a mission ended, as the command's result: a failure is an error (after the report).
/// A helper thread that failed (the recorder, a ground-station link, ...) fails the command
/// once the run is over and its report written: the robot went on, but without it.
pub fn run_result(
    mission: Option<&MissionReport>,
    thread_failures: &[ThreadFailureEntry],
) -> Result<()> {
    mission_result(mission)?;
    threads_result(thread_failures)
}

fn mission_result(mission: Option<&MissionReport>) -> Result<()> {
    match mission.map(|m| &m.end) {
        Some(missions::MissionEnd::Failed {
            message,
            line,
            column,
        }) => anyhow::bail!("the mission failed at line {line}, column {column}: {message}"),
        Some(missions::MissionEnd::Aborted(why)) => {
            eprintln!("ballbot: the mission was aborted: {why}");
            Ok(())
        }
        _ => Ok(()),
    }
}

fn threads_result(failures: &[ThreadFailureEntry]) -> Result<()> {
    match failures {
        [] => Ok(()),
        [f, rest @ ..] => anyhow::bail!(
            "at {:.3} s the {} thread failed: {}{}",
            f.t,
            f.thread,
            f.message,
            if rest.is_empty() {
                String::new()
            } else {
                format!(" ({} more in the report's thread_failures)", rest.len())
            }
        ),
    }
}
