//! The `ballbot` binary as a user runs it.

use std::path::PathBuf;
use std::process::{Command, Output};

/// Where the runs' flight logs go (not into the source tree).
fn log_dir() -> PathBuf {
    std::env::temp_dir().join("ballbot-cli-test-logs")
}

fn ballbot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ballbot"))
        .env("LOG_DIR", log_dir())
        .args(args)
        .output()
        .expect("ballbot runs")
}

/// Fails the test with the command's stderr unless it succeeded.
fn succeeded(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
        succeeded(&out);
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
    // Each value in range, together a Butterworth with a double pole at -1.
    std::fs::write(&path, "LOOP_HZ = 100\nMPC_LPF_HZ = 50\n").unwrap();
    let out = ballbot(&["params", "--params", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad-params.toml")
            && err.contains("MPC_LPF_HZ = 50, LOOP_HZ = 100")
            && err.contains("MPC_LPF_HZ must be at most LOOP_HZ / 4"),
        "{err}"
    );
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
    succeeded(&out);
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
    succeeded(&out);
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
    // A recording whose command limit was edited negative: refused by field, not a panic.
    let mut tampered: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&experiment).unwrap()).unwrap();
    tampered["planes"][0]["controller"]["u_max"] = serde_json::json!(-1.0);
    let broken = temp("negative-u-max.json");
    std::fs::write(&broken, tampered.to_string()).unwrap();
    let out = ballbot(&["identify", broken.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("planes[0] (y).controller.u_max") && stderr.contains("-1 is outside"),
        "{stderr}"
    );
}

/// The report with its wall-clock fields taken out.
fn without_wall_clock(mut r: serde_json::Value) -> serde_json::Value {
    // The ground-station link counters depend on how fast its thread ran beside the loop.
    for field in [
        "wall_seconds",
        "realtime_factor",
        "tick",
        "mpc",
        "gcs",
        "hub_dropped",
        // The flight log is named by the wall-clock start time.
        "log",
    ] {
        r.as_object_mut().unwrap().remove(field);
    }
    for id in r["identification"].as_array_mut().unwrap() {
        for field in ["seconds", "fit_seconds"] {
            id.as_object_mut().unwrap().remove(field);
        }
    }
    r
}

#[test]
fn the_main_job_runs_the_pipeline_and_is_reproducible() {
    // `ballbot sitl --mission missions/paper.rhai --seed 3` twice, and the main job itself
    // (which runs the same mission, built in).
    let paper = format!("{}/../missions/paper.rhai", env!("CARGO_MANIFEST_DIR"));
    let run = |name: &str, mission: Option<&str>| {
        let path = temp(name);
        let mut args = vec![
            "sitl",
            "--seed",
            "3",
            "--speed",
            "max",
            "--report",
            path.to_str().unwrap(),
        ];
        if let Some(file) = mission {
            args.extend(["--mission", file]);
        }
        let out = ballbot(&args);
        succeeded(&out);
        report(&path)
    };
    let a = run("main-a.json", Some(&paper));
    let b = run("main-b.json", Some(&paper));
    let main = run("main.json", None);
    assert_eq!(
        without_wall_clock(a.clone()),
        without_wall_clock(b),
        "two runs differ beyond wall-clock fields"
    );
    assert_eq!(a["motor_command_hash"], main["motor_command_hash"]);
    assert_eq!(a["mission_run"]["end"], "completed");
    assert_eq!(
        main["mission_run"]["file"],
        "missions/paper.rhai (built in)"
    );
    // The identified p within 5 % of the truth.
    let p = a["identification"][0]["p"].as_array().unwrap();
    let truth = a["truth"]["y"]["p"].as_array().unwrap();
    for (i, (p, t)) in p.iter().zip(truth).enumerate() {
        let (p, t) = (p.as_f64().unwrap(), t.as_f64().unwrap());
        assert!(
            (p - t).abs() <= 0.05 * t.abs(),
            "p{}: {p} against {t}",
            i + 1
        );
    }
    assert_eq!(a["final_mode"], "TRACK");
    assert_eq!(a["identification"][0]["accepted"], true);
    // IDENTIFY's excitation tilts the body by up to about 3 deg on purpose; the rest of the run
    // (BALANCE before, LQR, TRACK) stays within 1 deg.
    let unexcited = a["balance"]["unexcited_max_abs_tilt_deg"].as_f64().unwrap();
    assert!(unexcited < 1.0, "{unexcited}");
    assert!(a["balance"]["max_abs_tilt_deg"].as_f64().unwrap() > unexcited);
    let step = &a["tracking"][0];
    assert_eq!(step["kind"], "smooth-step");
    assert!(step["settle_s"].as_f64().unwrap() <= 5.0, "{step}");
    assert_eq!(a["mpc"]["failures"], 0);
}

#[test]
fn a_saved_model_is_used_by_the_next_run_in_sitl_and_on_a_board() {
    // Identify y and keep the model.
    let model = temp("model.toml");
    let out = ballbot(&[
        "sitl",
        "--identify",
        "y",
        "--seed",
        "2",
        "--duration",
        "215",
        "--save-model",
        model.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    succeeded(&out);
    assert!(stdout.contains("model of y saved"), "{stdout}");
    let saved = std::fs::read_to_string(&model).unwrap();
    assert!(saved.contains("MDL_USE = 1"), "{saved}");

    // SITL tracks with it at once: nothing identified, the step settles.
    let path = temp("track-with-model.json");
    let out = ballbot(&[
        "sitl",
        "--track",
        "smooth-step:y:0.2",
        "--params",
        model.to_str().unwrap(),
        "--report",
        path.to_str().unwrap(),
    ]);
    succeeded(&out);
    let r = report(&path);
    assert_eq!(r["identification"].as_array().unwrap().len(), 0, "{r}");
    assert!(r["sim_seconds"].as_f64().unwrap() < 40.0);
    assert_eq!(r["final_mode"], "TRACK");
    let settle = r["tracking"][0]["settle_s"].as_f64().expect("settled");
    assert!(settle <= 5.0, "{settle}");

    // The same against a board: the emulated microcontroller on UDP, in lockstep.
    let (port, stop, emulator) = emulated_board(9);
    let path = temp("board-track.json");
    let out = ballbot(&[
        "run",
        "--hal",
        &format!("udp:127.0.0.1:{port}"),
        "--track",
        "smooth-step:y:0.2",
        "--params",
        model.to_str().unwrap(),
        "--duration",
        "30",
        "--report",
        path.to_str().unwrap(),
    ]);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let (board, _) = emulator.join().unwrap();
    succeeded(&out);
    let r = report(&path);
    assert_eq!(r["mission"], "track");
    assert_eq!(r["final_mode"], "TRACK", "{r}");
    let settle = r["tracking"][0]["settle_s"]
        .as_f64()
        .expect("settled on the board");
    assert!(settle <= 5.0, "{settle}");
    assert!(!board.fallen);
    assert_eq!(board.link.bad_frames(), 0);

    // Identifying on a board and keeping the model: the board (lockstep) is faster than real
    // time, so the identification may end after the run; it is still reported and saved.
    let (port, stop, emulator) = emulated_board(10);
    let board_model = temp("board-model.toml");
    let out = ballbot(&[
        "run",
        "--hal",
        &format!("udp:127.0.0.1:{port}"),
        "--identify",
        "y",
        "--duration",
        "215",
        "--save-model",
        board_model.to_str().unwrap(),
    ]);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    emulator.join().unwrap();
    succeeded(&out);
    let saved = std::fs::read_to_string(&board_model).unwrap();
    assert!(saved.contains("MDL_USE = 1"), "{saved}");

    // Nothing to save is an error that says why.
    let out = ballbot(&[
        "sitl",
        "--balance",
        "pid",
        "--duration",
        "3",
        "--save-model",
        temp("none.toml").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no identification was accepted"), "{err}");
}

/// The emulated microcontroller on a UDP port of its own, in lockstep, in a thread: its port, the
/// flag that stops it, and the thread (which returns the emulator's report).
fn emulated_board(
    seed: u64,
) -> (
    u16,
    std::sync::Arc<std::sync::atomic::AtomicBool>,
    std::thread::JoinHandle<(hal::EmulatorReport, bool)>,
) {
    let transport = link::UdpTransport::open(&link::Address::Udp {
        mode: link::UdpMode::In,
        host: "127.0.0.1".into(),
        port: 0,
    })
    .unwrap();
    let port = transport.local_addr().unwrap().port();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let emulator = std::thread::spawn(move || {
        let plant = hal::Plant::new(hal::PlantParams::default(), seed);
        let pacing = hal::Pacing::Lockstep {
            stall: std::time::Duration::from_millis(100),
        };
        let mut emulator = hal::Emulator::new(plant, Box::new(transport), pacing);
        let report = emulator.run(&flag, None).unwrap();
        (report, emulator.plant().held())
    });
    (port, stop, emulator)
}

#[test]
fn a_run_on_a_board_logs_the_hal_link_frame_for_frame() {
    use hal::dialect::MavMessage;
    let (port, stop, emulator) = emulated_board(12);
    let log = temp("board.mcap");
    let out = ballbot(&[
        "run",
        "--hal",
        &format!("udp:127.0.0.1:{port}"),
        "--balance",
        "pid",
        "--duration",
        "3",
        "--gcs",
        "none",
        "--log",
        log.to_str().unwrap(),
    ]);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    emulator.join().unwrap();
    succeeded(&out);
    let log = autopilot::flightlog::FlightLog::open(&log).expect("the log reads");
    // Every frame on its own message, parsed back by the HAL dialect.
    let frames = |topic: &str| -> Vec<(u64, MavMessage)> {
        log.topic(topic)
            .map(|m| {
                assert_eq!(m.channel.message_encoding, "mavlink2", "{topic}");
                assert!(
                    m.channel.schema.is_none(),
                    "{topic}: raw frames have no schema"
                );
                assert_eq!(
                    m.channel.metadata["address"],
                    format!("udpout:127.0.0.1:{port}")
                );
                let mut reader = link::FrameReader::<MavMessage>::new();
                reader.push(&m.data);
                let message = reader.next_message().expect("one whole frame").message;
                assert!(
                    reader.next_message().is_none(),
                    "{topic}: one frame a message"
                );
                (m.log_time / 1000, message)
            })
            .collect()
    };
    let received = frames("/mavlink/hal/in");
    let sent = frames("/mavlink/hal/out");
    let sensors: Vec<u64> = received
        .iter()
        .filter_map(|(t, m)| match m {
            MavMessage::BALLBOT_SENSOR(d) => {
                assert_eq!(
                    *t, d.time_usec,
                    "a sensor frame is stamped with its own time"
                );
                Some(d.time_usec)
            }
            _ => None,
        })
        .collect();
    let logged: Vec<u64> = log.topic("/sensors").map(|m| m.log_time / 1000).collect();
    assert!(logged.len() > 500, "{} sensor frames in 3 s", logged.len());
    // Every frame the run took is on the wire channel (which also has any the board sent
    // before the run started or after it ended).
    let on_wire: std::collections::BTreeSet<u64> = sensors.iter().copied().collect();
    assert!(
        logged.iter().all(|t| on_wire.contains(t)),
        "a sensor frame the run took is missing from /mavlink/hal/in"
    );
    assert!(sensors.len() >= logged.len());
    let commands = sent
        .iter()
        .filter(|(_, m)| matches!(m, MavMessage::BALLBOT_MOTOR(_)))
        .count();
    assert!(
        commands >= logged.len(),
        "{commands} motor commands for {} frames",
        logged.len()
    );
}

#[test]
fn ctrl_c_ends_a_run_on_a_board_disarmed_with_its_report() {
    let (port, stop, emulator) = emulated_board(11);
    let path = temp("interrupted.json");
    // No duration: it balances until interrupted. Let it arm and balance first.
    let out = interrupted_run(port, &path);
    // The emulator keeps its plant after the autopilot has gone: the hand caught the body
    // when the motors were disabled (the emulator applies what is on the wire when stopped).
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let (board, held) = emulator.join().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    succeeded(&out);
    assert!(stdout.contains(", interrupted"), "{stdout}");
    let r = report(&path);
    assert_eq!(r["interrupted"], true);
    assert_eq!(r["final_mode"], "BALANCE");
    assert!(r["sim_seconds"].as_f64().unwrap() > 1.0);
    assert!(held, "the last command disabled the motors");
    assert!(!board.fallen);
}

#[test]
fn a_silent_board_is_reported_and_ctrl_c_still_ends_the_run() {
    // A UDP port nobody answers on.
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = silent.local_addr().unwrap().port();
    let path = temp("silent.json");
    let out = interrupted_run(port, &path);
    succeeded(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no sensor frame from the board yet"),
        "{stderr}"
    );
    let r = report(&path);
    assert_eq!(r["interrupted"], true);
    assert_eq!(r["sim_seconds"], 0.0);
    assert!(r["frame_timeouts"].as_u64().unwrap() > 10, "{r}");
}

/// `ballbot run --balance pid` on the board at UDP `port` with its report at `path`, sent a real
/// SIGINT 1.5 s after it said it runs (its Ctrl-C handler is installed before that line); its
/// output once it has exited.
fn interrupted_run(port: u16, path: &std::path::Path) -> Output {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_ballbot"))
        .env("LOG_DIR", log_dir())
        .args([
            "run",
            "--hal",
            &format!("udp:127.0.0.1:{port}"),
            "--balance",
            "pid",
            "--gcs",
            "none",
            "--report",
            path.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (lines_tx, lines) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            all.push_str(&line);
            all.push('\n');
            let _ = lines_tx.send(line);
        }
        all
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match lines.recv_timeout(left) {
            Ok(line) if line.contains("Ctrl-C ends the run") => break,
            Ok(_) => {}
            Err(_) => {
                let _ = child.kill();
                panic!("`ballbot run` never said it runs (\"Ctrl-C ends the run\") within 20 s");
            }
        }
    }
    // The run itself: let it arm and balance for a while.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let mut out = child.wait_with_output().unwrap();
    out.stderr = reader.join().unwrap().into_bytes();
    out
}

#[test]
fn impossible_values_and_combinations_are_refused_before_anything_runs() {
    for (args, needle) in [
        (&["sitl", "--duration", "nan"][..], "is not a duration"),
        (&["sitl", "--duration", "0"][..], "is not a duration"),
        (&["sitl", "--speed", "1e-20"][..], "is not a speed"),
        (
            &["sitl", "--idle", "--track", "hold"][..],
            "cannot be used with",
        ),
        (
            &["sitl", "--gcs", "none", "--gcs", "udpout:127.0.0.1:14550"][..],
            "cannot be combined",
        ),
        (&["sitl", "--gcs", "tcp:host:1"][..], "unknown transport"),
    ] {
        let out = ballbot(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} ran");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

#[test]
fn a_log_that_cannot_be_written_is_refused_before_anything_runs() {
    // /dev/full takes the file's creation and refuses its first bytes.
    let out = ballbot(&[
        "sitl",
        "--balance",
        "pid",
        "--duration",
        "1",
        "--gcs",
        "none",
        "--log",
        "/dev/full",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("flight log: /dev/full") && stderr.contains("No space left on device"),
        "{stderr}"
    );
}
