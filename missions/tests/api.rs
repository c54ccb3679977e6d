//! The vehicle functions a mission calls: their arguments, the vehicle's refusals and aborts,
//! `wait_until`, the journal, and what `state()`, `excite` and `identify` give the script.

mod fake;

use fake::{Fake, RECORDED, TICK, failure, mission, run};
use missions::{Dynamic, Map, MissionEnd, PathSpec, PlaneState, state_map};

/// The failure of `source` on a new vehicle: (message, line, column).
fn fails(source: &str) -> (String, usize, usize) {
    let (end, _) = run(source);
    let (message, line, column) = failure(&end);
    (message.to_string(), line, column)
}

#[test]
fn bad_arguments_name_the_function_and_the_argument_at_the_call() {
    // GIVEN calls with bad arguments, each on line 2 after a valid call, at column 3
    let cases = [
        (
            "wait(-1)",
            "wait: `seconds` must be above 0 and at most 86400, not -1",
        ),
        ("wait(0)", "wait: `seconds` must be above 0"),
        (
            "wait(\"soon\")",
            "wait: `seconds` must be a number, not string",
        ),
        (
            "hold(1e6)",
            "hold: `seconds` must be above 0 and at most 86400",
        ),
        (
            "excite(#{plane: \"z\"})",
            "excite: `plane` must be \"x\", \"y\" or \"both\", not \"z\"",
        ),
        (
            "excite(#{alpha: 2})",
            "excite: the option `plane` is missing",
        ),
        (
            "excite(#{plane: \"y\", periods: 1})",
            "excite: `periods` must be from 2 to 20, not 1",
        ),
        (
            "excite(#{plane: \"y\", amplitude: 1})",
            "excite: unknown option `amplitude` (the options are plane, alpha, periods, lead)",
        ),
        (
            "path([[0, \"a\"]])",
            "path: `points[0][1]` must be a number, not string",
        ),
        (
            "path([[0, 0], [1]])",
            "path: `points[1]` must be an [x, y] pair in metres, not [1]",
        ),
        (
            "path([[0, 0]], #{sped: 1})",
            "path: unknown option `sped` (the options are speed, dwell)",
        ),
        (
            "smooth_step(#{axis: \"y\"})",
            "smooth_step: the option `distance` is missing",
        ),
        (
            "smooth_step(#{axis: \"z\", distance: 0.2})",
            "smooth_step: `axis` must be \"x\" or \"y\", not \"z\"",
        ),
        (
            "smooth_step(#{axis: \"x\", distance: 6})",
            "smooth_step: `distance` must be from -5 to 5, not 6",
        ),
        (
            "smooth_step(\"x\")",
            "smooth_step: the options must be a map like #{axis: ...}, not string",
        ),
        (
            "go_to(0, 0, 0)",
            "go_to: `speed` must be above 0 and at most 10, not 0",
        ),
        (
            "circle(#{radius: 0.2})",
            "circle: the option `period` is missing",
        ),
        (
            "figure_eight(#{size: -1, period: 10})",
            "figure_eight: `size` must be above 0",
        ),
        ("track(3)", "track: `spec` must be a string, not i64"),
        (
            "wait_until(state().time > 1.0, 5)",
            "wait_until: `condition` must be a function of the state such as |s| s.time > 10.0, \
             not bool",
        ),
        (
            "wait_until(|s| true, -5)",
            "wait_until: `timeout` must be above 0",
        ),
        ("mode(1)", "mode: `name` must be a string, not i64"),
        (
            "set_param(\"ID_ALPHA\", \"big\")",
            "set_param: `value` must be a number, not string",
        ),
        (
            "has_model(\"z\")",
            "has_model: `plane` must be \"x\" or \"y\", not \"z\"",
        ),
        (
            "identify(#{})",
            "identify: `recording` must be what excite() returned, not map",
        ),
        (
            "use_model(1)",
            "use_model: `result` must be what identify() returned, not i64",
        ),
        (
            "save_model(\"../m.toml\")",
            "save_model: `file` must be a plain file name ending in .toml",
        ),
        (
            "save_model(\"sub/m.toml\")",
            "save_model: `file` must be a plain file name ending in .toml",
        ),
        (
            "save_model(\".git/config\")",
            "save_model: `file` must be a plain file name ending in .toml",
        ),
        (
            "save_model(\"/tmp/m\")",
            "save_model: `file` must be a plain file name ending in .toml",
        ),
    ];
    for (call, expected) in cases {
        let (message, line, column) = fails(&format!("arm();\n  {call};"));
        // THEN each fails there, naming the function and the argument
        assert!(message.starts_with(expected), "{call}: {message}");
        assert_eq!((line, column), (2, 3), "{call}");
    }
}

#[test]
fn an_argument_error_inside_a_function_says_which_function_and_where() {
    let (message, line, column) = fails("fn settle() {\n    wait(-1)\n}\nsettle();");
    assert_eq!(
        message,
        "in function `settle`: wait: `seconds` must be above 0 and at most 86400, not -1"
    );
    assert_eq!((line, column), (2, 5));
}

#[test]
fn integers_and_floats_are_both_numbers() {
    let (end, fake) = run("arm();\nwait(1);\nwait(0.5);\ngo_to(1, 2.5, 1);");
    assert_eq!(end, MissionEnd::Completed);
    let world = fake.world();
    assert_eq!(world.ticks, 1 + 200 + 100 + 200);
    assert_eq!(
        world.paths,
        [PathSpec::Waypoints {
            points: vec![[1.0, 2.5]],
            speed: Some(1.0),
            dwell: 0.0
        }]
    );
}

#[test]
fn the_vehicle_gets_what_the_script_asked_for() {
    // GIVEN a mission using every path and option form
    let (end, fake) = run("arm();
mode(\"identify\");
excite(\"both\");
excite(#{plane: \"x\", alpha: 2.5, periods: 4, lead: 1});
smooth_step(#{axis: \"y\", distance: -0.2});
path([[0, 0], [0.5, 0]], #{speed: 0.2, dwell: 2});
circle(#{radius: 0.3, period: 20});
figure_eight(#{size: 0.4, period: 30});
track(\"square:1:0.1\");
");
    assert_eq!(end, MissionEnd::Completed);
    let world = fake.world();
    // THEN the mode's name is upper-cased, the options arrive as given, defaults as documented
    assert!(world.calls.contains(&"set_mode(IDENTIFY)".to_string()));
    assert_eq!(world.excitations[0].planes, [true, true]);
    assert_eq!(world.excitations[0].alpha, None);
    let e = world.excitations[1];
    assert_eq!(
        (e.planes, e.alpha, e.periods, e.lead),
        ([true, false], Some(2.5), Some(4.0), Some(1.0))
    );
    assert_eq!(
        world.paths,
        [
            PathSpec::SmoothStep {
                axis: "y".into(),
                distance: -0.2,
                duration: 3.0
            },
            PathSpec::Waypoints {
                points: vec![[0.0, 0.0], [0.5, 0.0]],
                speed: Some(0.2),
                dwell: 2.0
            },
            PathSpec::Circle {
                radius: 0.3,
                period: 20.0
            },
            PathSpec::FigureEight {
                size: 0.4,
                period: 30.0
            },
            PathSpec::Track("square:1:0.1".into()),
        ]
    );
}

#[test]
fn a_refusal_is_a_script_error_with_the_reason() {
    // GIVEN a parameter out of the declaration's range
    let (message, line, column) = fails("arm();\nset_param(\"ID_ALPHA\", 500);");
    // THEN the mission fails there with the vehicle's reason, after the function's name
    assert_eq!(
        message,
        "set_param: ID_ALPHA must be from 0 to 100, not 500"
    );
    assert_eq!((line, column), (2, 1));
    // ...and the script can catch it and go on
    let (end, fake) = run("
try {
    mode(\"LQR\");
} catch (e) {
    log(`no LQR: ${e}`);
    arm();
}
mode(\"BALANCE\");
");
    assert_eq!(end, MissionEnd::Completed);
    let world = fake.world();
    assert_eq!(world.logs, ["no LQR: mode: LQR needs a model"]);
    assert_eq!(world.mode, "BALANCE");
}

#[test]
fn an_abort_ends_a_wait_within_a_tick_and_is_not_caught() {
    // GIVEN a vehicle the ground station takes over at 1 s, and a mission in a long wait inside
    // a try
    let fake = Fake::new().aborting_at(1.0, "the ground station set BALANCE");
    let (end, journal) = fake.run(
        "arm();\ntry {\n    wait(60);\n} catch (e) {\n    log(\"caught\");\n}\nlog(\"after\");",
    );
    // THEN the mission ends aborted with the reason, at 1 s, and nothing after the wait ran
    assert_eq!(
        end,
        MissionEnd::Aborted("the ground station set BALANCE".into())
    );
    let world = fake.world();
    assert!((world.time() - 1.0).abs() < TICK / 2.0, "{}", world.time());
    assert!(world.logs.is_empty(), "{:?}", world.logs);
    // ...and the journal has the aborted wait, with its line
    let last = journal.steps().pop().unwrap();
    assert_eq!((last.line, last.call.as_str()), (3, "wait(60)"));
    assert_eq!(
        last.outcome,
        "mission aborted: the ground station set BALANCE"
    );
}

#[test]
fn an_abort_is_not_caught_in_a_function_nor_in_a_wait_until_condition() {
    for source in [
        "fn settle() { try { wait(60) } catch { log(\"caught\") } }\nsettle();\nlog(\"after\");",
        "try { wait_until(|s| { wait(60); true }, 100) } catch { log(\"caught\") }\nlog(\"after\");",
        "try { wait_until(|s| s.time > 50.0, 100) } catch { log(\"caught\") }\nlog(\"after\");",
    ] {
        let fake = Fake::new().aborting_at(0.5, "disarmed by the ground station");
        let (end, _) = fake.run(source);
        assert_eq!(
            end,
            MissionEnd::Aborted("disarmed by the ground station".into()),
            "{source}"
        );
        assert!(
            fake.world().logs.is_empty(),
            "{source}: {:?}",
            fake.world().logs
        );
    }
}

#[test]
fn after_an_abort_every_vehicle_call_is_aborted() {
    // GIVEN a mission aborted already when it starts
    let fake = Fake::new().aborting_at(0.0, "failsafe: tilt");
    let (end, journal) = fake.run("arm();");
    assert_eq!(end, MissionEnd::Aborted("failsafe: tilt".into()));
    // THEN the call is journaled as aborted, even the instant ones
    assert_eq!(
        journal.steps()[0].outcome,
        "mission aborted: failsafe: tilt"
    );
    let (end, journal) = fake.run("let a = param(\"ID_ALPHA\");");
    assert_eq!(end, MissionEnd::Aborted("failsafe: tilt".into()));
    assert_eq!(journal.steps()[0].call, "param(\"ID_ALPHA\")");
}

#[test]
fn wait_until_returns_true_when_its_condition_holds() {
    // GIVEN a condition on the state map that holds after 1 s
    let (end, fake) =
        run("let held = wait_until(|s| s.time > 1.0, 3);\nlog(held);\nlog(state().time);");
    // THEN it returns true at the first tick past 1 s
    assert_eq!(end, MissionEnd::Completed);
    let world = fake.world();
    assert_eq!(world.logs[0], "true");
    assert_eq!(world.ticks, 201);
    // ...and a condition that holds already returns at once, without a tick
    let (_, fake) = run("log(wait_until(|s| !s.armed, 3));");
    assert_eq!(fake.world().logs, ["true"]);
    assert_eq!(fake.world().ticks, 0);
}

#[test]
fn wait_until_returns_false_at_the_timeout() {
    let (end, fake) = run("log(wait_until(|s| s.mode == \"TRACK\", 0.5));");
    assert_eq!(end, MissionEnd::Completed);
    let world = fake.world();
    assert_eq!(world.logs, ["false"]);
    assert_eq!(world.ticks, 100, "0.5 s of ticks");
}

#[test]
fn wait_until_reports_the_conditions_errors() {
    // GIVEN conditions that fail: an unknown variable, and a number where a bool is due
    for (condition, expected) in [
        ("|s| s.mode.len() / 0 > 1", "Division by zero"),
        ("|s| s.time", "Output type incorrect"),
    ] {
        let (message, line, column) = fails(&format!("arm();\nwait_until({condition}, 2);"));
        // THEN the mission fails at the wait_until, saying the condition failed and why
        assert!(
            message.starts_with("wait_until: the condition failed:"),
            "{message}"
        );
        assert!(message.contains(expected), "{message}");
        assert_eq!((line, column), (2, 1));
    }
    // ...and the error can be caught like any other
    let (end, _) = run("try { wait_until(|s| s.mode.len() / 0 > 1, 2) } catch { }");
    assert_eq!(end, MissionEnd::Completed);
}

#[test]
fn the_journal_records_the_calls_that_changed_the_vehicle() {
    // GIVEN a mission with calls that change the vehicle, and some that do not
    let (end, journal) = Fake::new().run(
        "arm();
wait(1);
set_param(\"ID_ALPHA\", 2);
let a = param(\"ID_ALPHA\");
let r = excite(\"y\");
let id = identify(r);
use_model(id);
log(state().mode);
smooth_step(#{axis: \"x\", distance: 0.2});
save_model(\"model.toml\");
mode(\"LQR\");
try { mode(\"WARP\") } catch { }
",
    );
    assert_eq!(end, MissionEnd::Completed);
    // THEN each change is there with the vehicle time after it, its line and its outcome;
    // waits, reads and logs are not
    let steps: Vec<(f64, usize, String, String)> = journal
        .steps()
        .into_iter()
        .map(|s| ((s.time / TICK).round() * TICK, s.line, s.call, s.outcome))
        .collect();
    let at = |ticks: u32| f64::from(ticks) * TICK;
    let ok = "ok".to_string();
    assert_eq!(
        steps,
        [
            (at(1), 1, "arm()".into(), ok.clone()),
            (at(202), 3, "set_param(\"ID_ALPHA\", 2)".into(), ok.clone()),
            (at(602), 5, "excite(y)".into(), ok.clone()),
            (at(603), 6, "identify(...)".into(), ok.clone()),
            (at(603), 7, "use_model(...)".into(), ok.clone()),
            (
                at(803),
                9,
                "smooth_step(#{\"axis\": \"x\", \"distance\": 0.2})".into(),
                ok.clone()
            ),
            (at(803), 10, "save_model(\"model.toml\")".into(), ok.clone()),
            (at(804), 11, "mode(\"LQR\")".into(), ok.clone()),
            (at(804), 12, "mode(\"WARP\")".into(), "no mode WARP".into()),
        ]
    );
    // ...and the step it is on is the last vehicle call
    assert_eq!(journal.current(), "line 12: mode(\"WARP\")");
}

#[test]
fn state_is_a_map_of_the_vehicle_now() {
    // GIVEN a vehicle with known plane states
    let fake = Fake::new();
    fake.world().planes = [
        PlaneState {
            tilt: 1.5,
            rate: -2.0,
            position: 0.25,
            velocity: 0.1,
            reference: 0.3,
        },
        PlaneState {
            tilt: -0.5,
            rate: 4.0,
            position: -1.0,
            velocity: -0.2,
            reference: -1.25,
        },
    ];
    // WHEN the script reads every key
    let (end, _) = fake.run(
        "arm();
let s = state();
log(`${s.time} ${s.mode} ${s.armed}`);
log(`${s.x.tilt} ${s.x.rate} ${s.x.position} ${s.x.velocity} ${s.x.reference}`);
log(`${s.y.tilt} ${s.y.rate} ${s.y.position} ${s.y.velocity} ${s.y.reference}`);
log(s.keys());
log(s.x.keys());
",
    );
    // THEN it gets them, in SI units and degrees
    assert_eq!(end, MissionEnd::Completed);
    assert_eq!(
        fake.world().logs,
        [
            "0.005 BALANCE true",
            "1.5 -2.0 0.25 0.1 0.3",
            "-0.5 4.0 -1.0 -0.2 -1.25",
            "[\"armed\", \"mode\", \"time\", \"x\", \"y\"]",
            "[\"position\", \"rate\", \"reference\", \"tilt\", \"velocity\"]",
        ]
    );
    // ...and state_map (for the autopilot's own use) is the same map
    let map = state_map(&missions::Vehicle::state(&fake));
    assert_eq!(map["mode"].clone().into_string().unwrap(), "BALANCE");
}

#[test]
fn a_recording_and_an_identification_have_getters() {
    let (end, fake) = run("arm();
let r = excite(\"y\");
log(r.planes);
log(`${r.samples} ${r.seconds} ${r.ended}`);
log(r);
let id = identify(r);
log(`${id.accepted} ${id.reason}`);
log(id.y.p);
log(`${id.y.fit.tilt} ${id.y.fit.speed} ${id.y.fit.rate} ${id.y.fit_truth.tilt}`);
log(`${id.y.plane} ${id.y.accepted} ${id.y.reason}`);
log(id.x);
log(id.planes.len());
log(id);
");
    assert_eq!(end, MissionEnd::Completed);
    let ended = (1.0 + RECORDED / TICK) * TICK;
    assert_eq!(
        fake.world().logs,
        [
            "[\"y\"]".to_string(),
            format!("400 2.0 {ended}"),
            "recording of y (400 samples, 2.0 s)".to_string(),
            "true y: fits above 80 %".to_string(),
            "[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]".to_string(),
            "95.0 90.0 85.0 97.0".to_string(),
            "y true fits above 80 %".to_string(),
            String::new(),
            "1".to_string(),
            "identification (accepted): y: fits above 80 %".to_string(),
        ]
    );
}

#[test]
fn use_model_refuses_an_identification_that_was_not_accepted() {
    let fake = Fake::new().refusing_models();
    let (end, _) = fake.run("arm();\nlet id = identify(excite(\"x\"));\nif !id.accepted { log(id.reason) }\nuse_model(id);");
    let (message, line, _) = failure(&end);
    assert_eq!(message, "use_model: x: tilt fit 40 % below 80 %");
    assert_eq!(line, 4);
    assert_eq!(fake.world().logs, ["x: tilt fit 40 % below 80 %"]);
    assert!(fake.world().models.is_empty());
}

#[test]
fn args_print_and_log_reach_the_script_and_the_vehicle() {
    // GIVEN arguments for the mission
    let mut args = Map::new();
    args.insert("distance".into(), Dynamic::from_float(0.3));
    let m = mission(
        "print(`distance ${args.distance}`);
log(args.missing == ());
debug(1);
log(42);
log(0.5);
log([1, 2]);",
    );
    let fake = Fake::new();
    let (end, _) = fake.run_mission(&m, args);
    assert_eq!(end, MissionEnd::Completed);
    // THEN print, log and debug all go to the vehicle's log
    // (a float too: the standard library's `log(x)`, a logarithm, does not take its place)
    assert_eq!(
        fake.world().logs,
        ["distance 0.3", "true", "1", "42", "0.5", "[1, 2]"]
    );
    // ...and `args` is a constant of the top level, not seen inside a function
    let (message, ..) = fails("fn f() { args }\nf();");
    assert!(message.contains("Variable not found: args"), "{message}");
}
