//! Records the versions of the key dependencies (from the workspace's Cargo.lock) for
//! `meta.json`.

use std::fmt::Write;

fn main() {
    let lock = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../Cargo.lock");
    println!("cargo:rerun-if-changed={}", lock.display());
    let text = std::fs::read_to_string(&lock).unwrap_or_default();
    let wanted = [
        "rapier3d", "parry3d", "nalgebra", "urdf-rs", "clarabel", "burn", "plotters",
    ];
    let mut out = String::new();
    let mut name = None;
    for line in text.lines() {
        if let Some(n) = line.strip_prefix("name = ") {
            name = Some(n.trim_matches('"').to_string());
        } else if let (Some(v), Some(n)) = (line.strip_prefix("version = "), name.take())
            && wanted.contains(&n.as_str())
        {
            let _ = write!(out, "{n}={};", v.trim_matches('"'));
        }
    }
    println!("cargo:rustc-env=CRANE_DEP_VERSIONS={out}");
}
