//! Mission files as a user runs them: `ballbot sitl --mission FILE`, `ballbot check FILE`,
//! the sandbox's limits and errors, and every shipped mission.

use std::path::PathBuf;
use std::process::{Command, Output};

fn ballbot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ballbot"))
        .args(args)
        .output()
        .expect("ballbot runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ballbot-missions-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A mission file with this text.
fn mission(name: &str, text: &str) -> PathBuf {
    let path = temp(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn shipped(name: &str) -> String {
    format!("{}/../missions/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The identified model of the default plant (MDL_USE = 1): missions skip identifying.
fn model_params() -> String {
    format!("{}/../tests/gcs/model.toml", env!("CARGO_MANIFEST_DIR"))
}

/// Runs `ballbot sitl --mission FILE --gcs none ...`; its output and report.
fn sitl(file: &str, extra: &[&str], report_name: &str) -> (Output, serde_json::Value) {
    let report = temp(report_name);
    let out = ballbot(
        &[
            &["sitl", "--mission", file, "--gcs", "none", "--report"][..],
            &[report.to_str().unwrap()],
            extra,
        ]
        .concat(),
    );
    let json = std::fs::read_to_string(&report)
        .map(|t| serde_json::from_str(&t).unwrap())
        .unwrap_or(serde_json::Value::Null);
    (out, json)
}

#[test]
fn an_endless_loop_is_stopped_by_the_operation_limit_and_the_robot_keeps_balancing() {
    // GIVEN a mission that arms and then computes forever without waiting
    let file = mission(
        "endless.rhai",
        "wait(0.2);\narm();\nlet n = 0;\nloop { n += 1; }\n",
    );
    // WHEN it runs
    let (out, r) = sitl(file.to_str().unwrap(), &[], "endless.json");
    // THEN the limit stops it with a message naming the limit and where
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("MIS_OPS") && err.contains("line 4"), "{err}");
    let m = &r["mission_run"];
    assert_eq!(m["end"], "failed");
    assert_eq!(m["line"], 4);
    // ...and the robot is left balancing (no model: BALANCE), upright
    assert_eq!(r["final_mode"], "BALANCE");
    assert_eq!(r["fallen"], false);
    let report_md = temp("endless.md");
    assert!(
        std::fs::read_to_string(report_md)
            .unwrap()
            .contains("MIS_OPS")
    );
}

#[test]
fn a_syntax_error_is_reported_with_line_and_column_before_anything_is_armed() {
    let file = mission("syntax.rhai", "wait(0.2);\narm();\nlet x = ;\n");
    let (out, r) = sitl(file.to_str().unwrap(), &[], "syntax.json");
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("syntax.rhai:3:9"), "{err}");
    // Nothing ran: no report.
    assert!(r.is_null(), "{r}");
}

#[test]
fn a_runtime_error_mid_mission_reports_where_and_leaves_the_robot_balancing() {
    // GIVEN a mission that excites and then sets a parameter that does not exist
    let file = mission(
        "runtime.rhai",
        "wait(0.2);\narm();\nmode(\"IDENTIFY\");\nwait(3);\nset_param(\"NO_SUCH\", 1);\nwait(60);\n",
    );
    let (out, r) = sitl(file.to_str().unwrap(), &[], "runtime.json");
    // THEN the error names the parameter, the line and the column
    assert!(!out.status.success());
    let m = &r["mission_run"];
    assert_eq!(m["end"], "failed", "{m}");
    assert_eq!(m["line"], 5);
    assert_eq!(m["column"], 1);
    assert!(m["reason"].as_str().unwrap().contains("NO_SUCH"), "{m}");
    // ...and IDENTIFY's excitation is stopped: the robot balances in BALANCE (no model), 5 s on
    assert_eq!(r["final_mode"], "BALANCE");
    assert_eq!(r["fallen"], false);
    let t = r["sim_seconds"].as_f64().unwrap();
    assert!((t - (3.2 + 5.0)).abs() < 0.05, "ran {t} s");
}

#[test]
fn with_a_model_a_failed_mission_leaves_the_robot_in_lqr() {
    let file = mission(
        "lqr-fail.rhai",
        "wait(0.2);\narm();\nwait(1);\nsmooth_step(#{ axis: \"z\", distance: 0.1 });\n",
    );
    let (out, r) = sitl(
        file.to_str().unwrap(),
        &["--params", &model_params()],
        "lqr-fail.json",
    );
    assert!(!out.status.success());
    let m = &r["mission_run"];
    assert_eq!(m["line"], 4, "{m}");
    assert!(m["reason"].as_str().unwrap().contains("axis"), "{m}");
    assert_eq!(r["final_mode"], "LQR");
    assert_eq!(r["fallen"], false);
}

#[test]
fn check_lists_every_problem_with_line_and_column() {
    let good = ballbot(&["check", &shipped("paper.rhai")]);
    assert!(good.status.success(), "{}", stderr(&good));
    let file = mission(
        "check.rhai",
        "arm();\nwait(1, 2);\nfly_to_the_moon();\nsmooth_step(#{ axis: \"y\", distance: 0.1 });\n",
    );
    let out = ballbot(&["check", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(
        err.contains("check.rhai:2:1") && err.contains("`wait`"),
        "{err}"
    );
    assert!(
        err.contains("check.rhai:3:1") && err.contains("fly_to_the_moon"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 2, "{err}");
    let broken = mission("check-syntax.rhai", "arm(\n");
    let out = ballbot(&["check", broken.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn the_square_and_waypoint_missions_fly_their_paths_and_end_holding() {
    for (name, kind) in [
        ("square.rhai", "waypoints"),
        ("waypoints.rhai", "waypoints"),
    ] {
        let (out, r) = sitl(
            &shipped(name),
            &["--params", &model_params(), "--seed", "2"],
            &format!("{name}.json"),
        );
        assert!(out.status.success(), "{name}: {}", stderr(&out));
        assert_eq!(r["mission_run"]["end"], "completed", "{name}");
        assert_eq!(r["final_mode"], "TRACK", "{name}");
        assert_eq!(r["fallen"], false, "{name}");
        let tracking = r["tracking"].as_array().unwrap();
        let last = tracking.last().unwrap();
        assert_eq!(last["kind"], kind, "{name}");
        assert!(
            last["final_error_m"].as_f64().unwrap() < 0.01,
            "{name}: {last}"
        );
    }
}

#[test]
fn the_retry_mission_identifies_and_steps() {
    let (out, r) = sitl(&shipped("identify_until_good.rhai"), &[], "retry.json");
    assert!(out.status.success(), "{}", stderr(&out));
    let m = &r["mission_run"];
    assert_eq!(m["end"], "completed", "{m}");
    assert_eq!(r["identification"][0]["accepted"], true);
    assert_eq!(r["final_mode"], "TRACK");
    let step = &r["tracking"][0];
    assert!(step["settle_s"].as_f64().unwrap() <= 5.0, "{step}");
}

#[test]
fn the_operation_limit_is_the_mis_ops_parameter() {
    // GIVEN MIS_OPS lowered to 1000, and a mission that computes 500 loop turns before arming
    let params = temp("ops.toml");
    std::fs::write(&params, "MIS_OPS = 1000\n").unwrap();
    let file = mission(
        "ops.rhai",
        "wait(0.2);\nlet n = 0;\nfor i in 0..500 { n += i; }\narm();\nwait(1);\n",
    );
    let (out, r) = sitl(
        file.to_str().unwrap(),
        &["--params", params.to_str().unwrap()],
        "ops.json",
    );
    // THEN the loop is stopped at its line, nothing was armed
    assert!(!out.status.success());
    let m = &r["mission_run"];
    assert_eq!(m["line"], 3, "{m}");
    assert!(m["reason"].as_str().unwrap().contains("1000"), "{m}");
    assert_eq!(r["final_mode"], "IDLE");
    // ...and with the default limit the same mission completes
    let (out, r) = sitl(file.to_str().unwrap(), &[], "ops-default.json");
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(r["mission_run"]["end"], "completed");
}

#[test]
fn a_loop_of_calls_refused_at_once_is_still_an_endless_loop() {
    // GIVEN a mission that retries a refused call forever: no vehicle time passes
    let file = mission(
        "retry-forever.rhai",
        "wait(0.2);\narm();\nloop { try { mode(\"WARP\") } catch { } }\n",
    );
    let (out, r) = sitl(file.to_str().unwrap(), &[], "retry-forever.json");
    // THEN the operation limit stops it, and the robot balances
    assert!(!out.status.success());
    assert!(stderr(&out).contains("MIS_OPS"), "{}", stderr(&out));
    assert_eq!(r["final_mode"], "BALANCE");
    // ...and the shipped shortcut missions run as files too, with their defaults
    let (out, r) = sitl(
        &shipped("balance.rhai"),
        &["--duration", "5"],
        "balance-file.json",
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(r["final_mode"], "BALANCE");
}
