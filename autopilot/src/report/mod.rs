//! The run report: an interface that scripts and tests read, so fields are added, never
//! renamed.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::design::LqrDesign;
use crate::mpc::metrics::TrackingReport;
use crate::runtime::RunSummary;

mod identification;
mod mission;
mod mpc;

pub use identification::{IdentificationEntry, IdentificationFailure, identification_entries};
pub use mission::{MissionOutcome, StepReport};
pub use mpc::MpcReport;

fn fmt_num(x: f64) -> String {
    // Non-finite numbers are `null` in the JSON.
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "-".to_string()
    }
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("-".to_string(), fmt_num)
}

/// Balance quality after settling.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BalanceReport {
    /// Largest |tilt|, deg.
    pub max_abs_tilt_deg: f64,
    /// RMS tilt, deg.
    pub rms_tilt_deg: f64,
    /// Largest position excursion from the hold point in LQR, per plane, m.
    pub max_abs_position_m: [f64; 2],
    /// Largest |tilt| outside IDENTIFY (whose excitation tilts on purpose) and the settling
    /// time after it, deg.
    pub unexcited_max_abs_tilt_deg: f64,
    /// RMS tilt outside IDENTIFY, deg.
    pub unexcited_rms_tilt_deg: f64,
}

/// The plant's linearization of a plane.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[allow(non_snake_case)]
pub struct TruthPlane {
    /// `A`, rows.
    pub A: [[f64; 4]; 4],
    /// `B`.
    pub B: [f64; 4],
    /// `p1..p8`.
    pub p: [f64; 8],
}

/// An LQR design.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[allow(non_snake_case)]
pub struct LqrReport {
    /// The gain (5 entries with the delay state).
    pub K: Vec<f64>,
    /// State weights.
    pub Q: [f64; 4],
    /// Input weight.
    pub R: f64,
    /// Largest closed-loop eigenvalue magnitude.
    pub max_abs_eig: f64,
    /// Riccati residual.
    pub riccati_residual: f64,
    /// Where the model came from.
    pub model_source: String,
    /// The model's `p1..p8`.
    pub model_p: [f64; 8],
}

impl From<&LqrDesign> for LqrReport {
    fn from(d: &LqrDesign) -> Self {
        Self {
            K: if d.with_delay {
                d.k.to_vec()
            } else {
                d.k[..4].to_vec()
            },
            Q: d.q,
            R: d.r,
            max_abs_eig: d.max_abs_eig,
            riccati_residual: d.residual,
            model_source: d.source.name().to_string(),
            model_p: d.model.p,
        }
    }
}

/// Tick timing.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TickReport {
    /// Median, us.
    pub us_p50: f64,
    /// 99th percentile, us.
    pub us_p99: f64,
    /// Ticks over 1 ms.
    pub overruns: u64,
}

/// A failsafe.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FailsafeReport {
    /// Vehicle time, s.
    pub t: f64,
    /// What.
    pub kind: String,
    /// What was done.
    pub action: String,
}

/// A refused command.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RefusalReport {
    /// Vehicle time, s.
    pub t: f64,
    /// The command.
    pub command: String,
    /// Why.
    pub reason: String,
}

/// A reference slowed to the MPC's speed bound.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SlowedReport {
    /// Vehicle time, s.
    pub t: f64,
    /// The fastest either axis of the reference asked for, m/s.
    pub asked_mps: f64,
    /// What it was slowed to, m/s.
    pub allowed_mps: f64,
    /// The largest acceleration of either axis it asked for (curves), m/s^2.
    pub asked_mps2: f64,
    /// What a curve's acceleration is limited to, m/s^2.
    pub allowed_mps2: f64,
    /// How many times slower it was followed.
    pub factor: f64,
}

/// A helper thread that failed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ThreadFailureEntry {
    /// When the run heard of it, s since the first frame.
    pub t: f64,
    /// The thread.
    pub thread: String,
    /// The panic's message or the error it stopped on.
    pub message: String,
}

/// The report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Report {
    /// Format version.
    pub version: u32,
    /// Seed of the simulation.
    pub seed: u64,
    /// What ran.
    pub mission: String,
    /// The plant file.
    pub plant: String,
    /// Vehicle time, s (simulated in SITL, the board's on the robot); the JSON key stays
    /// `sim_seconds`, which the report's readers use.
    #[serde(rename = "sim_seconds")]
    pub vehicle_seconds: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// sim / wall.
    pub realtime_factor: f64,
    /// Whether it fell.
    pub fallen: bool,
    /// Ended by Ctrl-C (or another interrupt) before its duration.
    pub interrupted: bool,
    /// Mode at the end.
    pub final_mode: String,
    /// SHA-256 of every motor command.
    pub motor_command_hash: String,
    /// Balance quality.
    pub balance: BalanceReport,
    /// SITL: the plant's linearization per plane.
    pub truth: Option<BTreeMap<String, TruthPlane>>,
    /// Identification results, one per identified plane.
    pub identification: Vec<IdentificationEntry>,
    /// Identification workers that failed (panicked), with the message.
    pub identification_failures: Vec<String>,
    /// Helper threads that failed (the recorder, a ground-station link, the live view, the
    /// mission) while the robot went on.
    pub thread_failures: Vec<ThreadFailureEntry>,
    /// LQR designs per plane.
    pub lqr: BTreeMap<String, LqrReport>,
    /// Tracking results.
    pub tracking: Vec<TrackingReport>,
    /// MPC statistics (when the MPC solved).
    pub mpc: Option<MpcReport>,
    /// Tick timing.
    pub tick: TickReport,
    /// Failsafes that fired.
    pub failsafes: Vec<FailsafeReport>,
    /// Commands refused.
    pub refusals: Vec<RefusalReport>,
    /// References faster than the MPC's speed bound: slowed along the same path (`factor` above
    /// 1), or followed as given with the bound holding the ball back (`factor` 1).
    pub slowed_references: Vec<SlowedReport>,
    /// Frames that did not arrive in time.
    pub frame_timeouts: u64,
    /// Faults of the board's frames: its clock going back or jumping, trackball readings that
    /// jumped.
    pub board_faults: crate::core::BoardFaults,
    /// Telemetry samples the run's clients were too slow to take.
    pub hub_dropped: u64,
    /// What each ground-station link counted (frames, bad frames, unsigned frames dropped).
    pub gcs: Vec<crate::gcs::LinkReport>,
    /// Path of the flight log (MCAP), when one was written.
    pub log: Option<String>,
    /// How the mission went (its file, end and steps), when one ran.
    pub mission_run: Option<MissionOutcome>,
}

impl Report {
    /// A run's report: the summary's figures and the LQR of each plane the core ended with.
    /// SITL adds the truth.
    pub fn of_run(
        summary: &RunSummary,
        core: &crate::Core,
        seed: u64,
        mission: &str,
        plant: &str,
    ) -> Self {
        let mut report = Self::from_summary(summary, seed, mission, plant);
        report.board_faults = core.board_faults();
        for plane in hal::Plane::BOTH {
            if let Some(design) = core.lqr(plane) {
                report
                    .lqr
                    .insert(plane.name().to_string(), LqrReport::from(design));
            }
        }
        report
    }

    /// The parts a run summary fills (all but the LQRs and the truth).
    pub fn from_summary(summary: &RunSummary, seed: u64, mission: &str, plant: &str) -> Self {
        Self {
            version: 1,
            seed,
            mission: mission.to_string(),
            plant: plant.to_string(),
            vehicle_seconds: summary.vehicle_seconds,
            interrupted: summary.interrupted,
            wall_seconds: summary.wall_seconds,
            realtime_factor: summary.vehicle_seconds / summary.wall_seconds.max(1e-9),
            fallen: summary.fallen,
            final_mode: summary.final_mode.name().to_string(),
            motor_command_hash: summary.motor_command_hash.clone(),
            balance: BalanceReport {
                max_abs_tilt_deg: summary.tilt_deg.max_abs(),
                rms_tilt_deg: summary.tilt_deg.rms(),
                max_abs_position_m: summary.max_abs_position,
                unexcited_max_abs_tilt_deg: summary.tilt_unexcited_deg.max_abs(),
                unexcited_rms_tilt_deg: summary.tilt_unexcited_deg.rms(),
            },
            truth: None,
            identification: identification_entries(&summary.identifications),
            identification_failures: summary.identification_failures.clone(),
            thread_failures: summary
                .thread_failures
                .iter()
                .map(|(t, f)| ThreadFailureEntry {
                    t: *t,
                    thread: f.thread.clone(),
                    message: f.message.clone(),
                })
                .collect(),
            lqr: BTreeMap::new(),
            tracking: summary.tracking.clone(),
            mpc: MpcReport::of(summary),
            tick: TickReport {
                us_p50: summary.tick.quantile(0.5),
                us_p99: summary.tick.quantile(0.99),
                overruns: summary.tick.overruns(),
            },
            failsafes: summary
                .failsafes
                .iter()
                .map(|f| FailsafeReport {
                    t: f.t,
                    kind: f.kind.name().to_string(),
                    action: f.action.name().to_string(),
                })
                .collect(),
            refusals: summary
                .refusals
                .iter()
                .map(|(t, c, why)| RefusalReport {
                    t: *t,
                    command: format!("{c:?}"),
                    reason: why.to_string(),
                })
                .collect(),
            slowed_references: summary
                .slowed
                .iter()
                .map(|(t, s)| SlowedReport {
                    t: *t,
                    asked_mps: s.asked_mps,
                    allowed_mps: s.allowed_mps,
                    asked_mps2: s.asked_mps2,
                    allowed_mps2: s.allowed_mps2,
                    factor: s.factor,
                })
                .collect(),
            frame_timeouts: summary.frame_timeouts,
            board_faults: Default::default(),
            hub_dropped: summary.hub_dropped,
            gcs: Vec::new(),
            log: None,
            mission_run: None,
        }
    }

    /// The terminal summary.
    pub fn summary_text(&self) -> String {
        let mut out = String::new();
        out.push_str(&format!(
            "ballbot {}: {:.1} s simulated in {:.2} s ({:.0}x real time), seed {}{}\n",
            self.mission,
            self.vehicle_seconds,
            self.wall_seconds,
            self.realtime_factor,
            self.seed,
            if self.interrupted {
                ", interrupted"
            } else {
                ""
            }
        ));
        out.push_str(&format!(
            "  final mode {}, fallen: {}, tilt after settling: max {:.3} deg, rms {:.3} deg",
            self.final_mode, self.fallen, self.balance.max_abs_tilt_deg, self.balance.rms_tilt_deg
        ));
        if !self.identification.is_empty() {
            out.push_str(&format!(
                " (outside IDENTIFY and 2 s after: max {:.3} deg, rms {:.3} deg)",
                self.balance.unexcited_max_abs_tilt_deg, self.balance.unexcited_rms_tilt_deg
            ));
        }
        out.push('\n');
        for id in &self.identification {
            let fits = id.fits();
            out.push_str(&format!(
                "  identification {}: accepted {} ({}), fits {} / {} / {} %, p = {}\n",
                id.plane(),
                id.accepted(),
                id.reason(),
                fmt_opt(fits.map(|f| f.tilt)),
                fmt_opt(fits.map(|f| f.pos_rate)),
                fmt_opt(fits.map(|f| f.tilt_rate)),
                id.p()
                    .map(|p| p.map(fmt_num).join(", "))
                    .unwrap_or_default()
            ));
            if let (Some(p), Some(sigma)) = (id.p(), id.p_sigma()) {
                let relative: Vec<String> = (0..8)
                    .map(|i| match sigma[i] / p[i].abs() {
                        r if r.is_finite() => format!("{:.2}", 100.0 * r),
                        _ => "-".to_string(),
                    })
                    .collect();
                out.push_str(&format!(
                    "    predicted sd of p1..p8: {} %\n",
                    relative.join(", ")
                ));
            }
        }
        for failure in &self.identification_failures {
            out.push_str(&format!("  {failure}\n"));
        }
        for f in &self.thread_failures {
            out.push_str(&format!(
                "  at {:.3} s the {} thread failed: {}\n",
                f.t, f.thread, f.message
            ));
        }
        for (plane, lqr) in &self.lqr {
            out.push_str(&format!(
                "  LQR {plane} ({} model): K = {:?}, max |eig| {:.5}\n",
                lqr.model_source,
                lqr.K.iter().map(|k| format!("{k:.4}")).collect::<Vec<_>>(),
                lqr.max_abs_eig
            ));
        }
        for t in &self.tracking {
            let what = match t.kind.as_str() {
                "smooth-step" => format!(
                    "{} m in {}: within 1 cm after {} s, overshoot {} %",
                    fmt_num(t.distance_m),
                    t.axis.as_deref().unwrap_or("?"),
                    fmt_opt(t.settle_s),
                    fmt_opt(t.overshoot_percent),
                ),
                "hold" => format!("rms drift {} m", fmt_num(t.rms_error_m)),
                _ => format!(
                    "({} m): rms cross-track {} m, max {} m",
                    fmt_num(t.distance_m),
                    fmt_num(t.rms_error_m),
                    fmt_num(t.max_error_m),
                ),
            };
            out.push_str(&format!(
                "  tracking {} {what}; final error {} m, max tilt {} deg, max speed {} m/s\n",
                t.kind,
                fmt_opt(t.final_error_m),
                fmt_num(t.max_abs_tilt_deg),
                fmt_num(t.max_speed_mps),
            ));
        }
        if let Some(m) = &self.mpc {
            out.push_str(&format!(
                "  mpc: {} solves, {} constrained ({} by clarabel), {} failed; tick with solve median {} us, p99 {} us\n",
                m.solves, m.constrained, m.clarabel, m.failures, fmt_num(m.solve_us_p50), fmt_num(m.solve_us_p99)
            ));
        }
        out.push_str(&format!(
            "  tick: median {:.1} us, p99 {:.1} us, {} over 1 ms\n",
            self.tick.us_p50, self.tick.us_p99, self.tick.overruns
        ));
        for f in &self.failsafes {
            out.push_str(&format!(
                "  failsafe at {:.2} s: {} -> {}\n",
                f.t, f.kind, f.action
            ));
        }
        let f = &self.board_faults;
        if f.clock_back + f.clock_jump + f.trackball_jump > 0 {
            out.push_str(&format!(
                "  board faults: clock back {} times, jumped {} times; {} trackball readings \
                 jumped (taken as no motion)\n",
                f.clock_back, f.clock_jump, f.trackball_jump
            ));
        }
        if self.hub_dropped > 0 {
            out.push_str(&format!(
                "  {} telemetry samples skipped by clients slower than the run (a ground-station \
                 link needs only the latest)\n",
                self.hub_dropped
            ));
        }
        for r in &self.refusals {
            out.push_str(&format!(
                "  refused at {:.2} s: {} ({})\n",
                r.t, r.command, r.reason
            ));
        }
        for s in &self.slowed_references {
            if s.factor > 1.0 {
                out.push_str(&format!(
                    "  at {:.2} s the reference was slowed {:.2}x: it asks {:.3} m/s of an axis, \
                     the MPC allows {:.3} m/s\n",
                    s.t, s.factor, s.asked_mps, s.allowed_mps
                ));
                if s.allowed_mps2 > 0.0 && s.asked_mps2 > s.allowed_mps2 {
                    out.push_str(&format!(
                        "    and {:.3} m/s^2 of acceleration, a curve is allowed {:.3} m/s^2\n",
                        s.asked_mps2, s.allowed_mps2
                    ));
                }
            } else {
                out.push_str(&format!(
                    "  at {:.2} s the reference asks {:.3} m/s of an axis: followed as given, \
                     the MPC's bound holds the ball to {:.3} m/s\n",
                    s.t, s.asked_mps, s.allowed_mps
                ));
            }
        }
        if let Some(m) = &self.mission_run {
            out.push_str(&m.text());
        }
        out.push_str(&format!(
            "  motor command hash {}\n",
            self.motor_command_hash
        ));
        out
    }

    /// The report as Markdown: the summary, then the mission's steps as a table.
    pub fn markdown(&self) -> String {
        let mut out = format!("# ballbot run: {}\n\n```\n", self.mission);
        out.push_str(&self.summary_text());
        out.push_str("```\n\n");
        if let Some(m) = &self.mission_run {
            out.push_str(&m.markdown());
        }
        out
    }
}

#[cfg(test)]
mod tests;
