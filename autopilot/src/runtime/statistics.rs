//! What a run measures as it goes: the motor-command hash, tick times, tilt after settling
//! (with and without IDENTIFY's excitation), position drift while holding, failsafes and
//! refusals, MPC solve counts, and TRACK's samples for the tracking report. Nothing here
//! allocates per tick except the TRACK samples, reserved when TRACK starts.

use hal::{Board, MotorCommand, Plane};

use crate::TickOutput;
use crate::core::Core;
use crate::mode::{Command, Event, FailsafeAction, FailsafeKind, Mode, Slowed};
use crate::mpc::metrics::{TrackSample, TrackingReport, measure};
use crate::mpc::reference::Reference;
use crate::mpc::{ExportedQp, QpStructure, SolveKind};
use crate::stats::{CommandHash, Magnitude, TickTimes};

/// Refusals kept for the report (and logged); later ones reach the clients as events only.
const MAX_REFUSALS_KEPT: usize = 200;

/// A failsafe as it went into the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeRecord {
    /// Vehicle time, s.
    pub t: f64,
    /// What.
    pub kind: FailsafeKind,
    /// What was done.
    pub action: FailsafeAction,
}

/// MPC solve counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MpcCounts {
    /// Solves.
    pub solves: u64,
    /// Failed solves (LQR alone until the next one).
    pub failures: u64,
    /// Solves that needed the constrained QP (the active-set method or clarabel).
    pub constrained: u64,
    /// Of those, the ones clarabel solved because the active-set method could not.
    pub clarabel: u64,
}

/// The running statistics of a run.
#[derive(Debug)]
pub struct RunStats {
    /// Hash of every motor command sent.
    pub hash: CommandHash,
    /// Tick durations.
    pub tick: TickTimes,
    /// Durations of the ticks that ran an MPC solve.
    pub mpc_ticks: TickTimes,
    /// |tilt| after settling, deg.
    pub tilt: Magnitude,
    /// The same outside IDENTIFY and the settling time after it, deg.
    pub tilt_unexcited: Magnitude,
    /// Largest drift from the held position per plane in LQR and TRACK, m.
    pub max_abs_position: [f64; 2],
    /// Failsafes.
    pub failsafes: Vec<FailsafeRecord>,
    /// Refused commands with the reason.
    pub refusals: Vec<(f64, Command, &'static str)>,
    /// References slowed to the MPC's speed bound.
    pub slowed: Vec<(f64, Slowed)>,
    /// Frames that did not arrive in time.
    pub frame_timeouts: u64,
    /// MPC solve counts.
    pub mpc_counts: MpcCounts,
    settle: f64,
    armed_at: Option<f64>,
    identify_seen_at: Option<f64>,
    /// TRACK's samples since its reference (and origin) last changed.
    track_samples: Vec<TrackSample>,
    /// The reference and origin those samples follow.
    track_reference: Option<(Reference, [f64; 2])>,
    /// Each reference followed before, with its samples, measured after the run.
    track_segments: Vec<(Reference, [f64; 2], Vec<TrackSample>)>,
    export: Option<(Vec<QpStructure>, Vec<ExportedQp>)>,
}

impl RunStats {
    /// Statistics that start `settle` s after arming; `export`: keep every QP solved.
    pub fn new(settle: f64, export: bool) -> Self {
        Self {
            hash: CommandHash::default(),
            tick: TickTimes::new(1000.0),
            mpc_ticks: TickTimes::new(1000.0),
            tilt: Magnitude::default(),
            tilt_unexcited: Magnitude::default(),
            max_abs_position: [0.0; 2],
            failsafes: Vec::new(),
            refusals: Vec::new(),
            slowed: Vec::new(),
            frame_timeouts: 0,
            mpc_counts: MpcCounts::default(),
            settle,
            armed_at: None,
            identify_seen_at: None,
            track_samples: Vec::new(),
            track_reference: None,
            track_segments: Vec::new(),
            export: export.then(|| (Vec::new(), Vec::new())),
        }
    }

    /// A command went to the motors.
    pub fn sent(&mut self, motor: &MotorCommand) {
        self.hash.add(motor);
    }

    /// Records an event at `t` s; `left` is the vehicle time the run has left (TRACK's
    /// samples are reserved for it).
    pub fn event(&mut self, t: f64, event: &Event, left: f64, tick_period: f64) {
        match event {
            Event::Failsafe(kind, action) => {
                tracing::warn!(t, kind = kind.name(), action = action.name(), "failsafe");
                self.failsafes.push(FailsafeRecord {
                    t,
                    kind: *kind,
                    action: *action,
                });
            }
            Event::ModeChanged { from, to } => {
                tracing::info!(t, from = from.name(), to = to.name(), "mode");
                if *to == Mode::Track && left.is_finite() {
                    let ticks = (left / tick_period).ceil().max(0.0) as usize;
                    self.track_samples.reserve(ticks + 1);
                }
                if *to == Mode::Balance && *from == Mode::Idle {
                    self.armed_at = Some(t);
                }
            }
            // Refusals can come from the network at any rate: the first ones are logged and
            // kept, the rest reach the clients as events only.
            Event::Refused(command, why) if self.refusals.len() < MAX_REFUSALS_KEPT => {
                tracing::warn!(t, ?command, why, "command refused");
                self.refusals.push((t, *command, *why));
            }
            Event::ReferenceSlowed(slowed) if self.slowed.len() < MAX_REFUSALS_KEPT => {
                tracing::warn!(t, "{}", slowed.text());
                self.slowed.push((t, *slowed));
            }
            _ => {}
        }
    }

    /// Records one tick at `t` s that took `tick_us`.
    pub fn tick(&mut self, t: f64, tick_us: f64, core: &Core, out: &TickOutput, board: &dyn Board) {
        self.tick.record(tick_us);
        if core.mode() == Mode::Track {
            self.track_tick(t, tick_us, core, out, board);
        } else {
            // TRACK ended: keep its samples and measure them after the run (measuring a path
            // takes far longer than a frame period).
            self.close_track_segment();
        }
        if let Some(armed) = self.armed_at
            && core.armed()
            && t >= armed + self.settle
        {
            let states = &out.telemetry.states;
            let truth = board.plant().map(|p| [p.tilt(Plane::X), p.tilt(Plane::Y)]);
            let tilts = truth.unwrap_or([states[0][1], states[1][1]]);
            let magnitude = tilts[0].hypot(tilts[1]).to_degrees();
            self.tilt.add(magnitude);
            if core.mode() == Mode::Identify {
                self.identify_seen_at = Some(t);
            } else if self
                .identify_seen_at
                .is_none_or(|seen| t >= seen + self.settle)
            {
                self.tilt_unexcited.add(magnitude);
            }
            if matches!(core.mode(), Mode::Lqr | Mode::Track) {
                for i in 0..2 {
                    let drift = states[i][0] - out.telemetry.hold_position[i];
                    self.max_abs_position[i] = self.max_abs_position[i].max(drift.abs());
                }
            }
        }
    }

    fn track_tick(
        &mut self,
        t: f64,
        tick_us: f64,
        core: &Core,
        out: &TickOutput,
        board: &dyn Board,
    ) {
        let mut solved = false;
        for plane in Plane::BOTH {
            let Some(step) = core.last_mpc(plane) else {
                continue;
            };
            if step.time_us != out.telemetry.time_us {
                continue;
            }
            solved = true;
            let counts = &mut self.mpc_counts;
            counts.solves += 1;
            match step.kind {
                SolveKind::Failed => counts.failures += 1,
                SolveKind::LeastDistance | SolveKind::GoldfarbIdnani => counts.constrained += 1,
                SolveKind::Clarabel => {
                    counts.constrained += 1;
                    counts.clarabel += 1;
                }
                SolveKind::Unconstrained => {}
            }
            if let Some((structures, qps)) = &mut self.export
                && let Some(mpc) = core.mpc(plane)
            {
                if !structures.iter().any(|s| s.plane == plane.name()) {
                    structures.push(mpc.structure(plane.name()));
                }
                let mut qp = mpc.export(plane.name(), t, step.u0, step.kind);
                qp.tick_us = tick_us;
                qps.push(qp);
            }
        }
        if solved {
            self.mpc_ticks.record(tick_us);
        }
        // A new reference (or origin) starts a segment of its own: each is measured against the
        // reference it followed.
        let following = (core.reference(), core.track_origin());
        if self.track_reference != Some(following) {
            self.close_track_segment();
            self.track_reference = Some(following);
        }
        // Tilt and speed are the plant's own where there is one (SITL): the bounds are to hold on
        // the robot, not only on what its sensors say.
        let s = &out.telemetry.states;
        let (tilt, speed) = match board.plant() {
            Some(p) => (
                [p.tilt(Plane::X), p.tilt(Plane::Y)],
                [p.speed(Plane::X), p.speed(Plane::Y)],
            ),
            None => ([s[0][1], s[1][1]], [s[0][2], s[1][2]]),
        };
        self.track_samples.push(TrackSample {
            t,
            position: [s[0][0], s[1][0]],
            tilt_deg: tilt[0].abs().max(tilt[1].abs()).to_degrees(),
            speed,
        });
    }

    /// Keeps the current reference's samples for [`RunStats::tracking`].
    fn close_track_segment(&mut self) {
        if let Some((reference, origin)) = self.track_reference.take()
            && !self.track_samples.is_empty()
        {
            let samples = std::mem::take(&mut self.track_samples);
            self.track_segments.push((reference, origin, samples));
        }
    }

    /// Each reference TRACK followed, in order, measured against it (after the run: it takes a
    /// while).
    pub fn tracking(&mut self) -> Vec<TrackingReport> {
        self.close_track_segment();
        self.track_segments
            .drain(..)
            .map(|(reference, origin, samples)| measure(&reference, origin, &samples))
            .collect()
    }

    /// Writes the QPs kept for `--export-qps`.
    pub fn write_exported(&self, path: &std::path::Path) {
        let Some((structures, qps)) = &self.export else {
            return;
        };
        let json = serde_json::json!({ "structure": structures, "qps": qps });
        if let Err(e) = std::fs::write(path, json.to_string()) {
            tracing::error!(path = %path.display(), error = %e, "cannot write the exported QPs");
        }
    }
}
