//! Models without an in-place vertical hop (COM off centre): the atlas is
//! seeded by parameter homotopy from the fore-aft symmetric model.

use gaitd::atlas::{compute, AtlasOptions};
use gaitd::continuation::Silent;
use gaitd::gait::Gait;
use gaitd::model::ModelParams;
use gaitd::orbit::stride::{max_abs, residual};

#[test]
fn com_towards_the_hind_legs_bounds_extended_when_slow_and_gathered_when_fast() {
    let params = ModelParams { com_from_hind_hip: 0.4, ..ModelParams::default() };
    let model = params.build().unwrap();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    let orbits: Vec<_> = atlas.branches.iter().flat_map(|b| b.orbits.iter()).collect();
    assert!(!orbits.is_empty());
    for o in &orbits {
        assert!(max_abs(&residual(&model, &o.orbit.0).unwrap()) <= 1e-9);
    }
    // Pronking does not exist for forward speeds (MODEL.md §4).
    assert!(!orbits.iter().any(|o| o.gait == Gait::PF && o.speed > 0.1));
    // BE at lower speeds, BG the only bounding gait above 3.2 (+- 0.2).
    let be_max = orbits.iter().filter(|o| o.gait == Gait::BE).map(|o| o.speed).fold(f64::NEG_INFINITY, f64::max);
    let bg_max = orbits.iter().filter(|o| o.gait == Gait::BG).map(|o| o.speed).fold(f64::NEG_INFINITY, f64::max);
    assert!(be_max > 1.0 && (be_max - 3.2).abs() <= 0.2, "BE exists up to {be_max}");
    assert!(bg_max > be_max + 1.0, "BG exists up to {bg_max}");
    // Both bounding gaits end near speed 5 (reported, loosely checked).
    assert!(bg_max < 6.0, "BG exists up to {bg_max}");
    eprintln!("lb = 0.4: BE up to {be_max:.3}, BG up to {bg_max:.3}");
}
