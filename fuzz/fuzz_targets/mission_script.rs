//! `cargo +nightly fuzz run mission_script`: the harness `tests::fuzz::mission_script` (see `fuzz/README.md`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tests::fuzz::mission_script(data));
