//! A waypoint path: straight legs from a start point through up to [`MAX_WAYPOINTS`] waypoints
//! at a speed limit, dwelling at each waypoint, then holding at the last (as a PX4 or ArduPilot
//! mission does). Each leg starts and ends at rest, speeding up and slowing down at
//! [`LEG_ACCELERATION`]: a corner taken at speed would need an unbounded acceleration, which the
//! ball cannot follow without cutting the corner. Fixed capacity, so a path is `Copy` and the
//! control tick never allocates.

/// Waypoints a path can hold.
pub const MAX_WAYPOINTS: usize = 32;

/// How fast a leg speeds up and slows down unless told otherwise, m/s^2: about 1.5 deg of lean,
/// half the MPC's default tilt bound (the core gives every path `MIS_ACC`).
pub const LEG_ACCELERATION: f64 = 0.25;

/// Why a path was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// No waypoint.
    #[error("a path needs at least one waypoint")]
    Empty,
    /// More than [`MAX_WAYPOINTS`].
    #[error("{0} waypoints: a path holds at most {MAX_WAYPOINTS}")]
    TooMany(usize),
    /// A coordinate is not finite or farther than 100 m.
    #[error("waypoint {index} ({x}, {y}) is not a point within 100 m of the start")]
    BadPoint {
        /// Which waypoint (1 = the first after the start).
        index: usize,
        /// x, m.
        x: f64,
        /// y, m.
        y: f64,
    },
    /// The speed is not in (0, 2] m/s.
    #[error("the speed must be above 0 and at most 2 m/s, not {0}")]
    Speed(f64),
    /// The dwell is negative or not finite.
    #[error("the dwell must be 0 s or more, not {0}")]
    Dwell(f64),
}

/// The path; positions in metres from the TRACK origin, times in vehicle seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaypointPath {
    from: [f64; 2],
    points: [[f64; 2]; MAX_WAYPOINTS],
    len: usize,
    speed: f64,
    acceleration: f64,
    dwell: f64,
    start: f64,
}

impl WaypointPath {
    /// From `from` through `points` at `speed` m/s, dwelling `dwell` s at each, leaving `from`
    /// at `start`.
    ///
    /// # Errors
    /// [`PathError`] naming what is wrong.
    pub fn new(
        from: [f64; 2],
        points: &[[f64; 2]],
        speed: f64,
        dwell: f64,
        start: f64,
    ) -> Result<Self, PathError> {
        if points.is_empty() {
            return Err(PathError::Empty);
        }
        if points.len() > MAX_WAYPOINTS {
            return Err(PathError::TooMany(points.len()));
        }
        for (i, p) in points.iter().enumerate() {
            let far = (p[0] - from[0]).hypot(p[1] - from[1]);
            if !far.is_finite() || far > 100.0 {
                return Err(PathError::BadPoint {
                    index: i + 1,
                    x: p[0],
                    y: p[1],
                });
            }
        }
        if !(speed > 0.0 && speed <= 2.0) {
            return Err(PathError::Speed(speed));
        }
        if !(dwell >= 0.0 && dwell.is_finite()) {
            return Err(PathError::Dwell(dwell));
        }
        let mut stored = [[0.0; 2]; MAX_WAYPOINTS];
        stored[..points.len()].copy_from_slice(points);
        Ok(Self {
            from,
            points: stored,
            len: points.len(),
            speed,
            acceleration: LEG_ACCELERATION,
            dwell,
            start,
        })
    }

    /// The same path with its legs speeding up and slowing down at `acceleration` m/s^2
    /// (positive; a path slowed `f` times keeps its shape in time with `acceleration / f^2`).
    pub fn with_acceleration(mut self, acceleration: f64) -> Self {
        if acceleration > 0.0 && acceleration.is_finite() {
            self.acceleration = acceleration;
        }
        self
    }

    /// How fast the legs speed up and slow down, m/s^2.
    pub fn acceleration(&self) -> f64 {
        self.acceleration
    }

    /// How long a leg of `length` m takes, s: at rest at both ends, at most `speed`.
    fn leg_time(&self, length: f64) -> f64 {
        let (v, a) = (self.speed, self.acceleration);
        if length >= v * v / a {
            length / v + v / a
        } else {
            2.0 * (length / a).sqrt()
        }
    }

    /// The distance along a leg of `length` m at `tau` s after leaving its start.
    fn leg_distance(&self, length: f64, tau: f64) -> f64 {
        let (v, a) = (self.speed, self.acceleration);
        let total = self.leg_time(length);
        let tau = tau.clamp(0.0, total);
        // Speeding up for `ramp` s (to v, or to the peak of a short leg), then slowing down.
        let ramp = (v / a).min(total / 2.0);
        if tau <= ramp {
            0.5 * a * tau * tau
        } else if tau >= total - ramp {
            length - 0.5 * a * (total - tau).powi(2)
        } else {
            0.5 * a * ramp * ramp + v * (tau - ramp)
        }
    }

    /// The fastest the reference moves along a leg of `length` m, m/s.
    pub fn leg_peak_speed(&self, length: f64) -> f64 {
        self.speed.min((self.acceleration * length).sqrt())
    }

    /// A square of side `side` counter-clockwise from `from` and back, dwelling at each corner.
    ///
    /// # Errors
    /// As [`WaypointPath::new`].
    pub fn square(
        from: [f64; 2],
        side: f64,
        speed: f64,
        dwell: f64,
        start: f64,
    ) -> Result<Self, PathError> {
        let [x, y] = from;
        let corners = [[x + side, y], [x + side, y + side], [x, y + side], [x, y]];
        Self::new(from, &corners, speed, dwell, start)
    }

    /// The same path leaving its start at `start` s.
    pub fn starting_at(mut self, start: f64) -> Self {
        self.start = start;
        self
    }

    /// The same path shifted so that it leaves `from` (every waypoint moves with it).
    pub fn moved_to(mut self, from: [f64; 2]) -> Self {
        let shift = [from[0] - self.from[0], from[1] - self.from[1]];
        for p in &mut self.points[..self.len] {
            p[0] += shift[0];
            p[1] += shift[1];
        }
        self.from = from;
        self
    }

    /// The start point.
    pub fn from(&self) -> [f64; 2] {
        self.from
    }

    /// The waypoints after the start.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points[..self.len]
    }

    /// When it leaves the start point, s.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// Speed along the legs, m/s.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Dwell at each waypoint, s.
    pub fn dwell(&self) -> f64 {
        self.dwell
    }

    /// How many waypoints the reference has arrived at by vehicle time `t`.
    pub fn reached(&self, t: f64) -> usize {
        let mut clock = self.start;
        for (i, (a, b)) in self.legs().enumerate() {
            clock += self.leg_time(distance(a, b));
            if t < clock {
                return i;
            }
            clock += self.dwell;
        }
        self.len
    }

    /// Length of all legs, m.
    pub fn length(&self) -> f64 {
        self.legs().map(|(a, b)| distance(a, b)).sum()
    }

    /// Where the reference is at vehicle time `t`.
    pub fn at(&self, t: f64) -> [f64; 2] {
        let mut clock = self.start;
        for (a, b) in self.legs() {
            let length = distance(a, b);
            let leg = self.leg_time(length);
            if t < clock + leg {
                let s = if length > 0.0 {
                    self.leg_distance(length, t - clock) / length
                } else {
                    0.0
                };
                return [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
            }
            clock += leg + self.dwell;
            if t < clock {
                return b;
            }
        }
        self.points[self.len - 1]
    }

    /// When the last dwell ends, s.
    pub fn end(&self) -> f64 {
        let legs: f64 = self
            .legs()
            .map(|(a, b)| self.leg_time(distance(a, b)))
            .sum();
        self.start + legs + self.len as f64 * self.dwell
    }

    /// The legs `(from, to)` in order.
    pub fn legs(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        std::iter::once(self.from)
            .chain(self.points().iter().copied())
            .zip(self.points().iter().copied())
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        distance(a, b) < 1e-9
    }

    #[test]
    fn a_square_visits_its_corners_at_its_speed_and_dwells() {
        // Each 1 m leg: 0.4 s speeding up and slowing down at 0.25 m/s^2, 9.6 s at 0.1 m/s.
        let p = WaypointPath::square([0.0, 0.0], 1.0, 0.1, 1.0, 0.0).unwrap();
        assert!(close(p.at(-5.0), [0.0, 0.0]));
        assert!(close(p.at(0.4), [0.02, 0.0]), "{:?}", p.at(0.4));
        assert!(close(p.at(5.2), [0.5, 0.0]));
        assert!(close(p.at(10.3), [1.0 - 0.5 * 0.25 * 0.01, 0.0]));
        assert!(
            close(p.at(10.5), [1.0, 0.0]),
            "dwelling at the first corner"
        );
        assert!(close(p.at(22.0), [1.0, 1.0]));
        assert!(close(p.at(28.0), [0.5, 1.0]));
        assert!((p.end() - 45.6).abs() < 1e-12);
        assert!(close(p.at(100.0), [0.0, 0.0]), "holds at the last waypoint");
        assert!((p.length() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn repeated_points_and_zero_dwell_are_fine() {
        // A 0.5 m leg too short to reach 0.5 m/s at 0.25 m/s^2: 2 sqrt(2) s, peaking half way.
        let p = WaypointPath::new([0.0, 0.0], &[[0.0, 0.0], [0.3, 0.4]], 0.5, 0.0, 2.0).unwrap();
        assert!(close(p.at(2.0), [0.0, 0.0]));
        let half = 2.0 + 2f64.sqrt();
        assert!(close(p.at(half), [0.15, 0.2]));
        assert!(close(p.at(2.0 + 2.0 * 2f64.sqrt()), [0.3, 0.4]));
        assert!((p.leg_peak_speed(0.5) - 0.25f64.sqrt() * 0.5f64.sqrt()).abs() < 1e-12);
        assert!(p.at(2.7)[0].is_finite());
    }

    #[test]
    fn legs_start_and_end_at_rest_within_the_acceleration() {
        let p = WaypointPath::new(
            [0.0; 2],
            &[[1.0, 0.0], [1.0, 0.05], [0.0, 0.05]],
            0.2,
            0.0,
            0.0,
        )
        .unwrap();
        let dt = 1e-3;
        let speed = |t: f64| {
            let (a, b) = (p.at(t), p.at(t + dt));
            distance(a, b) / dt
        };
        let steps = (p.end() / dt) as usize;
        let mut last = 0.0;
        for k in 0..steps {
            let v = speed(k as f64 * dt);
            assert!(v <= 0.2 + 1e-9, "{v} m/s at {} s", k as f64 * dt);
            assert!(
                (v - last).abs() <= LEG_ACCELERATION * dt + 1e-6,
                "{last} -> {v} at {} s",
                k as f64 * dt
            );
            last = v;
        }
        // At rest at each corner.
        let mut clock = 0.0;
        for (a, b) in p.legs() {
            clock += p.leg_time(distance(a, b));
            assert!(speed(clock - dt) < 1e-3 && close(p.at(clock), b), "{b:?}");
        }
    }

    #[test]
    fn bad_paths_are_refused_naming_the_problem() {
        let ok = [[1.0, 0.0]];
        assert_eq!(
            WaypointPath::new([0.0; 2], &[], 0.1, 0.0, 0.0),
            Err(PathError::Empty)
        );
        assert_eq!(
            WaypointPath::new([0.0; 2], &[[0.0; 2]; 33], 0.1, 0.0, 0.0),
            Err(PathError::TooMany(33))
        );
        let e = WaypointPath::new([0.0; 2], &[[1.0, 0.0], [f64::NAN, 2.0]], 0.1, 0.0, 0.0);
        assert!(
            matches!(e, Err(PathError::BadPoint { index: 2, .. })),
            "{e:?}"
        );
        assert_eq!(
            WaypointPath::new([0.0; 2], &ok, 0.0, 0.0, 0.0),
            Err(PathError::Speed(0.0))
        );
        assert_eq!(
            WaypointPath::new([0.0; 2], &ok, 0.1, -1.0, 0.0),
            Err(PathError::Dwell(-1.0))
        );
        assert!(
            WaypointPath::new([0.0; 2], &[[200.0, 0.0]], 0.1, 0.0, 0.0)
                .unwrap_err()
                .to_string()
                .contains("waypoint 1 (200, 0)")
        );
    }

    #[test]
    fn waypoints_count_as_reached_when_the_reference_arrives() {
        let path = WaypointPath::new([0.0; 2], &[[1.0, 0.0], [1.0, 1.0]], 0.5, 1.0, 10.0).unwrap();
        // Each 1 m leg at 0.5 m/s: 2 s speeding up and slowing down, 1 s at speed.
        assert_eq!(path.reached(0.0), 0);
        assert_eq!(path.reached(13.9), 0);
        assert_eq!(path.reached(14.0), 1);
        assert_eq!(path.reached(18.9), 1);
        assert_eq!(path.reached(19.0), 2);
        assert_eq!(path.reached(100.0), 2);
    }
}
