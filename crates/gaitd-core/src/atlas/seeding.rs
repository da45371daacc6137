//! Where an atlas starts: the in-place hop's pronking branches, or the
//! centred model's branches carried to this model by homotopy.

use super::build::*;
use super::*;

/// The root task of a model with an in-place vertical hop: the pronking
/// branch where it leaves the hop family.
pub(super) fn vertical_hop_tasks(
    model: &Model,
    settings: &Settings,
    observer: &dyn Observer,
) -> Result<Vec<Task>, AtlasError> {
    observer.progress(&Progress {
        fraction: 0.0,
        current: "seed: vertical hop family".into(),
        orbits: 0,
    });
    // The root: the first branch point of the vertical hops whose pronking
    // daughter is time-reversal symmetric (the paper's PF, legs vertical
    // at the apex). Other pronking families (legs swung at the apex) also
    // branch off the hops; they are not followed.
    let vertical = Breaking {
        from: Subspace::Vertical,
        into: Subspace::Pronking,
    };
    let time_reversible = |seed: &crate::seed::Seed| {
        bifurcation::first_daughter_orbit(
            model,
            vertical,
            &seed.hop,
            &seed.direction,
            &bifurcation::DAUGHTER_STEPS,
        )
        .is_some_and(|first| crate::gait::symmetries(model, &first).time_reversible)
    };
    let root = crate::seed::find_seed_where(model, observer, time_reversible)
        .map_err(|e| match e {
            crate::seed::SeedError::Cancelled => AtlasError::Cancelled,
            other => AtlasError::NoSeed(other.to_string()),
        })?
        .ok_or_else(|| AtlasError::NoSeed("no time-reversible pronking branch leaves the vertical hops".into()))?;
    // Start just on the backward side of the hop and continue forward
    // through it, so that the branch covers speed 0 (its backward half
    // is the mirror image of the forward one).
    let backward = -&root.direction;
    let start = bifurcation::first_daughter_orbit(model, vertical, &root.hop, &backward, &[0.05, 0.02])
        .filter(|o| o.speed() < 0.0 && o.speed() > settings.min_speed - 0.05)
        .or_else(|| {
            bifurcation::first_daughter_orbit(
                model,
                vertical,
                &root.hop,
                &root.direction,
                &bifurcation::DAUGHTER_STEPS,
            )
        })
        .ok_or_else(|| AtlasError::NoSeed("could not step onto the pronking branch".into()))?;
    let tasks = vec![Task {
        subspace: Subspace::Pronking,
        start,
        direction: root.direction.clone(),
        parent_subspace: None,
        parent_branch: None,
        from_bifurcation: None,
        origin: None,
        group: 0,
    }];
    Ok(tasks)
}

/// The root tasks of a model without a vertical hop (COM off centre, or
/// hind and front legs differing so that a vertical stance pitches): every
/// branch of the nearest fore-aft symmetric model (same parameters with
/// `lb = 0.5`, `kr = 1`; its atlas `anchor_atlas`, computed by the
/// caller) is sampled at several speeds and each sample is
/// carried to this model by parameter homotopy at fixed speed; each orbit
/// that arrives starts two branches (both directions in speed). Pronking
/// samples continue in the bounding subspace: hind = front is not
/// invariant here.
pub(super) fn homotopy_tasks(
    model: &Model,
    anchor_atlas: &Atlas,
    options: &AtlasOptions,
    settings: &Settings,
    observer: &dyn Observer,
) -> Result<(Vec<Task>, Seeding), AtlasError> {
    let anchor_params = anchor_atlas.model.params;
    observer.progress(&Progress {
        fraction: 0.4,
        current: "parameter homotopy from the symmetric model".into(),
        orbits: 0,
    });
    let mut samples: Vec<(Gait, Subspace, OrbitVector)> = Vec::new();
    for branch in anchor_atlas
        .branches
        .iter()
        .filter(|b| b.mirror_of.is_none() && b.orbits.len() > 2)
    {
        let subspace = if branch.subspace == Subspace::Pronking {
            Subspace::Bounding
        } else {
            branch.subspace
        };
        if !options.follows(subspace) {
            continue;
        }
        let n = branch.orbits.len();
        let picks = if branch.gait == Gait::PF { 8 } else { 3 };
        for k in 0..picks {
            let orbit = &branch.orbits[(2 * k + 1) * (n - 1) / (2 * picks)];
            if orbit.speed < settings.min_speed || orbit.speed > settings.max_speed {
                continue;
            }
            samples.push((orbit.gait, subspace, orbit.orbit));
        }
    }
    // At fixed speed first; where the orbit of that speed folds away, let
    // it drift along its family instead (any orbit of the family seeds it).
    let carried = parallel_map(&samples, options.threads, |(_, subspace, orbit)| {
        use crate::homotopy::{carry_holding, Hold};
        carry_holding(&anchor_params, &model.params, orbit, *subspace, Hold::Speed, observer).or_else(|e| match e {
            crate::homotopy::HomotopyError::Cancelled => Err(e),
            _ => carry_holding(&anchor_params, &model.params, orbit, *subspace, Hold::Nothing, observer),
        })
    });
    if observer.cancelled() {
        return Err(AtlasError::Cancelled);
    }
    let mut tasks = Vec::new();
    let mut report = Vec::new();
    for (index, ((gait, subspace, orbit), result)) in samples.iter().zip(carried).enumerate() {
        let outcome = match result {
            Err(crate::homotopy::HomotopyError::Vanished { reached, reason }) => {
                CarryOutcome::Vanished { reached, reason }
            }
            Err(other) => CarryOutcome::Vanished {
                reached: 0.0,
                reason: other.to_string(),
            },
            Ok(start) => {
                match crate::continuation::point(model, *subspace, start, &DVector::from_element(ORBIT_DIM, 0.0)) {
                    Err(e) => CarryOutcome::Vanished {
                        reached: 1.0,
                        reason: e.to_string(),
                    },
                    Ok(p) => {
                        for sign in [1.0, -1.0] {
                            tasks.push(Task {
                                subspace: *subspace,
                                start,
                                direction: &p.tangent * sign,
                                parent_subspace: None,
                                parent_branch: None,
                                from_bifurcation: None,
                                origin: None,
                                group: index + 1,
                            });
                        }
                        CarryOutcome::Arrived {
                            arrival_speed: start.speed(),
                            branches: Vec::new(),
                        }
                    }
                }
            }
        };
        report.push(CarriedSample {
            gait: *gait,
            speed: orbit.speed(),
            subspace: *subspace,
            outcome,
        });
    }
    if tasks.is_empty() {
        return Err(AtlasError::NoSeed(
            "no branch of the symmetric model could be carried to this model".into(),
        ));
    }
    Ok((
        tasks,
        Seeding {
            homotopy_from: Some(anchor_params),
            samples: report,
        },
    ))
}
