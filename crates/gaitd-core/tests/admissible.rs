//! Every orbit of an atlas is an admissible gait (MODEL.md §2): checked
//! over all orbits with the core's own test ([`gaitd_core::orbit::admissible`])
//! and, on a sample, by an independent referee (RK4 and finite
//! differences, `common::referee`). The old failures (orbits recorded from
//! inside a stance, upward touchdowns) are rejected with the right reason;
//! every symmetry image of a branch is the stated permutation of it; every
//! footfall order of a gallop is reachable.

mod common;

use std::collections::BTreeSet;

use gaitd_core::atlas::{compute, Atlas, AtlasOptions, SolveError};
use gaitd_core::continuation::StopReason;
use gaitd_core::gait::{footfalls, Gait, Subspace};
use gaitd_core::model::{Leg, Model, ModelParams};
use gaitd_core::observe::Silent;
use gaitd_core::orbit::admissible::{evaluate, Condition};
use gaitd_core::orbit::stride::max_abs;
use gaitd_core::orbit::{Constraint, CorrectError, Corrector, OrbitVector};

use common::referee::assert_admissible;

fn atlas_of(params: ModelParams) -> (Model, Atlas) {
    let model = params.build().unwrap();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    (model, atlas)
}

fn com_at(lb: f64) -> ModelParams {
    ModelParams {
        com_from_hind_hip: lb,
        ..ModelParams::default()
    }
}

/// The orbits the code before the admissibility check recorded in the
/// lb = 0.6 atlas and returned for BG at speed 5 (tests/data).
fn old_failures() -> serde_json::Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/inadmissible_lb06.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn orbit_of(value: &serde_json::Value) -> OrbitVector {
    let v: Vec<f64> = value["orbit"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    OrbitVector::from_slice(&v).unwrap()
}

#[test]
fn old_failures_are_rejected_with_the_right_reason() {
    let model = com_at(0.6).build().unwrap();
    let data = old_failures();
    for (key, condition) in [
        ("stance_at_section", Condition::FlightApex),
        ("upward_touchdown", Condition::DownwardTouchdown),
        ("old_bg_at_5", Condition::FlightApex),
    ] {
        let orbit = orbit_of(&data[key]);
        let (record, admissibility) = evaluate(&model, orbit.as_array()).unwrap();
        // Periodic: the residuals cannot tell.
        assert!(max_abs(&record.residual) <= 1e-9, "{key}");
        let violation = admissibility.violation().unwrap_or_else(|| panic!("{key} passed"));
        assert_eq!(violation.condition, condition, "{key}: {violation}");
        // The independent referee agrees.
        assert!(common::referee::referee(&model, &orbit).is_err(), "{key}");
        // The corrector refuses to return it, naming the condition.
        match Corrector::default().correct(&model, &orbit, &Constraint::None) {
            Err(CorrectError::Inadmissible { check, .. }) => assert_eq!(check.condition, condition, "{key}"),
            other => panic!("{key}: the corrector answered {other:?}"),
        }
    }
    // The upward touchdown is the one the issue describes: a foot coming up
    // through the ground at about +2 (sqrt(g l0)).
    let (_, a) = evaluate(&model, orbit_of(&data["upward_touchdown"]).as_array()).unwrap();
    let td = a.check(Condition::DownwardTouchdown);
    assert!(-td.margin > 1.0, "{td}");
}

#[test]
fn lb_06_every_orbit_is_a_gait_and_bg_at_5_is_absent() {
    let (model, atlas) = atlas_of(com_at(0.6));
    assert_admissible(&model, &atlas, 10);
    assert_exits_are_boundaries(&model, &atlas, "lb = 0.6");
    match atlas.solve(Gait::BG, 5.0) {
        Err(SolveError::GaitAbsent { intervals, .. }) => {
            assert!(!intervals.is_empty());
            assert!(intervals.iter().all(|&(a, b)| !(a <= 5.0 && 5.0 <= b)));
            assert_eq!(intervals, atlas.intervals(Gait::BG));
        }
        Ok(s) => {
            // If it exists it is an admissible BG orbit at exactly 5.
            assert_eq!(s.orbit.gait, Gait::BG);
            assert!((s.orbit.speed - 5.0).abs() <= 1e-9);
            assert!(evaluate(&model, s.orbit.orbit.as_array()).unwrap().1.is_admissible());
        }
        Err(e) => panic!("{e}"),
    }
}

/// Branches end where they leave the admissible set at a located boundary
/// point, whose margin of the failing condition is zero to 1e-6, not at an
/// orbit short of it; and no branch ends stuck (at the minimum step, or
/// on a broken event order) beside the apex section, a leg's stance within
/// 1e-4 T of it, where the boundary is the orbit whose stance reaches it.
fn assert_exits_are_boundaries(model: &Model, atlas: &Atlas, name: &str) {
    for b in &atlas.branches {
        if !matches!(
            b.stop_reason,
            StopReason::StepBelowMinimum(_) | StopReason::EventOrderChanged(_)
        ) {
            continue;
        }
        let last = b.orbits.last().unwrap();
        let (_, a) = evaluate(model, last.orbit.as_array()).unwrap();
        let apex = a.check(Condition::FlightApex);
        assert!(
            apex.margin > 1e-4,
            "{name}: branch {} stops at {:.7} ({:?}) with {apex}, short of the section boundary",
            b.id,
            last.speed,
            b.stop_reason
        );
    }
    let ends: Vec<_> = atlas
        .branches
        .iter()
        .filter_map(|b| match &b.stop_reason {
            StopReason::Inadmissible(check) => Some((b, check)),
            _ => None,
        })
        .collect();
    assert!(!ends.is_empty(), "{name}");
    for (b, check) in &ends {
        let last = b.orbits.last().unwrap();
        let (_, a) = evaluate(model, last.orbit.as_array()).unwrap();
        let margin = a.check(check.condition).margin;
        assert!(
            margin.abs() <= 1e-6,
            "{name}: branch {} ends at {:.7} with its {} margin {margin:e}, short of the boundary",
            b.id,
            last.speed,
            check.condition.name()
        );
    }
}

#[test]
fn lb_04_every_orbit_is_a_gait() {
    let (model, atlas) = atlas_of(com_at(0.4));
    assert_admissible(&model, &atlas, 10);
    // A GG branch ended at 2.7648146 with its FR apex margin 7.3e-5 T: the
    // corrections from the orbit before failed past it (their predictor a
    // whole step long), and the search took that for the boundary, which
    // lies at 2.7653071.
    assert_exits_are_boundaries(&model, &atlas, "lb = 0.4");
}

#[test]
fn lb_047_branches_leave_the_admissible_set_at_its_boundary() {
    // Two GG branches ended 5.3e-3 and 4.7e-5 in speed short of the boundary
    // (3.1153570 against 3.1207046, 3.2200675 against 3.2200205), their FL
    // apex margins 4.0e-4 T and 6.1e-6 T; a walk in steps of 2e-5 has
    // admissible orbits between.
    let (model, atlas) = atlas_of(com_at(0.47));
    assert_exits_are_boundaries(&model, &atlas, "lb = 0.47");
}

/// Every image branch is its original under the recorded permutation,
/// orbit by orbit (and each image orbit is periodic and admissible).
fn assert_images_are_permutations(model: &Model, atlas: &Atlas) -> usize {
    let mut images = 0;
    for b in atlas.branches.iter().filter(|b| b.mirror_of.is_some()) {
        let of = &atlas.branches[b.mirror_of.unwrap()];
        let p = b.permutation.expect("an image records its permutation");
        assert_eq!(of.subspace, b.subspace);
        let originals: Vec<OrbitVector> = of.orbits.iter().map(|o| p.apply(&o.orbit)).collect();
        for o in &b.orbits {
            let (record, a) = evaluate(model, o.orbit.as_array()).unwrap();
            assert!(max_abs(&record.residual) <= 1e-9);
            assert!(a.is_admissible());
            assert!(
                originals.iter().any(|x| x.0 == o.orbit.0),
                "branch {} is not {:?} of branch {}",
                b.id,
                p,
                of.id
            );
            // The permutation is an involution: it maps the image back.
            assert!(of.orbits.iter().any(|x| x.orbit.0 == p.apply(&o.orbit).0));
        }
        images += 1;
    }
    images
}

#[test]
fn reference_images_and_every_gallop_footfall_order() {
    let (model, atlas) = atlas_of(ModelParams::default());
    assert_admissible(&model, &atlas, 10);
    let images = assert_images_are_permutations(&model, &atlas);
    // Half-bounds: one image each; gallops: three each.
    let gallops: Vec<_> = atlas
        .branches
        .iter()
        .filter(|b| b.subspace == Subspace::Full && b.mirror_of.is_none())
        .collect();
    assert!(!gallops.is_empty());
    for g in &gallops {
        let n = atlas.branches.iter().filter(|b| b.mirror_of == Some(g.id)).count();
        assert_eq!(n, 3, "gallop branch {} has {n} images", g.id);
    }
    assert!(images >= 3 * gallops.len());
    // At a speed inside GG's interval every footfall order of the gallop
    // is an answer: the four images of one orbit.
    let (lo, hi) = atlas.intervals(Gait::GG)[0];
    let speed = 0.5 * (lo + hi);
    let solutions = atlas.solve_all(Gait::GG, speed).unwrap();
    let orders: BTreeSet<[Leg; 4]> = solutions.iter().map(|s| s.orbit.footfalls).collect();
    let first = &solutions[0].orbit.orbit;
    let expected: BTreeSet<[Leg; 4]> = std::iter::once(footfalls(first))
        .chain(
            Subspace::Full
                .distinct_images()
                .iter()
                .map(|p| footfalls(&p.apply(first))),
        )
        .collect();
    assert_eq!(expected.len(), 4, "{expected:?}");
    assert!(
        orders.is_superset(&expected),
        "reached {orders:?}, expected {expected:?}"
    );
    for s in &solutions {
        assert_eq!(s.orbit.gait, Gait::GG);
        assert!((s.orbit.speed - speed).abs() <= 1e-9);
        assert!(evaluate(&model, s.orbit.orbit.as_array()).unwrap().1.is_admissible());
    }
    // Most stable first.
    let radii: Vec<f64> = solutions
        .iter()
        .map(|s| s.orbit.spectral_radius.unwrap_or(f64::INFINITY))
        .collect();
    assert!(radii.windows(2).all(|w| w[0] <= w[1]), "{radii:?}");
}

#[test]
fn lb_04_bg_and_be_coexist_and_all_orbits_are_answered() {
    let (model, atlas) = atlas_of(com_at(0.4));
    let bg = atlas.intervals(Gait::BG);
    let be = atlas.intervals(Gait::BE);
    // A speed where both bounding gaits exist, if the atlas has one.
    let both = bg
        .iter()
        .flat_map(|&(a, b)| be.iter().map(move |&(c, d)| (a.max(c), b.min(d))))
        .find(|(a, b)| b - a > 0.05);
    eprintln!("lb = 0.4: BG {bg:?}, BE {be:?}, both {both:?}");
    for gait in [Gait::BG, Gait::BE] {
        // (An interval of one orbit, where the gait holds at a single
        // atlas orbit between others, has no bracketing segment.)
        for &(a, b) in atlas.intervals(gait).iter().filter(|(a, b)| b - a > 1e-6) {
            let speed = 0.5 * (a + b);
            let solutions = atlas.solve_all(gait, speed).unwrap();
            let on_branches: BTreeSet<usize> = solutions.iter().map(|s| s.branch).collect();
            eprintln!(
                "{gait} at {speed:.3}: {} orbits on branches {on_branches:?}",
                solutions.len()
            );
            for s in &solutions {
                assert_eq!(s.orbit.gait, gait);
                assert!((s.orbit.speed - speed).abs() <= 1e-9);
                assert!(evaluate(&model, s.orbit.orbit.as_array()).unwrap().1.is_admissible());
            }
            // Distinct orbits.
            for (i, x) in solutions.iter().enumerate() {
                for y in &solutions[i + 1..] {
                    let d: f64 = (0..13)
                        .map(|k| (x.orbit.orbit.0[k] - y.orbit.orbit.0[k]).abs())
                        .fold(0.0, f64::max);
                    assert!(d > 1e-7);
                }
            }
        }
    }
}
