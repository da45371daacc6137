//! Shared helpers for the integration tests: loading the published
//! reference orbits from `../shared/reference`.

#![allow(dead_code)]

pub mod folds;
pub mod random;
pub mod referee;
pub mod switches;
pub mod targeted;
pub mod walk;

use std::path::PathBuf;

use gaitd_core::orbit::OrbitVector;

/// One published branch.
pub struct ReferenceBranch {
    pub gait: String,
    pub orbits: Vec<OrbitVector>,
}

/// The reference folder, or `None` (with a skip notice) when it is absent.
/// Under CI its absence is a failure.
pub fn reference_dir() -> Option<PathBuf> {
    // `shared/` sits beside the repository: one level above the top
    // package, three above this crate.
    let found = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .map(|dir| dir.join("../shared/reference"))
        .find(|dir| dir.join("PF.json").exists());
    if let Some(dir) = found {
        return Some(dir);
    }
    if std::env::var_os("CI").is_some() {
        panic!("../shared/reference is missing under CI");
    }
    // Straight to the process's stderr, not through `eprintln!`: the test
    // harness captures the print macros of passing tests, so the notice
    // would only show with `--nocapture`.
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "WARNING: SKIP: ../shared/reference not found; the reference-orbit tests pass without checking anything (under CI=true they fail)"
    );
    None
}

/// Loads the branch `name` (PF, BG, BE or HG).
pub fn load(dir: &std::path::Path, name: &str) -> ReferenceBranch {
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let orbits = value["orbits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            let v: Vec<f64> = o.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            OrbitVector::from_slice(&v).unwrap()
        })
        .collect();
    ReferenceBranch {
        gait: name.to_string(),
        orbits,
    }
}

pub const BRANCHES: [&str; 4] = ["PF", "BG", "BE", "HG"];
