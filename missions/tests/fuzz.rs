//! The seeded fuzz loop of the mission scripts: the shipped missions mutated (bytes flipped,
//! pieces cut, repeated or moved, tokens of the language and the vehicle's calls put in,
//! numbers replaced by extreme ones, the text cut short) through the compiler, the check
//! (`ballbot check`) and, when they pass, a run on the fake vehicle. None may panic, every
//! run ends (the operation budget, the call depth, and a vehicle that aborts every call from
//! 60 s of vehicle time on), and a failure has a line and a column. A panic names the seed and
//! the case (`FUZZ_SEED=N` runs another seed).

mod fake;

use std::panic::{AssertUnwindSafe, catch_unwind};

use missions::{Limits, Map, Mission, MissionEnd};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SHIPPED: [&str; 7] = [
    include_str!("../../missions/paper.rhai"),
    include_str!("../../missions/identify.rhai"),
    include_str!("../../missions/balance.rhai"),
    include_str!("../../missions/track.rhai"),
    include_str!("../../missions/square.rhai"),
    include_str!("../../missions/waypoints.rhai"),
    include_str!("../../missions/identify_until_good.rhai"),
];

/// Pieces of the language and of the vehicle's interface to put into a script.
const TOKENS: [&str; 40] = [
    "(",
    ")",
    "{",
    "}",
    "[",
    "]",
    ";",
    ",",
    ".",
    "#{",
    "\"",
    "`",
    "${",
    "}`",
    "=",
    "==",
    "!",
    "-",
    "+",
    "*",
    "/",
    "%",
    "1e308",
    "-1e308",
    "0",
    "-0.0",
    "NaN",
    "9223372036854775807",
    "while true { ",
    "loop { wait(1); }",
    "fn f(x) { f(x + 1) } f(0);",
    "try { arm() } catch {}",
    "import \"other\" as o;",
    "eval(\"1\")",
    "wait(",
    "excite(#{plane: \"both\"})",
    "identify(",
    "track(#{ circle: #{radius: 0.3, period: 20} })",
    "set_param(\"ID_ALPHA\", ",
    "args.",
];

fn seed() -> u64 {
    std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5eed_0010)
}

/// A shipped mission with one to four mutations.
fn mutated(rng: &mut ChaCha8Rng) -> String {
    let mut text: Vec<u8> = SHIPPED[rng.random_range(0..SHIPPED.len())]
        .as_bytes()
        .to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let at = rng.random_range(0..=text.len());
        match rng.random_range(0..6) {
            0 if !text.is_empty() => {
                let i = at.min(text.len() - 1);
                text[i] ^= 1 << rng.random_range(0..7);
            }
            1 => {
                let end = (at + rng.random_range(0..40)).min(text.len());
                text.drain(at..end);
            }
            2 => {
                let end = (at + rng.random_range(0..60)).min(text.len());
                let piece = text[at..end].to_vec();
                let to = rng.random_range(0..=text.len());
                text.splice(to..to, piece);
            }
            3 => text.truncate(at),
            _ => {
                let token = TOKENS[rng.random_range(0..TOKENS.len())];
                text.splice(at..at, token.bytes());
            }
        }
    }
    String::from_utf8_lossy(&text).into_owned()
}

fn harness(source: &str, limits: Limits) {
    let problems = Mission::problems_of("fuzz.rhai", source, limits);
    match Mission::parse("fuzz.rhai", source, None, limits) {
        Ok(mission) => {
            assert!(problems.is_empty(), "parse passed what the check refused");
            let vehicle = fake::Fake::new().aborting_at(60.0, "the fuzz run's time is up");
            match vehicle.run_mission(&mission, Map::new()).0 {
                MissionEnd::Failed { line, message, .. } => {
                    assert!(!message.is_empty());
                    assert!(line > 0, "a failure without its line: {message}");
                }
                MissionEnd::Completed | MissionEnd::Aborted(_) => {}
            }
        }
        Err(_) => assert!(!problems.is_empty(), "a refused script lists no problem"),
    }
}

#[test]
fn the_mission_compiler_check_and_runtime_take_any_text() {
    let seed = seed();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Small limits: a runaway script meets them sooner (the defaults are the autopilot's).
    let limits = Limits {
        operations: 20_000,
        ..Limits::default()
    };
    let mut ran = 0;
    for case in 0..2_000 {
        let source = mutated(&mut rng);
        let passes = Mission::parse("fuzz.rhai", &source, None, limits).is_ok();
        if catch_unwind(AssertUnwindSafe(|| harness(&source, limits))).is_err() {
            panic!("mission fuzz: seed {seed}, case {case} panicked on:\n{source}");
        }
        ran += usize::from(passes);
    }
    // The mutations leave many scripts runnable: the runtime is exercised, not only the parser.
    assert!(
        ran > 200,
        "only {ran} of 2000 mutated scripts passed the check"
    );
}
