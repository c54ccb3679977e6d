//! Before a mission runs: syntax errors and the check of calls, with line and column.

mod fake;

use fake::{Fake, mission};
use missions::{FUNCTIONS, Limits, Map, Mission, MissionEnd, MissionError, Problem};

fn parse(source: &str) -> Result<Mission, MissionError> {
    Mission::parse("m.rhai", source, None, Limits::default())
}

fn check_error(source: &str) -> Problem {
    match parse(source) {
        Err(MissionError::Check { problem, .. }) => problem,
        other => panic!("expected a check error, got {other:?}"),
    }
}

#[test]
fn a_syntax_error_gives_its_line_and_column() {
    // GIVEN a mission with a missing expression on line 3
    let err = parse("arm();\nwait(1);\nlet x = ;\n").unwrap_err();
    // THEN it is a syntax error there (the `;` is at column 9), before anything runs
    let MissionError::Syntax {
        name,
        line,
        column,
        message,
    } = &err
    else {
        panic!("{err:?}");
    };
    assert_eq!((name.as_str(), *line, *column), ("m.rhai", 3, 9));
    assert_eq!(message, "Unexpected ';'");
    assert_eq!(err.to_string(), "m.rhai:3:9: Unexpected ';'");
}

#[test]
fn an_unknown_function_is_a_check_error_with_line_and_column() {
    // GIVEN a call statement of a function that does not exist, after a valid call
    let problem = check_error("arm();\n  fly(2);\n");
    // THEN the check refuses it at its place
    assert_eq!(
        problem,
        Problem {
            line: 2,
            column: 3,
            message: "no function `fly`".to_string()
        }
    );
    // ...as inside an expression and inside a function
    assert_eq!(check_error("let x = 1 + fly();").column, 13);
    assert_eq!(check_error("fn f() {\n  fly()\n}").line, 2);
}

#[test]
fn a_wrong_argument_count_is_a_check_error() {
    let problem = check_error("arm();\nwait(1, 2);");
    assert_eq!((problem.line, problem.column), (2, 1));
    assert_eq!(problem.message, "`wait` takes 1 argument(s), not 2");
    // path takes 1 or 2
    let problem = check_error("path();");
    assert_eq!(problem.message, "`path` takes 1 or 2 argument(s), not 0");
}

#[test]
fn the_check_lists_every_problem_with_functions_methods_and_the_scripts_own() {
    // GIVEN a mission with problems of each kind, on lines of their own
    let source = "\
fn step(d) { smooth_step(#{axis: \"x\", distance: d}) }
fn grow(n) { this + n }
arm();
fly();
wait(1, 2);
step();
step(0.1, 2);
let a = [1];
a.push(1, 2);
a.frobnicate();
let x = 1;
x.grow();
x.grow(1);
step(0.1);
fn later() { hover(1) }
";
    // WHEN it is compiled, THEN the first problem is the error...
    assert_eq!(check_error(source).line, 4);
    // ...and the list has them all, in order, with their places
    let all = unchecked(source).problems();
    let found: Vec<(usize, usize, &str)> = all
        .iter()
        .map(|p| (p.line, p.column, p.message.as_str()))
        .collect();
    assert_eq!(
        found,
        [
            (4, 1, "no function `fly`"),
            (5, 1, "`wait` takes 1 argument(s), not 2"),
            (6, 1, "`step` takes 1 argument(s), not 0"),
            (7, 1, "`step` takes 1 argument(s), not 2"),
            (9, 3, "`push` takes 1 argument(s), not 2"),
            (10, 3, "no function `frobnicate`"),
            (12, 3, "`grow` takes 1 argument(s), not 0"),
            (15, 14, "no function `hover`"),
        ]
    );
}

/// `source` compiled without the check, as `ballbot check` does to list every problem.
fn unchecked(source: &str) -> Mission {
    Mission::compile("m.rhai", source, None, Limits::default()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_language_and_standard_library_pass_the_check() {
    // GIVEN a mission using keywords, closures, methods, properties and the script's own
    // function as a method
    let m = mission(
        "fn grow(n) { this + n }
let f = |x| x * 2;
let g = Fn(\"grow\");
print(type_of(f));
debug(f.call(2));
let a = [3, 1, 2];
a.sort();
a.push(4);
let s = `${a.len()}`.to_upper();
let x = 1;
log(x.grow(2));
log(is_def_var(\"x\"));
log(parse_int(\"3\") + abs(-1) + max(1, 2));
let m = #{a: 1};
log(m.keys().len() + m.a);
",
    );
    // THEN it has no problems, and it runs
    assert!(m.problems().is_empty(), "{:?}", m.problems());
    let fake = Fake::new();
    let (end, _) = fake.run_mission(&m, Map::new());
    assert_eq!(end, MissionEnd::Completed);
    assert_eq!(fake.world().logs[..2], ["Fn", "4"]);
}

#[test]
fn every_function_in_the_table_is_registered_with_its_argument_counts() {
    // GIVEN each vehicle function called with each count the table gives, with arguments of
    // no use to any of them
    for (name, counts) in FUNCTIONS {
        for count in *counts {
            let args = vec!["#{bogus: ()}"; *count].join(", ");
            let source = format!("{name}({args});");
            let m = mission(&source);
            // WHEN it runs, THEN the engine found the function (it refused the arguments, or
            // the vehicle refused the call, or it ran), never "function not found"
            let (end, _) = Fake::new().run_mission(&m, Map::new());
            if let MissionEnd::Failed { message, .. } = &end {
                assert!(!message.contains("not found"), "{source}: {message}");
            }
        }
    }
}

#[test]
fn a_name_that_is_no_variable_is_an_error_before_the_run() {
    // GIVEN a mission cut short in the middle of a call, and one with a typo in a variable
    for (source, name, line, column) in [
        ("arm();\nwait(1);\nwait_unt", "wait_unt", 3, 1),
        (
            "let plane = \"y\";\nexcite(#{ plane: plnae });",
            "plnae",
            2,
            18,
        ),
    ] {
        // WHEN it is parsed
        match parse(source) {
            // THEN it is refused with the name and its place, before anything runs
            Err(MissionError::Syntax {
                line: l,
                column: c,
                message,
                ..
            }) => {
                assert!(message.contains(name), "{message}");
                assert_eq!((l, c), (line, column), "{message}");
            }
            other => panic!("{source:?}: expected a syntax error, got {other:?}"),
        }
    }
    // AND `args` and a function's parameters are variables
    assert!(parse("let p = args.plane;\nfn f(x) { x + 1 }\nlet y = f(2);").is_ok());
    // AND an import's alias is, below its import: in the script and in a function after it
    let folder = fake::temp_folder("strict-imports");
    std::fs::write(folder.join("steps.rhai"), "fn settle(s) { wait(s); }").unwrap();
    let with_folder = |source: &str| {
        Mission::parse("m.rhai", source, Some(&folder), Limits::default()).map(|_| ())
    };
    assert!(with_folder("import \"steps\" as steps;\nsteps::settle(1);").is_ok());
    assert!(with_folder("import \"steps\" as steps;\nfn f() { steps::settle(1) }\nf();").is_ok());
    // AND a function above the import does not know its alias yet (rhai's order)
    match with_folder("fn f() { steps::settle(1) }\nimport \"steps\" as steps;\nf();") {
        Err(MissionError::Syntax {
            line: 1, message, ..
        }) => {
            assert!(message.contains("steps"), "{message}")
        }
        other => panic!("expected the alias unknown on line 1, got {other:?}"),
    }
}
