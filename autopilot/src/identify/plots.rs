//! The paper's figures for an identification: measured against simulated outputs over the
//! validation period (its model-output figure), and the magnitudes at the excited lines.
//! PNG or SVG by the file's extension.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::closed_loop::Outputs;
use super::experiment::{Experiment, PlaneRecord};
use super::{Identification, LineCheck, validation_outputs};

/// Why a plot was not written.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

/// Writes the identification's figures into `dir`: `identification_{plane}_fit.{ext}` (the
/// first 20 s of the validation period), `identification_{plane}_parameters.{ext}` (each p's
/// predicted standard deviation) and `identification_{plane}_lines.{ext}`.
///
/// # Errors
/// [`PlotError`].
pub fn write_plots(
    dir: &std::path::Path,
    ext: &str,
    experiment: &Experiment,
    record: &PlaneRecord,
    id: &Identification,
) -> Result<Vec<std::path::PathBuf>, PlotError> {
    let mut written = Vec::new();
    if let Some((measured, simulated)) = validation_outputs(experiment, record, id) {
        let n = ((20.0 / experiment.ts) as usize).min(measured.len());
        let path = dir.join(format!("identification_{}_fit.{ext}", id.plane));
        let title = format!(
            "plane {}: measured vs model on validation data (fits {:.1} / {:.1} / {:.1} %)",
            id.plane, id.fit_percent.tilt, id.fit_percent.pos_rate, id.fit_percent.tilt_rate
        );
        plot_fit(
            &path,
            &title,
            &measured[..n],
            &simulated[..n],
            experiment.ts,
        )?;
        written.push(path);
    }
    if let Some(sigma) = &id.p_sigma {
        let path = dir.join(format!("identification_{}_parameters.{ext}", id.plane));
        let worst = (0..8)
            .map(|i| 100.0 * sigma[i] / id.p[i].abs())
            .fold(0.0, f64::max);
        let title = format!(
            "plane {}: predicted standard deviation of p1..p8 (largest {worst:.2} %)",
            id.plane
        );
        plot_parameters(&path, &title, &id.p, sigma)?;
        written.push(path);
    }
    let path = dir.join(format!("identification_{}_lines.{ext}", id.plane));
    plot_lines(
        &path,
        &format!("plane {}: response to d at the excited lines", id.plane),
        &id.lines,
    )?;
    written.push(path);
    Ok(written)
}

fn failed(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Draws with `$paint(&root, ...)` on an SVG or PNG drawing area, by the file's extension.
macro_rules! draw {
    ($path:expr, $size:expr, $paint:ident ( $($arg:expr),* )) => {{
        let path: &Path = $path;
        if path.extension().is_some_and(|e| e == "svg") {
            let root = SVGBackend::new(path, $size).into_drawing_area();
            $paint(&root, $($arg),*).map_err(|e| failed(path, e))?;
            root.present().map_err(|e| failed(path, e))
        } else {
            let root = BitMapBackend::new(path, $size).into_drawing_area();
            $paint(&root, $($arg),*).map_err(|e| failed(path, e))?;
            root.present().map_err(|e| failed(path, e))
        }
    }};
}

const CHANNELS: [(&str, f64); 3] = [
    ("tilt [deg]", 57.29577951308232),
    ("ball speed [cm/s]", 100.0),
    ("tilt rate [deg/s]", 57.29577951308232),
];

fn fit_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    measured: &[Outputs],
    simulated: &[Outputs],
    ts: f64,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(30);
    top.titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let panels = body.split_evenly((3, 1));
    for (c, panel) in panels.iter().enumerate() {
        let (name, scale) = CHANNELS[c];
        let m: Vec<(f64, f64)> = measured
            .iter()
            .enumerate()
            .map(|(k, v)| (k as f64 * ts, v[c] * scale))
            .collect();
        let s: Vec<(f64, f64)> = simulated
            .iter()
            .enumerate()
            .map(|(k, v)| (k as f64 * ts, v[c] * scale))
            .collect();
        let lo = m
            .iter()
            .chain(&s)
            .map(|p| p.1)
            .fold(f64::INFINITY, f64::min);
        let hi = m
            .iter()
            .chain(&s)
            .map(|p| p.1)
            .fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.05 * (hi - lo).max(1e-9);
        let t_end = measured.len() as f64 * ts;
        let mut chart = ChartBuilder::on(panel)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(name)
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(m, BLUE.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label("measured")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(s, RED.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label("model (simulated from d)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Measured against simulated outputs (tilt, ball speed, tilt rate), one panel each.
///
/// # Errors
/// [`PlotError`] when the file cannot be drawn.
pub fn plot_fit(
    path: &Path,
    title: &str,
    measured: &[Outputs],
    simulated: &[Outputs],
    ts: f64,
) -> Result<(), PlotError> {
    draw!(
        path,
        (1200, 900),
        fit_panels(title, measured, simulated, ts)
    )
}

fn line_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    lines: &[LineCheck],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(30);
    top.titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let panels = body.split_evenly((1, 3));
    let names = [
        "|tilt / d| [rad s/m]",
        "|speed / d|",
        "|tilt rate / d| [rad/m]",
    ];
    for (c, panel) in panels.iter().enumerate() {
        let values: Vec<f64> = lines
            .iter()
            .flat_map(|l| [l.measured[c], l.model[c]])
            .collect();
        let lo = values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .max(1e-9)
            * 0.5;
        let hi = values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .max(1e-9)
            * 2.0;
        let mut chart = ChartBuilder::on(panel)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d((0.3f64..8.0f64).log_scale(), (lo..hi).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc(names[c])
            .y_label_formatter(&|v| format!("{v:.3}"))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                lines
                    .iter()
                    .map(|l| Circle::new((l.hz, l.measured[c]), 5, BLUE.filled())),
            )
            .map_err(|e| e.to_string())?
            .label("measured")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE.filled()));
        chart
            .draw_series(
                lines
                    .iter()
                    .map(|l| Cross::new((l.hz, l.model[c]), 6, RED.stroke_width(2))),
            )
            .map_err(|e| e.to_string())?
            .label("model")
            .legend(|(x, y)| Cross::new((x + 10, y), 4, RED));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The magnitude from `d` to each channel at the excited lines, measured and modelled.
///
/// # Errors
/// [`PlotError`] when the file cannot be drawn.
pub fn plot_lines(path: &Path, title: &str, lines: &[LineCheck]) -> Result<(), PlotError> {
    draw!(path, (1200, 450), line_panels(title, lines))
}

fn parameter_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    p: &[f64; 8],
    sigma: &[f64; 8],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let relative: Vec<f64> = (0..8).map(|i| 100.0 * sigma[i] / p[i].abs()).collect();
    let top = relative.iter().copied().fold(0.0, f64::max).max(1e-6) * 2.4;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(0.5f64..8.5f64, -top..top)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_labels(8)
        .x_label_formatter(&|v| format!("p{}", v.round() as i64))
        .y_desc("p - identified [% of |p|]")
        .y_label_formatter(&|v| format!("{v:.1}"))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, style, label) in [
        (2.0, BLUE.mix(0.35).stroke_width(8), "±2 sd"),
        (1.0, BLUE.stroke_width(3), "±1 sd"),
    ] {
        chart
            .draw_series(relative.iter().enumerate().map(|(i, r)| {
                ErrorBar::new_vertical((i + 1) as f64, -k * r, 0.0, k * r, style, 12)
            }))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The identified parameters' predicted standard deviations, each relative to its value, as
/// error bars (±1 and ±2 sd).
///
/// # Errors
/// [`PlotError`] when the file cannot be drawn.
pub fn plot_parameters(
    path: &Path,
    title: &str,
    p: &[f64; 8],
    sigma: &[f64; 8],
) -> Result<(), PlotError> {
    draw!(path, (900, 500), parameter_panel(title, p, sigma))
}
