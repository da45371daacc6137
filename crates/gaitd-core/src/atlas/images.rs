//! The symmetry images of branches: each branch mapped by every left/right
//! leg swap that is an exact symmetry of the model and gives a new branch.

use super::build::*;
use super::dedup::*;
use super::*;

/// The largest |residual| of `orbit` if it is periodic (to 1e-9) and
/// admissible, `None` otherwise: the check on an orbit the atlas adds
/// without correcting it (an image, a bifurcation point as a branch's end).
pub(super) fn periodic_and_admissible(model: &Model, orbit: &OrbitVector) -> Option<f64> {
    let (record, admissibility) = crate::orbit::admissible::evaluate(model, orbit.as_array()).ok()?;
    let max = crate::orbit::stride::max_abs(&record.residual);
    (max <= 1e-9 && admissibility.is_admissible()).then_some(max)
}

/// The image of a branch under a leg swap: every orbit permuted and kept
/// only if it is periodic (1e-9) and admissible. A leg permutation keeps
/// the gait label (which pairs are synchronised, the sign of dphi). The
/// orbits are checked on `threads` workers.
pub(super) fn mirror_branch(
    model: &Model,
    id: usize,
    of: &Branch,
    swap: Permutation,
    parent: Option<usize>,
    from_bifurcation: Option<usize>,
    threads: usize,
) -> Branch {
    let orbits = mirror_orbits(model, &of.orbits, swap, threads);
    mirror_branch_with(id, of, swap, parent, from_bifurcation, orbits)
}

/// The images under `swap` of `orbits` that are periodic (1e-9) and
/// admissible, checked on `threads` workers.
pub(super) fn mirror_orbits(
    model: &Model,
    orbits: &[BranchOrbit],
    swap: Permutation,
    threads: usize,
) -> Vec<BranchOrbit> {
    parallel_map(orbits, threads, |o| {
        let image = swap.apply(&o.orbit);
        let max = periodic_and_admissible(model, &image)?;
        Some(BranchOrbit::new(
            image,
            o.mean_speed,
            o.multipliers.clone(),
            o.stable,
            max,
        ))
    })
    .into_iter()
    .flatten()
    .collect()
}

/// [`mirror_branch`] with the image's orbits computed already
/// ([`mirror_orbits`] of `of`'s).
pub(super) fn mirror_branch_with(
    id: usize,
    of: &Branch,
    swap: Permutation,
    parent: Option<usize>,
    from_bifurcation: Option<usize>,
    orbits: Vec<BranchOrbit>,
) -> Branch {
    Branch {
        id,
        gait: of.gait,
        gaits: of.gaits.clone(),
        subspace: of.subspace,
        parent,
        from_bifurcation,
        mirror_of: Some(of.id),
        permutation: Some(swap),
        speed_min: orbits.iter().map(|o| o.speed).fold(f64::INFINITY, f64::min),
        speed_max: orbits.iter().map(|o| o.speed).fold(f64::NEG_INFINITY, f64::max),
        stop_reason: match &of.stop_reason {
            // The condition fails on the image of the leg.
            StopReason::Inadmissible(check) => StopReason::Inadmissible(crate::orbit::Check {
                leg: check.leg.map(|leg| Leg::ALL[swap.map(leg.index())]),
                ..*check
            }),
            other => other.clone(),
        },
        orbits,
    }
}

/// Adds every image of every branch under the leg swaps that give a
/// distinct gait of the same model ([`Subspace::distinct_images`]) that
/// the tree has not found itself: the second hind-leg lead of a
/// half-bound seeded by homotopy, the other footfall orders of a gallop.
/// An image whose curve is already a branch is not added again.
pub(super) fn add_images(model: &Model, branches: &mut Vec<Branch>, threads: usize) {
    let originals: Vec<(usize, Permutation)> = branches
        .iter()
        .filter(|b| b.mirror_of.is_none())
        .flat_map(|b| b.subspace.distinct_images().iter().map(move |&p| (b.id, p)))
        .filter(|&(id, p)| {
            // Already present: recorded as this branch's image, or the
            // curve of another branch passes through the image's middle.
            let recorded = branches
                .iter()
                .any(|c| c.mirror_of == Some(id) && c.permutation == Some(p));
            let b = &branches[id];
            let probe = b.orbits.get(b.orbits.len() / 2).map(|o| p.apply(&o.orbit));
            let walked = probe.is_some_and(|probe| {
                // (On the branch itself: the swap maps it to itself, as on a
                // stub that runs next to a more symmetric subspace.)
                branches.iter().any(|c| {
                    c.subspace == b.subspace && {
                        let curve: Vec<OrbitVector> = c.orbits.iter().map(|o| o.orbit).collect();
                        lies_on(&probe, &curve)
                    }
                })
            });
            !recorded && !walked
        })
        .collect();
    let images = parallel_map(&originals, threads, |&(id, p)| {
        let of = &branches[id];
        // One thread an image: the images already run in parallel.
        mirror_branch(model, 0, of, p, of.parent, None, 1)
    });
    for mut image in images {
        if image.orbits.is_empty() || branches.len() >= MAX_BRANCHES + MAX_IMAGES {
            continue;
        }
        image.id = branches.len();
        branches.push(image);
    }
}
