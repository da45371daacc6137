//! Every published orbit is periodic under our stride map.

mod common;

use gaitd_core::model::Model;
use gaitd_core::orbit::stride::{max_abs, residual};

#[test]
fn every_reference_orbit_has_residual_below_1e_9() {
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let mut count = 0;
    let mut worst = 0.0_f64;
    for name in common::BRANCHES {
        let branch = common::load(&dir, name);
        for (i, orbit) in branch.orbits.iter().enumerate() {
            let r = residual(&model, orbit.as_array()).unwrap_or_else(|e| panic!("{name}[{i}]: {e}"));
            let m = max_abs(&r);
            assert!(m < 1e-9, "{name}[{i}] max |residual| = {m:e}");
            worst = worst.max(m);
            count += 1;
        }
    }
    assert_eq!(count, 1217);
    eprintln!("{count} reference orbits, worst max |residual| {worst:e}");
}
