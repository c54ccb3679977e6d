//! `API.md`'s examples compile and pass the check, so the document stays true to the code.

use missions::{FUNCTIONS, Limits, Mission};

const API: &str = include_str!("../API.md");

/// The ```rhai blocks of the document.
fn examples() -> Vec<&'static str> {
    API.split("```rhai\n")
        .skip(1)
        .map(|block| block.split("```").next().unwrap_or_default())
        .collect()
}

#[test]
fn every_example_compiles_and_passes_the_check() {
    let examples = examples();
    assert!(examples.len() > 20, "{} examples", examples.len());
    for example in examples {
        if let Err(e) = Mission::parse("API.md", example, None, Limits::default()) {
            panic!("{e}\n{example}");
        }
    }
}

#[test]
fn every_function_has_a_section() {
    for (name, _) in FUNCTIONS {
        assert!(
            API.contains(&format!("### `{name}(")),
            "no section for {name}"
        );
    }
}
