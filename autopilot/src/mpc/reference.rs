//! References for TRACK, in vehicle time: hold, the paper's smooth step (a step with a
//! sinusoidal transition), waypoint paths at a speed limit with a dwell at each waypoint (a
//! square is one), a circle and a figure-eight. Both planes at once.

use std::f64::consts::PI;

use hal::Plane;

use super::waypoints::WaypointPath;
use crate::mode::Slowed;

/// The most a reference is slowed to the MPC's speed bound; a faster one is refused.
pub const MAX_SLOWING: f64 = 50.0;

/// How fast a reference may ask the ball to go (`MPC_SPEED_MAX`, `MPC_REF_SPEED`,
/// `MPC_REF_ACC`, `MIS_ACC`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedBound {
    /// The MPC's speed bound, m/s.
    pub speed_max: f64,
    /// The fraction of `speed_max` a reference is slowed to (0: followed as given).
    pub speed_fraction: f64,
    /// The largest acceleration a curve may ask of either axis, m/s^2 (0: no limit).
    pub acceleration_max: f64,
    /// The acceleration of a waypoint path's legs, m/s^2.
    pub leg_acceleration: f64,
}

/// A reference path; times are vehicle seconds, positions metres from the TRACK origin.
#[derive(Debug, Clone, Copy, PartialEq)]
// A waypoint path is stored inline (fixed capacity, about 0.5 KB) rather than boxed: the core
// copies the commanded reference, and a box would allocate in the control tick.
#[allow(clippy::large_enum_variant)]
pub enum Reference {
    /// Stay at a point.
    Hold {
        /// The point (x, y).
        at: [f64; 2],
    },
    /// Move one axis from `from` to `to` over `duration`, with a half-cosine transition.
    SmoothStep {
        /// The axis that moves.
        axis: Plane,
        /// Start point (x, y).
        from: [f64; 2],
        /// Distance along the axis, m.
        distance: f64,
        /// When the transition starts, s.
        start: f64,
        /// How long it takes, s.
        duration: f64,
    },
    /// Straight legs through waypoints at a speed limit, dwelling at each, then holding.
    Waypoints(WaypointPath),
    /// A circle through `from` (its leftmost point), counter-clockwise.
    Circle {
        /// Start point (x, y).
        from: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Time for one turn, s.
        period: f64,
        /// When it starts, s.
        start: f64,
    },
    /// A figure-eight (a Lissajous curve 1:2) through `from`.
    FigureEight {
        /// Start point (x, y).
        from: [f64; 2],
        /// Half-width along x, m.
        size: f64,
        /// Time for one figure, s.
        period: f64,
        /// When it starts, s.
        start: f64,
    },
}

/// The paper's smooth step: 0 before, 1 after, `(1 - cos(pi s)) / 2` in between.
pub fn smooth_step(s: f64) -> f64 {
    if s <= 0.0 {
        0.0
    } else if s >= 1.0 {
        1.0
    } else {
        0.5 * (1.0 - (PI * s).cos())
    }
}

impl Reference {
    /// The reference position (x, y) at vehicle time `t`.
    pub fn at(&self, t: f64) -> [f64; 2] {
        match *self {
            Reference::Hold { at } => at,
            Reference::SmoothStep {
                axis,
                from,
                distance,
                start,
                duration,
            } => {
                let mut p = from;
                p[axis.index()] += distance * smooth_step((t - start) / duration);
                p
            }
            Reference::Waypoints(ref path) => path.at(t),
            Reference::Circle {
                from,
                radius,
                period,
                start,
            } => {
                let phase = 2.0 * PI * (t - start).max(0.0) / period;
                [
                    from[0] + radius * (1.0 - phase.cos()),
                    from[1] - radius * phase.sin(),
                ]
            }
            Reference::FigureEight {
                from,
                size,
                period,
                start,
            } => {
                let phase = 2.0 * PI * (t - start).max(0.0) / period;
                [
                    from[0] + size * phase.sin(),
                    from[1] + 0.5 * size * (2.0 * phase).sin(),
                ]
            }
        }
    }

    /// What makes this reference unusable, if anything: a number that is not finite, a
    /// duration or size that is not positive, a point farther than 100 m. (A waypoint path is
    /// checked when it is built.)
    pub fn problem(&self) -> Option<&'static str> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let near = |p: [f64; 2]| p[0].hypot(p[1]) <= 100.0;
        match *self {
            Reference::Hold { at } => (!(finite(&at) && near(at)))
                .then_some("the hold point must be finite and within 100 m"),
            Reference::SmoothStep {
                from,
                distance,
                start,
                duration,
                ..
            } => {
                if !finite(&[from[0], from[1], distance, start, duration]) {
                    Some("the step's numbers must be finite")
                } else if duration <= 0.0 {
                    Some("the step's transition must last more than 0 s")
                } else if !near(from) || distance.abs() > 100.0 {
                    Some("the step must stay within 100 m")
                } else {
                    None
                }
            }
            Reference::Waypoints(_) => None,
            Reference::Circle {
                from,
                radius: size,
                period,
                start,
            }
            | Reference::FigureEight {
                from,
                size,
                period,
                start,
            } => {
                if !finite(&[from[0], from[1], size, period, start]) {
                    Some("the curve's numbers must be finite")
                } else if size <= 0.0 || period <= 0.0 {
                    Some("the curve's size and period must be above 0")
                } else if !near(from) || size > 100.0 {
                    Some("the curve must stay within 100 m")
                } else {
                    None
                }
            }
        }
    }

    /// The fastest either axis of the reference moves, m/s (the MPC bounds each plane's ball
    /// speed): exact for each kind, so it costs nothing in the control tick.
    pub fn peak_plane_speed(&self) -> f64 {
        match *self {
            Reference::Hold { .. } => 0.0,
            // d/dt of d (1 - cos(pi s)) / 2 peaks at pi d / (2 T).
            Reference::SmoothStep {
                distance, duration, ..
            } => PI * distance.abs() / (2.0 * duration),
            Reference::Waypoints(ref path) => path
                .legs()
                .map(|(a, b)| {
                    let (dx, dy) = ((b[0] - a[0]).abs(), (b[1] - a[1]).abs());
                    let len = dx.hypot(dy);
                    if len > 0.0 {
                        path.leg_peak_speed(len) * dx.max(dy) / len
                    } else {
                        0.0
                    }
                })
                .fold(0.0, f64::max),
            // x = R (1 - cos), y = -R sin: each axis peaks at 2 pi R / T.
            Reference::Circle { radius, period, .. } => 2.0 * PI * radius / period,
            // x = S sin(w t), y = S/2 sin(2 w t): both peak at S w.
            Reference::FigureEight { size, period, .. } => 2.0 * PI * size / period,
        }
    }

    /// The largest acceleration of either axis of a curve, m/s^2 (a circle: `R w^2`; a
    /// figure-eight: `2 S w^2`, its y axis at twice the frequency). Steps and waypoint legs are
    /// straight: their acceleration is along the path and takes nothing off it (0 here).
    pub fn peak_plane_acceleration(&self) -> f64 {
        match *self {
            Reference::Circle { radius, period, .. } => radius * (2.0 * PI / period).powi(2),
            Reference::FigureEight { size, period, .. } => 2.0 * size * (2.0 * PI / period).powi(2),
            Reference::Hold { .. } | Reference::SmoothStep { .. } | Reference::Waypoints(_) => 0.0,
        }
    }

    /// The same path `factor` times slower (`factor >= 1`), from the same start: the same
    /// geometry, every speed divided by `factor` (a waypoint path's dwells kept).
    ///
    /// # Errors
    /// A waypoint path slowed below what a path may be built with.
    pub fn slowed(&self, factor: f64) -> Result<Reference, super::waypoints::PathError> {
        let mut slowed = *self;
        match &mut slowed {
            Reference::Hold { .. } => {}
            Reference::SmoothStep { duration, .. } => *duration *= factor,
            Reference::Circle { period, .. } | Reference::FigureEight { period, .. } => {
                *period *= factor;
            }
            Reference::Waypoints(path) => {
                *path = WaypointPath::new(
                    path.from(),
                    path.points(),
                    path.speed() / factor,
                    path.dwell(),
                    path.start(),
                )?
                .with_acceleration(path.acceleration() / (factor * factor));
            }
        }
        Ok(slowed)
    }

    /// This reference (a waypoint path's legs at `bound.leg_acceleration`), or the same path
    /// slowed so that no axis asks more than `speed_fraction` times `speed_max`, nor a curve more
    /// than `acceleration_max`, with what to say about it; refused when that would make it over
    /// [`MAX_SLOWING`] times slower.
    /// With `speed_fraction = 0` a reference is kept as it is; past `speed_max` the [`Slowed`]
    /// says that the MPC's bounds hold it back.
    ///
    /// # Errors
    /// Why the reference cannot be followed within the bound.
    pub fn within_speed_bound(
        self,
        bound: &SpeedBound,
    ) -> Result<(Reference, Option<Slowed>), &'static str> {
        let reference = self.with_leg_acceleration(bound.leg_acceleration);
        let SpeedBound {
            speed_max,
            speed_fraction: fraction,
            acceleration_max,
            ..
        } = *bound;
        let asked = reference.peak_plane_speed();
        let asked_acceleration = reference.peak_plane_acceleration();
        let allowed = fraction * speed_max;
        // Slowed f times, a reference's speeds are divided by f and its accelerations by f^2.
        let by_speed = if fraction > 0.0 { asked / allowed } else { 0.0 };
        let by_acceleration = if acceleration_max > 0.0 {
            (asked_acceleration / acceleration_max).sqrt()
        } else {
            0.0
        };
        let factor = by_speed.max(by_acceleration);
        let slowed = Slowed {
            asked_mps: asked,
            allowed_mps: if fraction > 0.0 { allowed } else { speed_max },
            asked_mps2: asked_acceleration,
            allowed_mps2: acceleration_max,
            factor: factor.max(1.0),
        };
        if factor <= 1.0 {
            // Followed as given. With a fraction of 0 (the paper's) the MPC's bounds hold the
            // ball back, and a reference beyond them says so.
            let announced = fraction <= 0.0 && asked > speed_max;
            return Ok((reference, announced.then_some(slowed)));
        }
        if factor > MAX_SLOWING {
            return Err("the reference would have to be slowed over 50 times for the MPC's bounds");
        }
        let slowed_reference = reference
            .slowed(factor)
            .map_err(|_| "the reference cannot be slowed to the MPC's bounds")?;
        Ok((slowed_reference, Some(slowed)))
    }

    /// A waypoint path's legs at `acceleration` (other references as they are).
    fn with_leg_acceleration(self, acceleration: f64) -> Reference {
        match self {
            Reference::Waypoints(path) => {
                Reference::Waypoints(path.with_acceleration(acceleration))
            }
            other => other,
        }
    }

    /// When the path starts moving, s (hold: 0).
    pub fn start(&self) -> f64 {
        match *self {
            Reference::Hold { .. } => 0.0,
            Reference::Waypoints(ref path) => path.start(),
            Reference::SmoothStep { start, .. }
            | Reference::Circle { start, .. }
            | Reference::FigureEight { start, .. } => start,
        }
    }

    /// When the path has reached its end (steps, the last waypoint's dwell, one lap of the
    /// closed curves), s.
    pub fn end(&self) -> f64 {
        match *self {
            Reference::Hold { .. } => 0.0,
            Reference::SmoothStep {
                start, duration, ..
            } => start + duration,
            Reference::Waypoints(ref path) => path.end(),
            Reference::Circle { period, start, .. }
            | Reference::FigureEight { period, start, .. } => start + period,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smooth_step_goes_from_start_to_target() {
        let r = Reference::SmoothStep {
            axis: Plane::Y,
            from: [0.1, 0.0],
            distance: 0.2,
            start: 1.0,
            duration: 3.0,
        };
        assert_eq!(r.at(0.0), [0.1, 0.0]);
        assert!((r.at(2.5)[1] - 0.1).abs() < 1e-12);
        assert_eq!(r.at(10.0), [0.1, 0.2]);
    }

    #[test]
    fn the_peak_speed_is_the_fastest_axis_and_slowing_keeps_the_path() {
        let square = WaypointPath::square([0.0; 2], 1.0, 0.3, 0.0, 1.0).unwrap();
        let legs = WaypointPath::new([0.0; 2], &[[0.3, 0.4]], 0.5, 0.0, 1.0).unwrap();
        let cases = [
            Reference::SmoothStep {
                axis: Plane::Y,
                from: [0.0; 2],
                distance: 1.0,
                start: 1.0,
                duration: 1.0,
            },
            Reference::Waypoints(square),
            Reference::Waypoints(legs),
            Reference::Circle {
                from: [0.0; 2],
                radius: 0.5,
                period: 10.0,
                start: 1.0,
            },
            Reference::FigureEight {
                from: [0.0; 2],
                size: 1.0,
                period: 40.0,
                start: 1.0,
            },
        ];
        for r in cases {
            // The exact peak is the largest finite difference over the path.
            let measured = |r: &Reference| {
                let dt = 1e-4;
                let steps = ((r.end() - r.start()) / dt) as usize;
                (0..steps)
                    .map(|k| {
                        let t = r.start() + k as f64 * dt;
                        let (a, b) = (r.at(t), r.at(t + dt));
                        ((b[0] - a[0]).abs().max((b[1] - a[1]).abs())) / dt
                    })
                    .fold(0.0, f64::max)
            };
            let peak = r.peak_plane_speed();
            assert!((measured(&r) - peak).abs() < 1e-3 * peak, "{r:?}: {peak}");
            if matches!(r, Reference::Circle { .. } | Reference::FigureEight { .. }) {
                // The exact peak acceleration is the largest second difference.
                let dt = 1e-3;
                let steps = ((r.end() - r.start()) / dt) as usize;
                let second = (1..steps)
                    .map(|k| {
                        let t = r.start() + k as f64 * dt;
                        let (a, b, c) = (r.at(t - dt), r.at(t), r.at(t + dt));
                        (0..2)
                            .map(|i| ((a[i] - 2.0 * b[i] + c[i]) / (dt * dt)).abs())
                            .fold(0.0, f64::max)
                    })
                    .fold(0.0, f64::max);
                let acc = r.peak_plane_acceleration();
                assert!(
                    (second - acc).abs() < 1e-3 * acc,
                    "{r:?}: {second} vs {acc}"
                );
                let slow = r.slowed(2.5).unwrap();
                assert!((slow.peak_plane_acceleration() - acc / 6.25).abs() < 1e-12);
            }
            let slow = r.slowed(2.5).unwrap();
            assert!((slow.peak_plane_speed() - peak / 2.5).abs() < 1e-9 * peak);
            assert!(
                (measured(&slow) - peak / 2.5).abs() < 1e-3 * peak,
                "{slow:?}"
            );
            assert_eq!(slow.start(), r.start());
            let (a, b) = (r.at(r.end() + 100.0), slow.at(slow.end() + 100.0));
            assert!(
                (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
                "{r:?}"
            );
        }
    }

    #[test]
    fn closed_curves_start_where_the_vehicle_is_and_close() {
        for r in [
            Reference::Circle {
                from: [0.2, -0.1],
                radius: 0.5,
                period: 30.0,
                start: 1.0,
            },
            Reference::FigureEight {
                from: [0.2, -0.1],
                size: 0.5,
                period: 30.0,
                start: 1.0,
            },
        ] {
            for t in [0.0, 1.0, r.end()] {
                let p = r.at(t);
                assert!(
                    (p[0] - 0.2).abs() < 1e-9 && (p[1] + 0.1).abs() < 1e-9,
                    "{r:?} {t}"
                );
            }
        }
    }
}
