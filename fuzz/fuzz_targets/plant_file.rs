//! `cargo +nightly fuzz run plant_file`: the harness `tests::fuzz::plant_file` (see `fuzz/README.md`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tests::fuzz::plant_file(data));
