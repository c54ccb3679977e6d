//! `ballbot campaign` as a user runs it: the paper's pipeline on plants drawn around the
//! default plant, judged against each plant's own linearization (issue 12, item 7).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ballbot-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ballbot(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ballbot"))
        .current_dir(cwd)
        .env(
            "LOG_DIR",
            std::env::temp_dir().join("ballbot-cli-test-logs"),
        )
        .args(args)
        .output()
        .expect("ballbot runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

/// The goal of docs/identification.md, computed here from the truth alone: 5 % for p3, p6 and
/// an A entry at least a tenth of its row's largest, 15 % for the others.
fn allowed_percent(truth: &[f64]) -> Vec<f64> {
    let mut allowed = vec![5.0; 8];
    for row in [[0usize, 1, 6], [3, 4, 7]] {
        let largest = row.iter().map(|&i| truth[i].abs()).fold(0.0, f64::max);
        for i in row {
            if truth[i].abs() < largest / 10.0 {
                allowed[i] = 15.0;
            }
        }
    }
    allowed
}

/// Checks that a plant's explanation of a missed goal is present and that what it claims
/// holds on the report's own numbers.
fn check_explanation(index: usize, id: &Value, setup: &Value) {
    let e = &id["explanation"];
    let fits = &id["fit_percent"];
    let truth = &id["fit_truth_percent"];
    let channels = ["tilt", "pos_rate", "tilt_rate"];
    match e["kind"].as_str() {
        Some("noise") => {
            assert_eq!(id["accepted"], true, "plant {index}");
            // The fits are at the noise ceiling: within the margin of the truth's on every
            // channel.
            let margin = f(&setup["ceiling_margin"]);
            for c in channels {
                assert!(
                    f(&fits[c]) >= f(&truth[c]) - margin,
                    "plant {index}: {c} fit {} against the truth's {}",
                    fits[c],
                    truth[c]
                );
            }
            // The other seeds: the mean error over every run that identified is within the
            // goal on every parameter.
            let check = &id["noise_check"];
            let own = floats(&id["error_percent"]);
            let mut runs = vec![own];
            for other in check["error_percent"].as_array().unwrap() {
                if !other.is_null() {
                    runs.push(floats(other));
                }
            }
            assert!(runs.len() >= 4, "plant {index}: {} runs", runs.len());
            assert_eq!(runs.len() as u64, check["runs"].as_u64().unwrap());
            let allowed = floats(&id["allowed_percent"]);
            for k in 0..8 {
                let mean = runs.iter().map(|r| r[k]).sum::<f64>() / runs.len() as f64;
                assert!(
                    mean.abs() <= allowed[k],
                    "plant {index}: p{} mean error {mean:.2} % over {} seeds",
                    k + 1,
                    runs.len()
                );
            }
        }
        Some("ceiling-below-threshold") => {
            assert_eq!(id["accepted"], false, "plant {index}");
            let threshold = f(&setup["id_fit_min"]);
            let c = e["channel"].as_str().unwrap();
            assert!(
                f(&truth[c]) < threshold && f(&fits[c]) < threshold,
                "plant {index}"
            );
        }
        _ => panic!("plant {index} missed the goal without an explanation: {id}"),
    }
}

#[test]
fn eight_plants_are_identified_within_the_goal_or_explained_and_track_the_step_within_5_s() {
    let cwd = dir("eight");
    let out = ballbot(
        &cwd,
        &[
            "campaign", "--plants", "8", "--spread", "0.25", "--seed", "1", "--out", "out",
        ],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", stderr(&out));
    let report = read_json(&cwd.join("out/campaign.json"));
    let setup = &report["setup"];
    assert_eq!(setup["plants"], 8);
    assert_eq!(setup["mission"], "missions/paper.rhai (built in)");
    let plants = report["plants"].as_array().unwrap();
    assert_eq!(plants.len(), 8);
    for (index, plant) in plants.iter().enumerate() {
        assert_eq!(plant["index"], index);
        // Every scaled factor within the spread, every drawn value in the plant file.
        let factors = plant["factors"].as_object().unwrap();
        assert_eq!(factors.len(), 12);
        for (field, factor) in factors {
            assert!(
                (0.75..=1.25).contains(&f(factor)),
                "plant {index}: {field} x{factor}"
            );
        }
        let file = cwd.join(plant["plant_file"].as_str().unwrap());
        let toml = std::fs::read_to_string(&file).unwrap();
        let mass = f(&plant["plant"]["body"]["mass"]);
        assert!(
            toml.contains(&format!("mass = {mass}")),
            "{}",
            file.display()
        );
        assert_eq!(plant["fallen"], false, "plant {index}");
        assert_eq!(plant["mission_end"], "completed", "plant {index}: {plant}");
        // Identified within the goal of docs/identification.md, judged here from p and the
        // plant's own linearization, or the miss explained.
        let id = &plant["identification"];
        assert!(id.is_object(), "plant {index}: no identification: {plant}");
        let p = floats(&id["p"]);
        let truth = floats(&plant["truth_p"]);
        let allowed = allowed_percent(&truth);
        assert_eq!(floats(&id["allowed_percent"]), allowed, "plant {index}");
        let within = id["accepted"] == true
            && (0..8).all(|k| 100.0 * ((p[k] - truth[k]) / truth[k]).abs() <= allowed[k]);
        assert_eq!(id["within_goal"], within, "plant {index}");
        if !within {
            check_explanation(index, id, setup);
        }
        // The 20 cm step within 1 cm in at most 5 s.
        let settle = f(&plant["step"]["settle_s"]);
        assert!(settle <= 5.0, "plant {index}: settled after {settle} s");
        assert_eq!(plant["failures"].as_array().unwrap().len(), 0, "{plant}");
    }
    assert_eq!(report["summary"]["passed"], 8);
    // The table on the terminal, the Markdown and the figure.
    assert!(
        text.contains("median |e|") && text.contains("8 plants: 8 passed"),
        "{text}"
    );
    let md = std::fs::read_to_string(cwd.join("out/campaign.md")).unwrap();
    assert!(md.contains("| **max \\|e\\|** |"), "{md}");
    for figure in ["errors.png", "errors.svg"] {
        assert!(
            std::fs::metadata(cwd.join("out").join(figure))
                .unwrap()
                .len()
                > 1000
        );
    }
    // A plant runs alone with the command the report gives: the same motor commands.
    let plant = &plants[3];
    let reproduce = plant["reproduce"].as_str().unwrap();
    let mut args: Vec<&str> = reproduce.split(' ').skip(1).collect();
    args.extend(["--log", "none", "--report", "alone.json"]);
    let alone = ballbot(&cwd, &args);
    assert!(alone.status.success(), "{}", stderr(&alone));
    let alone = read_json(&cwd.join("alone.json"));
    assert_eq!(alone["motor_command_hash"], plant["motor_command_hash"]);
    assert_eq!(
        alone["identification"][0]["p"],
        plant["identification"]["p"]
    );
    let _ = std::fs::remove_dir_all(&cwd);
}

/// The report without its wall-clock fields.
fn without_wall_clock(mut report: Value) -> Value {
    report.as_object_mut().unwrap().remove("timing");
    for plant in report["plants"].as_array_mut().unwrap() {
        plant.as_object_mut().unwrap().remove("wall_seconds");
    }
    report
}

#[test]
fn the_report_does_not_depend_on_the_number_of_jobs() {
    let run = |jobs: &str| {
        let cwd = dir(&format!("jobs-{jobs}"));
        let out = ballbot(
            &cwd,
            &[
                "campaign", "--plants", "2", "--seed", "5", "--jobs", jobs, "--out", "out",
            ],
        );
        assert!(
            out.status.success() || out.status.code() == Some(1),
            "{}",
            stderr(&out)
        );
        let report = read_json(&cwd.join("out/campaign.json"));
        assert_eq!(report["timing"]["jobs"], jobs.parse::<u64>().unwrap());
        let _ = std::fs::remove_dir_all(&cwd);
        without_wall_clock(report)
    };
    let one = run("1");
    let two = run("2");
    assert_eq!(one, two);
    assert_ne!(
        one["plants"][0]["motor_command_hash"],
        one["plants"][1]["motor_command_hash"]
    );
}

#[test]
fn bad_input_is_refused_before_any_plant_flies() {
    let cwd = dir("bad");
    let broken = cwd.join("broken.toml");
    std::fs::write(
        &broken,
        hal::plant::DEFAULT_PLANT_TOML.replace("inertia = 0.09", "inertia = -0.09"),
    )
    .unwrap();
    let broken = broken.to_str().unwrap().to_string();
    let cases: [(&[&str], &str); 8] = [
        (&["--plants", "0"], "give 1 to 10000"),
        (&["--plants", "many"], "not a number of plants"),
        (&["--spread", "0"], "strictly between 0 and 1"),
        (&["--spread", "1.5"], "strictly between 0 and 1"),
        (&["--spread", "NaN"], "strictly between 0 and 1"),
        (&["--jobs", "0"], "worker threads"),
        (
            &["--plant", "/nonexistent/plant.toml"],
            "/nonexistent/plant.toml",
        ),
        (&["--plant", &broken], "body.inertia"),
    ];
    for (args, expected) in cases {
        let out = ballbot(&cwd, &[&["campaign", "--out", "out"], args].concat());
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).contains(expected),
            "{args:?}: {}",
            stderr(&out)
        );
        assert!(!cwd.join("out").exists(), "{args:?} started a campaign");
    }
    let _ = std::fs::remove_dir_all(&cwd);
}
