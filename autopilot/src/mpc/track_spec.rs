//! Paths in the command line's form: `smooth-step:AXIS:M[:S]`, `square:SIDE:SPEED`,
//! `waypoints:SPEED:DWELL:X,Y:...`, `circle:R:PERIOD`, `figure-eight:SIZE:PERIOD`, `hold`.

use hal::Plane;

use super::reference::Reference;
use super::waypoints::WaypointPath;

/// A path in the command line's form (`--track`, and a mission's `track(spec)`).
#[derive(Debug, Clone, Copy, PartialEq)]
// Holds a waypoint path inline (about 0.5 KB), as `Reference` does; built once per run.
#[allow(clippy::large_enum_variant)]
pub enum TrackSpec {
    /// The paper's smooth step along an axis, m (3 s transition).
    SmoothStep(Plane, f64, f64),
    /// Waypoints from the TRACK origin (`waypoints:SPEED:DWELL:X,Y:...`, or a square:
    /// `square:SIDE:SPEED`, 2 s dwell at each corner).
    Waypoints(WaypointPath),
    /// A circle of radius m, one turn in s.
    Circle(f64, f64),
    /// A figure-eight of half-width m, one figure in s.
    FigureEight(f64, f64),
    /// Hold position for a minute.
    Hold,
}

impl std::str::FromStr for TrackSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = text.split(':').collect();
        let number = |s: &str, what: &str| -> Result<f64, String> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("`{text}`: {what} must be a number above zero, not `{s}`"))
        };
        match parts.as_slice() {
            ["hold"] => Ok(TrackSpec::Hold),
            ["smooth-step", axis, metres, rest @ ..] if rest.len() <= 1 => {
                let axis: Plane = axis.parse().map_err(|e| format!("`{text}`: {e}"))?;
                let d: f64 = metres
                    .parse()
                    .map_err(|_| format!("`{text}`: the distance must be a number"))?;
                if d == 0.0 || !d.is_finite() || d.abs() > 5.0 {
                    return Err(format!(
                        "`{text}`: the distance must be between -5 and 5 m and not zero"
                    ));
                }
                let duration = match rest {
                    [seconds] => number(seconds, "the transition's duration")?,
                    _ => 3.0,
                };
                Ok(TrackSpec::SmoothStep(axis, d, duration))
            }
            ["square", side, speed] => WaypointPath::square(
                [0.0; 2],
                number(side, "the side")?,
                number(speed, "the speed")?,
                2.0,
                0.0,
            )
            .map(TrackSpec::Waypoints)
            .map_err(|e| format!("`{text}`: {e}")),
            ["waypoints", speed, dwell, points @ ..] => {
                let speed = number(speed, "the speed")?;
                let dwell: f64 = dwell
                    .parse()
                    .map_err(|_| format!("`{text}`: the dwell must be a number of seconds"))?;
                let points = points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let xy: Vec<Option<f64>> =
                            p.split(',').map(|v| v.trim().parse().ok()).collect();
                        match xy.as_slice() {
                            [Some(x), Some(y)] => Ok([*x, *y]),
                            _ => Err(format!(
                                "`{text}`: waypoint {} is `{p}`, not X,Y in metres",
                                i + 1
                            )),
                        }
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                WaypointPath::new([0.0; 2], &points, speed, dwell, 0.0)
                    .map(TrackSpec::Waypoints)
                    .map_err(|e| format!("`{text}`: {e}"))
            }
            ["circle", r, period] => Ok(TrackSpec::Circle(
                number(r, "the radius")?,
                number(period, "the period")?,
            )),
            ["figure-eight", size, period] => Ok(TrackSpec::FigureEight(
                number(size, "the size")?,
                number(period, "the period")?,
            )),
            _ => Err(format!(
                "`{text}` is not a track: use smooth-step:AXIS:METRES[:SECONDS], square:SIDE_M:SPEED_M_S, \
                 waypoints:SPEED_M_S:DWELL_S:X,Y[:X,Y...], circle:RADIUS_M:PERIOD_S, \
                 figure-eight:SIZE_M:PERIOD_S or hold"
            )),
        }
    }
}

impl TrackSpec {
    /// The planes the path moves (x, y).
    pub fn planes(self) -> [bool; 2] {
        match self {
            TrackSpec::SmoothStep(Plane::X, ..) => [true, false],
            TrackSpec::SmoothStep(Plane::Y, ..) => [false, true],
            _ => [true, true],
        }
    }

    /// The reference from the TRACK origin, starting at `start` s.
    pub fn reference(self, start: f64) -> Reference {
        self.reference_from([0.0; 2], start)
    }

    /// The reference from `from` (m from the TRACK origin), starting at `start` s.
    pub fn reference_from(self, from: [f64; 2], start: f64) -> Reference {
        match self {
            TrackSpec::SmoothStep(axis, distance, duration) => Reference::SmoothStep {
                axis,
                from,
                distance,
                start,
                duration,
            },
            TrackSpec::Waypoints(path) => {
                Reference::Waypoints(path.moved_to(from).starting_at(start))
            }
            TrackSpec::Circle(radius, period) => Reference::Circle {
                from,
                radius,
                period,
                start,
            },
            TrackSpec::FigureEight(size, period) => Reference::FigureEight {
                from,
                size,
                period,
                start,
            },
            TrackSpec::Hold => Reference::Hold { at: from },
        }
    }

    /// How long TRACK runs: the path and 20 s to settle (a minute for hold).
    pub fn seconds(self) -> f64 {
        match self {
            TrackSpec::Hold => 60.0,
            _ => 1.0 + (self.reference(0.0).end()) + 20.0,
        }
    }
}
