//! The targeted atlas (`AtlasOptions::scope`, used by `gaitd_core::solve`)
//! gives the whole atlas's answer, on the off-centre models where the
//! atlas is costly (lb = 0.4, 0.6). The random-model set is compared in
//! `random_models.rs`, on the atlases it computes anyway.

use gaitd_core::atlas::{compute, AtlasOptions};
use gaitd_core::model::ModelParams;
use gaitd_core::observe::Silent;

mod common;

#[test]
fn targeted_atlases_answer_as_the_whole_atlas_off_centre() {
    for lb in [0.4, 0.6] {
        let model = ModelParams {
            com_from_hind_hip: lb,
            ..ModelParams::default()
        }
        .build()
        .unwrap();
        let full = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
        let compared = common::targeted::assert_targeted_matches(&model, &full, &[], &format!("lb = {lb}"));
        assert!(compared > 20, "lb = {lb}: only {compared} answers compared");
    }
}
