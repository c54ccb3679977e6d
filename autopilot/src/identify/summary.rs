//! The Markdown summary of identifications.

use std::fmt::Write as _;

use super::{Identification, IdentifyError};

fn method_text(method: &str) -> &'static str {
    match method {
        "lines" => "the excited lines of the first period, weighted by the noise there",
        "simulation" => "the simulation error over the first period",
        _ => "an unknown method",
    }
}

/// A Markdown report: per plane the parameters (against the truth when known), the fits and
/// the excited lines.
pub fn markdown(
    results: &[(String, Result<Identification, IdentifyError>)],
    truth: Option<&[f64; 8]>,
) -> String {
    let mut out = String::from("# Identification\n\n");
    for (plane, result) in results {
        let _ = writeln!(out, "## Plane {plane}\n");
        let id = match result {
            Ok(id) => id,
            Err(e) => {
                let _ = writeln!(out, "Refused: {e}.\n");
                continue;
            }
        };
        let _ = writeln!(
            out,
            "Accepted: **{}** ({}). {} samples, {} LM iterations, {:.3} s ({:.3} s to p and its sd).\n",
            id.accepted, id.reason, id.samples, id.iterations, id.seconds, id.fit_seconds
        );
        let _ = writeln!(out, "Fitted on {}.\n", method_text(&id.method));
        out.push_str("| parameter | identified | sd | sd % | initial |");
        if truth.is_some() {
            out.push_str(" truth | error | error / sd |");
        }
        out.push('\n');
        out.push_str(if truth.is_some() {
            "|---|---|---|---|---|---|---|---|\n"
        } else {
            "|---|---|---|---|---|\n"
        });
        for i in 0..8 {
            let sigma = id.p_sigma.map(|s| s[i]);
            let _ = write!(
                out,
                "| p{} | {:.6} | {} | {} | {:.6} |",
                i + 1,
                id.p[i],
                sigma.map_or("-".into(), |s| format!("{s:.2e}")),
                sigma.map_or("-".into(), |s| format!(
                    "{:.2} %",
                    100.0 * s / id.p[i].abs()
                )),
                id.p_initial[i]
            );
            if let Some(t) = truth {
                let _ = write!(
                    out,
                    " {:.6} | {:+.2} % | {} |",
                    t[i],
                    100.0 * (id.p[i] - t[i]) / t[i],
                    sigma.map_or("-".into(), |s| format!("{:+.1}", (id.p[i] - t[i]) / s))
                );
            }
            out.push('\n');
        }
        if id.p_sigma.is_some() {
            out.push_str(
                "\nsd: the predicted standard deviation, from the estimate's covariance at the \
                 excited lines with the noise measured in the bins beside them.\n",
            );
        }
        let f = &id.fit_percent;
        let _ = writeln!(
            out,
            "\nValidation fits (tilt / pos' / tilt'): {:.1} / {:.1} / {:.1} %",
            f.tilt, f.pos_rate, f.tilt_rate
        );
        if let Some(t) = &id.fit_truth_percent {
            let _ = writeln!(
                out,
                "The true linearization on the same data: {:.1} / {:.1} / {:.1} %",
                t.tilt, t.pos_rate, t.tilt_rate
            );
        }
        out.push_str("\n| line (Hz) | measured tilt/d | model | measured pos'/d | model | measured tilt'/d | model |\n|---|---|---|---|---|---|---|\n");
        for l in &id.lines {
            let _ = writeln!(
                out,
                "| {:.2} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
                l.hz,
                l.measured[0],
                l.model[0],
                l.measured[1],
                l.model[1],
                l.measured[2],
                l.model[2]
            );
        }
        out.push('\n');
    }
    out
}
