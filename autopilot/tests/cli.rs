//! The `ballbot` binary as a user runs it.

use std::path::PathBuf;
use std::process::{Command, Output};

fn ballbot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ballbot"))
        .args(args)
        .output()
        .expect("ballbot runs")
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ballbot-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn report(path: &PathBuf) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_same_seed_gives_the_same_motor_commands() {
    let run = |seed: &str, name: &str| {
        let path = temp(name);
        let args = [
            "sitl",
            "--balance",
            "lqr",
            "--seed",
            seed,
            "--speed",
            "max",
            "--duration",
            "20",
        ];
        let out = ballbot(&[&args[..], &["--report", path.to_str().unwrap()]].concat());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        report(&path)
    };
    let a = run("7", "a.json");
    let b = run("7", "b.json");
    let c = run("8", "c.json");
    assert_eq!(a["motor_command_hash"], b["motor_command_hash"]);
    assert_ne!(a["motor_command_hash"], c["motor_command_hash"]);
    assert_eq!(a["final_mode"], "LQR");
    assert_eq!(a["fallen"], false);
    for field in [
        "version",
        "seed",
        "mission",
        "plant",
        "sim_seconds",
        "wall_seconds",
        "realtime_factor",
        "balance",
        "truth",
        "lqr",
        "tick",
        "failsafes",
    ] {
        assert!(a.get(field).is_some(), "report field {field}");
    }
    assert_eq!(a["lqr"]["y"]["K"].as_array().unwrap().len(), 5);
}

#[test]
fn a_bad_params_file_is_refused_with_the_name_and_range() {
    let path = temp("bad-params.toml");
    std::fs::write(&path, "FS_TILT_DEG = 90\n").unwrap();
    let out = ballbot(&[
        "sitl",
        "--balance",
        "pid",
        "--params",
        path.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("FS_TILT_DEG") && err.contains("1 to 45"),
        "{err}"
    );
    std::fs::write(&path, "NO_SUCH_PARAM = 1\n").unwrap();
    let out = ballbot(&["params", "--params", path.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("NO_SUCH_PARAM"));
}

#[test]
fn a_bad_plant_file_is_refused_naming_the_field() {
    let path = temp("bad-plant.toml");
    let text = hal::plant::DEFAULT_PLANT_TOML.replace("mass = 3.6", "mass = -3.6");
    std::fs::write(&path, text).unwrap();
    let out = ballbot(&[
        "sitl",
        "--balance",
        "pid",
        "--plant",
        path.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("ball.mass"), "{err}");
}

#[test]
fn a_missing_serial_device_is_named() {
    let out = ballbot(&[
        "run",
        "--hal",
        "serial:/dev/nonexistent:921600",
        "--duration",
        "1",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/nonexistent"), "{err}");
}

#[test]
fn params_lists_every_parameter() {
    let out = ballbot(&["params"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for spec in autopilot::params::SPECS {
        assert!(text.contains(spec.name), "{} missing", spec.name);
    }
}

#[test]
fn identify_repeats_the_identification_offline_from_the_experiment_file() {
    let experiment = temp("experiment.json");
    let report_path = temp("identify-report.json");
    let out = ballbot(&[
        "sitl",
        "--identify",
        "y",
        "--seed",
        "2",
        "--duration",
        "215",
        "--experiment",
        experiment.to_str().unwrap(),
        "--report",
        report_path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let online = report(&report_path)["identification"][0].clone();
    assert_eq!(online["accepted"], true);
    let dir = temp("identify-out");
    let out = ballbot(&[
        "identify",
        experiment.to_str().unwrap(),
        "--plane",
        "y",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let offline: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("identification.json")).unwrap())
            .unwrap();
    assert_eq!(
        offline[0]["p"], online["p"],
        "the same data gives the same answer"
    );
    for file in [
        "identification.md",
        "identification_y_fit.png",
        "identification_y_lines.svg",
    ] {
        assert!(dir.join(file).exists(), "{file}");
    }
    // A plane the experiment does not have, and a file that is no experiment.
    let out = ballbot(&["identify", experiment.to_str().unwrap(), "--plane", "x"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no plane `x`"));
    let bogus = temp("bogus.json");
    std::fs::write(&bogus, "{\"hello\": 1}").unwrap();
    let out = ballbot(&["identify", bogus.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an IDENTIFY recording"));
}

/// The report with its wall-clock fields taken out.
fn without_wall_clock(mut r: serde_json::Value) -> serde_json::Value {
    for field in ["wall_seconds", "realtime_factor", "tick", "mpc"] {
        r.as_object_mut().unwrap().remove(field);
    }
    for id in r["identification"].as_array_mut().unwrap() {
        id.as_object_mut().unwrap().remove("seconds");
    }
    r
}

#[test]
fn the_main_job_runs_the_pipeline_and_is_reproducible() {
    let run = |name: &str| {
        let path = temp(name);
        let out = ballbot(&[
            "sitl",
            "--seed",
            "3",
            "--speed",
            "max",
            "--report",
            path.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        report(&path)
    };
    let a = run("main-a.json");
    let b = run("main-b.json");
    assert_eq!(
        without_wall_clock(a.clone()),
        without_wall_clock(b),
        "two runs differ beyond wall-clock fields"
    );
    assert_eq!(a["final_mode"], "TRACK");
    assert_eq!(a["identification"][0]["accepted"], true);
    let step = &a["tracking"][0];
    assert_eq!(step["kind"], "smooth-step");
    assert!(step["settle_s"].as_f64().unwrap() <= 5.0, "{step}");
    assert_eq!(a["mpc"]["failures"], 0);
}
