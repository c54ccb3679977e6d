//! TRACK's running state: the reference and where it is measured from, the MPC of each plane,
//! its input held between solves and smoothed by the Butterworth low-pass. The core calls
//! [`Tracker::step`] once per tick in TRACK; every `ratio` ticks it solves the MPC of each plane
//! on the reference sampled over the horizon.

use crate::conditioning::PlanarStates;
use crate::control::Butterworth2;

use super::reference::Reference;
use super::waypoints::{MAX_WAYPOINTS, PathError, WaypointPath};
use super::{DualModeMpc, MAX_HORIZON, SolveKind};

/// A reference starts moving this long after it was given, s: the MPC sees it coming over its
/// horizon and leans into it, where a path leaving at once would be chased.
pub const TRACK_LEAD: f64 = 1.0;

/// The last MPC solve of a plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcStep {
    /// Frame time, us.
    pub time_us: u64,
    /// The predictor state `[pos - hold, tilt, pos', tilt', u_prev]` (from the state estimate
    /// with `MPC_EST > 0`; the low-pass's memory is the rest of the predictor's state).
    pub z0: [f64; 5],
    /// The first input.
    pub u0: f64,
    /// How it was solved.
    pub kind: SolveKind,
    /// The predicted position over the horizon (local frame, m), `predicted[k]` at `(k + 1) *
    /// dt` after the solve; the first `horizon` entries are used.
    pub predicted: [f32; MAX_HORIZON],
    /// Steps of the horizon.
    pub horizon: u16,
    /// The MPC's step, s.
    pub dt: f32,
}

impl MpcStep {
    /// The predicted positions over the horizon (local frame, m).
    pub fn predicted(&self) -> &[f32] {
        &self.predicted[..usize::from(self.horizon).min(MAX_HORIZON)]
    }
}

/// What one plane's LQR loop looks like to the tracker this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneLoop {
    /// The LQR is installed (a plane without one keeps the double loop and gets no MPC input).
    pub active: bool,
    /// The position the LQR holds, m.
    pub hold: f64,
    /// The LQR's previous command (the predictor's delayed input), steps/s.
    pub previous: f64,
}

/// TRACK's state.
#[derive(Debug)]
pub struct Tracker {
    mpc: [Option<Box<DualModeMpc>>; 2],
    reference: Reference,
    origin: [f64; 2],
    raw: [f64; 2],
    filtered: [f64; 2],
    filters: [Butterworth2; 2],
    /// The rate the low-pass runs at, Hz.
    rate_hz: f64,
    tick: u64,
    horizon_refs: [Vec<f64>; 2],
    last: [Option<MpcStep>; 2],
    /// Every solve fails (tests of what a failure does).
    #[cfg(any(test, feature = "test-hooks"))]
    force_failure: bool,
}

impl Default for Tracker {
    fn default() -> Self {
        Self {
            mpc: [None, None],
            reference: Reference::Hold { at: [0.0; 2] },
            origin: [0.0; 2],
            raw: [0.0; 2],
            filtered: [0.0; 2],
            filters: [Butterworth2::new(1.0, 200.0); 2],
            rate_hz: 200.0,
            tick: 0,
            horizon_refs: [Vec::new(), Vec::new()],
            last: [None, None],
            #[cfg(any(test, feature = "test-hooks"))]
            force_failure: false,
        }
    }
}

impl Tracker {
    /// Installs (or removes) the MPC of plane `i`. Call between ticks (it allocates).
    pub fn set_mpc(&mut self, i: usize, mpc: Option<DualModeMpc>) {
        if let Some(m) = &mpc {
            self.horizon_refs[i] = vec![0.0; m.settings().horizon];
            // The predictor models the low-pass at the MPC's cutoff (MPC_LPF_HZ changed in
            // TRACK): the running filter takes it, its output going on from where it was.
            let memory = self.filters[i].memory();
            self.filters[i] =
                Butterworth2::new(m.settings().lowpass_hz, self.rate_hz).with_memory(memory);
        }
        self.mpc[i] = mpc.map(Box::new);
    }

    /// The MPC of plane `i`.
    pub fn mpc(&self, i: usize) -> Option<&DualModeMpc> {
        self.mpc[i].as_deref()
    }

    /// The state estimate of plane `i` this tick (`MPC_EST`).
    pub fn estimate(&self, i: usize) -> Option<[f64; 4]> {
        self.mpc[i].as_deref().and_then(DualModeMpc::estimate)
    }

    /// The last solve of plane `i`.
    pub fn last(&self, i: usize) -> Option<MpcStep> {
        self.last[i]
    }

    /// Where the reference is measured from.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// The reference (relative to [`Tracker::origin`]).
    pub fn reference(&self) -> Reference {
        self.reference
    }

    /// Replaces the reference.
    pub fn set_reference(&mut self, reference: Reference) {
        self.reference = reference;
    }

    /// The raw MPC inputs (held between solves) and the filtered ones, steps/s.
    pub fn inputs(&self) -> ([f64; 2], [f64; 2]) {
        (self.raw, self.filtered)
    }

    /// Tests: treat every solve as failed.
    #[cfg(any(test, feature = "test-hooks"))]
    pub fn force_failure(&mut self, on: bool) {
        self.force_failure = on;
    }

    /// Starts TRACK at `origin` holding there, the low-pass at `cutoff_hz` run at `rate_hz`.
    pub fn start(&mut self, origin: [f64; 2], cutoff_hz: f64, rate_hz: f64) {
        self.origin = origin;
        self.reference = Reference::Hold { at: [0.0; 2] };
        self.raw = [0.0; 2];
        self.filtered = [0.0; 2];
        self.filters = [Butterworth2::new(cutoff_hz, rate_hz); 2];
        self.rate_hz = rate_hz;
        self.tick = 0;
        // A run of failed solves ended with the last TRACK: its held position is not this one's.
        for mpc in self.mpc.iter_mut().flatten() {
            mpc.forget_failure();
        }
    }

    /// One tick of each plane's state estimate (in LQR and TRACK, before [`Tracker::step`]):
    /// the measured states and the commands sent last tick.
    pub fn observe(&mut self, states: &PlanarStates, previous: [f64; 2]) {
        for (i, mpc) in self.mpc.iter_mut().enumerate() {
            if let Some(mpc) = mpc {
                mpc.observe(&states[i], previous[i]);
            }
        }
    }

    /// Starts the state estimates afresh (entering LQR or TRACK from another mode).
    pub fn reset_estimates(&mut self) {
        for mpc in self.mpc.iter_mut().flatten() {
            mpc.reset_estimate();
        }
    }

    /// Whether every active plane has its MPC.
    pub fn ready(&self, active: [bool; 2]) -> bool {
        (0..2).all(|i| !active[i] || self.mpc[i].is_some())
    }

    /// The reference position now, in the local frame, m.
    pub fn position_at(&self, time_us: u64) -> [f64; 2] {
        let p = self.reference.at(time_us as f64 * 1e-6);
        [self.origin[0] + p[0], self.origin[1] + p[1]]
    }

    /// Waypoints the reference has reached so far (0 for other references).
    pub fn waypoints_reached(&self, time_us: u64) -> usize {
        match &self.reference {
            Reference::Waypoints(path) => path.reached(time_us as f64 * 1e-6),
            _ => 0,
        }
    }

    /// One tick in TRACK: every `ratio` ticks a solve per plane; every tick the filtered inputs
    /// added to the LQR's commands.
    pub fn step(
        &mut self,
        time_us: u64,
        states: &PlanarStates,
        loops: [PlaneLoop; 2],
        period: f64,
    ) -> [f64; 2] {
        let t_now = time_us as f64 * 1e-6;
        let mut out = [0.0; 2];
        for i in 0..2 {
            let Some(mpc) = self.mpc[i].as_deref_mut() else {
                continue;
            };
            if !loops[i].active {
                continue;
            }
            let settings = *mpc.settings();
            let s = mpc.estimate().unwrap_or(states[i]);
            if self.tick.is_multiple_of(settings.ratio as u64) {
                let dt = settings.ratio as f64 * period;
                let refs = &mut self.horizon_refs[i];
                for (k, r) in refs.iter_mut().enumerate() {
                    let p = self.reference.at(t_now + (k + 1) as f64 * dt);
                    *r = self.origin[i] + p[i] - loops[i].hold;
                }
                let z0 = [s[0] - loops[i].hold, s[1], s[2], s[3], loops[i].previous];
                let lowpass = self.filters[i].memory();
                #[cfg(any(test, feature = "test-hooks"))]
                mpc.fail_solves(self.force_failure);
                let (u0, kind) = mpc.solve(&z0, &lowpass, refs);
                self.raw[i] = u0;
                let mut predicted = [0.0f32; MAX_HORIZON];
                mpc.predicted_positions(kind, &mut predicted);
                let horizon = settings.horizon.min(MAX_HORIZON);
                for p in &mut predicted[..horizon] {
                    *p += loops[i].hold as f32;
                }
                self.last[i] = Some(MpcStep {
                    time_us,
                    z0,
                    u0,
                    kind,
                    predicted,
                    horizon: horizon as u16,
                    dt: dt as f32,
                });
            }
            out[i] = self.filters[i].update(self.raw[i]);
        }
        self.filtered = out;
        self.tick += 1;
        out
    }
}

/// A path given in the local frame moved into TRACK's frame (relative to `origin`), leaving
/// `here` (local frame) at `start` s. Allocation-free.
///
/// # Errors
/// The path's own check ([`PathError`]).
pub fn relative_path(
    path: &WaypointPath,
    origin: [f64; 2],
    here: [f64; 2],
    start: f64,
) -> Result<WaypointPath, PathError> {
    let mut points = [[0.0; 2]; MAX_WAYPOINTS];
    let n = path.points().len();
    for (dst, p) in points.iter_mut().zip(path.points()) {
        *dst = [p[0] - origin[0], p[1] - origin[1]];
    }
    let from = [here[0] - origin[0], here[1] - origin[1]];
    Ok(
        WaypointPath::new(from, &points[..n], path.speed(), path.dwell(), start)?
            .with_acceleration(path.acceleration()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_local_path_is_moved_into_the_track_frame() {
        let path = WaypointPath::new([0.0; 2], &[[1.0, 2.0], [3.0, 2.0]], 0.1, 1.0, 0.0).unwrap();
        let moved = relative_path(&path, [0.5, 0.5], [0.75, 0.25], 10.0).unwrap();
        assert_eq!(moved.from(), [0.25, -0.25]);
        assert_eq!(moved.points(), &[[0.5, 1.5], [2.5, 1.5]]);
        assert_eq!(moved.start(), 10.0);
        assert_eq!(moved.speed(), 0.1);
        assert_eq!(moved.dwell(), 1.0);
    }

    #[test]
    fn a_tracker_without_mpc_adds_nothing() {
        let mut tracker = Tracker::default();
        tracker.start([1.0, 2.0], 1.0, 200.0);
        let loops = [PlaneLoop {
            active: true,
            hold: 0.0,
            previous: 0.0,
        }; 2];
        assert_eq!(tracker.step(0, &[[0.0; 4]; 2], loops, 0.005), [0.0; 2]);
        assert_eq!(tracker.position_at(0), [1.0, 2.0]);
        assert!(!tracker.ready([true, false]));
        assert!(tracker.ready([false, false]));
    }
}
