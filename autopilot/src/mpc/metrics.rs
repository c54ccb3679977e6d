//! How well TRACK followed its reference: settling, overshoot, tilt and error of a step;
//! cross-track error along a closed path; drift while holding.

use serde::Serialize;

use super::reference::Reference;

/// One TRACK sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackSample {
    /// Vehicle time, s.
    pub t: f64,
    /// Position (x, y), m.
    pub position: [f64; 2],
    /// |tilt| of either plane, deg (the plant's own in SITL).
    pub tilt_deg: f64,
    /// Ball speed per plane (x, y), m/s (the plant's own in SITL).
    pub speed: [f64; 2],
}

/// The report's `tracking` entry.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct TrackingReport {
    /// smooth-step, waypoints, circle, figure-eight or hold.
    pub kind: String,
    /// The moving axis (steps).
    pub axis: Option<String>,
    /// Step distance, path length (waypoints), radius (circle) or half-width (figure-eight), m.
    pub distance_m: f64,
    /// From the start of the transition until within 1 cm for good, s (steps).
    pub settle_s: Option<f64>,
    /// Past the target, percent of the distance (steps).
    pub overshoot_percent: Option<f64>,
    /// Largest |tilt| while tracking, deg.
    pub max_abs_tilt_deg: f64,
    /// Largest ball speed while tracking (magnitude over both planes), m/s.
    pub max_speed_mps: f64,
    /// Largest ball speed of either plane (what `MPC_SPEED_MAX` bounds), m/s.
    #[serde(default)]
    pub max_plane_speed_mps: f64,
    /// RMS of the distance to the reference position (steps, hold) or to the path (closed
    /// paths, over one lap), m.
    pub rms_error_m: f64,
    /// Largest such distance, m.
    pub max_error_m: f64,
    /// Distance from the reference at the last sample (where a path ends and holds), m; along
    /// the moving axis for a step (the other plane may have no model and keep the double loop).
    pub final_error_m: Option<f64>,
}

fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let s = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - s * dx).powi(2) + (p[1] - a[1] - s * dy).powi(2)).sqrt()
}

/// Measures a TRACK run against its reference; `origin` is where TRACK started.
pub fn measure(reference: &Reference, origin: [f64; 2], samples: &[TrackSample]) -> TrackingReport {
    let rel = |s: &TrackSample| [s.position[0] - origin[0], s.position[1] - origin[1]];
    let distance =
        |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let mut report = TrackingReport {
        kind: String::new(),
        axis: None,
        distance_m: 0.0,
        settle_s: None,
        overshoot_percent: None,
        max_abs_tilt_deg: samples.iter().map(|s| s.tilt_deg).fold(0.0, f64::max),
        max_speed_mps: samples
            .iter()
            .map(|s| s.speed[0].hypot(s.speed[1]))
            .fold(0.0, f64::max),
        max_plane_speed_mps: samples
            .iter()
            .map(|s| s.speed[0].abs().max(s.speed[1].abs()))
            .fold(0.0, f64::max),
        rms_error_m: 0.0,
        max_error_m: 0.0,
        final_error_m: samples.last().map(|s| match *reference {
            Reference::SmoothStep { axis, .. } => {
                let i = axis.index();
                (rel(s)[i] - reference.at(s.t)[i]).abs()
            }
            _ => distance(rel(s), reference.at(s.t)),
        }),
    };
    let errors: Vec<f64> = match *reference {
        Reference::Hold { .. } | Reference::SmoothStep { .. } => {
            // Distance to where the reference is at each moment.
            samples
                .iter()
                .map(|s| distance(rel(s), reference.at(s.t)))
                .collect()
        }
        Reference::Waypoints(ref path) => {
            // Cross-track: distance to the nearest leg, from leaving the start to the end.
            samples
                .iter()
                .filter(|s| s.t >= reference.start() && s.t <= reference.end())
                .map(|s| {
                    path.legs()
                        .map(|(a, b)| distance_to_segment(rel(s), a, b))
                        .fold(f64::INFINITY, f64::min)
                })
                .collect()
        }
        Reference::Circle { start, .. } | Reference::FigureEight { start, .. } => {
            // Cross-track: distance to the path, sampled finely over one lap.
            let end = reference.end();
            let path: Vec<[f64; 2]> = (0..=2000)
                .map(|k| reference.at(start + (end - start) * k as f64 / 2000.0))
                .collect();
            samples
                .iter()
                .filter(|s| s.t >= start && s.t <= end)
                .map(|s| {
                    let p = rel(s);
                    path.windows(2)
                        .map(|w| distance_to_segment(p, w[0], w[1]))
                        .fold(f64::INFINITY, f64::min)
                })
                .collect()
        }
    };
    report.rms_error_m =
        (errors.iter().map(|v| v * v).sum::<f64>() / errors.len().max(1) as f64).sqrt();
    report.max_error_m = errors.iter().copied().fold(0.0, f64::max);
    match *reference {
        Reference::Hold { .. } => report.kind = "hold".into(),
        Reference::SmoothStep {
            axis,
            from,
            distance,
            start,
            ..
        } => {
            let i = axis.index();
            let target = from[i] + distance;
            let off_target = |s: &TrackSample| (rel(s)[i] - target).abs() >= 0.01;
            let last_out = samples
                .iter()
                .filter(|s| s.t >= start && off_target(s))
                .map(|s| s.t)
                .fold(f64::NAN, f64::max);
            let settled = samples.last().is_some_and(|s| !off_target(s));
            let peak = samples
                .iter()
                .map(|s| (rel(s)[i] - from[i]) / distance)
                .fold(f64::NEG_INFINITY, f64::max);
            report.kind = "smooth-step".into();
            report.axis = Some(axis.name().into());
            report.distance_m = distance;
            report.settle_s = settled.then(|| {
                if last_out.is_nan() {
                    0.0
                } else {
                    last_out - start
                }
            });
            report.overshoot_percent = Some((100.0 * (peak - 1.0)).max(0.0));
        }
        Reference::Waypoints(ref path) => {
            report.kind = "waypoints".into();
            report.distance_m = path.length();
        }
        Reference::Circle { radius, .. } => {
            report.kind = "circle".into();
            report.distance_m = radius;
        }
        Reference::FigureEight { size, .. } => {
            report.kind = "figure-eight".into();
            report.distance_m = size;
        }
    }
    report
}
