//! The targeted atlas against the whole one: for every gait a scope holds,
//! the same intervals and, at every speed tried, the same orbits (issue
//! #12: "the targeted answer equals the atlas's answer").

use gaitd_core::atlas::{compute, Atlas, AtlasOptions, SolveError};
use gaitd_core::gait::Gait;
use gaitd_core::model::Model;
use gaitd_core::observe::Silent;

/// Speeds tried for each gait: fixed ones across the window, and the
/// middle and both ends (just inside) of each interval where it exists.
fn speeds_for(atlas: &Atlas, gait: Gait, extra: &[f64]) -> Vec<(f64, f64)> {
    let mut speeds: Vec<(f64, f64)> = [0.5, 1.5, 2.5, 3.5, 5.0, 7.0, 9.0]
        .iter()
        .chain(extra)
        .map(|&v| (v, ORBIT_TOLERANCE))
        .collect();
    for (a, b) in atlas.intervals(gait) {
        let inset = 1e-3 * (b - a);
        speeds.extend([
            (a + inset, NEAR_END_TOLERANCE),
            (0.5 * (a + b), ORBIT_TOLERANCE),
            (b - inset, NEAR_END_TOLERANCE),
        ]);
    }
    speeds.retain(|s| (0.0..=10.0).contains(&s.0));
    speeds
}

/// Largest difference of two answers (any of the 22 numbers).
const ORBIT_TOLERANCE: f64 = 1e-9;

/// The same, a thousandth of the interval's width from its end. An end
/// may be a located fold, beside which the orbit at a given speed is a
/// square root of the speed difference away from it and as ill
/// conditioned: the correction's tolerance (1e-12 in residual) leaves
/// ~1e-8 in the orbit there (FE 3e-3 from its fold on a random model:
/// 8.4e-9 between the two atlases' answers).
const NEAR_END_TOLERANCE: f64 = 1e-7;

/// Compares, for each scope that is not the whole space, the targeted
/// atlas of `model` with `full` (its whole atlas at default options);
/// returns the number of (gait, speed) answers compared.
pub fn assert_targeted_matches(model: &Model, full: &Atlas, extra_speeds: &[f64], case: &str) -> usize {
    let mut compared = 0;
    let mut scopes: Vec<_> = Gait::ALL.iter().filter_map(|g| gaitd_core::scope_of(*g)).collect();
    scopes.dedup();
    for scope in scopes {
        let options = AtlasOptions {
            scope: Some(scope),
            ..AtlasOptions::default()
        };
        let targeted = compute(model, &options, &Silent).unwrap_or_else(|e| panic!("{case}: {scope:?}: {e}"));
        let full_orbits: usize = full.branches.iter().map(|b| b.orbits.len()).sum();
        let targeted_orbits: usize = targeted.branches.iter().map(|b| b.orbits.len()).sum();
        assert!(
            targeted_orbits <= full_orbits,
            "{case}: {scope:?} grew more than the whole atlas"
        );
        for gait in Gait::ALL
            .into_iter()
            .filter(|g| gaitd_core::scope_of(*g) == Some(scope))
        {
            let (want, got) = (full.intervals(gait), targeted.intervals(gait));
            assert_eq!(
                want.len(),
                got.len(),
                "{case}: {gait} intervals {want:?} vs targeted {got:?}"
            );
            // Where they differ: the whole atlas also counts the first
            // orbits of a daughter branch outside the scope (a gallop
            // next to its branch point on a half-bound) that are still
            // synchronised within the classification tolerance. Such an
            // end must lie next to a branch point out of the scope, and
            // the sliver between the two ends must be thin.
            let mut slivers: Vec<(f64, f64)> = Vec::new();
            for (w, g) in want.iter().zip(&got) {
                for (a, b) in [(w.0, g.0), (w.1, g.1)] {
                    if (a - b).abs() <= 1e-9 {
                        continue;
                    }
                    let near_exit = full
                        .bifurcations
                        .iter()
                        .any(|p| !scope.contains(p.into) && (p.speed - a).abs().min((p.speed - b).abs()) <= 1e-3);
                    assert!(
                        (a - b).abs() <= 1e-3 && near_exit,
                        "{case}: {gait} intervals {want:?} vs targeted {got:?}"
                    );
                    slivers.push((a.min(b), a.max(b)));
                }
            }
            let in_sliver = |v: f64| slivers.iter().any(|&(a, b)| v >= a - 1e-9 && v <= b + 1e-9);
            for (speed, tolerance) in speeds_for(full, gait, extra_speeds) {
                if in_sliver(speed) {
                    continue;
                }
                compared += 1;
                match (full.solve_all(gait, speed), targeted.solve_all(gait, speed)) {
                    (Ok(want), Ok(got)) => {
                        assert_eq!(want.len(), got.len(), "{case}: {gait} at {speed}: orbit counts");
                        // Paired by distance, each once: the answers are
                        // sorted by spectral radius, on which an orbit and
                        // its leg-swap image tie to rounding.
                        let mut unused: Vec<&gaitd_core::Solution> = got.iter().collect();
                        for w in &want {
                            let distance = |g: &gaitd_core::Solution| {
                                w.orbit
                                    .orbit
                                    .0
                                    .iter()
                                    .zip(g.orbit.orbit.0.iter())
                                    .map(|(a, b)| (a - b).abs())
                                    .fold(0.0, f64::max)
                            };
                            let (k, d) = unused
                                .iter()
                                .enumerate()
                                .map(|(k, g)| (k, distance(g)))
                                .min_by(|a, b| a.1.total_cmp(&b.1))
                                .expect("as many as wanted");
                            assert!(d <= tolerance, "{case}: {gait} at {speed}: orbits differ by {d:e}");
                            let g = unused.swap_remove(k);
                            assert_eq!(w.orbit.stable, g.orbit.stable, "{case}: {gait} at {speed}");
                        }
                    }
                    // Absent in both (the intervals are compared above),
                    // or the same failed correction in both.
                    (Err(SolveError::GaitAbsent { .. }), Err(SolveError::GaitAbsent { .. })) => {}
                    (Err(w @ SolveError::Failed { .. }), Err(g @ SolveError::Failed { .. })) => {
                        assert_eq!(w, g, "{case}: {gait} at {speed}");
                    }
                    (want, got) => panic!(
                        "{case}: {gait} at {speed}: whole atlas {:?}, targeted {:?}",
                        want.map(|s| s.len()),
                        got.map(|s| s.len())
                    ),
                }
            }
        }
    }
    compared
}
