//! A waypoint path: straight legs from a start point through up to [`MAX_WAYPOINTS`] waypoints
//! at a speed limit, dwelling at each waypoint, then holding at the last (as a PX4 or ArduPilot
//! mission does). Fixed capacity, so a path is `Copy` and the control tick never allocates.

/// Waypoints a path can hold.
pub const MAX_WAYPOINTS: usize = 32;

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
            dwell,
            start,
        })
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
            clock += distance(a, b) / self.speed;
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
            let leg = distance(a, b) / self.speed;
            if t < clock + leg {
                let s = ((t - clock) / leg).max(0.0);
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
        self.start + self.length() / self.speed + self.len as f64 * self.dwell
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
        let p = WaypointPath::square([0.0, 0.0], 1.0, 0.1, 1.0, 0.0).unwrap();
        assert!(close(p.at(-5.0), [0.0, 0.0]));
        assert!(close(p.at(5.0), [0.5, 0.0]));
        assert!(
            close(p.at(10.5), [1.0, 0.0]),
            "dwelling at the first corner"
        );
        assert!(close(p.at(21.5), [1.0, 1.0]));
        assert!(close(p.at(27.0), [0.5, 1.0]));
        assert_eq!(p.end(), 44.0);
        assert!(close(p.at(100.0), [0.0, 0.0]), "holds at the last waypoint");
        assert!((p.length() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn repeated_points_and_zero_dwell_are_fine() {
        let p = WaypointPath::new([0.0, 0.0], &[[0.0, 0.0], [0.3, 0.4]], 0.5, 0.0, 2.0).unwrap();
        assert!(close(p.at(2.0), [0.0, 0.0]));
        assert!(close(p.at(2.5), [0.15, 0.2]));
        assert!(close(p.at(3.0), [0.3, 0.4]));
        assert!(p.at(2.7)[0].is_finite());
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
        assert_eq!(path.reached(0.0), 0);
        assert_eq!(path.reached(11.9), 0);
        assert_eq!(path.reached(12.0), 1);
        assert_eq!(path.reached(14.9), 1);
        assert_eq!(path.reached(15.0), 2);
        assert_eq!(path.reached(100.0), 2);
    }
}
