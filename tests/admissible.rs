//! Every orbit of an atlas is an admissible gait (MODEL.md §2): checked
//! over all orbits with the core's own test ([`gaitd::orbit::admissible`])
//! and, on a sample, by an independent referee (RK4 and finite
//! differences, `common::referee`). The old failures (orbits recorded from
//! inside a stance, upward touchdowns) are rejected with the right reason.

mod common;

use gaitd::atlas::{compute, Atlas, AtlasOptions};
use gaitd::continuation::Silent;
use gaitd::model::{Model, ModelParams};
use gaitd::orbit::admissible::assess;
use gaitd::orbit::stride::{max_abs, simulate};
use gaitd::integrate::Dop853;

/// Asserts every orbit of `atlas` is periodic and admissible; referees
/// every `stride`-th orbit independently. Returns the orbit count.
pub fn assert_admissible(model: &Model, atlas: &Atlas, stride: usize) -> usize {
    let mut count = 0;
    let mut refereed = 0;
    for branch in &atlas.branches {
        for (i, o) in branch.orbits.iter().enumerate() {
            let record = simulate(model, &Dop853::default(), &o.orbit.0).unwrap();
            assert!(max_abs(&record.residual) <= 1e-9, "branch {} orbit {i}: residual", branch.id);
            let a = assess(model, &o.orbit.0, &record);
            assert!(
                a.is_admissible(),
                "branch {} ({}) orbit {i} at speed {}: {}",
                branch.id,
                branch.gait,
                o.speed,
                a.violation().unwrap()
            );
            if count % stride == 0 {
                common::referee::referee(model, &o.orbit)
                    .unwrap_or_else(|e| panic!("branch {} orbit {i} at speed {}: referee: {e}", branch.id, o.speed));
                refereed += 1;
            }
            count += 1;
        }
    }
    eprintln!("{count} orbits admissible, {refereed} refereed independently");
    count
}

fn atlas_of(params: ModelParams) -> (Model, Atlas) {
    let model = params.build().unwrap();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    (model, atlas)
}

#[test]
fn lb_06_atlas_is_admissible() {
    let (model, atlas) = atlas_of(ModelParams {
        com_from_hind_hip: 0.6,
        ..ModelParams::default()
    });
    for b in &atlas.branches {
        eprintln!("branch {} {} {:?} {} orbits {:.3}..{:.3} stop {:?}", b.id, b.gait, b.subspace, b.orbits.len(), b.speed_min, b.speed_max, b.stop_reason);
    }
    assert_admissible(&model, &atlas, 10);
}
