//! The end of a branch that returns into a smaller subspace: the
//! bifurcation point it returns to, as located on the branch there, so
//! that its gaits' speed intervals end exactly where it meets that branch.
//!
//! The continuation ends such a branch at its last sample, within 0.02 of
//! the subspace (a return into the parent is tangential, a parabola), or
//! at a correction next to a transversal crossing; either is 1e-6 to 5e-5
//! from the bifurcation point in speed (the reference gallop from F ends
//! at 6.136220, G is at 6.136223). A branch of a subspace meets a smaller
//! one only at a bifurcation point of a branch there breaking into its
//! subspace, and the tree locates those to 1e-8 in speed; the point (or
//! its image under a left/right leg swap, for a mirror or image branch) is
//! taken as the branch's last orbit where it is the only one that near
//! ([`JOINED_NEAR_POINT`]), and periodic and admissible.

use super::build::{finish_branch, parallel_map};
use super::images::periodic_and_admissible;
use super::*;

/// Images of bifurcation points closer than this are one orbit (a point
/// fixed by a swap).
const SAME_ORBIT: f64 = 1e-9;

/// Ends each branch that joined a smaller subspace on the bifurcation
/// point it returns to (replacing a last orbit already inside that
/// subspace, a located crossing), described on `threads` workers.
pub(super) fn end_on_bifurcation_points(
    model: &Model,
    branches: &mut [Branch],
    bifurcations: &[Bifurcation],
    threads: usize,
) {
    let ends: Vec<(usize, OrbitVector)> = branches
        .iter()
        .enumerate()
        .filter(|(_, b)| matches!(b.stop_reason, StopReason::JoinedParent(_)) && b.orbits.len() >= 2)
        .filter_map(|(i, b)| {
            let last = b.orbits.last().expect("two orbits or more").orbit;
            let gap = |o: &OrbitVector| (o.0 - last.0).norm();
            let mut near: Vec<OrbitVector> = Vec::new();
            for p in bifurcations.iter().filter(|p| p.into == b.subspace) {
                // The left/right leg swaps, exact symmetries of every model.
                let images = Subspace::Full.distinct_images().iter().map(|g| g.apply(&p.orbit));
                for o in std::iter::once(p.orbit).chain(images) {
                    if gap(&o) <= JOINED_NEAR_POINT && near.iter().all(|n| (n.0 - o.0).norm() > SAME_ORBIT) {
                        near.push(o);
                    }
                }
            }
            (near.len() == 1).then(|| (i, near[0]))
        })
        .collect();
    let described = parallel_map(&ends, threads, |(_, o)| {
        periodic_and_admissible(model, o)?;
        describe(model, o).ok()
    });
    for ((i, _), orbit) in ends.into_iter().zip(described) {
        let Some(orbit) = orbit else { continue };
        let b = &branches[i];
        let mut orbits = b.orbits.clone();
        if b.is_junction(orbits.last().expect("two orbits or more")) {
            orbits.pop();
        }
        orbits.push(orbit);
        let permutation = b.permutation;
        let mut ended = finish_branch(
            b.id,
            b.subspace,
            b.parent,
            b.from_bifurcation,
            b.mirror_of,
            b.stop_reason.clone(),
            orbits,
        );
        ended.permutation = permutation;
        branches[i] = ended;
    }
}
