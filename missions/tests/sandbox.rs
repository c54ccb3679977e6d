//! The sandbox: each limit stops a script and says which limit; no `eval`; imports only from
//! the mission's own folder.

mod fake;

use fake::{Fake, failure, mission_with, run, temp_folder};
use missions::{Limits, Map, Mission, MissionEnd, MissionError};

#[test]
fn an_endless_loop_stops_at_the_operation_limit_naming_mis_ops() {
    // GIVEN a mission that loops without ever waiting on the vehicle (default limits)
    let (end, fake) = run("arm();\nloop {}");
    // THEN it fails at the loop, and the message names the limit and its parameter
    let (message, line, _) = failure(&end);
    assert!(message.contains("MIS_OPS"), "{message}");
    assert!(message.contains("1000000 operations"), "{message}");
    assert_eq!(line, 2);
    // ...having armed first (the autopilot leaves the robot balancing)
    assert!(fake.world().armed);
}

#[test]
fn the_operation_budget_starts_again_at_each_waiting_call() {
    // GIVEN a small operation limit, and a loop that does far more operations in all than the
    // limit but waits on the vehicle in each iteration
    let limits = Limits {
        operations: 1000,
        ..Limits::default()
    };
    let long = mission_with(
        "let n = 0;\nwhile n < 2000 { n += 1; let x = n * 2 + 1; wait(0.005); }",
        limits,
    );
    let fake = Fake::new();
    // WHEN it runs
    let (end, _) = fake.run_mission(&long, Map::new());
    // THEN it completes, having waited 2000 ticks
    assert_eq!(end, MissionEnd::Completed);
    assert_eq!(fake.world().ticks, 2000);
    // ...while the same loop without the wait is stopped by the limit
    let busy = mission_with(
        "let n = 0;\nwhile n < 2000 { n += 1; let x = n * 2 + 1; }",
        limits,
    );
    let (end, _) = Fake::new().run_mission(&busy, Map::new());
    assert!(failure(&end).0.contains("MIS_OPS"), "{end:?}");
}

#[test]
fn calls_that_answer_at_once_do_not_restart_the_budget() {
    // GIVEN a loop that only reads the state and a parameter (no vehicle time passes)
    let limits = Limits {
        operations: 1000,
        ..Limits::default()
    };
    let m = mission_with(
        "loop { let s = state(); let a = param(\"ID_ALPHA\"); }",
        limits,
    );
    // THEN the operation limit stops it
    let (end, _) = Fake::new().run_mission(&m, Map::new());
    assert!(failure(&end).0.contains("MIS_OPS"), "{end:?}");
}

#[test]
fn the_operation_limit_is_not_caught_by_try_catch_even_inside_a_wait_until_condition() {
    // GIVEN a condition that never returns, inside a try
    let (end, fake) =
        run("try {\n wait_until(|s| { loop {} }, 10)\n} catch (e) { print(\"caught\") }\narm();");
    // THEN the limit ends the mission: nothing after it runs
    assert!(failure(&end).0.contains("MIS_OPS"), "{end:?}");
    assert!(fake.world().logs.is_empty(), "{:?}", fake.world().logs);
    assert!(!fake.world().armed);
}

#[test]
fn recursion_stops_at_the_call_depth() {
    // GIVEN a function that calls itself without end
    let (end, _) = run("fn down(n) { down(n + 1) }\ndown(0);");
    // THEN it fails with a stack overflow, at the outermost call
    let (message, line, column) = failure(&end);
    assert_eq!(message, "Stack overflow");
    assert_eq!((line, column), (2, 1));
    // ...and a recursion within MIS_CALL_DEPTH runs
    let (end, fake) =
        run("fn down(n) { if n > 0 { down(n - 1) } else { log(\"bottom\") } }\ndown(20);");
    assert_eq!(end, MissionEnd::Completed);
    assert_eq!(fake.world().logs, ["bottom"]);
}

#[test]
fn a_deep_expression_is_refused_before_the_mission_runs() {
    // GIVEN an expression nested deeper than MIS_EXPR_DEPTH (64)
    let deep = format!("let x = {}1{};", "(".repeat(100), ")".repeat(100));
    // THEN it does not compile: a syntax error says the expression is too complex
    let err = Mission::parse("deep.rhai", &deep, None, Limits::default()).unwrap_err();
    let MissionError::Syntax { line, message, .. } = err else {
        panic!("{err:?}");
    };
    assert_eq!(line, 1);
    assert!(message.contains("complex"), "{message}");
    // ...and the same inside a function
    let in_fn = format!("fn f() {{ {deep} }}");
    let err = Mission::parse("deep.rhai", &in_fn, None, Limits::default()).unwrap_err();
    assert!(matches!(err, MissionError::Syntax { .. }), "{err:?}");
    // ...while one within it compiles
    let shallow = format!("let x = {}1{};", "(".repeat(20), ")".repeat(20));
    assert!(Mission::parse("ok.rhai", &shallow, None, Limits::default()).is_ok());
}

#[test]
fn a_string_past_mis_str_len_stops_the_mission() {
    // GIVEN a string that doubles past 4096 characters
    let (end, _) = run("let s = \"ab\";\nfor i in 0..20 { s += s }");
    let (message, line, _) = failure(&end);
    assert_eq!(message, "Length of string too large");
    assert_eq!(line, 2);
    // ...and a string literal past it does not compile
    let literal = format!("let s = \"{}\";", "a".repeat(5000));
    let err = Mission::parse("s.rhai", &literal, None, Limits::default()).unwrap_err();
    assert!(matches!(err, MissionError::Syntax { .. }), "{err:?}");
}

#[test]
fn an_array_past_mis_array_len_stops_the_mission() {
    // GIVEN an array that grows past 10000 items
    let (end, _) = run("let a = [];\nfor i in 0..20000 { a.push(i) }");
    let (message, line, _) = failure(&end);
    assert_eq!(message, "Size of array/BLOB too large");
    assert_eq!(line, 2);
}

#[test]
fn a_map_past_mis_map_len_stops_the_mission() {
    let limits = Limits {
        map_len: 10,
        ..Limits::default()
    };
    // GIVEN a map that gets more entries than the limit through a property
    let m = mission_with(
        "let m = #{};\nfor i in 0..20 { m.mixin(#{a: i}); m[`k${i}`] = i; m.last = i; }",
        limits,
    );
    let (end, _) = Fake::new().run_mission(&m, Map::new());
    let (message, line, _) = failure(&end);
    assert_eq!(message, "Size of object map too large");
    assert_eq!(line, 2);
    // ...or is used after growing through `m[key] = value` (rhai checks the map's size when
    // it is next used, not at that assignment)
    let m = mission_with(
        "let m = #{};\nfor i in 0..20 { m[`k${i}`] = i }\nlog(m.len());",
        limits,
    );
    let (end, _) = Fake::new().run_mission(&m, Map::new());
    let (message, line, _) = failure(&end);
    assert_eq!(message, "Size of object map too large");
    assert_eq!(line, 3);
    // ...and a map literal past it does not compile
    let literal = format!(
        "let m = #{{{}}};",
        (0..11)
            .map(|i| format!("k{i}: {i}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let err = Mission::parse("m.rhai", &literal, None, limits).unwrap_err();
    assert!(matches!(err, MissionError::Syntax { .. }), "{err:?}");
}

#[test]
fn eval_is_refused() {
    // GIVEN a mission that calls eval
    let err = Mission::parse(
        "e.rhai",
        "arm();\neval(\"disarm()\");",
        None,
        Limits::default(),
    )
    .unwrap_err();
    // THEN it does not compile, at eval's line and column
    let MissionError::Syntax {
        line,
        column,
        message,
        ..
    } = err
    else {
        panic!("{err:?}");
    };
    assert_eq!((line, column), (2, 1));
    assert!(message.contains("'eval' is disabled"), "{message}");
    // ...and a function pointer to it fails when made
    let (end, fake) = run("let f = Fn(\"eval\");\nf.call(\"arm()\");");
    let (message, line, _) = failure(&end);
    assert!(
        message.contains("'eval' is a reserved keyword"),
        "{message}"
    );
    assert_eq!(line, 1);
    assert!(!fake.world().armed);
}

#[test]
fn imports_outside_the_missions_folder_are_refused() {
    let folder = temp_folder("outside");
    std::fs::write(folder.join("x.rhai"), "fn f() { 1 }").unwrap();
    for path in ["../x", "/etc/x", "./x", ""] {
        // GIVEN a mission file in the folder that imports by a path that leaves it
        let file = folder.join("m.rhai");
        std::fs::write(&file, format!("import \"{path}\" as x;\narm();")).unwrap();
        let m = Mission::load(&file, Limits::default()).unwrap();
        // WHEN it runs, THEN the import fails, saying why, before anything else happens
        let fake = Fake::new();
        let (end, _) = fake.run_mission(&m, Map::new());
        let (message, line, column) = failure(&end);
        assert!(
            message.contains("imports only from its own folder"),
            "{path}: {message}"
        );
        assert!(message.contains(&format!("\"{path}\"")), "{message}");
        assert_eq!((line, column), (1, 8), "{path}");
        assert!(!fake.world().armed);
    }
    // ...and a built-in mission (no folder) imports nothing
    let (end, _) = run("import \"x\" as x;");
    assert!(failure(&end).0.contains("no folder"), "{end:?}");
    let _ = std::fs::remove_dir_all(&folder);
}

#[test]
fn a_module_in_the_missions_own_folder_is_imported() {
    // GIVEN a module beside the mission (and one in a subfolder) whose functions call the
    // vehicle
    let folder = temp_folder("inside");
    std::fs::write(
        folder.join("steps.rhai"),
        "fn settle(seconds) { wait(seconds); log(\"settled\"); }\nexport const GAIN = 2;",
    )
    .unwrap();
    std::fs::create_dir(folder.join("lib")).unwrap();
    std::fs::write(
        folder.join("lib/greet.rhai"),
        "fn hello() { log(\"hello\") }",
    )
    .unwrap();
    let file = folder.join("mission.rhai");
    std::fs::write(
        &file,
        "import \"steps\" as steps;\nimport \"lib/greet\" as greet;\n\
         arm();\nsteps::settle(steps::GAIN * 0.5);\ngreet::hello();",
    )
    .unwrap();
    // WHEN the mission is loaded from its file and run
    let m = Mission::load(&file, Limits::default()).unwrap();
    let fake = Fake::new();
    let (end, _) = fake.run_mission(&m, Map::new());
    // THEN the modules' functions ran on the vehicle
    assert_eq!(end, MissionEnd::Completed);
    let world = fake.world();
    assert_eq!(world.logs, ["settled", "hello"]);
    assert_eq!(world.ticks, 1 + 200, "arm's tick and a 1 s wait");
    drop(world);
    // ...and a name that is not there fails as not found
    std::fs::write(&file, "import \"nosuch\" as n;").unwrap();
    let m = Mission::load(&file, Limits::default()).unwrap();
    let (end, _) = Fake::new().run_mission(&m, Map::new());
    assert!(failure(&end).0.contains("nosuch"), "{end:?}");
    let _ = std::fs::remove_dir_all(&folder);
}

#[test]
fn a_wait_until_condition_gets_the_operation_budget_of_one_instant_per_tick() {
    // GIVEN a condition whose work grows by 100 loop iterations at each tick, with a budget of
    // 1000 operations (the second evaluation needs more)
    let limits = Limits {
        operations: 1000,
        ..Limits::default()
    };
    let m = mission_with(
        "let n = 0;
let held = wait_until(|s| {
    n += 1;
    let i = 0;
    while i < n * 100 { i += 1; }
    false
}, 5);
log(`held ${held} after ${n} evaluations`);",
        limits,
    );
    let fake = Fake::new();
    let (end, _) = fake.run_mission(&m, Map::new());
    // THEN the limit stops it within a few ticks, once one evaluation needs more than the budget
    let (message, ..) = failure(&end);
    assert!(message.contains("MIS_OPS"), "{message}");
    assert!(fake.world().ticks < 10, "{} ticks", fake.world().ticks);
}
