//! References for TRACK, in vehicle time: hold, the paper's smooth step (a step with a
//! sinusoidal transition), a square of waypoints at a speed limit with a dwell at each corner,
//! a circle and a figure-eight. Both planes at once.

use std::f64::consts::PI;

use hal::Plane;

/// A reference path; times are vehicle seconds, positions metres from the TRACK origin.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// A square of side `side` from `from`, counter-clockwise, at `speed`, dwelling at corners.
    Square {
        /// First corner (x, y).
        from: [f64; 2],
        /// Side, m.
        side: f64,
        /// Speed along the sides, m/s.
        speed: f64,
        /// Dwell at each corner, s.
        dwell: f64,
        /// When it starts, s.
        start: f64,
    },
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
            Reference::Square {
                from,
                side,
                speed,
                dwell,
                start,
            } => {
                let leg = side / speed;
                let cycle = 4.0 * (leg + dwell);
                let corners = [[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]];
                let tau = (t - start).max(0.0) % cycle;
                let k = (tau / (leg + dwell)) as usize % 4;
                let into = tau - k as f64 * (leg + dwell);
                let a = corners[k];
                let b = corners[(k + 1) % 4];
                let s = (into / leg).min(1.0);
                [
                    from[0] + a[0] + s * (b[0] - a[0]),
                    from[1] + a[1] + s * (b[1] - a[1]),
                ]
            }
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

    /// When the path has reached its end (steps and one lap of the closed curves), s.
    pub fn end(&self) -> f64 {
        match *self {
            Reference::Hold { .. } => 0.0,
            Reference::SmoothStep {
                start, duration, ..
            } => start + duration,
            Reference::Square {
                side,
                speed,
                dwell,
                start,
                ..
            } => start + 4.0 * (side / speed + dwell),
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
    fn the_square_visits_its_corners() {
        let r = Reference::Square {
            from: [0.0, 0.0],
            side: 1.0,
            speed: 0.1,
            dwell: 1.0,
            start: 0.0,
        };
        let c = r.at(10.5);
        assert!((c[0] - 1.0).abs() < 1e-9 && c[1].abs() < 1e-9, "{c:?}");
        let c = r.at(21.5);
        assert!(
            (c[0] - 1.0).abs() < 1e-9 && (c[1] - 1.0).abs() < 1e-9,
            "{c:?}"
        );
    }
}
