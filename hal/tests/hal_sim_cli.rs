//! `ballbot-hal-sim`'s command line: a fault it cannot read is refused before anything runs.

use std::process::Command;

#[test]
fn a_fault_it_cannot_read_is_refused_with_what_was_expected() {
    let out = Command::new(env!("CARGO_BIN_EXE_ballbot-hal-sim"))
        .args(["--udp", "127.0.0.1:0", "--fault", "clock:soon:-5"])
        .output()
        .expect("ballbot-hal-sim runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--fault") && stderr.contains("`soon` is not a time"),
        "{stderr}"
    );
}
