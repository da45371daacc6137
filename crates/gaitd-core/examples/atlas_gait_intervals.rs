//! The atlas of a model (here the reference model with the COM moved to
//! lb = 0.45) and which gait exists at which apex speeds.
//!
//! `cargo run --release -p gaitd-core --example atlas_gait_intervals`

use gaitd_core::{atlas, AtlasOptions, ModelParams, Observer, Progress};

/// Prints progress to stderr, a line per tenth.
struct Tenths(std::sync::atomic::AtomicUsize);

impl Observer for Tenths {
    fn progress(&self, progress: &Progress) {
        let tenth = (progress.fraction * 10.0) as usize;
        if self.0.fetch_max(tenth, std::sync::atomic::Ordering::Relaxed) < tenth {
            eprintln!("{:>3.0}% {}", progress.fraction * 100.0, progress.current);
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let params = ModelParams {
        com_from_hind_hip: 0.45,
        ..ModelParams::default()
    };
    let model = params.build()?;
    let atlas = atlas::compute(&model, &AtlasOptions::default(), &Tenths(Default::default()))?;
    println!(
        "{} branches, {} bifurcation points",
        atlas.branches.len(),
        atlas.bifurcations.len()
    );
    for (gait, intervals) in atlas.gait_intervals() {
        let text: Vec<String> = intervals.iter().map(|(a, b)| format!("[{a:.3}, {b:.3}]")).collect();
        println!("{gait}: {}", text.join(", "));
    }
    Ok(())
}
