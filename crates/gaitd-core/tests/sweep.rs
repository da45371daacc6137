//! Design sweeps (`gaitd_core::sweep`, issue #17): each row is its own
//! model's atlas, summarised (the same intervals and bifurcation points as
//! the atlas computed directly), the stable speeds are speeds where a
//! plain solve finds a stable orbit, and a sweep can be cancelled.

use gaitd_core::atlas::{compute, AtlasOptions};
use gaitd_core::observe::{Observer, Progress};
use gaitd_core::sweep::{list, sweep, SweepError, SweepRequest};
use gaitd_core::{solve, Gait, ModelParams, Silent};

#[test]
fn each_row_is_its_model_s_atlas_and_its_stable_speeds_solve_stable() {
    let base = ModelParams::default();
    let points = list(&base, &[serde_json::json!({"J": 1.5}), serde_json::json!({})]).unwrap();
    let request = SweepRequest {
        points: points.clone(),
        max_speed: 8.0,
    };
    let table = sweep(&request, &Silent).unwrap();
    assert_eq!(table.rows.len(), 2);
    for (row, params) in table.rows.iter().zip(&points) {
        assert_eq!(&row.params, params);
        assert!(row.error.is_none());
        let options = AtlasOptions {
            max_speed: 8.0,
            ..AtlasOptions::default()
        };
        let atlas = compute(&params.build().unwrap(), &options, &Silent).unwrap();
        let gaits: Vec<Gait> = Gait::ALL
            .into_iter()
            .filter(|g| !atlas.intervals(*g).is_empty())
            .collect();
        assert_eq!(row.gaits.iter().map(|g| g.gait).collect::<Vec<_>>(), gaits);
        for g in &row.gaits {
            assert_eq!(g.intervals, atlas.intervals(g.gait), "{:?}", g.gait);
            for &(lo, hi) in &g.stable {
                assert!(g.intervals.iter().any(|&(a, b)| a <= lo && hi <= b), "{:?}", g.gait);
            }
        }
        let labels: Vec<(String, f64)> = atlas.bifurcations.iter().map(|b| (b.label.clone(), b.speed)).collect();
        assert_eq!(row.bifurcations, labels);
    }
    // On the reference model slow pronking is stable (and nothing else):
    // a plain solve in the middle of the stable run finds it stable.
    let reference = &table.rows[1];
    let pf = reference.gaits.iter().find(|g| g.gait == Gait::PF).unwrap();
    assert_eq!(pf.stable.len(), 1, "{:?}", pf.stable);
    let (lo, hi) = pf.stable[0];
    assert!(lo < hi && hi < 1.0, "{:?}", pf.stable);
    let s = solve(&base, Gait::PF, 0.5 * (lo + hi).max(0.1), &Silent).unwrap();
    assert!(s.orbit.stable, "{:?}", s.orbit.spectral_radius);
    assert!(pf.least_spectral_radius.unwrap() <= 1.0 + 1e-6);
    for g in reference.gaits.iter().filter(|g| g.gait != Gait::PF) {
        assert!(g.stable.is_empty() && g.least_spectral_radius.unwrap() > 1.0, "{:?}", g);
    }
    // CSV: a header and one row per (point, gait, interval).
    let csv = table.to_csv();
    let rows: usize = table
        .rows
        .iter()
        .map(|r| r.gaits.iter().map(|g| g.intervals.len()).sum::<usize>())
        .sum();
    assert_eq!(csv.lines().count(), 1 + rows);
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .starts_with("point,k,ks,J,l,lb,kr,gait,speed_lo,speed_hi"));
}

struct CancelAfter(std::sync::atomic::AtomicUsize);

impl Observer for CancelAfter {
    fn progress(&self, _: &Progress) {
        self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
    fn cancelled(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed) > 3
    }
}

#[test]
fn a_sweep_can_be_cancelled_and_refuses_a_window_out_of_range() {
    let points = vec![ModelParams::default(); 3];
    let cancel = CancelAfter(std::sync::atomic::AtomicUsize::new(0));
    let request = SweepRequest {
        points: points.clone(),
        max_speed: 8.0,
    };
    assert_eq!(sweep(&request, &cancel), Err(SweepError::Cancelled));
    let bad = SweepRequest {
        points,
        max_speed: 1e308,
    };
    assert!(matches!(sweep(&bad, &Silent), Err(SweepError::Request { field, .. }) if field == "max_speed"));
}
