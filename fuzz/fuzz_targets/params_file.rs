//! `cargo +nightly fuzz run params_file`: the harness `tests::fuzz::params_file` (see `fuzz/README.md`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tests::fuzz::params_file(data));
