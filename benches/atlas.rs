//! Wall time of the full atlas of the reference model (issue #3 target:
//! <= 10 s on 2 cores), with points per branch.
//!
//! Run: `cargo bench --bench atlas`.

use std::time::Instant;

use gaitd::atlas::{compute, AtlasOptions};
use gaitd::continuation::Silent;
use gaitd::model::Model;

fn main() {
    let model = Model::default();
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..3 {
        let start = Instant::now();
        let atlas = compute(&model, &AtlasOptions::default(), &Silent).expect("atlas");
        times.push(start.elapsed().as_secs_f64());
        last = Some(atlas);
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let atlas = last.unwrap();
    println!("full atlas, reference model, speeds 0..10, {} threads", AtlasOptions::default().threads);
    println!("wall time: median {:.2} s (min {:.2}, max {:.2}) over 3 runs", times[1], times[0], times[2]);
    println!("{:>3} {:<4} {:<11} {:>6} {:>16}  stop", "id", "gait", "subspace", "points", "speed range");
    let mut total = 0;
    for b in &atlas.branches {
        total += b.orbits.len();
        println!(
            "{:>3} {:<4} {:<11} {:>6} {:>7.3}..{:<7.3}  {}{}",
            b.id,
            b.gait.name(),
            b.subspace.name(),
            b.orbits.len(),
            b.speed_min,
            b.speed_max,
            serde_json::to_string(&b.stop_reason).unwrap(),
            b.mirror_of.map(|m| format!(" (mirror of {m})")).unwrap_or_default()
        );
    }
    println!("{total} orbits in {} branches", atlas.branches.len());
    for f in &atlas.bifurcations {
        println!("point {:<3} speed {:.5} on branch {:>2} into {:<10} daughters {:?}", f.label, f.speed, f.on_branch, f.into.name(), f.daughters);
    }
}
