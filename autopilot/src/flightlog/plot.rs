//! `ballbot log plot`: the paper's figures from a flight log, as PNG and SVG: y and its
//! reference over time with the settling band, the x-y path against the reference path, u_mpc
//! raw against filtered, the tilt over time, and (through [`crate::identify::write_plots`]) the
//! identification fit on the validation data.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::Value;

use super::{FlightLog, LogError};

/// The settling band around the final reference, m (the paper's 1 cm).
pub const SETTLING_BAND: f64 = 0.01;

/// Points per series at most (the rest are thinned evenly: an SVG stays small).
const MAX_POINTS: usize = 4000;

/// One line of a chart.
struct Series {
    name: &'static str,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

/// A chart: a title, axis names, lines and an optional horizontal band.
struct Chart {
    title: String,
    x_label: &'static str,
    y_label: &'static str,
    series: Vec<Series>,
    band: Option<(f64, f64)>,
    /// Same scale on both axes (a path in the plane).
    equal_axes: bool,
}

fn thin(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let step = points.len().div_ceil(MAX_POINTS).max(1);
    points.into_iter().step_by(step).collect()
}

fn bounds(chart: &Chart) -> Option<((f64, f64), (f64, f64))> {
    let all = chart.series.iter().flat_map(|s| &s.points);
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in all {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if let Some((lo, hi)) = chart.band {
        y0 = y0.min(lo);
        y1 = y1.max(hi);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        return None;
    }
    let pad = |a: f64, b: f64| {
        let span = (b - a).abs().max(1e-6);
        (a - 0.05 * span, b + 0.05 * span)
    };
    let (mut xr, mut yr) = (pad(x0, x1), pad(y0, y1));
    if chart.equal_axes {
        let half = 0.5 * (xr.1 - xr.0).max(yr.1 - yr.0);
        let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
        xr = (cx - half, cx + half);
        yr = (cy - half, cy + half);
    }
    Some((xr, yr))
}

fn paint<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart) -> Result<(), String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let ((x0, x1), (y0, y1)) = bounds(chart).ok_or("no finite point to draw")?;
    let mut ctx = ChartBuilder::on(root)
        .caption(&chart.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    ctx.configure_mesh()
        .x_desc(chart.x_label)
        .y_desc(chart.y_label)
        .draw()
        .map_err(|x| e(&x))?;
    if let Some((lo, hi)) = chart.band {
        ctx.draw_series(std::iter::once(Rectangle::new(
            [(x0, lo), (x1, hi)],
            RGBColor(200, 230, 200).mix(0.6).filled(),
        )))
        .map_err(|x| e(&x))?
        .label("settling band")
        .legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 5), (x + 16, y + 5)],
                RGBColor(200, 230, 200).filled(),
            )
        });
    }
    for s in &chart.series {
        let color = s.color;
        ctx.draw_series(LineSeries::new(
            s.points.iter().copied(),
            color.stroke_width(2),
        ))
        .map_err(|x| e(&x))?
        .label(s.name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
    }
    ctx.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|x| e(&x))?;
    Ok(())
}

fn draw(path: &Path, chart: &Chart) -> Result<(), LogError> {
    let failed = |what: String| LogError::Format {
        path: path.to_path_buf(),
        what: format!("cannot draw: {what}"),
    };
    let size = if chart.equal_axes {
        (800, 800)
    } else {
        (1000, 500)
    };
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        paint(&root, chart).map_err(failed)?;
        root.present().map_err(|e| failed(e.to_string()))
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        paint(&root, chart).map_err(failed)?;
        root.present().map_err(|e| failed(e.to_string()))
    }
}

fn num(v: &Value, key: &str, i: Option<usize>) -> f64 {
    let x = v.get(key);
    let x = match i {
        Some(i) => x.and_then(|a| a.get(i)),
        None => x,
    };
    x.and_then(Value::as_f64).unwrap_or(f64::NAN)
}

/// The charts a log has data for, by file stem.
fn charts(log: &FlightLog) -> Result<Vec<(&'static str, Chart)>, LogError> {
    let mut out = Vec::new();
    let reference = log.topic_json("/reference")?;
    if !reference.is_empty() {
        let final_ref = reference
            .last()
            .map_or(0.0, |(_, m)| num(m, "reference", Some(1)));
        out.push((
            "y_reference",
            Chart {
                title: "TRACK: ball position y and its reference".into(),
                x_label: "vehicle time [s]",
                y_label: "y [m]",
                series: vec![
                    Series {
                        name: "reference",
                        color: RED,
                        points: thin(
                            reference
                                .iter()
                                .map(|(t, m)| (*t, num(m, "reference", Some(1))))
                                .collect(),
                        ),
                    },
                    Series {
                        name: "y",
                        color: BLUE,
                        points: thin(
                            reference
                                .iter()
                                .map(|(t, m)| (*t, num(m, "position", Some(1))))
                                .collect(),
                        ),
                    },
                ],
                band: Some((final_ref - SETTLING_BAND, final_ref + SETTLING_BAND)),
                equal_axes: false,
            },
        ));
        out.push((
            "xy_path",
            Chart {
                title: "TRACK: x-y path against the reference path".into(),
                x_label: "x [m]",
                y_label: "y [m]",
                series: vec![
                    Series {
                        name: "reference path",
                        color: RED,
                        points: thin(
                            reference
                                .iter()
                                .map(|(_, m)| {
                                    (num(m, "reference", Some(0)), num(m, "reference", Some(1)))
                                })
                                .collect(),
                        ),
                    },
                    Series {
                        name: "ball",
                        color: BLUE,
                        points: thin(
                            reference
                                .iter()
                                .map(|(_, m)| {
                                    (num(m, "position", Some(0)), num(m, "position", Some(1)))
                                })
                                .collect(),
                        ),
                    },
                ],
                band: None,
                equal_axes: true,
            },
        ));
        let track_from = reference.first().map_or(0.0, |(t, _)| *t);
        let control: Vec<(f64, Value)> = log
            .topic_json("/control")?
            .into_iter()
            .filter(|(t, _)| *t >= track_from)
            .collect();
        out.push((
            "u_mpc",
            Chart {
                title: "TRACK: u_mpc of the y plane, raw and filtered".into(),
                x_label: "vehicle time [s]",
                y_label: "u_mpc [steps/s]",
                series: vec![
                    Series {
                        name: "raw",
                        color: RGBColor(150, 150, 150),
                        points: thin(
                            control
                                .iter()
                                .map(|(t, m)| (*t, num(m, "u_mpc_raw", Some(1))))
                                .collect(),
                        ),
                    },
                    Series {
                        name: "filtered",
                        color: BLUE,
                        points: thin(
                            control
                                .iter()
                                .map(|(t, m)| (*t, num(m, "u_mpc_filtered", Some(1))))
                                .collect(),
                        ),
                    },
                ],
                band: None,
                equal_axes: false,
            },
        ));
    }
    let tilt_x = log.topic_json("/state/x")?;
    let tilt_y = log.topic_json("/state/y")?;
    if !tilt_y.is_empty() {
        out.push((
            "tilt",
            Chart {
                title: "tilt over time".into(),
                x_label: "vehicle time [s]",
                y_label: "tilt [deg]",
                series: vec![
                    Series {
                        name: "x plane",
                        color: RGBColor(0, 150, 0),
                        points: thin(
                            tilt_x
                                .iter()
                                .map(|(t, m)| (*t, num(m, "tilt_deg", None)))
                                .collect(),
                        ),
                    },
                    Series {
                        name: "y plane",
                        color: BLUE,
                        points: thin(
                            tilt_y
                                .iter()
                                .map(|(t, m)| (*t, num(m, "tilt_deg", None)))
                                .collect(),
                        ),
                    },
                ],
                band: None,
                equal_axes: false,
            },
        ));
    }
    Ok(out)
}

/// Writes every figure the log has data for into `dir` (PNG and SVG); the files written.
///
/// # Errors
/// [`LogError`] when the folder cannot be made or a figure cannot be drawn.
pub fn write_figures(log: &FlightLog, dir: &Path) -> Result<Vec<PathBuf>, LogError> {
    std::fs::create_dir_all(dir).map_err(|error| LogError::Io {
        path: dir.to_path_buf(),
        error,
    })?;
    let mut written = Vec::new();
    for (stem, chart) in charts(log)? {
        for ext in ["png", "svg"] {
            let path = dir.join(format!("{stem}.{ext}"));
            draw(&path, &chart)?;
            written.push(path);
        }
    }
    Ok(written)
}
