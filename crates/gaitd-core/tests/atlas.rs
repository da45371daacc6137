//! The gait atlas of the reference model: branches of all nine gaits from
//! one in-place hop, the bifurcation points of MODEL.md §4, agreement with
//! the published branches, and `solve`.

mod common;

use std::sync::OnceLock;

use gaitd_core::atlas::{compute, Atlas, AtlasOptions, SolveError};
use gaitd_core::gait::{symmetries, Gait};
use gaitd_core::model::Model;
use gaitd_core::observe::Silent;
use gaitd_core::orbit::admissible::evaluate;
use gaitd_core::orbit::layout::{OrbitVector, PERIODIC_DIM};
use gaitd_core::orbit::stride::{max_abs, residual};
use gaitd_core::orbit::{Constraint, Corrector};

fn atlas() -> &'static Atlas {
    static ATLAS: OnceLock<Atlas> = OnceLock::new();
    ATLAS.get_or_init(|| compute(&Model::default(), &AtlasOptions::default(), &Silent).expect("atlas"))
}

#[test]
fn atlas_has_branches_of_all_nine_gaits() {
    let atlas = atlas();
    for gait in Gait::ALL {
        // A branch can change gait (dphi at the apex changes sign), and a
        // branch walked from two bifurcation points is kept once: the
        // galloping branch from F carries GG and, towards G, GE.
        assert!(
            atlas.branches.iter().any(|b| b.gaits.contains(&gait)),
            "no branch of gait {gait}"
        );
    }
    for b in &atlas.branches {
        assert!(
            b.speed_max <= 10.0 + 0.5 && b.speed_min >= -0.05,
            "branch {} out of window",
            b.id
        );
        assert!(!b.orbits.is_empty());
    }
}

#[test]
fn bifurcation_points_match_the_paper() {
    let atlas = atlas();
    // MODEL.md §4: point, branch it lies on, branch it spawns, speed.
    let table = [
        ("A", Gait::PF, &[Gait::BG, Gait::BE][..], 4.4),
        ("B", Gait::BG, &[Gait::HG][..], 4.6),
        ("C", Gait::BE, &[Gait::HE][..], 6.1),
        ("D", Gait::BG, &[Gait::FG][..], 5.7),
        ("E", Gait::BE, &[Gait::FE][..], 4.8),
        ("F", Gait::FG, &[Gait::GG][..], 6.0),
        ("G", Gait::HE, &[Gait::GE][..], 6.2),
    ];
    for (label, on, spawns, speed) in table {
        let point = atlas
            .bifurcations
            .iter()
            .find(|b| b.label == label)
            .unwrap_or_else(|| panic!("no bifurcation {label}"));
        assert_eq!(
            atlas.branches[point.on_branch].gait, on,
            "{label} lies on the wrong branch"
        );
        for gait in spawns {
            assert!(
                point.daughters.iter().any(|&d| atlas.branches[d].gaits.contains(gait)),
                "{label} does not spawn {gait}"
            );
        }
        assert!(
            (point.speed - speed).abs() <= 0.15,
            "{label} at {} (paper {speed})",
            point.speed
        );
    }
    let a = atlas.bifurcations.iter().find(|b| b.label == "A").unwrap();
    assert!((a.speed - 4.434).abs() <= 1e-3, "A at {}", a.speed);
}

#[test]
fn every_atlas_orbit_is_periodic() {
    let model = Model::default();
    let mut count = 0;
    for b in &atlas().branches {
        for o in &b.orbits {
            let r = max_abs(&residual(&model, o.orbit.as_array()).unwrap());
            assert!(r <= 1e-9, "branch {} orbit at speed {}: residual {r:e}", b.id, o.speed);
            assert!(o.max_abs_residual <= 1e-9);
            assert_eq!(o.multipliers.len(), 12);
            count += 1;
        }
    }
    assert!(count > 300);
}

#[test]
fn published_branches_are_orbits_of_the_computed_ones() {
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let atlas = atlas();
    for name in common::BRANCHES {
        let gait: Gait = name.parse().unwrap();
        let reference = common::load(&dir, name);
        // The computed branches of that gait (a pitchfork's daughter and
        // its mirror image both count: the published HG may lead with
        // either hind leg).
        let branches: Vec<_> = atlas.branches.iter().filter(|b| b.gait == gait).collect();
        assert!(!branches.is_empty(), "no computed {name} branch");
        let mut worst = 0.0_f64;
        for (i, published) in reference.orbits.iter().enumerate() {
            let speed = published.speed();
            let mut best = f64::INFINITY;
            'search: for branch in &branches {
                let corrector = Corrector::default().with_basis(Some(branch.subspace.basis()));
                // Guesses: interpolation on every bracketing segment, and
                // near a fold tip (between two computed points of the same
                // side) the computed orbits close in speed.
                let mut guesses = Vec::new();
                for pair in branch.orbits.windows(2) {
                    let (a, b) = (&pair[0], &pair[1]);
                    if speed < a.speed.min(b.speed) - 1e-9 || speed > a.speed.max(b.speed) + 1e-9 {
                        continue;
                    }
                    let w = if (b.speed - a.speed).abs() > 0.0 {
                        (speed - a.speed) / (b.speed - a.speed)
                    } else {
                        0.0
                    };
                    let mut guess = a.orbit;
                    for k in 0..22 {
                        guess.0[k] += w * (b.orbit.0[k] - a.orbit.0[k]);
                    }
                    guesses.push(guess);
                }
                guesses.extend(
                    branch
                        .orbits
                        .iter()
                        .filter(|o| (o.speed - speed).abs() < 0.02)
                        .map(|o| o.orbit),
                );
                // At a fold in speed the speed constraint is singular, and
                // long chords around it interpolate badly: there, the point
                // of each chord nearest the published orbit, corrected in
                // the hyperplane through the published orbit normal to the
                // chord (it lands on the published orbit if and only if the
                // computed branch passes through it).
                let mut constrained: Vec<_> = guesses.into_iter().map(|g| (g, Constraint::Speed(speed))).collect();
                for pair in branch.orbits.windows(2) {
                    let (a, b) = (&pair[0].orbit.0, &pair[1].orbit.0);
                    let chord = b - a;
                    let length = chord.norm();
                    if !(length > 0.0) {
                        continue;
                    }
                    let t = (published.0 - a).dot(&chord) / (length * length);
                    let foot = a + chord * t.clamp(0.0, 1.0);
                    if !(0.0..=1.0).contains(&t) || (published.0 - foot).norm() > 0.02 {
                        continue;
                    }
                    let tangent = nalgebra::DVector::from_iterator(22, chord.iter().map(|c| c / length));
                    constrained.push((
                        OrbitVector(foot),
                        Constraint::Arclength {
                            tangent,
                            origin: *published.as_array(),
                            step: 0.0,
                        },
                    ));
                }
                for (guess, constraint) in constrained {
                    let Ok(out) = corrector.correct(&model, &guess, &constraint) else {
                        continue;
                    };
                    let dist = (0..PERIODIC_DIM)
                        .map(|k| (out.orbit.0[k] - published.0[k]).abs())
                        .fold(0.0, f64::max);
                    best = best.min(dist);
                    if best <= 1e-6 {
                        break 'search;
                    }
                }
            }
            assert!(
                best <= 1e-6,
                "{name}[{i}] at speed {speed}: nearest computed orbit differs by {best:e}"
            );
            worst = worst.max(best);
        }
        eprintln!(
            "{name}: {} published orbits matched, worst state difference {worst:e}",
            reference.orbits.len()
        );
    }
}

#[test]
fn time_reversal_gives_an_orbit_for_bounding_not_for_half_bounding() {
    let model = Model::default();
    let atlas = atlas();
    let pick = |gait: Gait| {
        let b = atlas.branches.iter().find(|b| b.gait == gait).unwrap();
        b.orbits[b.orbits.len() / 2].orbit
    };
    let bg = symmetries(&model, &pick(Gait::BG));
    assert!(bg.time_reversible, "psi(BG) residual {:e}", bg.time_reversal_residual);
    assert!(bg.permutations.contains(&"(BL,BR)(FL,FR)"));
    let hg = symmetries(&model, &pick(Gait::HG));
    assert!(!hg.time_reversible, "psi(HG) residual {:e}", hg.time_reversal_residual);
    assert!(hg.permutations.contains(&"(FL,FR)") && !hg.permutations.contains(&"(BL,BR)"));
}

#[test]
fn solve_lands_on_the_exact_speed_or_names_the_intervals() {
    let model = Model::default();
    let atlas = atlas();
    let be = atlas.solve(Gait::BE, 7.0).unwrap();
    assert_eq!(be.orbit.gait, Gait::BE);
    assert!((be.orbit.speed - 7.0).abs() <= 1e-9);
    assert!(max_abs(&residual(&model, be.orbit.orbit.as_array()).unwrap()) <= 1e-9);
    match atlas.solve(Gait::HG, 8.0) {
        Err(SolveError::GaitAbsent { intervals, .. }) => {
            assert!(!intervals.is_empty());
            assert!(intervals.iter().all(|&(a, b)| b < 8.0 && a <= b));
        }
        other => panic!("HG at speed 8 should be absent, got {other:?}"),
    }
}

#[test]
fn floquet_multipliers_include_the_trivial_one() {
    for b in &atlas().branches {
        for o in b.orbits.iter().step_by(7) {
            let nearest = o
                .multipliers
                .iter()
                .map(|m| ((m[0] - 1.0).powi(2) + m[1].powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest < 1e-6,
                "branch {} speed {}: no multiplier at 1 ({nearest:e})",
                b.id,
                o.speed
            );
        }
    }
}

#[test]
fn atlas_does_not_depend_on_thread_count() {
    let model = Model::default();
    let one = compute(
        &model,
        &AtlasOptions {
            threads: 1,
            ..AtlasOptions::default()
        },
        &Silent,
    )
    .unwrap();
    let a = serde_json::to_string(&one).unwrap();
    let b = serde_json::to_string(atlas()).unwrap();
    assert_eq!(a, b);
}

/// Regression: nalgebra's unbounded Schur iteration spun forever on the
/// return map of a bifurcation point of this model (a 1-ulp change of the
/// swing stiffness); the multipliers now come from a bounded iteration.
#[test]
fn regression_schur_hang_on_a_one_ulp_perturbed_model() {
    let params = gaitd_core::model::ModelParams {
        swing_stiffness: 20.000000000000004,
        ..Default::default()
    };
    let model = params.build().unwrap();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    assert!(atlas.bifurcations.iter().any(|b| b.label == "A"));
    let described = atlas
        .branches
        .iter()
        .flat_map(|b| b.orbits.iter())
        .filter(|o| o.multipliers.len() == 12)
        .count();
    assert!(described > 300);
}

/// Where a branch changes gait (the apex pitch rate changes sign), the
/// orbit of the switch is on it: no two consecutive orbits have pitch rates
/// of opposite signs without a located switch (|dphi| <= 1e-10) between, so
/// the gait intervals end at the switch whatever the step.
#[test]
fn every_gait_switch_on_a_branch_is_located() {
    use gaitd_core::continuation::GAIT_SWITCH_PITCH_RATE;
    let atlas = atlas();
    let mut switches = 0;
    for b in &atlas.branches {
        let own = usize::from(b.from_bifurcation.is_some());
        let orbits = &b.orbits[own.min(b.orbits.len())..];
        for w in orbits.windows(2) {
            let (p, q) = (w[0].orbit.pitch_rate(), w[1].orbit.pitch_rate());
            if b.subspace == gaitd_core::gait::Subspace::Pronking {
                continue;
            }
            assert!(
                (p >= 0.0) == (q >= 0.0) || p.abs() <= GAIT_SWITCH_PITCH_RATE || q.abs() <= GAIT_SWITCH_PITCH_RATE,
                "branch {}: pitch rate {p:e} then {q:e} at speeds {} and {} with no switch between",
                b.id,
                w[0].speed,
                w[1].speed
            );
        }
        switches += orbits
            .iter()
            .filter(|o| o.orbit.pitch_rate().abs() <= GAIT_SWITCH_PITCH_RATE)
            .count();
    }
    // The gallop from F carries GG and, towards G, GE.
    assert!(switches >= 1, "no gait switch located");
    // Between a switch and the next orbit the gait of that orbit is
    // solved for on that branch (the switch counts for both gaits).
    let mut solved = 0;
    for b in &atlas.branches {
        for w in b.orbits.windows(2) {
            let (switch, next) = if w[0].orbit.pitch_rate().abs() <= GAIT_SWITCH_PITCH_RATE {
                (&w[0], &w[1])
            } else if w[1].orbit.pitch_rate().abs() <= GAIT_SWITCH_PITCH_RATE {
                (&w[1], &w[0])
            } else {
                continue;
            };
            if next.orbit.pitch_rate().abs() <= GAIT_SWITCH_PITCH_RATE || (next.speed - switch.speed).abs() < 1e-6 {
                continue;
            }
            let speed = 0.5 * (switch.speed + next.speed);
            let all = atlas.solve_all(next.gait, speed).expect("solved next to a switch");
            assert!(
                all.iter().any(|s| s.branch == b.id && s.orbit.gait == next.gait),
                "{} at {speed} not found on branch {} next to its switch",
                next.gait,
                b.id
            );
            solved += 1;
        }
    }
    assert!(solved >= 1);
    let gg = atlas.intervals(Gait::GG);
    let ge = atlas.intervals(Gait::GE);
    // GE starts at the loop's switch, which GG reaches (GG goes on a
    // little below it, to the loop's fold at 4.93934, just before the
    // switch at 4.93974).
    let ends = |i: &[(f64, f64)]| i.iter().flat_map(|&(a, b)| [a, b]).collect::<Vec<_>>();
    let switch_speeds: Vec<f64> = atlas
        .branches
        .iter()
        .flat_map(|b| b.orbits.iter())
        .filter(|o| o.speed > 1e-9 && o.orbit.pitch_rate().abs() <= GAIT_SWITCH_PITCH_RATE)
        .map(|o| o.speed)
        .collect();
    assert!(
        switch_speeds
            .iter()
            .any(|v| ends(&ge).contains(v) && gg.iter().any(|&(lo, hi)| lo <= *v && *v <= hi)),
        "GG {gg:?} and GE {ge:?} do not meet at a switch ({switch_speeds:?})"
    );
}

/// Every turn of a branch in speed is a located orbit (the walk along the
/// branch turns there, to 1e-7: [`common::folds`]), so a gait's interval
/// ends at the fold; and between a fold and the sample beside it the
/// gait is solved for (before folds were located, BG at 4.195 was
/// "absent": the reference bounding branch's fold was the sample at
/// 4.19847, where it turns at 4.19180).
#[test]
fn each_speed_fold_is_located_and_solved_beside() {
    let atlas = atlas();
    let checked = common::folds::assert_located(&Model::default(), atlas);
    assert!(checked >= 5, "{checked} folds checked");
    let mut solved = 0;
    for b in atlas.branches.iter().filter(|b| b.mirror_of.is_none()) {
        for fold in b.speed_folds() {
            let (before, at) = (&b.orbits[fold.index - 1], &b.orbits[fold.index]);
            if before.gait != at.gait || (before.speed - at.speed).abs() < 1e-6 {
                continue;
            }
            let speed = 0.5 * (before.speed + at.speed);
            let all = atlas.solve_all(at.gait, speed).expect("solved beside a fold");
            assert!(all.iter().all(|s| s.orbit.gait == at.gait));
            assert!(
                atlas
                    .intervals(at.gait)
                    .iter()
                    .any(|&(lo, hi)| lo <= at.speed && at.speed <= hi),
                "{} intervals do not reach the fold at {}",
                at.gait,
                at.speed
            );
            solved += 1;
        }
    }
    assert!(solved >= 3, "{solved} solved beside a fold");
}

/// The reference gallop loop changes gait (GG to GE) where it crosses a
/// family of orbits with dphi = 0 throughout (a second null direction of
/// the Jacobian inside the full space), the corner where a switch was once
/// located off the loop ([`common::switches`]); every switch of the atlas
/// is where a walk along its branch crosses dphi = 0.
#[test]
fn each_gait_switch_lies_on_its_branch() {
    let seen = common::switches::assert_on_their_branches(&Model::default(), atlas());
    assert!(seen.checked >= 1, "no gait switch checked");
    assert!(
        seen.crossings >= 1,
        "no gait switch at a crossing with a dphi = 0 family"
    );
}

/// Off centre the first generation is many homotopy samples in several
/// subspaces, which run ahead of their turn on spare workers (the
/// samples of one subspace held back while an earlier one walks): the
/// atlas is still the one that settling every task in order gives, bit
/// for bit, on one worker or three.
#[test]
fn an_off_centre_atlas_does_not_depend_on_thread_count() {
    let model = gaitd_core::model::ModelParams {
        com_from_hind_hip: 0.46,
        ..Default::default()
    }
    .build()
    .unwrap();
    let with = |threads: usize| {
        let options = AtlasOptions {
            threads,
            scope: Some(gaitd_core::gait::Subspace::HindSync),
            ..AtlasOptions::default()
        };
        serde_json::to_string(&compute(&model, &options, &Silent).unwrap()).unwrap()
    };
    let one = with(1);
    assert!(
        one.contains("hind_sync"),
        "no hind-sync branch to run beside the bounding ones"
    );
    assert_eq!(one, with(2));
    assert_eq!(one, with(3));
}

/// The half-bounding branches join PF at A (MODEL.md §4): each of the
/// four from B, C, D and E ends on A itself, which a walk along the
/// branch in short steps from its last sample reaches (to a step); and
/// HE and FG, whose branches rise to A, exist down to A's speed. Those
/// branches used to end at their last sample within 0.02 of the bounding
/// subspace (4.44146 and 4.44169), and HE at 4.437 was answered "absent";
/// their stop reason named only the last sample's speed.
#[test]
fn the_half_bounding_branches_end_at_a() {
    let (model, atlas) = (Model::default(), atlas());
    let a = atlas.bifurcations.iter().find(|p| p.label == "A").expect("A");
    for gait in [Gait::HG, Gait::HE, Gait::FG, Gait::FE] {
        let b = atlas
            .branches
            .iter()
            .find(|b| b.mirror_of.is_none() && b.gait == gait && b.from_bifurcation.is_some())
            .unwrap_or_else(|| panic!("no {gait} branch"));
        let end = b.orbits.last().expect("orbits");
        assert!(
            (end.orbit.0 - a.orbit.0).norm() <= 1e-12,
            "the {gait} branch ends at {} ({}), not at A",
            end.speed,
            end.gait
        );
        // Its stop says so, with A's speed (the walk's names its last
        // sample's).
        let stop = format!("{:?}", b.stop_reason);
        assert!(stop.contains("ends on A at speed 4.4341"), "{gait}: {stop}");
        let before = &b.orbits[b.orbits.len() - 2];
        let mut nearest = f64::INFINITY;
        let reached = common::walk::walk_until(&model, b.subspace, &before.orbit, &a.orbit, |nodes| {
            let d = (nodes[2].0 - a.orbit.0).norm();
            if d > nearest {
                return Some(nearest);
            }
            nearest = d;
            None
        })
        .expect("the walk turns away");
        assert!(
            reached <= common::walk::STEP,
            "the walk along the {gait} branch from {} passes A at {reached:e}",
            before.speed
        );
    }
    for gait in [Gait::HE, Gait::FG] {
        let lowest = atlas.intervals(gait)[0].0;
        assert!(
            (lowest - a.speed).abs() <= 1e-12,
            "{gait} from {lowest}, A at {}",
            a.speed
        );
        let speed = a.speed + 4e-3;
        let solved = atlas
            .solve(gait, speed)
            .unwrap_or_else(|e| panic!("{gait} at {speed}: {e}"));
        assert_eq!(solved.orbit.gait, gait);
        assert!(solved.orbit.max_abs_residual <= 1e-9);
        let (_, admissibility) = evaluate(&model, solved.orbit.orbit.as_array()).expect("simulated");
        assert!(admissibility.is_admissible(), "{gait} at {speed}: {admissibility:?}");
    }
}
