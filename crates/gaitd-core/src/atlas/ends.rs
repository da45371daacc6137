//! The end of a branch that returns into a smaller subspace: the
//! bifurcation point it returns to, as located on the branch there, so
//! that its gaits' speed intervals end exactly where it meets that branch.
//!
//! The continuation ends such a branch at its last sample, within 0.02 of
//! the subspace (a return into the parent is tangential, a parabola), or
//! at a correction next to a transversal crossing; either is 1e-6 to 5e-5
//! from the bifurcation point in speed (the reference gallop from F ends
//! at 6.136220, G is at 6.136223). A branch of a subspace meets a smaller
//! one only at a bifurcation point of a branch there, and the tree locates
//! those to 1e-8 in speed: one breaking into the branch's subspace, or one
//! inside the smaller subspace where more than one symmetry breaks at
//! once (the reference half-bounding branches join PF at A, MODEL.md §4,
//! where PF breaks into bounding and both half-bounding subspaces, and A
//! is located as PF's breaking into bounding: they ended 7e-3 short of
//! it, at their last samples, 4.4415 for HE). The point (or its image
//! under a left/right leg swap, for a mirror or image branch) is taken as
//! the branch's last orbit where it is the only one that near
//! ([`JOINED_NEAR_POINT`]), and periodic and admissible.

use super::build::{finish_branch, parallel_map};
use super::images::periodic_and_admissible;
use super::*;

/// Images of bifurcation points closer than this are one orbit (a point
/// fixed by a swap).
const SAME_ORBIT: f64 = 1e-9;

/// An orbit of the branch this near the point it ends on, with orbits
/// farther from it after it, is the point located less well and gives way
/// to it: a speed fold located next to the point (a daughter's speed is
/// extremal where it meets its parent's subspace), 6e-6 to 1.2e-5 from
/// it, before the branch's last correction, 1.6e-3 to 7e-3 from it.
const AT_THE_POINT: f64 = 1e-4;

/// Ends each branch that joined a smaller subspace on the bifurcation
/// point it returns to (replacing a last orbit already inside that
/// subspace, a located crossing), described on `threads` workers.
pub(super) fn end_on_bifurcation_points(
    model: &Model,
    branches: &mut [Branch],
    bifurcations: &[Bifurcation],
    threads: usize,
) {
    let ends: Vec<(usize, OrbitVector, &str)> = branches
        .iter()
        .enumerate()
        .filter(|(_, b)| matches!(b.stop_reason, StopReason::JoinedParent(_)) && b.orbits.len() >= 2)
        .filter_map(|(i, b)| {
            let last = b.orbits.last().expect("two orbits or more").orbit;
            let mut near: Vec<(OrbitVector, &str)> = Vec::new();
            // Points of the branch's subspace and of those inside it.
            for p in bifurcations.iter().filter(|p| b.subspace.contains(p.into)) {
                // The left/right leg swaps, exact symmetries of every model.
                let images = Subspace::Full.distinct_images().iter().map(|g| g.apply(&p.orbit));
                for o in std::iter::once(p.orbit).chain(images) {
                    if o.distance_to(&last) <= JOINED_NEAR_POINT
                        && near.iter().all(|(n, _)| n.distance_to(&o) > SAME_ORBIT)
                    {
                        near.push((o, &p.label));
                    }
                }
            }
            (near.len() == 1).then(|| (i, near[0].0, near[0].1))
        })
        .collect();
    let described = parallel_map(&ends, threads, |(_, o, _)| {
        periodic_and_admissible(model, o)?;
        describe(model, o).ok()
    });
    for ((i, point, label), orbit) in ends.into_iter().zip(described) {
        let Some(orbit) = orbit else { continue };
        let b = &branches[i];
        // The walk's stop names the speed of its last sample; the branch
        // now ends on the point.
        let stop_reason = match &b.stop_reason {
            StopReason::JoinedParent(detail) => {
                StopReason::JoinedParent(format!("{detail}, and ends on {label} at speed {:.4}", orbit.speed))
            }
            other => other.clone(),
        };
        let orbits = ended_on(b, &point, orbit);
        let permutation = b.permutation;
        let mut ended = finish_branch(
            b.id,
            b.subspace,
            b.parent,
            b.from_bifurcation,
            b.mirror_of,
            stop_reason,
            orbits,
        );
        ended.permutation = permutation;
        branches[i] = ended;
    }
}

/// The orbits of `b` ended on `point` (described as `described`): the
/// point comes after the orbit of the branch's last stretch within
/// [`JOINED_NEAR_POINT`] of it that is nearest it, and the orbits past
/// that one go. The last orbit is usually the nearest; but a speed fold
/// located beside the point can come before the branch's last correction,
/// farther from it (lb = 0.47, a gallop's return to the hind-sync subspace:
/// 6e-6 from the point, then 1.6e-3), and the branch then turned twice in
/// speed 1.2e-6 apart on its way to the point. The nearest orbit itself
/// gives way to the point where it lies in the smaller subspace (a located
/// crossing) or, with orbits dropped after it, at the point
/// ([`AT_THE_POINT`]). The branch's first orbit (a daughter's own
/// bifurcation point) stays.
fn ended_on(b: &Branch, point: &OrbitVector, described: BranchOrbit) -> Vec<BranchOrbit> {
    let gap = |o: &BranchOrbit| o.orbit.distance_to(point);
    let mut orbits = b.orbits.clone();
    let mut nearest = orbits.len() - 1;
    for k in (1..orbits.len()).rev() {
        let d = gap(&orbits[k]);
        if d > JOINED_NEAR_POINT {
            break;
        }
        if d < gap(&orbits[nearest]) {
            nearest = k;
        }
    }
    let dropped = nearest + 1 < orbits.len();
    orbits.truncate(nearest + 1);
    let last = orbits.last().expect("one orbit or more");
    if orbits.len() > 1 && (b.is_junction(last) || (dropped && gap(last) <= AT_THE_POINT)) {
        orbits.pop();
    }
    orbits.push(described);
    orbits
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The branch's orbits: the point `p` moved by `gaps` along one
    /// direction (all of one gait, none in a smaller subspace).
    fn branch_through(p: &OrbitVector, gaps: &[f64]) -> Branch {
        let orbits: Vec<BranchOrbit> = gaps
            .iter()
            .map(|&g| {
                let mut u = *p;
                u.0[crate::orbit::layout::Y] += g;
                BranchOrbit::new(u, 1.0, Vec::new(), false, 0.0)
            })
            .collect();
        let subspace = orbits[0].gait.subspace();
        super::super::build::finish_branch(0, subspace, None, None, None, StopReason::SpeedLimit, orbits)
    }

    fn gaps_to(p: &OrbitVector, orbits: &[BranchOrbit]) -> Vec<f64> {
        orbits.iter().map(|o| o.orbit.distance_to(p)).collect()
    }

    #[test]
    fn a_branch_ends_on_its_point_after_the_orbit_nearest_it() {
        let p = crate::seed::vertical_hop(&Model::default(), 1.1);
        let point = BranchOrbit::new(p, 1.0, Vec::new(), false, 0.0);
        let near = |gaps: &[f64]| {
            let b = branch_through(&p, gaps);
            gaps_to(&p, &ended_on(&b, &p, point.clone()))
        };
        let close = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        // Coming nearer to the end: the point is appended.
        let ended = near(&[0.5, 0.03, 1.6e-3]);
        assert!(close(&ended, &[0.5, 0.03, 1.6e-3, 0.0]), "{ended:?}");
        // A located turn at the point before the last correction: the
        // correction goes, the turn gives way to the point.
        let ended = near(&[0.5, 0.03, 6e-6, 1.6e-3]);
        assert!(close(&ended, &[0.5, 0.03, 0.0]), "{ended:?}");
        // An orbit nearer than the last but not at the point stays.
        let ended = near(&[0.5, 0.03, 1e-3, 1.6e-3]);
        assert!(close(&ended, &[0.5, 0.03, 1e-3, 0.0]), "{ended:?}");
        // Only the last stretch within reach counts: the branch's first
        // orbit (a daughter's own point) stays, however near.
        let ended = near(&[0.0, 0.2, 0.03, 1.6e-3]);
        assert!(close(&ended, &[0.0, 0.2, 0.03, 1.6e-3, 0.0]), "{ended:?}");
        let ended = near(&[0.0, 0.03, 1.6e-3]);
        assert!(close(&ended, &[0.0, 0.03, 1.6e-3, 0.0]), "{ended:?}");
    }
}
