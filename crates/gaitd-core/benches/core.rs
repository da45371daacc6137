//! Timings of the numerical core (issue #2 targets): one stride, one
//! residual + full Jacobian, one correction from a 1e-3 perturbation.
//!
//! Run: `cargo bench --bench core` (reads ../shared/reference).

use std::time::{Duration, Instant};

use gaitd_core::integrate::{Dop853, Stats};
use gaitd_core::model::Model;
use gaitd_core::orbit::jacobian::linearize;
use gaitd_core::orbit::stride::residual_with;
use gaitd_core::orbit::{Constraint, Corrector, OrbitVector};

#[path = "../tests/common/mod.rs"]
mod common;

fn load(name: &str) -> Vec<OrbitVector> {
    let dir = common::reference_dir().expect("the benchmarks need ../shared/reference");
    common::load(&dir, name).orbits
}

/// Median wall time of `f` over enough runs to fill ~1 s.
fn time<F: FnMut()>(mut f: F) -> Duration {
    f();
    let start = Instant::now();
    f();
    let once = start.elapsed().max(Duration::from_micros(1));
    let runs = ((1.0 / once.as_secs_f64()) as usize).clamp(5, 5000);
    let mut samples: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect();
    samples.sort();
    samples[samples.len() / 2]
}

fn main() {
    let model = Model::default();
    let solver = Dop853::default();
    let corrector = Corrector::default();
    println!(
        "{:<6} {:>14} {:>14} {:>18} {:>8} {:>7}",
        "branch", "stride", "resid+jac", "correct(1e-3)", "steps", "iters"
    );
    for name in ["PF", "BG", "BE", "HG"] {
        let orbits = load(name);
        let orbit = orbits[orbits.len() / 2];
        let mut stats = Stats::default();
        residual_with(&model, &solver, orbit.as_array(), &mut stats).unwrap();
        let stride = time(|| {
            std::hint::black_box(residual_with(&model, &solver, orbit.as_array(), &mut Stats::default()).unwrap());
        });
        let jac = time(|| {
            std::hint::black_box(linearize(&model, &solver, orbit.as_array()).unwrap());
        });
        let mut guess = orbit;
        for (i, v) in guess.0.iter_mut().enumerate() {
            *v += 1e-3 * if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        let mut iters = 0;
        let correct = time(|| {
            let out = corrector.correct(&model, &guess, &Constraint::None).unwrap();
            iters = out.iterations;
        });
        println!(
            "{:<6} {:>11.1} us {:>11.1} us {:>15.2} ms {:>8} {:>7}",
            name,
            stride.as_secs_f64() * 1e6,
            jac.as_secs_f64() * 1e6,
            correct.as_secs_f64() * 1e3,
            stats.accepted_steps,
            iters
        );
    }
}
