//! The report is an interface: its JSON keys are pinned here, on a report built from a small
//! hand-made run summary.

use std::collections::BTreeSet;

use serde_json::Value;

use super::Report;
use crate::identify::{Fits, Identification, IdentifyError, LineCheck};
use crate::mode::{FailsafeAction, FailsafeKind, Mode};
use crate::mpc::metrics::TrackingReport;
use crate::runtime::{FailsafeRecord, IdentifyOutcome, MpcCounts, RunSummary};
use crate::stats::{Magnitude, TickTimes};

fn identification() -> Identification {
    let fits = Fits {
        tilt: 70.0,
        pos_rate: 50.0,
        tilt_rate: 45.0,
    };
    Identification {
        plane: "y".to_string(),
        p: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0],
        p_sigma: Some([0.01; 8]),
        method: "lines".to_string(),
        p_initial: [0.5; 8],
        tilt_offset: 0.001,
        initial_state: [0.0; 3],
        fit_percent: fits,
        fit_truth_percent: Some(fits),
        accepted: true,
        reason: "every fit above 40 %".to_string(),
        iterations: 12,
        seconds: 0.5,
        fit_seconds: 0.1,
        samples: 40000,
        lines: vec![LineCheck {
            hz: 0.1,
            measured: [1.0; 3],
            model: [1.0; 3],
        }],
        lqr_max_abs_eig: Some(0.99),
    }
}

fn summary() -> RunSummary {
    let mut tick = TickTimes::new(1000.0);
    tick.record(20.0);
    let mut mpc_ticks = TickTimes::new(1000.0);
    mpc_ticks.record(300.0);
    let mut tilt = Magnitude::default();
    tilt.add(0.1);
    RunSummary {
        vehicle_seconds: 5.0,
        wall_seconds: 0.5,
        fallen: false,
        final_mode: Mode::Track,
        interrupted: false,
        motor_command_hash: "00".to_string(),
        tilt_deg: tilt,
        tilt_unexcited_deg: tilt,
        max_abs_position: [0.01, 0.02],
        tick,
        failsafes: vec![FailsafeRecord {
            t: 1.0,
            kind: FailsafeKind::GcsLost,
            action: FailsafeAction::Hold,
        }],
        refusals: vec![(2.0, crate::Command::Arm, "already armed")],
        slowed: vec![(
            3.0,
            crate::mode::Slowed {
                asked_mps: 0.3,
                allowed_mps: 0.135,
                asked_mps2: 0.0,
                allowed_mps2: 0.1,
                factor: 0.3 / 0.135,
            },
        )],
        frame_timeouts: 0,
        identifications: vec![
            IdentifyOutcome {
                plane: "y".to_string(),
                result: Ok(identification()),
            },
            IdentifyOutcome {
                plane: "x".to_string(),
                result: Err(IdentifyError::NoController),
            },
        ],
        identification_failures: vec!["the identification failed: singular".to_string()],
        thread_failures: vec![(
            4.5,
            crate::watch::ThreadFailure {
                thread: "recorder".to_string(),
                message: "No space left on device".to_string(),
            },
        )],
        hub_dropped: 3,
        tracking: vec![TrackingReport {
            kind: "smooth-step".to_string(),
            axis: Some("y".to_string()),
            distance_m: 0.2,
            settle_s: Some(3.0),
            overshoot_percent: Some(2.0),
            max_abs_tilt_deg: 1.0,
            max_speed_mps: 0.1,
            max_plane_speed_mps: 0.09,
            rms_error_m: 0.01,
            max_error_m: 0.05,
            final_error_m: Some(0.001),
        }],
        mpc_counts: MpcCounts {
            solves: 10,
            failures: 1,
            constrained: 2,
            clarabel: 1,
        },
        mpc_ticks,
    }
}

/// Every key path of a JSON value (`a.b`, `a[].b` for the entries of an array).
fn key_paths(value: &Value, prefix: &str, into: &mut BTreeSet<String>) {
    match value {
        Value::Object(map) => {
            for (key, v) in map {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                into.insert(path.clone());
                key_paths(v, &path, into);
            }
        }
        Value::Array(items) => {
            for v in items {
                key_paths(v, &format!("{prefix}[]"), into);
            }
        }
        _ => {}
    }
}

fn report_json() -> Value {
    let core = crate::Core::new(crate::Params::default());
    let report = Report::of_run(&summary(), &core, 7, "test", "plant.toml");
    serde_json::to_value(report).expect("a report serializes")
}

/// The keys of the report before its entries were typed, and the two added since.
const KEYS: &[&str] = &[
    "balance",
    "balance.max_abs_position_m",
    "balance.max_abs_tilt_deg",
    "balance.rms_tilt_deg",
    "balance.unexcited_max_abs_tilt_deg",
    "balance.unexcited_rms_tilt_deg",
    "board_faults",
    "board_faults.clock_back",
    "board_faults.clock_jump",
    "board_faults.trackball_jump",
    "failsafes",
    "failsafes[].action",
    "failsafes[].kind",
    "failsafes[].t",
    "fallen",
    "final_mode",
    "frame_timeouts",
    "gcs",
    "hub_dropped",
    "identification",
    "identification[].accepted",
    "identification[].fit_percent",
    "identification[].fit_percent.pos_rate",
    "identification[].fit_percent.tilt",
    "identification[].fit_percent.tilt_rate",
    "identification[].fit_seconds",
    "identification[].fit_truth_percent",
    "identification[].fit_truth_percent.pos_rate",
    "identification[].fit_truth_percent.tilt",
    "identification[].fit_truth_percent.tilt_rate",
    "identification[].initial_state",
    "identification[].iterations",
    "identification[].lines",
    "identification[].lines[].hz",
    "identification[].lines[].measured",
    "identification[].lines[].model",
    "identification[].lqr_max_abs_eig",
    "identification[].method",
    "identification[].p",
    "identification[].p_initial",
    "identification[].p_sigma",
    "identification[].plane",
    "identification[].reason",
    "identification[].samples",
    "identification[].seconds",
    "identification[].tilt_offset",
    "identification_failures",
    "interrupted",
    "log",
    "lqr",
    "mission",
    "mission_run",
    "motor_command_hash",
    "mpc",
    "mpc.clarabel",
    "mpc.constrained",
    "mpc.failures",
    "mpc.solve_us_p50",
    "mpc.solve_us_p99",
    "mpc.solves",
    "mpc.timing",
    "plant",
    "realtime_factor",
    "refusals",
    "refusals[].command",
    "refusals[].reason",
    "refusals[].t",
    "seed",
    "sim_seconds",
    "slowed_references",
    "slowed_references[].allowed_mps",
    "slowed_references[].allowed_mps2",
    "slowed_references[].asked_mps",
    "slowed_references[].asked_mps2",
    "slowed_references[].factor",
    "slowed_references[].t",
    "thread_failures",
    "thread_failures[].message",
    "thread_failures[].t",
    "thread_failures[].thread",
    "tick",
    "tick.overruns",
    "tick.us_p50",
    "tick.us_p99",
    "tracking",
    "tracking[].axis",
    "tracking[].distance_m",
    "tracking[].final_error_m",
    "tracking[].kind",
    "tracking[].max_abs_tilt_deg",
    "tracking[].max_error_m",
    "tracking[].max_plane_speed_mps",
    "tracking[].max_speed_mps",
    "tracking[].overshoot_percent",
    "tracking[].rms_error_m",
    "tracking[].settle_s",
    "truth",
    "version",
    "wall_seconds",
];

#[test]
fn the_report_keeps_its_json_keys() {
    // GIVEN a run with an identification, a failed one, tracking and MPC solves
    // WHEN its report is serialized
    let mut keys = BTreeSet::new();
    key_paths(&report_json(), "", &mut keys);
    // THEN the keys are the interface's
    let expected: BTreeSet<String> = KEYS.iter().map(|k| k.to_string()).collect();
    assert_eq!(keys, expected);
}

#[test]
fn a_failed_identification_is_an_entry_not_accepted_with_its_reason() {
    // GIVEN a run whose x plane had no controller record
    // WHEN its report is serialized
    let json = report_json();
    // THEN the entry names the plane, is not accepted and says why
    let failed = &json["identification"][1];
    assert_eq!(failed["plane"], "x");
    assert_eq!(failed["accepted"], false);
    assert_eq!(failed["reason"], "the record does not say which loop ran");
    assert_eq!(failed.as_object().map(|o| o.len()), Some(3));
}

#[test]
fn the_report_carries_identification_failures_and_dropped_samples() {
    // GIVEN a run whose identification worker panicked and whose clients dropped 3 samples
    // WHEN its report is serialized
    let json = report_json();
    // THEN both are there
    assert_eq!(
        json["identification_failures"][0],
        "the identification failed: singular"
    );
    assert_eq!(json["hub_dropped"], 3);
    assert_eq!(json["thread_failures"][0]["thread"], "recorder");
    assert_eq!(json["thread_failures"][0]["t"], 4.5);
    assert_eq!(json["mpc"]["solves"], 10);
    assert_eq!(json["tracking"][0]["settle_s"], 3.0);
}

#[test]
fn the_summary_text_reads_the_typed_entries() {
    // GIVEN a run's report
    let core = crate::Core::new(crate::Params::default());
    let report = Report::of_run(&summary(), &core, 7, "test", "plant.toml");
    // WHEN summarized
    let text = report.summary_text();
    // THEN each entry has its line
    for line in [
        "  identification y: accepted true (every fit above 40 %), fits 70.0000 / 50.0000 / \
         45.0000 %, p = 1.0000, 2.0000, 3.0000, 4.0000, 5.0000, 6.0000, 7.0000, 8.0000\n",
        "  identification x: accepted false (the record does not say which loop ran), fits - / \
         - / - %, p = \n",
        "  the identification failed: singular\n",
        "  tracking smooth-step 0.2000 m in y: within 1 cm after 3.0000 s, overshoot 2.0000 %; \
         final error 0.0010 m, max tilt 1.0000 deg, max speed 0.1000 m/s\n",
        "  mpc: 10 solves, 2 constrained (1 by clarabel), 1 failed; tick with solve median \
         300.0500 us, p99 300.0500 us\n",
        "  3 telemetry samples skipped by clients slower than the run (a ground-station link \
         needs only the latest)\n",
        "  at 3.00 s the reference was slowed 2.22x: it asks 0.300 m/s of an axis, the MPC \
         allows 0.135 m/s\n",
    ] {
        assert!(text.contains(line), "{line:?} not in\n{text}");
    }
}
