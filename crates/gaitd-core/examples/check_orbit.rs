//! Checks an orbit given as JSON (the 22 numbers of the reference layout,
//! and optionally model overrides): its residual and whether it is a gait
//! (admissible, MODEL.md §2).
//!
//! `echo '{"orbit": [...22 numbers...]}' | cargo run --release -p gaitd-core --example check_orbit`

use std::io::Read;

use gaitd_core::orbit::admissible;
use gaitd_core::orbit::stride::max_abs;
use gaitd_core::{ModelParams, OrbitVector};

#[derive(serde::Deserialize)]
struct Input {
    #[serde(default)]
    model: ModelParams,
    orbit: Vec<f64>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut text = String::new();
    std::io::stdin().read_to_string(&mut text)?;
    let input: Input = serde_json::from_str(&text)?;
    let model = input.model.build()?;
    let orbit = OrbitVector::from_slice(&input.orbit)?;
    let (record, admissibility) = admissible::evaluate(&model, orbit.as_array())?;
    println!("max |residual| {:.3e}", max_abs(&record.residual));
    match admissibility.violation() {
        None => println!("admissible: a gait"),
        Some(check) => println!("not a gait: {check}"),
    }
    Ok(())
}
