//! Recognising a branch already found: a task whose start lies on a
//! computed branch is not walked again, its point linked to that branch.

use super::*;

/// Whether `orbit` lies on the curve sampled by `curve`: within 1e-2 of
/// a chord of the polyline, or within what the curve can bow away from
/// that chord. An arc of chord `c` whose tangent turns by `alpha` bows
/// `c tan(alpha / 4) / 2 ~ c alpha / 8` from its chord; the turn of each
/// chord is estimated by the larger angle to its neighbours, and twice
/// the bow is allowed (the adaptive steps of [`crate::continuation`] make
/// chords long where the branch is straight, not where it bends).
pub(super) fn lies_on(orbit: &OrbitVector, curve: &[OrbitVector]) -> bool {
    let o = &orbit.0;
    let chords: Vec<_> = curve.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let angle = |i: usize, j: usize| -> f64 {
        let (u, v) = (&chords[i], &chords[j]);
        let cos = u.dot(v) / (u.norm() * v.norm()).max(1e-300);
        cos.clamp(-1.0, 1.0).acos()
    };
    (0..chords.len()).any(|k| {
        let a = &curve[k].0;
        let ab = &chords[k];
        let t = ((o - a).dot(ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
        let turn = match (k.checked_sub(1), (k + 1 < chords.len()).then_some(k + 1)) {
            (Some(p), Some(n)) => angle(p, k).max(angle(k, n)),
            (Some(p), None) => angle(p, k),
            (None, Some(n)) => angle(k, n),
            (None, None) => 0.0,
        };
        (o - a - ab * t).norm() < 1e-2 + ab.norm() * turn / 4.0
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
                // The two walks of one homotopy sample are the two halves
                // of its branch, unless the first closed the loop.
                && (task.group == 0 || c.group != task.group || c.closed)
                && starts.iter().any(|s| lies_on(s, &c.orbits))
        })
        .map(|c| c.branch)
}

/// The closed branch already found that a root `task`'s walk, itself a
/// closed loop, went round again, if any: one in the same subspace, also
/// closed, on which most of the walk's orbits lie. A loop is found from
/// each homotopy sample that lands on it, and a sample's start can lie
/// off the sampled curve of the loop found first by more than
/// [`lies_on`] allows where the loop turns sharply (lb = 0.47: a bounding
/// loop from two samples, its start 1.25e-2 from the other walk's nearest
/// orbit), so the two walks are compared whole.
pub(super) fn loop_walked_before(curves: &[Curve], task: &Task, trace: &Trace) -> Option<usize> {
    if task.group == 0 || trace.stop != StopReason::FoldBackToStart {
        return None;
    }
    let swaps = task.subspace.distinct_images();
    curves
        .iter()
        .find(|c| {
            c.subspace == task.subspace
                && c.closed
                && std::iter::once(None).chain(swaps.iter().map(Some)).any(|swap| {
                    let on = trace
                        .points
                        .iter()
                        .filter(|p| {
                            let o = swap.map_or(p.orbit, |s| s.apply(&p.orbit));
                            lies_on(&o, &c.orbits)
                        })
                        .count();
                    2 * on > trace.points.len()
                })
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
