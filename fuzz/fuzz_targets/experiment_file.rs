//! `cargo +nightly fuzz run experiment_file`: the harness `tests::fuzz::experiment_file` (see `fuzz/README.md`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tests::fuzz::experiment_file(data));
