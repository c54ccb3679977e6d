//! Generates the Rust bindings of the HAL dialect `mavlink/ballbot.xml` (which includes the
//! standard `common.xml`) with `mavlink-bindgen`.

use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it"));
    let xml = manifest.join("mavlink").join("ballbot.xml");
    let generated = mavlink_bindgen::generate(
        mavlink_bindgen::XmlDefinitions::Files(vec![xml.clone()]),
        &out,
    )
    .unwrap_or_else(|err| panic!("cannot generate bindings from {}: {err}", xml.display()));
    mavlink_bindgen::emit_cargo_build_messages(&generated);
    for include in ["common.xml", "standard.xml", "minimal.xml"] {
        println!(
            "cargo:rerun-if-changed={}",
            manifest.join("mavlink").join(include).display()
        );
    }
    let module = out.join("ballbot.rs");
    std::fs::write(
        out.join("dialect_module.rs"),
        format!(
            "#[path = {:?}]\npub mod ballbot;\n",
            module.display().to_string()
        ),
    )
    .expect("OUT_DIR is writable");
}
