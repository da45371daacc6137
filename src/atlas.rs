//! The gait atlas of a model: every branch found by continuation from the
//! in-place hop, the bifurcation points that connect them, and the query
//! "the orbit of gait G at apex speed V".
//!
//! The tree is built generation by generation: the vertical hop family
//! gives the pronking branch; each branch is scanned for symmetry-breaking
//! points in the subspaces of its candidate daughters
//! ([`crate::bifurcation`]); each point spawns daughter branches in both
//! directions. Branches of one generation run in parallel; the result is
//! assembled in a fixed order, so it does not depend on thread timing.

use serde::{Deserialize, Serialize};

use crate::continuation::{Observer, StopReason};
use crate::gait::{Gait, Subspace};
use crate::model::Model;
use crate::orbit::{Constraint, Corrector, OrbitVector};

/// Settings of an atlas computation.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AtlasOptions {
    /// Lowest apex speed of interest (default 0).
    pub min_speed: f64,
    /// Highest apex speed of interest (default 10).
    pub max_speed: f64,
    /// Worker threads for branches of one generation (default: all cores).
    pub threads: usize,
}

impl Default for AtlasOptions {
    fn default() -> Self {
        AtlasOptions {
            min_speed: 0.0,
            max_speed: 10.0,
            threads: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        }
    }
}

impl AtlasOptions {
    /// Checks the speed window.
    pub fn validate(&self) -> Result<(), String> {
        if !self.min_speed.is_finite() || !self.max_speed.is_finite() {
            return Err("speed window must be finite".into());
        }
        if !(0.0..=20.0).contains(&self.max_speed) || self.max_speed <= self.min_speed || self.min_speed < 0.0 {
            return Err(format!(
                "speed window [{}, {}] is out of range: need 0 <= min_speed < max_speed <= 20",
                self.min_speed, self.max_speed
            ));
        }
        Ok(())
    }
}

/// One orbit of a branch, with what a client needs to pick it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BranchOrbit {
    pub orbit: OrbitVector,
    /// Apex forward speed.
    pub speed: f64,
    /// Apex pitch rate.
    pub dphi: f64,
    pub period: f64,
    /// Mean forward speed x(T) / T.
    pub mean_speed: f64,
    pub gait: Gait,
    /// Floquet multipliers (re, im) of the apex return map.
    pub multipliers: Vec<[f64; 2]>,
    pub stable: bool,
    pub max_abs_residual: f64,
}

/// A branch: a 1-parameter family of orbits in one symmetry subspace.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Branch {
    pub id: usize,
    /// The gait most of its orbits have.
    pub gait: Gait,
    pub subspace: Subspace,
    /// The branch it bifurcates from, and the bifurcation point.
    pub parent: Option<usize>,
    pub from_bifurcation: Option<usize>,
    /// When the branch is the mirror image (a leg permutation) of another.
    pub mirror_of: Option<usize>,
    pub speed_min: f64,
    pub speed_max: f64,
    pub stop_reason: StopReason,
    /// Orbits in continuation order.
    pub orbits: Vec<BranchOrbit>,
}

/// A bifurcation point on a branch.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Bifurcation {
    pub id: usize,
    /// A letter (the paper's A-G where the point matches its table).
    pub label: String,
    pub speed: f64,
    pub on_branch: usize,
    /// Subspace of the daughters.
    pub into: Subspace,
    pub daughters: Vec<usize>,
    pub orbit: OrbitVector,
}

/// The atlas of one model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Atlas {
    pub branches: Vec<Branch>,
    pub bifurcations: Vec<Bifurcation>,
}

/// Why an atlas or a solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AtlasError {
    #[error("no in-place hop found for this model: {0}")]
    NoSeed(String),
    #[error("cancelled")]
    Cancelled,
    #[error("invalid options: {0}")]
    Options(String),
}

/// Why a solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolveError {
    #[error("gait {gait} does not exist at apex speed {speed} for this model; it exists for speeds {}", format_intervals(.intervals))]
    GaitAbsent { gait: Gait, speed: f64, intervals: Vec<(f64, f64)> },
    #[error("the correction onto gait {gait} at speed {speed} failed: {reason}")]
    Failed { gait: Gait, speed: f64, reason: String },
}

fn format_intervals(intervals: &[(f64, f64)]) -> String {
    if intervals.is_empty() {
        return "nowhere in the computed speed window".into();
    }
    intervals.iter().map(|(a, b)| format!("[{a:.4}, {b:.4}]")).collect::<Vec<_>>().join(", ")
}

/// A solved orbit of a requested gait and speed.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Solution {
    pub orbit: BranchOrbit,
    /// The atlas branch it was corrected from.
    pub branch: usize,
}

impl Atlas {
    /// The speed intervals (merged, ascending) where `gait` exists.
    pub fn intervals(&self, gait: Gait) -> Vec<(f64, f64)> {
        let mut raw = Vec::new();
        for branch in &self.branches {
            let mut run: Option<(f64, f64)> = None;
            for o in &branch.orbits {
                if o.gait == gait {
                    run = Some(match run {
                        None => (o.speed, o.speed),
                        Some((a, b)) => (a.min(o.speed), b.max(o.speed)),
                    });
                } else if let Some(r) = run.take() {
                    raw.push(r);
                }
            }
            if let Some(r) = run {
                raw.push(r);
            }
        }
        raw.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for (a, b) in raw {
            match merged.last_mut() {
                Some(last) if a <= last.1 + 1e-9 => last.1 = last.1.max(b),
                _ => merged.push((a, b)),
            }
        }
        merged
    }

    /// The orbit of `gait` at apex speed `speed` exactly: the nearest
    /// atlas orbits of that gait bracketing the speed, interpolated and
    /// corrected under the speed constraint in the branch's subspace.
    pub fn solve(&self, model: &Model, gait: Gait, speed: f64) -> Result<Solution, SolveError> {
        let absent = || SolveError::GaitAbsent { gait, speed, intervals: self.intervals(gait) };
        // Candidate segments: consecutive orbits of the gait whose speeds
        // bracket the request (a fold gives two; take both, nearest first).
        let mut candidates: Vec<(f64, usize, OrbitVector)> = Vec::new();
        for branch in &self.branches {
            for pair in branch.orbits.windows(2) {
                let (a, b) = (&pair[0], &pair[1]);
                if a.gait != gait || b.gait != gait {
                    continue;
                }
                let (lo, hi) = if a.speed <= b.speed { (a, b) } else { (b, a) };
                if speed < lo.speed - 1e-12 || speed > hi.speed + 1e-12 {
                    continue;
                }
                let span = hi.speed - lo.speed;
                let w = if span > 0.0 { (speed - lo.speed) / span } else { 0.0 };
                let mut guess = lo.orbit;
                for i in 0..guess.0.len() {
                    guess.0[i] = (1.0 - w) * lo.orbit.0[i] + w * hi.orbit.0[i];
                }
                candidates.push((span, branch.id, guess));
            }
        }
        if candidates.is_empty() {
            return Err(absent());
        }
        candidates.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap().then(a.1.cmp(&b.1)));
        let mut last_reason = String::new();
        for (_, branch_id, guess) in candidates {
            let subspace = self.branches[branch_id].subspace;
            let corrector = Corrector::default().with_basis(Some(subspace.basis()));
            match corrector.correct(model, &guess, &Constraint::Speed(speed)) {
                Ok(out) if crate::gait::classify(&out.orbit) == gait => {
                    let orbit = crate::continuation::describe(model, &out.orbit)
                        .map_err(|e| SolveError::Failed { gait, speed, reason: e.to_string() })?;
                    return Ok(Solution { orbit, branch: branch_id });
                }
                Ok(out) => last_reason = format!("the corrected orbit is {}", crate::gait::classify(&out.orbit)),
                Err(e) => last_reason = e.to_string(),
            }
        }
        Err(SolveError::Failed { gait, speed, reason: last_reason })
    }
}

/// Computes the atlas of `model`.
pub fn compute(model: &Model, options: &AtlasOptions, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
    options.validate().map_err(AtlasError::Options)?;
    crate::bifurcation::build_atlas(model, options, observer)
}
