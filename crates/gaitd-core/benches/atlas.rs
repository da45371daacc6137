//! Wall time of the full atlas of the reference model (issue #3 target:
//! <= 10 s on 2 cores), with points per branch; then the atlases of the
//! two asymmetric models of the paper's Fig. 4 (lb = 0.4 and 0.6, seeded by
//! homotopy) and the locus of point A over lb in [0.45, 0.55] (issue #5).
//!
//! Run: `cargo bench --bench atlas`.

use std::time::Instant;

use gaitd_core::atlas::{compute, AtlasOptions};
use gaitd_core::gait::Gait;
use gaitd_core::locus::{follow, LocusRequest, Parameter};
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::Silent;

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
    println!(
        "full atlas, reference model, speeds 0..10, {} threads",
        AtlasOptions::default().threads
    );
    println!(
        "wall time: median {:.2} s (min {:.2}, max {:.2}) over 3 runs",
        times[1], times[0], times[2]
    );
    println!(
        "{:>3} {:<4} {:<11} {:>6} {:>16}  stop",
        "id", "gait", "subspace", "points", "speed range"
    );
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
            b.mirror_of
                .map(|m| format!(
                    " (image of {m} under {})",
                    b.permutation.map(|p| p.name()).unwrap_or("?")
                ))
                .unwrap_or_default()
        );
    }
    println!("{total} orbits in {} branches", atlas.branches.len());
    for f in &atlas.bifurcations {
        println!(
            "point {:<3} speed {:.5} on branch {:>2} into {:<10} daughters {:?}",
            f.label,
            f.speed,
            f.on_branch,
            f.into.name(),
            f.daughters
        );
    }

    for lb in [0.4, 0.6] {
        let model = ModelParams {
            com_from_hind_hip: lb,
            ..ModelParams::default()
        }
        .build()
        .expect("valid");
        let start = Instant::now();
        let atlas = compute(&model, &AtlasOptions::default(), &Silent).expect("atlas");
        let seconds = start.elapsed().as_secs_f64();
        let orbits: usize = atlas.branches.iter().map(|b| b.orbits.len()).sum();
        println!(
            "\natlas of lb = {lb}: {seconds:.2} s, {orbits} orbits in {} branches",
            atlas.branches.len()
        );
        for gait in Gait::ALL {
            let intervals: Vec<String> = atlas
                .intervals(gait)
                .iter()
                .map(|(a, b)| format!("[{a:.3}, {b:.3}]"))
                .collect();
            println!(
                "  {gait}: {}",
                if intervals.is_empty() {
                    "absent".to_string()
                } else {
                    intervals.join(" ")
                }
            );
        }
        for b in atlas
            .branches
            .iter()
            .filter(|b| b.parent.is_none() && b.mirror_of.is_none())
        {
            let folds: Vec<String> = b.speed_folds().iter().map(|f| format!("{:.3}", f.speed)).collect();
            println!(
                "  root branch {} ({}): speeds {:.3}..{:.3}, folds at [{}]",
                b.id,
                b.subspace.name(),
                b.speed_min,
                b.speed_max,
                folds.join(", ")
            );
        }
    }
    let request = LocusRequest {
        label: "A".into(),
        parameter: Parameter::ComFromHindHip,
        from: 0.45,
        to: 0.55,
        step: Some(0.005),
    };
    let start = Instant::now();
    let loci = follow(&model, &atlas, &request, &Silent).expect("locus");
    println!(
        "\nlocus of A over lb in [0.45, 0.55]: {:.2} s",
        start.elapsed().as_secs_f64()
    );
    for locus in &loci {
        let first = locus.points.first().expect("non-empty");
        let last = locus.points.last().expect("non-empty");
        println!(
            "  {} -> {}: {} points, lb {:.4} (speed {:.3}) .. {:.4} (speed {:.3}); {}",
            locus.breaking.from.name(),
            locus.breaking.into.name(),
            locus.points.len(),
            first.value,
            first.speed,
            last.value,
            last.speed,
            locus.ends.join("; ")
        );
    }
}
