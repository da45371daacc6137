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

/// `compute_from` with the centred model's atlas computed by the caller
/// (as the service keeps it) gives what `compute` gives, which computes
/// that atlas itself; an atlas that cannot seed the model is refused.
#[test]
fn a_centred_atlas_handed_in_seeds_the_same_atlas() {
    use gaitd_core::atlas::{centred, compute_from, AtlasError};
    use gaitd_core::gait::{Gait, Subspace};

    let params = ModelParams {
        com_from_hind_hip: 0.4,
        ..ModelParams::default()
    };
    let model = params.build().unwrap();
    let anchor_model = centred(&params).build().unwrap();
    let anchor = compute(&anchor_model, &AtlasOptions::default(), &Silent).unwrap();
    let options = AtlasOptions {
        scope: Some(Subspace::Bounding),
        ..AtlasOptions::default()
    };
    let computed = compute(&model, &options, &Silent).unwrap();
    let handed = compute_from(&model, &options, &anchor, &Silent).unwrap();
    assert_eq!(handed.scope, Some(Subspace::Bounding));
    for gait in [Gait::PF, Gait::BG, Gait::BE] {
        let (a, b) = (computed.intervals(gait), handed.intervals(gait));
        assert_eq!(a.len(), b.len(), "{gait:?}: {a:?} vs {b:?}");
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x.0 - y.0).abs() < 1e-6 && (x.1 - y.1).abs() < 1e-6,
                "{gait:?}: {a:?} vs {b:?}"
            );
        }
        for speed in [0.5, 1.5, 2.5, 4.0, 6.0] {
            match (computed.solve(gait, speed), handed.solve(gait, speed)) {
                (Ok(x), Ok(y)) => {
                    let d = (x.orbit.orbit.as_array().iter())
                        .zip(y.orbit.orbit.as_array().iter())
                        .map(|(p, q)| (p - q).abs())
                        .fold(0.0, f64::max);
                    assert!(d < 1e-9, "{gait:?} at {speed}: orbits differ by {d:e}");
                }
                (Err(_), Err(_)) => {}
                (x, y) => panic!("{gait:?} at {speed}: {:?} vs {:?}", x.is_ok(), y.is_ok()),
            }
        }
    }

    // Refused: an atlas of another model, a window too narrow, a scope too small.
    let refused = |anchor: &gaitd_core::Atlas, options: &AtlasOptions| {
        matches!(
            compute_from(&model, options, anchor, &Silent),
            Err(AtlasError::Anchor(_))
        )
    };
    assert!(refused(&computed, &options), "the model's own atlas is no anchor");
    let mut narrow = anchor.clone();
    narrow.window.1 = 5.0;
    assert!(refused(&narrow, &options), "a window narrower than the options'");
    assert!(
        refused(&handed, &AtlasOptions::default()),
        "a scoped atlas for a whole one"
    );
}
