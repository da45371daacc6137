//! Ten random models inside the supported parameter ranges (README,
//! "Supported models"): each gets an atlas and, for a gait and speed drawn
//! at random, either an orbit of exactly that gait and speed with residual
//! at most 1e-9, or a "gait does not exist here" answer naming the speed
//! intervals where it does. Never a hang, never another failure. Every
//! orbit of every atlas is admissible (MODEL.md §2).

use std::sync::mpsc;
use std::time::Duration;

use gaitd_core::atlas::{compute, AtlasOptions, SolveError};
use gaitd_core::gait::{classify, Gait};
use gaitd_core::observe::Silent;
use gaitd_core::orbit::stride::{max_abs, residual};

mod common;
use common::random::{model_params, SplitMix};

/// Longest an atlas of one model may take before it counts as a hang
/// (they take 1-15 s; this is a guard, not a benchmark).
const DEADLINE: Duration = Duration::from_secs(240);

#[test]
fn ten_random_models_get_an_orbit_or_a_clear_absence() {
    let mut rng = SplitMix(20261213);
    let mut answered = 0;
    for case in 0..10 {
        let params = model_params(&mut rng);
        let gait = Gait::ALL[(rng.next() * 9.0) as usize % 9];
        let speed = rng.within((0.5, 6.0));
        let model = params.build().expect("inside the supported ranges");
        let (tx, rx) = mpsc::channel();
        let started = std::time::Instant::now();
        std::thread::spawn(move || {
            let _ = tx.send(compute(&model, &AtlasOptions::default(), &Silent).map(|atlas| {
                let solved = atlas.solve(gait, speed);
                (atlas, solved)
            }));
        });
        let outcome = rx
            .recv_timeout(DEADLINE)
            .unwrap_or_else(|_| panic!("case {case}: no answer within {DEADLINE:?} for {params:?}"));
        let (atlas, solved) = outcome.unwrap_or_else(|e| panic!("case {case}: atlas failed for {params:?}: {e}"));
        let orbits: usize = atlas.branches.iter().map(|b| b.orbits.len()).sum();
        assert!(orbits > 0, "case {case}: empty atlas for {params:?}");
        // Every orbit of the atlas is a gait (MODEL.md §2), a sample of
        // them refereed by an independent integrator.
        common::referee::assert_admissible(&model, &atlas, 25);
        // The targeted atlases answer as this one does.
        common::targeted::assert_targeted_matches(&model, &atlas, &[speed], &format!("case {case}"));
        let found = solved.is_ok();
        match solved {
            Ok(solution) => {
                let o = &solution.orbit;
                assert_eq!(o.gait, gait);
                assert_eq!(classify(&o.orbit), gait);
                assert!(
                    (o.speed - speed).abs() <= 1e-9,
                    "case {case}: speed {} for {speed}",
                    o.speed
                );
                assert!(max_abs(&residual(&model, o.orbit.as_array()).unwrap()) <= 1e-9);
                answered += 1;
            }
            Err(SolveError::GaitAbsent { intervals, .. }) => {
                assert_eq!(intervals, atlas.intervals(gait));
                assert!(
                    !intervals.iter().any(|&(a, b)| speed >= a && speed <= b),
                    "case {case}: {gait} at {speed} reported absent inside its intervals {intervals:?}"
                );
            }
            Err(e) => panic!("case {case}: {gait} at {speed} for {params:?}: {e}"),
        }
        eprintln!(
            "case {case}: {params:?}: {orbits} orbits in {:.1?}; {gait} at {speed:.3}: {}",
            started.elapsed(),
            if found { "found" } else { "absent" }
        );
    }
    // The draws are fixed; most land on a gait that exists.
    assert!(answered >= 3, "only {answered} of 10 requests found their gait");
}
