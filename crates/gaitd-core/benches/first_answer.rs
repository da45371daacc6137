//! First answer on a model never seen (issue #12: p50 <= 1 s, max <= 3 s):
//! `gaitd_core::solve` (the targeted atlas of the gait, what `gaitd solve`
//! runs) against the whole atlas and a solve on it (the path before), on
//! the same ten unseen models: lb = 0.4, lb = 0.6 and eight random
//! models inside the supported ranges, each with a gait and speed drawn
//! at random. Both answers are printed side by side, and must agree.
//! The ten targeted answers are timed first, one after the other, and the
//! whole atlases after them: on a machine whose cores slow down under
//! sustained load (this one's do), a targeted answer timed right after a
//! whole atlas took longer than the same answer timed alone (FE at 0.861:
//! 1.7 s against 1.1-1.3 s, the same code in the same hour).
//!
//! Run: `cargo bench --bench first_answer`.

use std::time::Instant;

use gaitd_core::atlas::{compute, AtlasOptions};
use gaitd_core::{solve, speed_window, Gait, ModelParams, Silent};

#[path = "../tests/common/random.rs"]
mod random;

/// The median of sorted values (the mean of the middle two for an even
/// count).
fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    0.5 * (sorted[(n - 1) / 2] + sorted[n / 2])
}

fn main() {
    let mut rng = random::SplitMix(20261217);
    let mut cases: Vec<(ModelParams, Gait, f64)> = vec![
        (
            ModelParams {
                com_from_hind_hip: 0.4,
                ..ModelParams::default()
            },
            Gait::BG,
            4.0,
        ),
        (
            ModelParams {
                com_from_hind_hip: 0.6,
                ..ModelParams::default()
            },
            Gait::BE,
            3.0,
        ),
    ];
    while cases.len() < 10 {
        let params = random::model_params(&mut rng);
        let gait = Gait::ALL[(rng.next() * 9.0) as usize % 9];
        cases.push((params, gait, rng.within((0.5, 6.0))));
    }
    println!(
        "first answer on an unseen model, {} threads",
        AtlasOptions::default().threads
    );
    println!(
        "{:>4} {:>6} {:>6} {:>11} {:>11}  answer",
        "gait", "speed", "lb", "targeted s", "whole s"
    );
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    let mut answers = Vec::new();
    for (params, gait, speed) in &cases {
        let start = Instant::now();
        answers.push(solve(params, *gait, *speed, &Silent));
        fast.push(start.elapsed().as_secs_f64());
    }
    for (((params, gait, speed), targeted), targeted_s) in cases.iter().zip(&answers).zip(&fast) {
        let start = Instant::now();
        let model = params.build().expect("a supported model");
        let options = AtlasOptions {
            max_speed: speed_window(*speed),
            ..AtlasOptions::default()
        };
        let whole = compute(&model, &options, &Silent).map(|atlas| atlas.solve(*gait, *speed));
        slow.push(start.elapsed().as_secs_f64());
        let answer = match (targeted, &whole) {
            (Ok(t), Ok(Ok(w))) => {
                let d = t
                    .orbit
                    .orbit
                    .0
                    .iter()
                    .zip(w.orbit.orbit.0.iter())
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    d <= 1e-9,
                    "{gait} at {speed} on {params:?}: the answers differ by {d:e}"
                );
                format!("found, same orbit to {d:.0e}")
            }
            (Err(e), Ok(Err(w))) => {
                assert_eq!(e.to_string(), w.to_string(), "{gait} at {speed} on {params:?}");
                "absent in both".to_string()
            }
            (t, w) => panic!(
                "{gait} at {speed} on {params:?}: targeted {:?}, whole {:?}",
                t.as_ref().err(),
                w.as_ref().map(|r| r.as_ref().err())
            ),
        };
        println!(
            "{:>4} {:>6.3} {:>6.3} {:>11.3} {:>11.3}  {answer}",
            gait.name(),
            speed,
            params.com_from_hind_hip,
            targeted_s,
            slow.last().unwrap()
        );
    }
    for (name, times) in [("targeted", &mut fast), ("whole atlas", &mut slow)] {
        times.sort_by(f64::total_cmp);
        println!(
            "{name:>12}: p50 {:.2} s, max {:.2} s over {} models",
            median(times),
            times[times.len() - 1],
            times.len()
        );
    }
}
