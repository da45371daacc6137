//! A referee for located speed folds (where a branch's apex speed turns
//! back): a walk along the branch in short fixed steps from the orbit
//! before each fold ([`super::walk`]) meets the turn, and the parabola
//! through the three orbits about it gives the extreme speed independently
//! of how the atlas located it. A fold left at the nearest sample is off
//! by up to ~1e-2 in speed (the reference bounding branch's BG fold was
//! sampled at 4.19847, where it turns at 4.19180).

use gaitd_core::atlas::Atlas;
use gaitd_core::model::Model;

use super::walk::walk_until;

/// Asserts that every speed fold of every continued (not mirrored) branch
/// of `atlas` is, to 1e-7 in speed, the turn the walk along the branch
/// meets; returns how many were checked.
pub fn assert_located(model: &Model, atlas: &Atlas) -> usize {
    let mut checked = 0;
    for b in atlas.branches.iter().filter(|b| b.mirror_of.is_none()) {
        for fold in b.speed_folds() {
            let (before, at) = (&b.orbits[fold.index - 1], &b.orbits[fold.index]);
            let walked = walk_until(model, b.subspace, &before.orbit, &at.orbit, |nodes| {
                let v = [nodes[0].speed(), nodes[1].speed(), nodes[2].speed()];
                let turned = if fold.maximum {
                    v[1] >= v[0] && v[1] > v[2]
                } else {
                    v[1] <= v[0] && v[1] < v[2]
                };
                if !turned {
                    return None;
                }
                // Equal steps: the vertex of the parabola through them.
                let curvature = v[0] - 2.0 * v[1] + v[2];
                Some(v[1] - (v[0] - v[2]).powi(2) / (8.0 * curvature))
            });
            let walked = walked.unwrap_or_else(|| panic!("branch {}: the walk did not reach the fold", b.id));
            assert!(
                (walked - fold.speed).abs() <= 1e-7,
                "branch {}: fold at v = {}, the walk along the branch turns at {walked}",
                b.id,
                fold.speed
            );
            checked += 1;
        }
    }
    checked
}
