//! `cargo +nightly fuzz run frame_reader`: the harness `tests::fuzz::frame_reader` (see `fuzz/README.md`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| tests::fuzz::frame_reader(data));
