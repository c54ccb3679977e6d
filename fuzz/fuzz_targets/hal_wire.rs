//! `cargo +nightly fuzz run hal_wire`: the harness `tests::fuzz::hal_wire` on a fresh core
//! for each input (see `fuzz/README.md`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut core = autopilot::Core::new(autopilot::Params::default());
    tests::fuzz::hal_wire(data, &mut core);
});
