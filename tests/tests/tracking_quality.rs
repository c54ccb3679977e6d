//! Issue 13's tracking table, re-measured: `ballbot sitl --track SPEC --seed 4` on the default
//! plant, the model identified in the same run. Paths within the speed bound are followed to
//! millimetres; paths faster than it are slowed along the same path and say so; and in the stress
//! cases the plant's own ball speed and tilt stay within the MPC's bounds. (`scripts/tracking_table.py`
//! prints the same table from the release binary.)

use std::path::PathBuf;

use autopilot::mission::shortcuts::Shortcut;
use autopilot::mpc::metrics::TrackingReport;
use autopilot::report::Report;
use autopilot::sitl::{MissionChoice, SitlOptions, run_sitl};

/// `MPC_SPEED_MAX` and `MPC_TILT_MAX` (the defaults).
const SPEED_MAX: f64 = 0.15;
const TILT_MAX: f64 = 3.0;

/// One run: the report and its TRACK period's figures.
fn track(spec: &str, params: Option<PathBuf>, plant: Option<PathBuf>) -> (TrackingReport, Report) {
    let options = SitlOptions {
        mission: MissionChoice::Shortcut(Shortcut::Track(spec.to_string())),
        seed: 4,
        params,
        plant,
        ..SitlOptions::default()
    };
    let report = run_sitl(&options).unwrap_or_else(|e| panic!("{spec}: {e}"));
    assert!(!report.fallen, "{spec}: fell");
    assert_eq!(report.final_mode, "TRACK", "{spec}");
    assert_eq!(report.mpc.as_ref().map(|m| m.failures), Some(0), "{spec}");
    let tracking = report.tracking.last().cloned().expect("a TRACK period");
    (tracking, report)
}

/// Runs the cases two at a time (the machine's cores); each result with its name.
fn run_all(
    cases: Vec<(&'static str, Option<PathBuf>, Option<PathBuf>)>,
) -> Vec<(&'static str, TrackingReport, Report)> {
    let mut out = Vec::new();
    for pair in cases.chunks(2) {
        let results: Vec<_> = std::thread::scope(|s| {
            let handles: Vec<_> = pair
                .iter()
                .map(|(spec, params, plant)| {
                    s.spawn(move || {
                        let (t, r) = track(spec, params.clone(), plant.clone());
                        (*spec, t, r)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a run"))
                .collect()
        });
        out.extend(results);
    }
    for (spec, t, _) in &out {
        eprintln!(
            "{spec:50} rms {:5.2} mm  max {:5.2} mm  plane speed {:.3} m/s  tilt {:.2} deg",
            t.rms_error_m * 1e3,
            t.max_error_m * 1e3,
            t.max_plane_speed_mps,
            t.max_abs_tilt_deg
        );
    }
    out
}

/// A file in a fresh temporary folder of this test.
fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ballbot-tracking-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Goal 1: at most 3 mm RMS and 8 mm at most off the path.
fn assert_followed_to_millimetres(spec: &str, t: &TrackingReport) {
    assert!(
        t.rms_error_m <= 0.003,
        "{spec}: rms cross-track {} m",
        t.rms_error_m
    );
    assert!(
        t.max_error_m <= 0.008,
        "{spec}: max cross-track {} m",
        t.max_error_m
    );
}

fn assert_within_bounds(spec: &str, t: &TrackingReport) {
    assert!(
        t.max_plane_speed_mps <= 1.05 * SPEED_MAX,
        "{spec}: the ball reached {:.4} m/s, the bound is {SPEED_MAX}",
        t.max_plane_speed_mps
    );
    assert!(
        t.max_abs_tilt_deg <= TILT_MAX,
        "{spec}: the body tilted {:.3} deg, the bound is {TILT_MAX}",
        t.max_abs_tilt_deg
    );
}

#[test]
fn paths_within_the_speed_bound_are_followed_to_3_mm_rms_and_8_mm_at_most() {
    let results = run_all(vec![
        ("square:1.0:0.1", None, None),
        ("circle:0.5:30", None, None),
        ("figure-eight:0.5:40", None, None),
        // Irregular: a diagonal and a leg back, dwelling 1 s; and five corners with no dwell.
        ("waypoints:0.1:1:0.5,0:0.8,0.4:0.2,0.6", None, None),
        (
            "waypoints:0.13:0:0.3,0.1:0.5,-0.2:0.9,0.4:0.1,0.5",
            None,
            None,
        ),
    ]);
    for (spec, t, report) in &results {
        assert!(
            report.slowed_references.is_empty(),
            "{spec}: slowed though within the bound"
        );
        assert_followed_to_millimetres(spec, t);
        assert_within_bounds(spec, t);
    }
}

#[test]
fn paths_faster_than_the_bound_are_slowed_along_the_same_path_and_say_so() {
    let results = run_all(vec![
        ("square:1.0:0.3", None, None),
        ("circle:0.5:10", None, None),
        ("figure-eight:1.0:40", None, None),
        ("smooth-step:y:1.0:1", None, None),
    ]);
    // Each asks an axis for more than 0.135 m/s (0.9 of the bound, MPC_REF_SPEED).
    let pi = std::f64::consts::PI;
    let asked = [0.3, pi * 0.1, 2.0 * pi / 40.0, pi / 2.0];
    for ((spec, t, report), asked) in results.iter().zip(asked) {
        let slowed = report
            .slowed_references
            .first()
            .unwrap_or_else(|| panic!("{spec}: no report entry"));
        assert!(
            (slowed.asked_mps - asked).abs() < 1e-9,
            "{spec}: {slowed:?}"
        );
        assert!((slowed.allowed_mps - 0.9 * SPEED_MAX).abs() < 1e-12);
        assert!((slowed.factor - asked / (0.9 * SPEED_MAX)).abs() < 1e-9);
        assert!(
            report.summary_text().contains("the reference was slowed"),
            "{spec}: the summary does not say so"
        );
        if spec.starts_with("smooth-step") {
            // Slowed 11.6 times it does not overshoot (riding the bound, it does: 6-8 %).
            let overshoot = t.overshoot_percent.expect("a step");
            assert!(overshoot <= 2.0, "{spec}: overshoot {overshoot} %");
            assert!(
                t.settle_s.is_some_and(|s| s <= 12.0),
                "{spec}: {:?}",
                t.settle_s
            );
        } else {
            // Followed on its own path: as close as a path within the bound.
            assert_followed_to_millimetres(spec, t);
        }
        assert_within_bounds(spec, t);
    }
}

#[test]
fn tight_curves_within_the_speed_bound_are_slowed_to_the_acceleration_bound() {
    // 0.126 m/s, within the speed bound, but 0.158 and 0.316 m/s^2 of centripetal acceleration
    // (3.4 and 4.6 mm RMS off the path when followed as given).
    let results = run_all(vec![
        ("circle:0.1:5", None, None),
        ("figure-eight:0.1:5", None, None),
    ]);
    let w = 2.0 * std::f64::consts::PI / 5.0;
    for ((spec, t, report), asked) in results.iter().zip([0.1 * w * w, 0.2 * w * w]) {
        let slowed = report
            .slowed_references
            .first()
            .unwrap_or_else(|| panic!("{spec}: no report entry"));
        assert!(
            (slowed.asked_mps2 - asked).abs() < 1e-9,
            "{spec}: {slowed:?}"
        );
        assert!(
            (slowed.factor - (asked / 0.1).sqrt()).abs() < 1e-9,
            "{spec}: {slowed:?}"
        );
        assert_followed_to_millimetres(spec, t);
        assert_within_bounds(spec, t);
    }
}

#[test]
fn the_bounds_hold_on_the_plant_in_the_stress_cases() {
    // Nothing slowed (MPC_REF_SPEED = MPC_REF_ACC = 0): the MPC's bounds alone hold the ball back.
    let as_given = temp_file("as-given.toml", "MPC_REF_SPEED = 0\nMPC_REF_ACC = 0\n");
    let plant = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hal/plants/default.toml"),
    )
    .unwrap();
    // Five times the sensor noise of the default plant.
    let noisy = plant
        .replace("tilt_sigma_deg = 0.05", "tilt_sigma_deg = 0.25")
        .replace("rate_sigma_dps = 0.2", "rate_sigma_dps = 1.0")
        .replace("noise_counts = 0.3", "noise_counts = 1.5");
    assert_ne!(
        noisy, plant,
        "the plant file changed: update the replacements"
    );
    let noisy = temp_file("noisy.toml", &noisy);
    let p = || Some(as_given.clone());
    let results = run_all(vec![
        ("smooth-step:y:1.0:1", p(), None),
        ("smooth-step:y:1.0:2", p(), None),
        ("smooth-step:y:1.0:3", p(), None),
        ("square:1.0:0.3", p(), None),
        ("circle:0.5:10", p(), None),
        ("smooth-step:y:0.2", p(), Some(noisy)),
    ]);
    for (spec, t, report) in &results {
        assert_within_bounds(spec, t);
        if spec.starts_with("smooth-step:y:0.2") {
            assert!(report.slowed_references.is_empty(), "{spec}");
        } else {
            // Too fast for the bound, followed as given: announced, not slowed.
            let entry = report.slowed_references.first().expect("announced");
            assert_eq!(entry.factor, 1.0, "{spec}");
            assert!(
                report.summary_text().contains("followed as given"),
                "{spec}: the summary does not say so"
            );
        }
        if spec.starts_with("smooth-step:y:1.0") {
            assert!(
                t.settle_s.is_some_and(|s| s < 12.0),
                "{spec}: {:?}",
                t.settle_s
            );
        }
    }
    let (_, noisy_step, _) = &results[5];
    assert!(
        noisy_step.settle_s.is_some_and(|s| s <= 5.0),
        "{:?}",
        noisy_step.settle_s
    );
}
