//! `cargo +nightly fuzz run gcs`: the harness `tests::fuzz::gcs` (see `fuzz/README.md`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tests::fuzz::gcs(data));
