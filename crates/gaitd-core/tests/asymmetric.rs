//! Models without an in-place vertical hop (COM off centre): the atlas is
//! seeded by parameter homotopy from the fore-aft symmetric model, and its
//! bounding gaits match the paper's Fig. 4 (MODEL.md §4).

use gaitd_core::atlas::{compute, Atlas, AtlasOptions, Branch, BranchOrbit, CarryOutcome};
use gaitd_core::bifurcation::{first_daughter_orbit, Breaking, DAUGHTER_STEPS};
use gaitd_core::continuation::StopReason;
use gaitd_core::gait::{counts_as, time_reversed, Gait, Permutation, Subspace};
use gaitd_core::homotopy::carry;
use gaitd_core::model::{Leg, Model, ModelParams};
use gaitd_core::orbit::admissible::{evaluate, Condition};
use gaitd_core::orbit::layout;
use gaitd_core::orbit::stride::{max_abs, residual};
use gaitd_core::orbit::{CorrectError, Corrector, OrbitVector};

mod common;
use gaitd_core::seed::find_seeds;

fn atlas_with_com_at(lb: f64) -> (Model, Atlas) {
    let params = ModelParams {
        com_from_hind_hip: lb,
        ..ModelParams::default()
    };
    let model = params.build().unwrap();
    // The atlas is seeded by homotopy from the centred model; its progress
    // never runs backwards and ends at 1.
    let seen = Fractions::default();
    let atlas = compute(&model, &AtlasOptions::default(), &seen).unwrap();
    let seen = seen.0.into_inner().unwrap();
    assert!(
        seen.windows(2).all(|w| w[0] <= w[1]),
        "progress ran backwards: {seen:?}"
    );
    assert_eq!(seen.last(), Some(&1.0));
    (model, atlas)
}

/// Every progress fraction reported.
#[derive(Default)]
struct Fractions(std::sync::Mutex<Vec<f64>>);

impl gaitd_core::Observer for Fractions {
    fn progress(&self, progress: &gaitd_core::Progress) {
        self.0.lock().unwrap().push(progress.fraction);
    }
}

fn all_orbits(atlas: &Atlas) -> Vec<&BranchOrbit> {
    atlas.branches.iter().flat_map(|b| b.orbits.iter()).collect()
}

fn max_speed<'a>(orbits: impl IntoIterator<Item = &'a BranchOrbit>, gait: Gait) -> f64 {
    orbits
        .into_iter()
        .filter(|o| o.gait == gait)
        .map(|o| o.speed)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn check_periodic_and_no_pronking(model: &Model, atlas: &Atlas) {
    let orbits = all_orbits(atlas);
    assert!(!orbits.is_empty());
    for o in &orbits {
        assert!(max_abs(&residual(model, o.orbit.as_array()).unwrap()) <= 1e-9);
    }
    // Pronking does not exist for forward speeds (MODEL.md §4).
    assert!(!orbits.iter().any(|o| o.gait == Gait::PF && o.speed > 0.1));
    // The homotopy is reported sample by sample: where each orbit of the
    // centred model went.
    let seeding = &atlas.seeding;
    let from = seeding.homotopy_from.expect("seeded by homotopy");
    assert_eq!((from.com_from_hind_hip, from.stiffness_ratio), (0.5, 1.0));
    assert!(!seeding.samples.is_empty());
    let mut started = 0;
    for s in &seeding.samples {
        match &s.outcome {
            CarryOutcome::Arrived {
                branches,
                arrival_speed,
            } => {
                assert!(arrival_speed.is_finite());
                started += branches.len();
                for &b in branches {
                    assert!(atlas.branches[b].parent.is_none() && atlas.branches[b].subspace == s.subspace);
                }
            }
            CarryOutcome::OnBranch { branch } => assert!(*branch < atlas.branches.len()),
            CarryOutcome::Vanished { reached, reason } => assert!((0.0..=1.0).contains(reached) && !reason.is_empty()),
            CarryOutcome::NotFollowed => {}
        }
    }
    assert_eq!(
        started,
        atlas
            .branches
            .iter()
            .filter(|b| b.parent.is_none() && b.mirror_of.is_none())
            .count()
    );
    let vanished = seeding
        .samples
        .iter()
        .filter(|s| matches!(s.outcome, CarryOutcome::Vanished { .. }))
        .count();
    eprintln!(
        "{} samples carried, {vanished} vanished on the way, {started} root branches",
        seeding.samples.len()
    );
}

/// The bounding branches the homotopy started (both directions from each
/// carried orbit), each up to its first turning point in speed: what a
/// continuation in speed from the carried orbit reaches, as in the paper.
fn seed_segments(atlas: &Atlas) -> Vec<&[BranchOrbit]> {
    atlas
        .branches
        .iter()
        .filter(|b: &&Branch| b.parent.is_none() && b.subspace == Subspace::Bounding)
        .map(|b| match b.speed_folds().first() {
            Some(fold) => &b.orbits[..=fold.index],
            None => &b.orbits[..],
        })
        .collect()
}

#[test]
fn com_towards_the_hind_legs_bounds_extended_when_slow_and_gathered_when_fast() {
    let (model, atlas) = atlas_with_com_at(0.4);
    check_periodic_and_no_pronking(&model, &atlas);
    let switches = common::switches::assert_on_their_branches(&model, &atlas);
    assert!(switches.checked >= 1, "no gait switch located");
    assert!(
        common::folds::assert_located(&model, &atlas) >= 1,
        "no speed fold checked"
    );
    let orbits = all_orbits(&atlas);
    // BE at lower speeds, BG the only bounding gait above 3.2 (+- 0.2).
    let be_max = max_speed(orbits.iter().copied(), Gait::BE);
    let bg_max = max_speed(orbits.iter().copied(), Gait::BG);
    assert!(be_max > 1.0 && (be_max - 3.2).abs() <= 0.2, "BE exists up to {be_max}");
    assert!(bg_max > be_max + 1.0, "BG exists up to {bg_max}");
    // Both bounding gaits end near speed 5 (reported, loosely checked).
    assert!(bg_max < 6.0, "BG exists up to {bg_max}");
    // Past its fold near 5.2 the bounding branch comes back down as BG to
    // below 1, so BG and BE coexist between about 0.92 and 3.03, a part the
    // paper does not show. Every orbit of it is admissible (asserted over
    // the whole atlas in tests/admissible.rs); here: BG at speed 2 has an
    // admissible orbit past the fold, and no BG orbit lies below 0.9 (the
    // BG from 0.64 of the code before admissibility checks had no flight
    // apex).
    let bg: Vec<(f64, f64)> = atlas
        .intervals(Gait::BG)
        .into_iter()
        .filter(|(a, b)| b - a > 1e-6)
        .collect();
    assert!(bg.iter().all(|&(a, _)| a > 0.9), "BG intervals {bg:?}");
    assert!(bg.iter().any(|&(a, b)| a < 1.0 && b > 5.0), "BG intervals {bg:?}");
    let at_2 = atlas.solve_all(Gait::BG, 2.0).expect("BG at speed 2");
    for s in &at_2 {
        let (_, admissibility) = evaluate(&model, s.orbit.orbit.as_array()).unwrap();
        assert!(admissibility.is_admissible());
        common::referee::referee(&model, &s.orbit.orbit).unwrap();
        let branch = &atlas.branches[s.branch];
        let fold = branch.speed_folds().first().copied().expect("a fold in speed");
        assert!(fold.maximum && (5.0..5.5).contains(&fold.speed), "{fold:?}");
    }
    let be_at_2 = atlas.solve_all(Gait::BE, 2.0).expect("BE at speed 2");
    assert!(!be_at_2.is_empty());
    eprintln!(
        "lb = 0.4: BE up to {be_max:.3}, BG up to {bg_max:.3}, BG intervals {bg:?}; at speed 2 {} BG and {} BE orbits",
        at_2.len(),
        be_at_2.len()
    );
}

#[test]
fn com_towards_the_front_legs_bounds_extended_above_2_5() {
    let (model, atlas) = atlas_with_com_at(0.6);
    check_periodic_and_no_pronking(&model, &atlas);
    let switches = common::switches::assert_on_their_branches(&model, &atlas);
    assert!(switches.checked >= 1, "no gait switch located");
    assert!(
        common::folds::assert_located(&model, &atlas) >= 1,
        "no speed fold checked"
    );
    let segments = seed_segments(&atlas);
    assert!(!segments.is_empty(), "no bounding branch was carried to lb = 0.6");
    let near: Vec<&BranchOrbit> = segments.iter().flat_map(|s| s.iter()).collect();
    // BE is the only bounding gait above 2.5 (+- 0.2) ...
    let bg_max = max_speed(near.iter().copied(), Gait::BG);
    let be_max = max_speed(near.iter().copied(), Gait::BE);
    assert!(
        bg_max <= 2.5 + 0.2,
        "BG exists up to {bg_max} next to the carried orbits"
    );
    // ... and covers every speed from there to 5: the speeds between two
    // consecutive orbits of a segment that are both BE (or the located
    // switch into BE, pitch rate zero) are BE, and they cover [2.7, 5].
    let is_be = |o: &BranchOrbit| counts_as(o.gait, o.orbit.pitch_rate(), Gait::BE);
    let mut covered: Vec<(f64, f64)> = segments
        .iter()
        .flat_map(|s| s.windows(2))
        .filter(|w| is_be(&w[0]) && is_be(&w[1]))
        .map(|w| (w[0].speed.min(w[1].speed), w[0].speed.max(w[1].speed)))
        .collect();
    covered.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut reach = 2.7;
    for &(a, b) in &covered {
        if a <= reach + 1e-9 {
            reach = reach.max(b);
        }
    }
    assert!(reach >= 5.0, "BE covers {covered:?} only up to {reach} from 2.7");
    let mut be: Vec<f64> = near.iter().filter(|o| o.gait == Gait::BE).map(|o| o.speed).collect();
    be.sort_by(f64::total_cmp);
    assert!(
        be.first().is_some_and(|&v| v <= 2.7) && be_max >= 5.0,
        "BE spans {be:?}"
    );
    // Where the segments end: each turns back at a fold in speed.
    let ends: Vec<f64> = segments.iter().map(|s| s.last().unwrap().speed).collect();
    assert!(be_max < 6.5, "BE exists up to {be_max}");
    eprintln!(
        "lb = 0.6: next to the carried orbits BG up to {bg_max:.3}, BE up to {be_max:.3}; segments end at {ends:.3?}"
    );
    // The whole atlas: BG only up to 2.32 (where the branch's pitch rate
    // changes sign, located; the "BG at 4.41-6.16" of the
    // code before admissibility checks was BE recorded from inside the hind
    // stance); BE up to a fold at 6.2, not the paper's "about 5": the
    // orbit at the fold is admissible and refereed independently.
    let orbits = all_orbits(&atlas);
    let bg_all = max_speed(orbits.iter().copied(), Gait::BG);
    assert!(bg_all < 2.33, "BG exists up to {bg_all}");
    let top = orbits
        .iter()
        .filter(|o| o.gait == Gait::BE)
        .max_by(|a, b| a.speed.total_cmp(&b.speed))
        .unwrap();
    assert!((6.1..6.3).contains(&top.speed), "BE exists up to {}", top.speed);
    let (_, admissibility) = evaluate(&model, top.orbit.as_array()).unwrap();
    assert!(admissibility.is_admissible());
    common::referee::referee(&model, &top.orbit).unwrap();
    let fold_branch = atlas
        .branches
        .iter()
        .find(|b| b.orbits.iter().any(|o| o.orbit.0 == top.orbit.0))
        .unwrap();
    assert!(fold_branch
        .speed_folds()
        .iter()
        .any(|f| f.maximum && (f.speed - top.speed).abs() < 1e-9));
    // Two BE orbits at 5.5, one on each side of that fold.
    let at = atlas.solve_all(Gait::BE, 5.5).unwrap();
    assert!(at.len() >= 2, "{} BE orbits at 5.5", at.len());
    // Past the fold the branch comes back down as BE to below 2, where a
    // hind stance reaches the apex; the other direction from the carried
    // orbit ends where a front touchdown turns upward.
    let last = fold_branch.orbits.last().unwrap();
    assert!(
        last.gait == Gait::BE && last.speed < 2.0,
        "{:?} at {}",
        last.gait,
        last.speed
    );
    assert!(
        matches!(&fold_branch.stop_reason, StopReason::Inadmissible(c)
            if c.condition == Condition::FlightApex && c.leg.is_some_and(|l| l.is_hind())),
        "{:?}",
        fold_branch.stop_reason
    );
    assert!(
        atlas.branches.iter().any(|b| b.parent.is_none()
            && b.subspace == Subspace::Bounding
            && matches!(&b.stop_reason, StopReason::Inadmissible(c)
                if c.condition == Condition::DownwardTouchdown && c.leg.is_some_and(|l| !l.is_hind()))),
        "no bounding root branch ends at an upward front touchdown"
    );
    eprintln!(
        "lb = 0.6, whole atlas: BG up to {bg_all:.3}, BE up to {:.3} (a fold)",
        top.speed
    );
}

/// The fore-aft mirror x -> -x: hind and front legs swapped; dx, phi, dphi
/// and every leg angle and rate negated; event times unchanged.
fn mirrored(orbit: &OrbitVector) -> OrbitVector {
    let mut out = Permutation::SwapHindFront.apply(orbit);
    for i in [layout::DX, layout::PHI, layout::DPHI] {
        out.0[i] = -out.0[i];
    }
    for leg in 0..4 {
        out.0[layout::alpha(leg)] = -out.0[layout::alpha(leg)];
        out.0[layout::dalpha(leg)] = -out.0[layout::dalpha(leg)];
    }
    out
}

/// The mirror is an exact symmetry between models: an orbit of (lb, kr) is
/// a backward orbit of (1 - lb, 1 / kr). Its composition with the time
/// reversal psi is not (the touchdown and liftoff resets of the swinging
/// legs are not reversible), which is why an off-centre model's atlas is
/// not used to seed its mirror image's forward gaits.
/// The slowest forward pronk of the centred model, carried at its speed to
/// `params` in the bounding subspace.
fn slow_bound(params: &ModelParams) -> OrbitVector {
    let centred = ModelParams::default();
    let model = centred.build().unwrap();
    let seed = find_seeds(&model).unwrap().remove(0);
    let breaking = Breaking {
        from: Subspace::Vertical,
        into: Subspace::Pronking,
    };
    let pronk = first_daughter_orbit(&model, breaking, &seed.hop, &seed.direction, &DAUGHTER_STEPS).unwrap();
    carry(&centred, params, &pronk, Subspace::Bounding).unwrap()
}

#[test]
fn the_fore_aft_mirror_maps_an_orbit_to_a_backward_orbit_of_the_mirrored_model() {
    let (lb, kr) = (0.4, 1.25);
    let params = ModelParams {
        com_from_hind_hip: lb,
        stiffness_ratio: kr,
        ..ModelParams::default()
    };
    let mirror = ModelParams {
        com_from_hind_hip: 1.0 - lb,
        stiffness_ratio: 1.0 / kr,
        ..ModelParams::default()
    }
    .build()
    .unwrap();
    let forward = slow_bound(&params);
    let m = params.build().unwrap();
    assert!(max_abs(&residual(&m, forward.as_array()).unwrap()) <= 1e-10);
    assert!(forward.speed() > 0.0);

    let backward = mirrored(&forward);
    assert_eq!(backward.speed(), -forward.speed());
    let r = max_abs(&residual(&mirror, backward.as_array()).unwrap());
    assert!(r <= 1e-10, "the mirror image has residual {r:e} on the mirrored model");
    // Under the original model it is no orbit (the model is off centre).
    assert!(max_abs(&residual(&m, backward.as_array()).unwrap()) > 1e-6);

    let reversed = time_reversed(&backward);
    let r = max_abs(&residual(&mirror, reversed.as_array()).unwrap());
    assert!(
        r > 1e-6,
        "mirror and time reversal gave a forward orbit (residual {r:e})"
    );
}

/// Why the lb = 0.6 atlas has no bounding below about 0.55: the slow
/// bounding family of lb = 0.4, mirrored, is a backward family of
/// lb = 0.6; followed forward it reaches speed 0 with the front legs in
/// stance all stride but within 1e-4 T of the apex, and just beyond it the
/// apex lies inside the front stance, so no orbit of it has the four-legs-off apex that
/// the section needs (MODEL.md §2).
#[test]
fn the_slow_bounding_family_of_a_front_heavy_body_loses_its_flight_apex_at_speed_zero() {
    let hind_heavy = ModelParams {
        com_from_hind_hip: 0.4,
        ..ModelParams::default()
    };
    let front_heavy = ModelParams {
        com_from_hind_hip: 0.6,
        ..ModelParams::default()
    }
    .build()
    .unwrap();
    let backward = mirrored(&slow_bound(&hind_heavy));
    assert!(backward.speed() < 0.0);
    let corrector = Corrector::default().with_basis(Some(Subspace::Bounding.basis()));
    let standing = corrector.correct_to_speed(&front_heavy, &backward, 0.0).unwrap().orbit;
    assert!(max_abs(&residual(&front_heavy, standing.as_array()).unwrap()) <= 1e-9);
    let period = standing.period();
    for leg in [Leg::FL, Leg::FR] {
        let (touchdown, liftoff) = standing.stance_times(leg.index());
        let at_apex = touchdown.min(period - touchdown).min(liftoff).min(period - liftoff);
        assert!(
            at_apex <= 1e-4 * period,
            "{leg:?} stance ({touchdown}, {liftoff}) of T = {period}"
        );
    }
    for speed in [0.01, 0.05] {
        match corrector.correct_to_speed(&front_heavy, &standing, speed) {
            Err(CorrectError::EventOrder(_)) => {}
            other => panic!("speed {speed}: expected the stance to cross the apex, got {other:?}"),
        }
    }
}

/// Distance of `orbit` from the linear subspace `s`.
fn distance_to(s: Subspace, orbit: &OrbitVector) -> f64 {
    let b = s.basis();
    let v = nalgebra::DVector::from_row_slice(orbit.as_array());
    (&v - &b * (b.transpose() * &v)).norm()
}

/// A branch that reaches a smaller subspace from outside it ends there
/// only at a bifurcation point (the only place a curve of a larger
/// subspace meets a branch of a smaller one), the point as located on the
/// branch there: never on another orbit of the smaller subspace, which a
/// correction near the crossing can land on (on lb = 0.58 a galloping
/// branch approaching G2 at 5.5557 ended on an orbit of the half-bound
/// branch at 5.5818, and GE was reported up to there), nor on a sample or
/// a correction next to it (the reference gallop from F ended at 6.136220,
/// G is at 6.136223; on lb = 0.42 a galloping branch stopped 2e-3 short
/// of its bifurcation point in speed).
#[test]
fn a_branch_ends_in_a_smaller_subspace_only_at_a_bifurcation_point() {
    let reference = compute(
        &ModelParams::default().build().unwrap(),
        &AtlasOptions::default(),
        &gaitd_core::Silent,
    )
    .unwrap();
    let g = reference.bifurcations.iter().find(|p| p.label == "G").expect("G");
    let ge = reference.intervals(Gait::GE);
    assert!(
        ge.iter().any(|&(_, hi)| hi == g.speed),
        "GE on the reference model ends at {ge:?}, not at G ({})",
        g.speed
    );
    let mut checked = 0;
    for lb in [0.58, 0.45, 0.42] {
        let (_, atlas) = atlas_with_com_at(lb);
        for b in atlas
            .branches
            .iter()
            .filter(|b| b.mirror_of.is_none() && b.orbits.len() >= 2)
        {
            let n = b.orbits.len();
            let (before, last) = (&b.orbits[n - 2], &b.orbits[n - 1]);
            let s = last.gait.subspace();
            if !b.is_junction(last) || distance_to(s, &before.orbit) <= 1e-6 {
                continue;
            }
            checked += 1;
            let nearest = atlas
                .bifurcations
                .iter()
                .map(|p| (p.speed - last.speed).abs())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest <= 1e-12,
                "lb = {lb}: branch {} ({}) ends in {} at speed {:.6}, {nearest:.1e} from the nearest bifurcation point ({:?})",
                b.id,
                b.subspace.name(),
                s.name(),
                last.speed,
                b.stop_reason
            );
        }
    }
    assert!(checked >= 1, "no branch ends on a crossing: the test checks nothing");
}

/// No branch is walked twice: two branches of one subspace share no orbit
/// inside them (a curve of periodic orbits is a one-dimensional manifold
/// at its regular points, and two walks of one curve locate the same folds
/// and gait switches on it, to 1e-8), and no bifurcation point is located
/// twice. On
/// lb = 0.53 a galloping root branch heading for its bifurcation point
/// X28 at 8.8692 ended 3.7e-3 short of it in speed where its end on the
/// crossing failed from a step 0.15 away, and X28's daughter walked the
/// whole branch again (72 orbits); on lb = 0.45 a galloping root branch
/// ended 2.3e-3 short of F4 (6.2704) and F4's daughter walked it again
/// (29 orbits). Now such a branch goes on, in steps of the distance left,
/// to the point (test above), where the daughter is found walked. On
/// lb = 0.53 a bounding loop was walked by both walks from one homotopy
/// sample (the two halves of an open branch, but a loop is whole), one of
/// them four times round, so each of its four bifurcation points was
/// located five times over; on lb = 0.42 a gallop was walked twice. On
/// lb = 0.47 a bounding loop was walked from two homotopy samples, the
/// second's start 1.25e-2 from the first walk's nearest orbit where the
/// loop turns, so C5 and C6 on it were listed twice (as C7 and C8); the
/// second loop is now found walked whole (`loop_walked_before`).
#[test]
fn no_branch_is_walked_twice() {
    let mut pairs = 0;
    for lb in [0.53, 0.45, 0.42, 0.47] {
        let (_, atlas) = atlas_with_com_at(lb);
        let own: Vec<&Branch> = atlas
            .branches
            .iter()
            .filter(|b| b.mirror_of.is_none() && b.orbits.len() >= 3)
            .collect();
        let inside = |b: &Branch| b.orbits[1..b.orbits.len() - 1].to_vec();
        for (i, p) in atlas.bifurcations.iter().enumerate() {
            if let Some(q) = atlas.bifurcations[..i]
                .iter()
                .find(|q| (q.orbit.0 - p.orbit.0).norm() <= 1e-6)
            {
                panic!(
                    "lb = {lb}: the bifurcation point {} at {:.9} is also {} (on branch {} and {})",
                    p.label, p.speed, q.label, p.on_branch, q.on_branch
                );
            }
        }
        for d in &own {
            for r in own.iter().filter(|r| r.id > d.id && r.subspace == d.subspace) {
                pairs += 1;
                let theirs = inside(r);
                let shared = inside(d)
                    .into_iter()
                    .find(|o| theirs.iter().any(|q| (q.orbit.0 - o.orbit.0).norm() <= 1e-7));
                assert!(
                    shared.is_none(),
                    "lb = {lb}: branch {} ({}, from {:?}) passes through the orbit at speed {:.7} of branch {} (from {:?})",
                    d.id,
                    d.subspace.name(),
                    d.from_bifurcation.map(|i| &atlas.bifurcations[i].label),
                    shared.map_or(f64::NAN, |o| o.speed),
                    r.id,
                    r.from_bifurcation.map(|i| &atlas.bifurcations[i].label)
                );
            }
        }
    }
    assert!(
        pairs >= 10,
        "only {pairs} pairs of branches compared: the test checks little"
    );
}

/// Every turn in speed of a branch is located, also where speed is too
/// flat about it for successive parabolas to settle (their vertices run
/// off into rounding): there the turn is the root of the tangent's speed
/// component. On lb = 0.53 a gallop's turn at 4.40846 was left at the
/// sample 4.40949 (the parabolas' vertices moved 8e-6 through nodes
/// 1e-6 apart), so the branch's lowest speed was 1.0e-3 too high.
#[test]
fn a_turn_in_speed_too_flat_for_parabolas_is_located() {
    let (model, atlas) = atlas_with_com_at(0.53);
    let checked = common::folds::assert_located(&model, &atlas);
    assert!(checked >= 3, "{checked} speed folds checked");
    let gallop_low = atlas
        .branches
        .iter()
        .filter(|b| b.subspace == Subspace::Full && b.mirror_of.is_none())
        .flat_map(|b| b.speed_folds())
        .any(|f| !f.maximum && (f.speed - 4.40846).abs() < 1e-5);
    assert!(
        gallop_low,
        "the gallop's turn at 4.40846 is not among the located folds"
    );
}

/// A closed branch (its walk came back by its start) is answered all the
/// way round: at a speed between its last orbit and its start, where the
/// loop closes, `solve_all` returns the orbit there. Before, only pairs of
/// consecutive orbits bracketed a speed, and on a random model the
/// orbits of a bounding loop's closing stretch (4.58 to 4.65) were
/// answered only where another walk had passed them.
#[test]
fn a_closed_branch_is_answered_where_it_closes() {
    let mut checked = 0;
    for lb in [0.47, 0.53] {
        let (_, atlas) = atlas_with_com_at(lb);
        for b in atlas
            .branches
            .iter()
            .filter(|b| b.mirror_of.is_none() && b.stop_reason == StopReason::FoldBackToStart)
        {
            let last = b.orbits.last().expect("orbits");
            let start = &b.orbits[usize::from(b.from_bifurcation.is_some())];
            if last.gait != start.gait || (last.speed - start.speed).abs() < 1e-6 {
                continue;
            }
            let speed = 0.5 * (last.speed + start.speed);
            let chord = (last.orbit.0 - start.orbit.0).norm();
            let middle = (last.orbit.0 + start.orbit.0) * 0.5;
            let answers = atlas
                .solve_all(last.gait, speed)
                .unwrap_or_else(|e| panic!("lb = {lb}: {} at {speed}: {e}", last.gait));
            let nearest = answers
                .iter()
                .map(|s| (s.orbit.orbit.0 - middle).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest <= chord,
                "lb = {lb}: branch {} closes between {} and {} ({}), its nearest answer at {speed} is {nearest:e} from there",
                b.id,
                last.speed,
                start.speed,
                last.gait
            );
            checked += 1;
        }
    }
    assert!(checked >= 2, "{checked} closed branches checked");
}
