//! The seeded fuzz loop: random bytes, valid frames of every message mutated (with and
//! without their CRC fixed up) and truncated frames into the link's frame reader, the HAL wire
//! and the control core, the ground-station services; text into the parameter, plant and
//! experiment parsers. None may panic. Each input path has its own seed, and a failure names
//! the seed and the case (run it again with `FUZZ_SEED`). Counts are sized so the whole file
//! runs in a few seconds in the test profile; `cargo fuzz` (see `fuzz/README.md`) runs the
//! same harnesses for as long as one likes.

use std::panic::{AssertUnwindSafe, catch_unwind};

use autopilot::identify::ExperimentFile;
use autopilot::identify::experiment::{
    Experiment, InnerRecord, LoopRecord, MultisineRecord, PlaneRecord,
};
use autopilot::identify::multisine::{Multisine, Phases};
use tests::fuzz::{self, Inputs};

fn seed(path: u64) -> u64 {
    std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5eed_0000 + path)
}

/// Runs `cases` inputs from `make` through `harness`; on a panic, fails naming the case and
/// the input.
fn fuzz_loop(
    name: &str,
    path: u64,
    cases: usize,
    mut make: impl FnMut(&mut Inputs) -> Vec<u8>,
    mut harness: impl FnMut(&[u8]),
) {
    let seed = seed(path);
    let mut inputs = Inputs::new(seed);
    for case in 0..cases {
        let bytes = make(&mut inputs);
        if catch_unwind(AssertUnwindSafe(|| harness(&bytes))).is_err() {
            panic!(
                "{name}: seed {seed}, case {case} panicked on {} bytes: {:02x?}",
                bytes.len(),
                &bytes[..bytes.len().min(512)]
            );
        }
    }
}

/// Random bytes, frames of the dialect (mutated, truncated), each a third of the time.
fn link_bytes(inputs: &mut Inputs, hal: bool) -> Vec<u8> {
    match inputs.random(2).len() {
        0 => inputs.random(600),
        _ => inputs.frames(hal),
    }
}

#[test]
fn the_frame_reader_takes_any_bytes() {
    fuzz_loop(
        "frame reader",
        1,
        300_000,
        |i| link_bytes(i, false),
        fuzz::frame_reader,
    );
    fuzz_loop(
        "frame reader (HAL)",
        2,
        300_000,
        |i| link_bytes(i, true),
        fuzz::frame_reader,
    );
}

#[test]
fn the_hal_wire_and_the_core_take_any_board_frame() {
    let mut core = autopilot::Core::new(autopilot::Params::default());
    fuzz_loop(
        "HAL wire",
        3,
        300_000,
        |i| link_bytes(i, true),
        |b| fuzz::hal_wire(b, &mut core),
    );
}

#[test]
fn the_ground_station_services_take_any_message() {
    // One station for the whole run, so state (a mission upload, a parameter list) carries
    // from one input to the next as on a real link; a fresh one now and then as well.
    let mut station = fuzz::Station::default();
    fuzz_loop(
        "ground station",
        4,
        300_000,
        |i| link_bytes(i, false),
        |b| station.receive(b),
    );
    fuzz_loop(
        "ground station (fresh)",
        5,
        20_000,
        |i| link_bytes(i, false),
        fuzz::gcs,
    );
    // The inputs got past the CRC into the services; a range or a rule refused PARAM_SETs.
    let r = station.reached;
    assert!(r.messages > 200_000, "{r:?}");
    assert!(r.param_sets > 1_000 && r.param_refusals > 100, "{r:?}");
    assert!(r.commands > 10_000 && r.answers > 10_000, "{r:?}");
}

#[test]
fn the_parameter_and_plant_parsers_take_any_text() {
    let names: Vec<&str> = autopilot::params::SPECS.iter().map(|s| s.name).collect();
    fuzz_loop(
        "parameter file",
        6,
        100_000,
        |i| i.toml(&names),
        fuzz::params_file,
    );
    // A plant file names every value: the shipped one, mutated.
    let plant = include_str!("../../hal/plants/default.toml");
    hal::PlantParams::from_toml(plant, "default").expect("the seed input is valid");
    fuzz_loop(
        "plant file",
        7,
        50_000,
        |i| i.mutated_text(plant),
        fuzz::plant_file,
    );
}

#[test]
fn the_experiment_parser_takes_any_text() {
    let n = 400;
    let mut multisine = MultisineRecord::from(Multisine::paper(4.0, 0, Phases::Zero));
    multisine.frequencies = [1.0, 2.0, 3.0, 4.0, 5.0];
    let valid = serde_json::to_string(&Experiment {
        version: 1,
        ts: 0.005,
        ball_radius: 0.1085,
        period: 1.0,
        planes: vec![PlaneRecord {
            plane: "y".into(),
            controller: Some(LoopRecord {
                k: [0.0, 2.0, 1.1, 0.05],
                inner: InnerRecord::P { kp: 4000.0 },
                u_max: 8000.0,
            }),
            multisine: Some(multisine),
            d: (0..n).map(|k| (k as f64 * 0.1).sin() * 0.01).collect(),
            x: vec![[0.0, 0.001, 0.0, 0.0]; n],
            u: vec![1.0; n],
            error: vec![0.0; n],
            integral: vec![0.0; n],
        }],
    })
    .unwrap();
    Experiment::from_json(&valid).expect("the seed input is valid");
    fuzz_loop(
        "experiment file",
        8,
        5_000,
        |i| i.mutated_text(&valid),
        fuzz::experiment_file,
    );
}
