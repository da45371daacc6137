//! Recognising a branch already found: a task whose start lies on a
//! computed branch is not walked again, its point linked to that branch.

use super::*;

/// Whether `orbit` lies on the polyline through `curve` (within 1e-2).
pub(super) fn lies_on(orbit: &OrbitVector, curve: &[OrbitVector]) -> bool {
    let o = &orbit.0;
    curve.windows(2).any(|w| {
        let (a, b) = (&w[0].0, &w[1].0);
        let ab = b - a;
        let t = ((o - a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
        (o - a - ab * t).norm() < 1e-2
    })
}

/// The branch already found that `task` would walk again, if any: one in
/// the same subspace whose curve passes through the task's start (for a
/// homotopy root, one from another sample; both directions from one
/// sample start at the same orbit).
pub(super) fn walked_before(curves: &[Curve], task: &Task) -> Option<usize> {
    // The start and its mirror images under the leg swaps that keep the
    // subspace (a homotopy sample can land on the mirror image of a
    // branch; a pitchfork daughter's mirror is a branch of its own).
    let swaps = task.subspace.distinct_images();
    let starts: Vec<OrbitVector> = std::iter::once(task.start)
        .chain(swaps.iter().map(|p| p.apply(&task.start)))
        .collect();
    curves
        .iter()
        .find(|c| {
            c.subspace == task.subspace
                && (task.group == 0 || c.group != task.group)
                && starts.iter().any(|s| lies_on(s, &c.orbits))
        })
        .map(|c| c.branch)
}

/// Records that the daughter `task` of a bifurcation point is the branch
/// `existing` (and, at a pitchfork, its mirror image) found before.
pub(super) fn link_duplicate(bifurcations: &mut [Bifurcation], branches: &[Branch], task: &Task, existing: usize) {
    let Some(bif) = task.from_bifurcation else { return };
    let partner = branches
        .iter()
        .find(|b| b.mirror_of == Some(existing) || branches[existing].mirror_of == Some(b.id))
        .map(|b| b.id);
    let pitchfork = task.parent_subspace.is_some_and(|from| {
        (Breaking {
            from,
            into: task.subspace,
        })
        .mirror()
        .is_some()
    });
    let daughters = &mut bifurcations[bif].daughters;
    for id in std::iter::once(existing).chain(partner.filter(|_| pitchfork)) {
        if !daughters.contains(&id) {
            daughters.push(id);
        }
    }
}
