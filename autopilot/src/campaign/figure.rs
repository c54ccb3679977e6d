//! The campaign's figure: the error of each `p` across plants, one column of dots per
//! parameter (a strip plot), its median as a bar, the 5 % goal as dashed lines. A dot is red
//! when that parameter missed its plant's goal. PNG or SVG by the file's extension.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::goal::GOAL_MAIN;
use super::outcome::IdentificationResult;
use crate::identify::plots::PlotError;

fn failed(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// One dot: parameter `k`, plant `index`, error percent, whether it missed the goal.
struct Dot {
    k: usize,
    index: usize,
    error: f64,
    missed: bool,
}

fn dots(ids: &[(usize, &IdentificationResult)]) -> Vec<Dot> {
    let mut out = Vec::new();
    for (index, id) in ids {
        for k in 0..8 {
            let name = format!("p{}", k + 1);
            out.push(Dot {
                k,
                index: *index,
                error: id.error_percent[k],
                missed: id.misses.iter().any(|m| m.parameter == name),
            });
        }
    }
    out.retain(|d| d.error.is_finite());
    out
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

fn paint<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    dots: &[Dot],
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let goal = 100.0 * GOAL_MAIN;
    let reach = dots
        .iter()
        .map(|d| d.error.abs())
        .fold(1.2 * goal, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5f64..8.5f64, -reach..reach)
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(8)
        .x_label_formatter(&|x| {
            let k = x.round();
            if (x - k).abs() < 1e-6 && (1.0..=8.0).contains(&k) {
                format!("p{k}")
            } else {
                String::new()
            }
        })
        .x_desc("parameter")
        .y_desc("error against the plant's own linearization [%]")
        .draw()
        .map_err(e)?;
    for level in [-goal, goal] {
        let series = chart
            .draw_series(DashedLineSeries::new(
                [(0.5, level), (8.5, level)],
                6,
                4,
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(e)?;
        if level > 0.0 {
            series
                .label("5 % goal (15 % for an A entry under a tenth of its row's largest)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
        }
    }
    // A fixed spread of each column's dots by plant index (deterministic, no overlap in a row).
    let offset = |index: usize| ((index % 11) as f64 - 5.0) * 0.035;
    for (missed, colour) in [(false, BLUE), (true, RED)] {
        let series = chart
            .draw_series(dots.iter().filter(|d| d.missed == missed).map(|d| {
                Circle::new(
                    (d.k as f64 + 1.0 + offset(d.index), d.error),
                    3,
                    colour.mix(0.8).filled(),
                )
            }))
            .map_err(e)?;
        series
            .label(if missed {
                "a plant outside its goal"
            } else {
                "a plant within its goal"
            })
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
    }
    for k in 0..8 {
        // The median of the column, a bar.
        if let Some(m) = median(dots.iter().filter(|d| d.k == k).map(|d| d.error).collect()) {
            let x = k as f64 + 1.0;
            chart
                .draw_series(LineSeries::new(
                    [(x - 0.3, m), (x + 0.3, m)],
                    BLACK.stroke_width(2),
                ))
                .map_err(e)?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    Ok(())
}

/// Draws the error of each `p` across plants (`ids`: plant index and its identification).
///
/// # Errors
/// [`PlotError`] when the file cannot be drawn.
pub fn plot_errors(
    path: &Path,
    title: &str,
    ids: &[(usize, &IdentificationResult)],
) -> Result<(), PlotError> {
    let dots = dots(ids);
    let size = (1100, 650);
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        paint(&root, title, &dots).map_err(|e| failed(path, e))?;
        root.present().map_err(|e| failed(path, e))
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        paint(&root, title, &dots).map_err(|e| failed(path, e))?;
        root.present().map_err(|e| failed(path, e))
    }
}
