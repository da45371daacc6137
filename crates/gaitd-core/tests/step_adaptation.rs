//! The adaptive step of branch continuation (crate::step::Adaptation)
//! finds the same bifurcation points as a small fixed step: every branch
//! of the atlas the tree continued itself is walked again from its first
//! orbit with steps of at most 0.04 and no adaptation, scanned for sign
//! changes of the same test functions, and each point located to 1e-9 in
//! speed; the two lists must agree to 1e-6 in apex speed, point by point.
//! On the reference model and on the two off-centre models of the paper's
//! Fig. 4 (lb = 0.4 and 0.6). Every orbit of each atlas is periodic to
//! 1e-9.

use gaitd_core::atlas::{compute, Atlas, AtlasOptions};
use gaitd_core::bifurcation::scan;
use gaitd_core::continuation::{continue_branch, Settings, StopReason};
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::Silent;
use gaitd_core::orbit::stride::{max_abs, residual};
use gaitd_core::orbit::OrbitVector;
use nalgebra::DVector;

/// A located point: the breaking's subspace, its apex speed, its orbit.
type Found = (String, f64, OrbitVector);

/// Whether `orbit` lies on the polyline through `curve` (within 0.02 of a
/// chord, or a tenth of the chord's length: long chords of the adaptive
/// walk bow away from the curve).
fn near(orbit: &OrbitVector, curve: &[OrbitVector]) -> bool {
    curve.windows(2).any(|w| {
        let (a, b) = (&w[0].0, &w[1].0);
        let ab = b - a;
        let t = ((orbit.0 - a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
        (orbit.0 - a - ab * t).norm() < 0.02 + 0.1 * ab.norm()
    })
}

/// The bifurcation points on `branch` found by a walk with small fixed
/// steps from the branch's first orbit of its own, and the walk's orbits.
fn with_small_steps(model: &Model, atlas: &Atlas, id: usize) -> (Vec<Found>, Vec<OrbitVector>) {
    let branch = &atlas.branches[id];
    let own = usize::from(branch.from_bifurcation.is_some());
    let start = branch.orbits[own].orbit;
    let next = branch.orbits[own + 1].orbit;
    let direction = DVector::from_iterator(22, (0..22).map(|i| next.0[i] - start.0[i]));
    let parent = branch.parent.map(|p| atlas.branches[p].subspace);
    let settings = Settings {
        initial_step: 0.01,
        max_step: 0.04,
        // The pronking branch starts just behind the in-place hop; points
        // outside the window are dropped below.
        min_speed: atlas.window.0 - 0.5,
        max_speed: atlas.window.1 + 0.5,
        max_points: 20_000,
        adaptation: None,
        ..Settings::default()
    };
    let trace = continue_branch(model, branch.subspace, start, &direction, parent, &settings, &Silent);
    let joined = matches!(trace.stop, StopReason::JoinedParent(_));
    eprintln!(
        "  small steps on branch {id} ({} orbits, stop {:?}): {} points, speeds {:.4}..{:.4}, stop {:?}",
        branch.orbits.len(),
        branch.stop_reason,
        trace.points.len(),
        trace
            .points
            .iter()
            .map(|p| p.orbit.speed())
            .fold(f64::INFINITY, f64::min),
        trace
            .points
            .iter()
            .map(|p| p.orbit.speed())
            .fold(f64::NEG_INFINITY, f64::max),
        trace.stop
    );
    let found = scan(model, branch.subspace, &trace.points, joined, 1e-9, &|| false)
        .into_iter()
        .map(|l| (l.breaking.into.name().to_string(), l.orbit.speed(), l.orbit))
        .filter(|(_, v, _)| *v >= atlas.window.0 && *v <= atlas.window.1)
        .collect();
    (found, trace.points.iter().map(|p| p.orbit).collect())
}

fn check(params: ModelParams, label: &str) {
    let model = params.build().unwrap();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    for b in &atlas.branches {
        for o in &b.orbits {
            let r = max_abs(&residual(&model, o.orbit.as_array()).unwrap());
            assert!(
                r <= 1e-9,
                "{label}: branch {} orbit at {}: residual {r:e}",
                b.id,
                o.speed
            );
        }
    }
    let mut compared = 0;
    for b in atlas
        .branches
        .iter()
        .filter(|b| b.mirror_of.is_none() && b.orbits.len() > 3)
    {
        let (fine, walked) = with_small_steps(&model, &atlas, b.id);
        let branch: Vec<OrbitVector> = b.orbits.iter().map(|o| o.orbit).collect();
        // Compared where both walks went: the two walks stop by their own
        // criteria (a branch that runs along a smaller subspace joins it
        // where its distance falls below a fraction of its largest).
        let mut adaptive: Vec<(String, f64)> = atlas
            .bifurcations
            .iter()
            .filter(|f| f.on_branch == b.id && near(&f.orbit, &walked))
            .map(|f| (f.into.name().to_string(), f.speed))
            .collect();
        let mut fine: Vec<(String, f64)> = fine
            .into_iter()
            .filter(|(_, _, o)| near(o, &branch))
            .map(|(into, v, _)| (into, v))
            .collect();
        adaptive.sort_by(|x, y| x.1.total_cmp(&y.1));
        fine.sort_by(|x, y| x.1.total_cmp(&y.1));
        eprintln!(
            "{label}: branch {} ({}): adaptive {adaptive:?}, small steps {fine:?}",
            b.id, b.gait
        );
        assert_eq!(
            adaptive.len(),
            fine.len(),
            "{label}: branch {}: adaptive {adaptive:?}, small steps {fine:?}",
            b.id
        );
        for (a, f) in adaptive.iter().zip(&fine) {
            assert_eq!(a.0, f.0, "{label}: branch {}", b.id);
            assert!(
                (a.1 - f.1).abs() <= 1e-6,
                "{label}: branch {}: into {} at {} (adaptive) vs {} (small steps)",
                b.id,
                a.0,
                a.1,
                f.1
            );
            compared += 1;
        }
    }
    assert!(compared > 0);
}

#[test]
fn reference_model_same_bifurcation_points_as_small_steps() {
    check(ModelParams::default(), "reference");
}

#[test]
fn com_at_0_4_same_bifurcation_points_as_small_steps() {
    check(
        ModelParams {
            com_from_hind_hip: 0.4,
            ..ModelParams::default()
        },
        "lb = 0.4",
    );
}

#[test]
fn com_at_0_6_same_bifurcation_points_as_small_steps() {
    check(
        ModelParams {
            com_from_hind_hip: 0.6,
            ..ModelParams::default()
        },
        "lb = 0.6",
    );
}
