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

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::bifurcation::{self, Breaking, Located};
use crate::continuation::{continue_branch, Settings, StopReason, Trace};
use crate::gait::{Gait, Permutation, Subspace, Suspension};
use crate::integrate::Dop853;
use crate::model::{Leg, Model, ModelParams};
use crate::observe::{Observer, Progress, Stage};
use crate::orbit::jacobian::{linearize, Linearization};
use crate::orbit::layout::ORBIT_DIM;
use crate::orbit::stride::{max_abs, StrideError};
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
    /// Largest modulus of the non-trivial multipliers (`None` where they
    /// could not be computed); smaller is more stable.
    pub spectral_radius: Option<f64>,
    pub max_abs_residual: f64,
    /// The legs in touchdown order from the apex ([`crate::gait::footfalls`]).
    pub footfalls: [Leg; 4],
    /// The suspension read off the apex geometry
    /// ([`crate::gait::suspension`]); the gait label follows dphi.
    pub suspension: Suspension,
}

impl BranchOrbit {
    /// An orbit with everything derived from its 22 numbers filled in.
    pub fn new(
        orbit: OrbitVector,
        mean_speed: f64,
        multipliers: Vec<[f64; 2]>,
        stable: bool,
        max_abs_residual: f64,
    ) -> Self {
        BranchOrbit {
            orbit,
            speed: orbit.speed(),
            dphi: orbit.pitch_rate(),
            period: orbit.period(),
            mean_speed,
            gait: crate::gait::classify(&orbit),
            spectral_radius: crate::orbit::floquet::spectral_radius_of(&multipliers),
            multipliers,
            stable,
            max_abs_residual,
            footfalls: crate::gait::footfalls(&orbit),
            suspension: crate::gait::suspension(&orbit),
        }
    }
}

/// Describes a converged orbit: speeds, gait, multipliers.
pub fn describe(model: &Model, orbit: &OrbitVector) -> Result<BranchOrbit, StrideError> {
    let lin = linearize(model, &Dop853::default(), &orbit.0)?;
    Ok(describe_with(orbit, &lin))
}

/// Like [`describe`], from a full linearization already at hand.
pub fn describe_with(orbit: &OrbitVector, lin: &Linearization) -> BranchOrbit {
    let floquet = crate::orbit::floquet::multipliers(&lin.jacobian);
    BranchOrbit::new(
        *orbit,
        lin.final_x / orbit.period(),
        floquet.as_ref().map(|f| f.multipliers.clone()).unwrap_or_default(),
        floquet.as_ref().map(|f| f.stable).unwrap_or(false),
        max_abs(lin.residual.as_slice()),
    )
}

/// A branch: a 1-parameter family of orbits in one symmetry subspace.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Branch {
    pub id: usize,
    /// The gait the branch is born as (that of its first orbit past the
    /// bifurcation point it starts from).
    pub gait: Gait,
    /// Every gait along the branch, in order of appearance: a branch can
    /// change gait without a bifurcation where dphi at the apex changes
    /// sign.
    pub gaits: Vec<Gait>,
    pub subspace: Subspace,
    /// The branch it bifurcates from, and the bifurcation point.
    pub parent: Option<usize>,
    pub from_bifurcation: Option<usize>,
    /// When the branch is the image of another under a leg permutation
    /// (`permutation`, an involution: it maps either branch to the other).
    pub mirror_of: Option<usize>,
    /// The leg swap that maps this branch to `mirror_of`.
    #[serde(default)]
    pub permutation: Option<Permutation>,
    pub speed_min: f64,
    pub speed_max: f64,
    pub stop_reason: StopReason,
    /// Orbits in continuation order.
    pub orbits: Vec<BranchOrbit>,
}

/// A turning point of a branch in speed: the branch reaches `speed` and
/// comes back. Where a gait "ends" at a fold it folds over into another
/// part of the same family rather than vanishing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeedFold {
    /// Index of the orbit of the branch at the turning point.
    pub index: usize,
    pub speed: f64,
    /// `true` where speed is a local maximum along the branch.
    pub maximum: bool,
}

impl Branch {
    /// The turning points in speed along the branch (orbits where the
    /// apex speed stops increasing and starts decreasing, or back),
    /// ignoring wiggles smaller than 1e-6.
    pub fn speed_folds(&self) -> Vec<SpeedFold> {
        let mut folds = Vec::new();
        // Index of the last extremum candidate and the current direction.
        let mut direction = 0.0_f64;
        let mut extreme = 0usize;
        for (i, o) in self.orbits.iter().enumerate().skip(1) {
            let change = o.speed - self.orbits[extreme].speed;
            if direction == 0.0 {
                if change.abs() > 1e-6 {
                    direction = change.signum();
                    extreme = i;
                }
                continue;
            }
            if change * direction > 0.0 {
                extreme = i;
            } else if change.abs() > 1e-6 {
                folds.push(SpeedFold {
                    index: extreme,
                    speed: self.orbits[extreme].speed,
                    maximum: direction > 0.0,
                });
                direction = -direction;
                extreme = i;
            }
        }
        folds
    }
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
    /// Where the atlas started.
    #[serde(default)]
    pub seeding: Seeding,
}

/// How an atlas was started: from the model's in-place hop, or (a model
/// without one) by parameter homotopy of the branches of the fore-aft
/// symmetric model with the same other parameters.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Seeding {
    /// The symmetric model the homotopy started from (`None`: the
    /// in-place hop of the model itself).
    pub homotopy_from: Option<ModelParams>,
    /// Every sample carried over, and what became of it.
    pub samples: Vec<CarriedSample>,
}

/// One orbit of the symmetric model carried to this model at fixed speed.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CarriedSample {
    /// Its gait on the symmetric model, its apex speed and the subspace it
    /// was carried in.
    pub gait: Gait,
    pub speed: f64,
    pub subspace: Subspace,
    /// In JSON: `"outcome": "arrived" | "on_branch" | "vanished" |
    /// "not_followed"` with the variant's fields beside it.
    #[serde(flatten)]
    pub outcome: CarryOutcome,
}

/// What became of a carried sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum CarryOutcome {
    /// It arrived, at apex speed `arrival_speed` (its own, unless the
    /// orbit of its speed folded away on the way and it drifted along its
    /// family), and started these branches (both directions in speed).
    Arrived { arrival_speed: f64, branches: Vec<usize> },
    /// It arrived on a branch started by an earlier sample.
    OnBranch { branch: usize },
    /// Its branch folded back or vanished on the way: `reached` is the
    /// fraction of the way to this model (0 = symmetric model).
    Vanished { reached: f64, reason: String },
    /// It arrived, but the atlas had reached its size limit.
    NotFollowed,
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
    #[error("gait {gait} does not exist at apex speed {speed} for this model; {}", where_it_exists(.intervals))]
    GaitAbsent {
        gait: Gait,
        speed: f64,
        intervals: Vec<(f64, f64)>,
    },
    #[error("the correction onto gait {gait} at speed {speed} failed: {reason}")]
    Failed { gait: Gait, speed: f64, reason: String },
}

/// Apex speeds a gait may be asked for (`gaitd solve`, `POST /v1/gaits`):
/// the atlas holds forward gaits only.
pub const SOLVE_SPEED_RANGE: (f64, f64) = (0.0, 20.0);

/// `speed` if it is finite and inside `(lo, hi)` (`-0` as `0`), else
/// `None`: the one speed check behind the CLI's and the API's messages.
pub fn speed_within(speed: f64, (lo, hi): (f64, f64)) -> Option<f64> {
    if !speed.is_finite() || !(lo..=hi).contains(&speed) {
        return None;
    }
    Some(if speed == 0.0 { 0.0 } else { speed })
}

/// The clause of an absent-gait message that says where the gait is.
fn where_it_exists(intervals: &[(f64, f64)]) -> String {
    if intervals.is_empty() {
        return NOWHERE.into();
    }
    let intervals = intervals
        .iter()
        .map(|(a, b)| format!("[{a:.4}, {b:.4}]"))
        .collect::<Vec<_>>()
        .join(", ");
    format!("it exists for speeds {intervals}")
}

/// Said of a gait that no branch of the atlas has, at any speed.
pub const NOWHERE: &str = "the atlas has it at no speed in its speed window";

/// A solved orbit of a requested gait and speed.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Solution {
    pub orbit: BranchOrbit,
    /// The atlas branch it was corrected from.
    pub branch: usize,
}

impl Atlas {
    /// Every gait the atlas has (in the order of [`Gait::ALL`]) with the
    /// apex speed intervals where it exists: the atlas's answer to "which
    /// gait at which speed" (MODEL.md §4).
    pub fn gait_intervals(&self) -> std::collections::BTreeMap<Gait, Vec<(f64, f64)>> {
        Gait::ALL
            .into_iter()
            .map(|gait| (gait, self.intervals(gait)))
            .filter(|(_, intervals)| !intervals.is_empty())
            .collect()
    }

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
        raw.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for (a, b) in raw {
            match merged.last_mut() {
                Some(last) if a <= last.1 + 1e-9 => last.1 = last.1.max(b),
                _ => merged.push((a, b)),
            }
        }
        merged
    }

    /// The orbit of `gait` at apex speed `speed` exactly: the first of
    /// [`Atlas::solve_all`] (the most stable).
    pub fn solve(&self, model: &Model, gait: Gait, speed: f64) -> Result<Solution, SolveError> {
        let mut all = self.solve_all(model, gait, speed)?;
        Ok(all.swap_remove(0))
    }

    /// Every orbit of `gait` at apex speed `speed` exactly: for each pair
    /// of consecutive atlas orbits of that gait whose speeds bracket it (on
    /// different branches, on the symmetry images of a branch, or on one
    /// branch past its folds), the interpolated guess corrected under the
    /// speed constraint in the branch's subspace; kept if it is of the
    /// gait, periodic to 1e-9 and admissible (the corrector refuses
    /// anything else). Orbits found twice are kept once. Sorted most
    /// stable first: smallest spectral radius (unknown last), then branch.
    /// Never empty when `Ok`.
    pub fn solve_all(&self, model: &Model, gait: Gait, speed: f64) -> Result<Vec<Solution>, SolveError> {
        let absent = || SolveError::GaitAbsent {
            gait,
            speed,
            intervals: self.intervals(gait),
        };
        let mut candidates: Vec<(usize, OrbitVector)> = Vec::new();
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
                candidates.push((branch.id, guess));
            }
        }
        if candidates.is_empty() {
            return Err(absent());
        }
        let mut found: Vec<Solution> = Vec::new();
        let mut last_reason = String::new();
        for (branch_id, guess) in candidates {
            let subspace = self.branches[branch_id].subspace;
            let corrector = Corrector::default().with_basis(Some(subspace.basis()));
            match corrector.correct(model, &guess, &Constraint::Speed(speed)) {
                Ok(out) if crate::gait::classify(&out.orbit) == gait => {
                    let orbit = match describe(model, &out.orbit) {
                        Ok(o) => o,
                        Err(e) => {
                            last_reason = e.to_string();
                            continue;
                        }
                    };
                    // Only an orbit that is periodic to 1e-9 is an answer.
                    if !(orbit.max_abs_residual <= 1e-9) {
                        last_reason = format!("the corrected orbit has residual {:e}", orbit.max_abs_residual);
                        continue;
                    }
                    let seen = found.iter().any(|f| same_orbit(&f.orbit.orbit, &orbit.orbit));
                    if !seen {
                        found.push(Solution {
                            orbit,
                            branch: branch_id,
                        });
                    }
                }
                Ok(out) => last_reason = format!("the corrected orbit is {}", crate::gait::classify(&out.orbit)),
                Err(e) => last_reason = e.to_string(),
            }
        }
        if found.is_empty() {
            return Err(SolveError::Failed {
                gait,
                speed,
                reason: last_reason,
            });
        }
        let radius = |s: &Solution| s.orbit.spectral_radius.unwrap_or(f64::INFINITY);
        found.sort_by(|a, b| radius(a).total_cmp(&radius(b)).then(a.branch.cmp(&b.branch)));
        Ok(found)
    }
}

/// Whether two orbits are one (the 22 numbers within 1e-7, event times
/// compared modulo the period).
fn same_orbit(a: &OrbitVector, b: &OrbitVector) -> bool {
    use crate::orbit::layout::{wrap_time, PERIOD, PERIODIC_DIM};
    let states = (0..PERIODIC_DIM).all(|i| (a.0[i] - b.0[i]).abs() <= 1e-7);
    let period = (a.0[PERIOD] - b.0[PERIOD]).abs() <= 1e-7;
    let times =
        (PERIODIC_DIM..PERIOD).all(|i| (wrap_time(a.0[i], a.period()) - wrap_time(b.0[i], b.period())).abs() <= 1e-7);
    states && period && times
}

/// Computes the atlas of `model`.
pub fn compute(model: &Model, options: &AtlasOptions, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
    options.validate().map_err(AtlasError::Options)?;
    build(model, options, observer, Seeds::HopOrHomotopy)
}

/// Most generations of the tree (PF, bounding, half-bounding, galloping).
const MAX_GENERATIONS: usize = 4;
/// Most branches an atlas grows (a guard against runaway trees).
const MAX_BRANCHES: usize = 48;

/// A branch to compute: where it starts and what it grew out of.
#[derive(Clone)]
struct Task {
    subspace: Subspace,
    start: OrbitVector,
    direction: DVector<f64>,
    parent_subspace: Option<Subspace>,
    parent_branch: Option<usize>,
    from_bifurcation: Option<usize>,
    /// The bifurcation point the branch grows from: its first orbit.
    origin: Option<OrbitVector>,
    /// Root tasks from one homotopy sample share a group (> 0); a root
    /// whose start lies on a branch of another group is a duplicate.
    group: usize,
}

/// The first orbit of a daughter branch and the direction to walk it.
type DaughterStart = (OrbitVector, DVector<f64>);

/// What a task produced: the branch and the bifurcation points on it,
/// each with the start of its daughter (if found).
struct TaskResult {
    trace: Trace,
    points: Vec<(Located, Option<DaughterStart>)>,
}

fn run_task(model: &Model, task: &Task, settings: &Settings, observer: &dyn Observer) -> TaskResult {
    let trace = continue_branch(
        model,
        task.subspace,
        task.start,
        &task.direction,
        task.parent_subspace,
        settings,
        observer,
    );
    let mut points = Vec::new();
    if trace.stop != StopReason::Cancelled {
        let joined = matches!(trace.stop, StopReason::JoinedParent(_));
        for located in bifurcation::scan(model, task.subspace, &trace.points, joined, 1e-5, &|| {
            observer.cancelled()
        }) {
            let speed = located.orbit.speed();
            if speed < settings.min_speed || speed > settings.max_speed {
                continue;
            }
            let daughter = bifurcation::branching_direction(model, &located).and_then(|d| {
                // Both signs for a transcritical point (two different
                // gaits); one for a pitchfork (the other is its mirror).
                let first = bifurcation::first_daughter_orbit(
                    model,
                    located.breaking,
                    &located.orbit,
                    &d,
                    &bifurcation::DAUGHTER_STEPS,
                )?;
                Some((first, d))
            });
            points.push((located, daughter));
        }
    }
    TaskResult { trace, points }
}

/// Runs tasks on `threads` workers; results come back in task order.
fn run_parallel(
    model: &Model,
    tasks: &[Task],
    settings: &Settings,
    threads: usize,
    observer: &dyn Observer,
) -> Vec<TaskResult> {
    parallel_map(tasks, threads, |task| run_task(model, task, settings, observer))
}

/// The paper's letter for a bifurcation from a branch of gait `on` into
/// subspace `into` (MODEL.md §4 table), used to label matching points.
fn paper_label(on: Gait, into: Subspace) -> Option<&'static str> {
    match (on, into) {
        (Gait::PF, Subspace::Bounding) => Some("A"),
        (Gait::BG, Subspace::FrontSync) => Some("B"),
        (Gait::BE, Subspace::FrontSync) => Some("C"),
        (Gait::BG, Subspace::HindSync) => Some("D"),
        (Gait::BE, Subspace::HindSync) => Some("E"),
        (Gait::FG, Subspace::Full) => Some("F"),
        (Gait::HE, Subspace::Full) => Some("G"),
        _ => None,
    }
}

/// The gaits along a branch, in the order they first appear.
fn gaits_along(orbits: &[BranchOrbit]) -> Vec<Gait> {
    let mut out: Vec<Gait> = Vec::new();
    for o in orbits {
        if !out.contains(&o.gait) {
            out.push(o.gait);
        }
    }
    out
}

fn branch_from(model: &Model, id: usize, task: &Task, trace: &Trace, mirror_of: Option<usize>) -> Branch {
    let origin = task.origin.and_then(|o| describe(model, &o).ok());
    let orbits: Vec<BranchOrbit> = origin
        .into_iter()
        .chain(trace.points.iter().map(|p| describe_with(&p.orbit, &p.linearization)))
        .collect();
    finish_branch(
        id,
        task.subspace,
        task.parent_branch,
        task.from_bifurcation,
        mirror_of,
        trace.stop.clone(),
        orbits,
    )
}

fn finish_branch(
    id: usize,
    subspace: Subspace,
    parent: Option<usize>,
    from_bifurcation: Option<usize>,
    mirror_of: Option<usize>,
    stop_reason: StopReason,
    orbits: Vec<BranchOrbit>,
) -> Branch {
    let speed_min = orbits.iter().map(|o| o.speed).fold(f64::INFINITY, f64::min);
    let speed_max = orbits.iter().map(|o| o.speed).fold(f64::NEG_INFINITY, f64::max);
    let gaits = gaits_along(&orbits);
    // A daughter's first orbit is its bifurcation point, of the parent's
    // gait; it is born as the gait of the next one.
    let born = if from_bifurcation.is_some() { 1 } else { 0 };
    let gait = orbits.get(born).or(orbits.first()).map(|o| o.gait).unwrap_or(Gait::PF);
    let gaits = if from_bifurcation.is_some() && orbits.len() > 1 {
        gaits_along(&orbits[1..])
    } else {
        gaits
    };
    Branch {
        id,
        gait,
        gaits,
        subspace,
        parent,
        from_bifurcation,
        mirror_of,
        permutation: None,
        speed_min,
        speed_max,
        stop_reason,
        orbits,
    }
}

/// The image of a branch under a leg swap: every orbit permuted and kept
/// only if it is periodic (1e-9) and admissible. A leg permutation keeps
/// the gait label (which pairs are synchronised, the sign of dphi).
fn mirror_branch(
    model: &Model,
    id: usize,
    of: &Branch,
    swap: Permutation,
    parent: Option<usize>,
    from_bifurcation: Option<usize>,
) -> Branch {
    let orbits: Vec<BranchOrbit> = of
        .orbits
        .iter()
        .filter_map(|o| {
            let image = swap.apply(&o.orbit);
            let (record, admissibility) = crate::orbit::admissible::evaluate(model, &image.0).ok()?;
            let max = crate::orbit::stride::max_abs(&record.residual);
            (max <= 1e-9 && admissibility.is_admissible())
                .then(|| BranchOrbit::new(image, o.mean_speed, o.multipliers.clone(), o.stable, max))
        })
        .collect();
    Branch {
        id,
        gait: of.gait,
        gaits: of.gaits.clone(),
        subspace: of.subspace,
        parent,
        from_bifurcation,
        mirror_of: Some(of.id),
        permutation: Some(swap),
        speed_min: orbits.iter().map(|o| o.speed).fold(f64::INFINITY, f64::min),
        speed_max: orbits.iter().map(|o| o.speed).fold(f64::NEG_INFINITY, f64::max),
        stop_reason: match &of.stop_reason {
            // The condition fails on the image of the leg.
            StopReason::Inadmissible(check) => StopReason::Inadmissible(crate::orbit::Check {
                leg: check.leg.map(|leg| Leg::ALL[swap.map(leg.index())]),
                ..*check
            }),
            other => other.clone(),
        },
        orbits,
    }
}

/// Adds every image of every branch under the leg swaps that give a
/// distinct gait of the same model ([`Subspace::distinct_images`]) that
/// the tree has not found itself: the second hind-leg lead of a
/// half-bound seeded by homotopy, the other footfall orders of a gallop.
/// An image whose curve is already a branch is not added again.
fn add_images(model: &Model, branches: &mut Vec<Branch>, threads: usize) {
    let originals: Vec<(usize, Permutation)> = branches
        .iter()
        .filter(|b| b.mirror_of.is_none())
        .flat_map(|b| b.subspace.distinct_images().iter().map(move |&p| (b.id, p)))
        .filter(|&(id, p)| {
            // Already present: recorded as this branch's image, or the
            // curve of another branch passes through the image's middle.
            let recorded = branches
                .iter()
                .any(|c| c.mirror_of == Some(id) && c.permutation == Some(p));
            let b = &branches[id];
            let probe = b.orbits.get(b.orbits.len() / 2).map(|o| p.apply(&o.orbit));
            let walked = probe.is_some_and(|probe| {
                // (On the branch itself: the swap maps it to itself, as on a
                // stub that runs next to a more symmetric subspace.)
                branches.iter().any(|c| {
                    c.subspace == b.subspace && {
                        let curve: Vec<OrbitVector> = c.orbits.iter().map(|o| o.orbit).collect();
                        lies_on(&probe, &curve)
                    }
                })
            });
            !recorded && !walked
        })
        .collect();
    let images = parallel_map(&originals, threads, |&(id, p)| {
        let of = &branches[id];
        mirror_branch(model, 0, of, p, of.parent, None)
    });
    for mut image in images {
        if image.orbits.is_empty() || branches.len() >= MAX_BRANCHES + MAX_IMAGES {
            continue;
        }
        image.id = branches.len();
        branches.push(image);
    }
}

/// Most image branches added to an atlas beyond [`MAX_BRANCHES`].
const MAX_IMAGES: usize = 48;

/// How an atlas may be seeded.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Seeds {
    /// The in-place hop, or else by homotopy from the centred model.
    HopOrHomotopy,
    /// The in-place hop only: the centred model a homotopy starts from,
    /// which must not itself start a homotopy (no recursion).
    HopOnly,
}

fn build(model: &Model, options: &AtlasOptions, observer: &dyn Observer, seeds: Seeds) -> Result<Atlas, AtlasError> {
    let settings = Settings {
        min_speed: options.min_speed,
        max_speed: options.max_speed,
        ..Settings::default()
    };
    // Seeded by homotopy, the first half of the progress is the centred
    // model's atlas and the carrying, the second this model's tree.
    let tree_stage = Stage {
        whole: observer,
        span: (0.5, 1.0),
        prefix: "",
    };
    let (tasks, seeding, tree_observer): (_, _, &dyn Observer) = if crate::seed::has_vertical_hop(model) {
        (
            vertical_hop_tasks(model, &settings, observer)?,
            Seeding::default(),
            observer,
        )
    } else if seeds == Seeds::HopOnly {
        return Err(AtlasError::NoSeed(format!(
            "the centred model {:?} has no in-place hop to start from",
            model.params
        )));
    } else {
        let (tasks, seeding) = homotopy_tasks(model, options, &settings, observer)?;
        (tasks, seeding, &tree_stage)
    };
    let (mut atlas, roots) = grow_tree(model, options, &settings, tree_observer, tasks)?;
    atlas.seeding = seeding;
    // Root task groups are sample indices + 1.
    for (group, outcome) in roots {
        let Some(sample) = atlas.seeding.samples.get_mut(group - 1) else {
            continue;
        };
        match (&mut sample.outcome, outcome) {
            (CarryOutcome::Arrived { branches, .. }, RootOutcome::Branch(id)) => branches.push(id),
            (o @ CarryOutcome::Arrived { .. }, RootOutcome::Duplicate(id)) => {
                if matches!(o, CarryOutcome::Arrived { branches, .. } if branches.is_empty()) {
                    *o = CarryOutcome::OnBranch { branch: id };
                }
            }
            _ => {}
        }
    }
    for sample in &mut atlas.seeding.samples {
        if matches!(&sample.outcome, CarryOutcome::Arrived { branches, .. } if branches.is_empty()) {
            sample.outcome = CarryOutcome::NotFollowed;
        }
    }
    Ok(atlas)
}

/// What became of a root task of a homotopy group.
enum RootOutcome {
    Branch(usize),
    Duplicate(usize),
}

/// The root task of a model with an in-place vertical hop: the pronking
/// branch where it leaves the hop family.
fn vertical_hop_tasks(model: &Model, settings: &Settings, observer: &dyn Observer) -> Result<Vec<Task>, AtlasError> {
    observer.progress(&Progress {
        fraction: 0.0,
        current: "seed: vertical hop family".into(),
        orbits: 0,
    });
    // The root: the first branch point of the vertical hops whose pronking
    // daughter is time-reversal symmetric (the paper's PF, legs vertical
    // at the apex). Other pronking families (legs swung at the apex) also
    // branch off the hops; they are not followed.
    let seeds = crate::seed::find_seeds_with(model, observer).map_err(|e| match e {
        crate::seed::SeedError::Cancelled => AtlasError::Cancelled,
        crate::seed::SeedError::NotFound(m) => AtlasError::NoSeed(m),
    })?;
    let vertical = Breaking {
        from: Subspace::Vertical,
        into: Subspace::Pronking,
    };
    let root = seeds
        .iter()
        .filter_map(|seed| {
            let first = bifurcation::first_daughter_orbit(
                model,
                vertical,
                &seed.hop,
                &seed.direction,
                &bifurcation::DAUGHTER_STEPS,
            )?;
            let psi = crate::gait::symmetries(model, &first);
            psi.time_reversible.then_some(seed)
        })
        .next()
        .ok_or_else(|| AtlasError::NoSeed("no time-reversible pronking branch leaves the vertical hops".into()))?;
    // Start just on the backward side of the hop and continue forward
    // through it, so that the branch covers speed 0 (its backward half
    // is the mirror image of the forward one).
    let backward = -&root.direction;
    let start = bifurcation::first_daughter_orbit(model, vertical, &root.hop, &backward, &[0.05, 0.02])
        .filter(|o| o.speed() < 0.0 && o.speed() > settings.min_speed - 0.05)
        .or_else(|| {
            bifurcation::first_daughter_orbit(
                model,
                vertical,
                &root.hop,
                &root.direction,
                &bifurcation::DAUGHTER_STEPS,
            )
        })
        .ok_or_else(|| AtlasError::NoSeed("could not step onto the pronking branch".into()))?;
    let tasks = vec![Task {
        subspace: Subspace::Pronking,
        start,
        direction: root.direction.clone(),
        parent_subspace: None,
        parent_branch: None,
        from_bifurcation: None,
        origin: None,
        group: 0,
    }];
    Ok(tasks)
}

/// The root tasks of a model without a vertical hop (COM off centre, or
/// hind and front legs differing so that a vertical stance pitches): every
/// branch of the nearest fore-aft symmetric model (same parameters with
/// `lb = 0.5`, `kr = 1`) is sampled at several speeds and each sample is
/// carried to this model by parameter homotopy at fixed speed; each orbit
/// that arrives starts two branches (both directions in speed). Pronking
/// samples continue in the bounding subspace: hind = front is not
/// invariant here.
fn homotopy_tasks(
    model: &Model,
    options: &AtlasOptions,
    settings: &Settings,
    observer: &dyn Observer,
) -> Result<(Vec<Task>, Seeding), AtlasError> {
    let anchor_params = ModelParams {
        com_from_hind_hip: 0.5,
        stiffness_ratio: 1.0,
        ..model.params
    };
    if anchor_params == model.params {
        // A homotopy from the model to itself would seed nothing.
        return Err(AtlasError::NoSeed(
            "the model has no in-place hop, and it is its own centred model".into(),
        ));
    }
    let anchor = anchor_params.build().map_err(|e| AtlasError::NoSeed(e.to_string()))?;
    let anchor_stage = Stage {
        whole: observer,
        span: (0.0, 0.4),
        prefix: "centred model: ",
    };
    let anchor_atlas = build(&anchor, options, &anchor_stage, Seeds::HopOnly)?;
    observer.progress(&Progress {
        fraction: 0.4,
        current: "parameter homotopy from the symmetric model".into(),
        orbits: 0,
    });
    let mut samples: Vec<(Gait, Subspace, OrbitVector)> = Vec::new();
    for branch in anchor_atlas
        .branches
        .iter()
        .filter(|b| b.mirror_of.is_none() && b.orbits.len() > 2)
    {
        let subspace = if branch.subspace == Subspace::Pronking {
            Subspace::Bounding
        } else {
            branch.subspace
        };
        let n = branch.orbits.len();
        let picks = if branch.gait == Gait::PF { 8 } else { 3 };
        for k in 0..picks {
            let orbit = &branch.orbits[(2 * k + 1) * (n - 1) / (2 * picks)];
            if orbit.speed < settings.min_speed || orbit.speed > settings.max_speed {
                continue;
            }
            samples.push((orbit.gait, subspace, orbit.orbit));
        }
    }
    // At fixed speed first; where the orbit of that speed folds away, let
    // it drift along its family instead (any orbit of the family seeds it).
    let carried = parallel_map(&samples, options.threads, |(_, subspace, orbit)| {
        use crate::homotopy::{carry_holding, Hold};
        carry_holding(&anchor_params, &model.params, orbit, *subspace, Hold::Speed, observer).or_else(|e| match e {
            crate::homotopy::HomotopyError::Cancelled => Err(e),
            _ => carry_holding(&anchor_params, &model.params, orbit, *subspace, Hold::Nothing, observer),
        })
    });
    if observer.cancelled() {
        return Err(AtlasError::Cancelled);
    }
    let mut tasks = Vec::new();
    let mut report = Vec::new();
    for (index, ((gait, subspace, orbit), result)) in samples.iter().zip(carried).enumerate() {
        let outcome = match result {
            Err(crate::homotopy::HomotopyError::Vanished { reached, reason }) => {
                CarryOutcome::Vanished { reached, reason }
            }
            Err(other) => CarryOutcome::Vanished {
                reached: 0.0,
                reason: other.to_string(),
            },
            Ok(start) => {
                match crate::continuation::point(model, *subspace, start, &DVector::from_element(ORBIT_DIM, 0.0)) {
                    Err(e) => CarryOutcome::Vanished {
                        reached: 1.0,
                        reason: e.to_string(),
                    },
                    Ok(p) => {
                        for sign in [1.0, -1.0] {
                            tasks.push(Task {
                                subspace: *subspace,
                                start,
                                direction: &p.tangent * sign,
                                parent_subspace: None,
                                parent_branch: None,
                                from_bifurcation: None,
                                origin: None,
                                group: index + 1,
                            });
                        }
                        CarryOutcome::Arrived {
                            arrival_speed: start.speed(),
                            branches: Vec::new(),
                        }
                    }
                }
            }
        };
        report.push(CarriedSample {
            gait: *gait,
            speed: orbit.speed(),
            subspace: *subspace,
            outcome,
        });
    }
    if tasks.is_empty() {
        return Err(AtlasError::NoSeed(
            "no branch of the symmetric model could be carried to this model".into(),
        ));
    }
    Ok((
        tasks,
        Seeding {
            homotopy_from: Some(anchor_params),
            samples: report,
        },
    ))
}

/// Maps `f` over `items` on `threads` workers, keeping the order.
fn parallel_map<T: Sync, R: Send, F: Fn(&T) -> R + Sync>(items: &[T], threads: usize, f: F) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1).min(items.len().max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                results.lock().expect("no panics while holding the lock")[i] = Some(r);
            });
        }
    });
    results
        .into_inner()
        .expect("threads joined")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// Whether `orbit` lies on the polyline through `curve` (within 1e-2).
fn lies_on(orbit: &OrbitVector, curve: &[OrbitVector]) -> bool {
    let o = DVector::from_row_slice(&orbit.0);
    curve.windows(2).any(|w| {
        let a = DVector::from_row_slice(&w[0].0);
        let b = DVector::from_row_slice(&w[1].0);
        let ab = &b - &a;
        let t = ((&o - &a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
        (&o - &a - &ab * t).norm() < 1e-2
    })
}

/// A computed branch as a curve, for recognising a task that would walk a
/// branch already found.
struct Curve {
    branch: usize,
    subspace: Subspace,
    /// Homotopy group of a root branch (0 for daughters).
    group: usize,
    /// The continuation points (without the bifurcation point a daughter
    /// starts from, which also lies on its sibling).
    orbits: Vec<OrbitVector>,
}

impl Curve {
    fn of(branch: &Branch, group: usize) -> Curve {
        let skip = usize::from(branch.from_bifurcation.is_some());
        Curve {
            branch: branch.id,
            subspace: branch.subspace,
            group,
            orbits: branch.orbits.iter().skip(skip).map(|o| o.orbit).collect(),
        }
    }
}

/// The branch already found that `task` would walk again, if any: one in
/// the same subspace whose curve passes through the task's start (for a
/// homotopy root, one from another sample; both directions from one
/// sample start at the same orbit).
fn walked_before(curves: &[Curve], task: &Task) -> Option<usize> {
    // The start and its mirror images under the leg swaps that keep the
    // subspace (a homotopy sample can land on the mirror image of a
    // branch; a pitchfork daughter's mirror is a branch of its own).
    let swaps = task.subspace.distinct_images();
    let starts: Vec<OrbitVector> = std::iter::once(task.start)
        .chain(swaps.iter().map(|p| p.apply(&task.start)))
        .collect();
    curves
        .iter()
        .find(|c| {
            c.subspace == task.subspace
                && (task.group == 0 || c.group != task.group)
                && starts.iter().any(|s| lies_on(s, &c.orbits))
        })
        .map(|c| c.branch)
}

/// Records that the daughter `task` of a bifurcation point is the branch
/// `existing` (and, at a pitchfork, its mirror image) found before.
fn link_duplicate(bifurcations: &mut [Bifurcation], branches: &[Branch], task: &Task, existing: usize) {
    let Some(bif) = task.from_bifurcation else { return };
    let partner = branches
        .iter()
        .find(|b| b.mirror_of == Some(existing) || branches[existing].mirror_of == Some(b.id))
        .map(|b| b.id);
    let pitchfork = task.parent_subspace.is_some_and(|from| {
        (Breaking {
            from,
            into: task.subspace,
        })
        .mirror()
        .is_some()
    });
    let daughters = &mut bifurcations[bif].daughters;
    for id in std::iter::once(existing).chain(partner.filter(|_| pitchfork)) {
        if !daughters.contains(&id) {
            daughters.push(id);
        }
    }
}

/// Grows the tree from the root tasks: each generation's branches run in
/// parallel, are scanned for bifurcation points, and spawn the next.
fn grow_tree(
    model: &Model,
    options: &AtlasOptions,
    settings: &Settings,
    observer: &dyn Observer,
    mut tasks: Vec<Task>,
) -> Result<(Atlas, Vec<(usize, RootOutcome)>), AtlasError> {
    let settings = settings.clone();
    let mut roots: Vec<(usize, RootOutcome)> = Vec::new();
    let mut branches: Vec<Branch> = Vec::new();
    let mut bifurcations: Vec<Bifurcation> = Vec::new();
    let mut curves: Vec<Curve> = Vec::new();
    let mut orbit_count = 0;
    for generation in 0..MAX_GENERATIONS {
        if tasks.is_empty() || observer.cancelled() {
            break;
        }
        observer.progress(&Progress {
            fraction: generation as f64 / MAX_GENERATIONS as f64,
            current: format!("generation {} ({} branches)", generation + 1, tasks.len()),
            orbits: orbit_count,
        });
        // Tasks that would walk a branch of an earlier generation again are
        // dropped before running (their bifurcation point is linked to it).
        tasks.retain(|task| match walked_before(&curves, task) {
            Some(existing) => {
                link_duplicate(&mut bifurcations, &branches, task, existing);
                if task.group > 0 {
                    roots.push((task.group, RootOutcome::Duplicate(existing)));
                }
                false
            }
            None => true,
        });
        let results = run_parallel(model, &tasks, &settings, options.threads, observer);
        if observer.cancelled() {
            return Err(AtlasError::Cancelled);
        }
        let mut next = Vec::new();
        for (task, result) in tasks.iter().zip(results) {
            if branches.len() >= MAX_BRANCHES {
                break;
            }
            // Tasks of one generation can walk one branch: several homotopy
            // samples land on it, or two bifurcation points are its two
            // ends (the galloping branch from F reaches G). Keep the first.
            if let Some(existing) = walked_before(&curves, task) {
                link_duplicate(&mut bifurcations, &branches, task, existing);
                if task.group > 0 {
                    roots.push((task.group, RootOutcome::Duplicate(existing)));
                }
                continue;
            }
            let id = branches.len();
            if task.group > 0 {
                roots.push((task.group, RootOutcome::Branch(id)));
            }
            let branch = branch_from(model, id, task, &result.trace, None);
            orbit_count += branch.orbits.len();
            let gait = branch.gait;
            curves.push(Curve::of(&branch, task.group));
            branches.push(branch);
            // A pitchfork's second daughter is the mirror image of the
            // first: add it right after the branch it mirrors.
            if let (Some(bif), Some(parent_subspace)) = (task.from_bifurcation, task.parent_subspace) {
                if let Some(swap) = (Breaking {
                    from: parent_subspace,
                    into: task.subspace,
                })
                .mirror()
                {
                    let mirror_id = branches.len();
                    let mirror = mirror_branch(model, mirror_id, &branches[id], swap, branches[id].parent, Some(bif));
                    orbit_count += mirror.orbits.len();
                    curves.push(Curve::of(&mirror, 0));
                    branches.push(mirror);
                    bifurcations[bif].daughters.push(mirror_id);
                }
                bifurcations[bif].daughters.push(id);
            }
            for (located, daughter) in result.points {
                let bif_id = bifurcations.len();
                let base = paper_label(gait, located.breaking.into)
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("X{bif_id}"));
                let repeats = bifurcations
                    .iter()
                    .filter(|b: &&Bifurcation| b.label.starts_with(&base))
                    .count();
                let label = if repeats == 0 {
                    base
                } else {
                    format!("{base}{}", repeats + 1)
                };
                bifurcations.push(Bifurcation {
                    id: bif_id,
                    label,
                    speed: located.orbit.speed(),
                    on_branch: id,
                    into: located.breaking.into,
                    daughters: Vec::new(),
                    orbit: located.orbit,
                });
                let Some((first, direction)) = daughter else { continue };
                let mut signs = vec![1.0];
                if located.breaking.mirror().is_none() {
                    signs.push(-1.0);
                }
                for sign in signs {
                    let start = if sign > 0.0 {
                        Some(first)
                    } else {
                        bifurcation::first_daughter_orbit(
                            model,
                            located.breaking,
                            &located.orbit,
                            &(-&direction),
                            &bifurcation::DAUGHTER_STEPS,
                        )
                    };
                    if let Some(start) = start {
                        next.push(Task {
                            subspace: located.breaking.into,
                            start,
                            direction: &direction * sign,
                            parent_subspace: Some(located.breaking.from),
                            parent_branch: Some(id),
                            from_bifurcation: Some(bif_id),
                            origin: Some(located.orbit),
                            group: 0,
                        });
                    }
                }
            }
        }
        tasks = next;
    }
    add_images(model, &mut branches, options.threads);
    for b in &mut bifurcations {
        b.daughters.sort_unstable();
    }
    observer.progress(&Progress {
        fraction: 1.0,
        current: "done".into(),
        orbits: orbit_count,
    });
    Ok((
        Atlas {
            branches,
            bifurcations,
            seeding: Seeding::default(),
        },
        roots,
    ))
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    /// An orbit of `gait` at apex speed `speed` (the other numbers are
    /// not looked at by the helpers under test).
    fn orbit_at(speed: f64, gait: Gait) -> BranchOrbit {
        let mut u = [0.0; ORBIT_DIM];
        u[0] = speed;
        u[ORBIT_DIM - 1] = 1.0;
        let mut o = BranchOrbit::new(OrbitVector(u), speed, Vec::new(), false, 0.0);
        o.gait = gait;
        o
    }

    fn branch(orbits: Vec<BranchOrbit>) -> Branch {
        Branch {
            id: 0,
            gait: orbits[0].gait,
            gaits: vec![orbits[0].gait],
            subspace: Subspace::Bounding,
            parent: None,
            from_bifurcation: None,
            mirror_of: None,
            permutation: None,
            speed_min: orbits.iter().map(|o| o.speed).fold(f64::INFINITY, f64::min),
            speed_max: orbits.iter().map(|o| o.speed).fold(f64::NEG_INFINITY, f64::max),
            stop_reason: StopReason::MaxPoints,
            orbits,
        }
    }

    #[test]
    fn speed_folds_are_the_turning_points_and_ignore_wiggles() {
        let speeds = [1.0, 2.0, 3.0, 3.0 + 5e-7, 2.5, 2.0, 2.2, 4.0];
        let b = branch(speeds.iter().map(|&v| orbit_at(v, Gait::BG)).collect());
        let folds = b.speed_folds();
        assert_eq!(folds.len(), 2, "{folds:?}");
        assert_eq!((folds[0].index, folds[0].maximum), (3, true));
        assert_abs_diff_eq!(folds[0].speed, 3.0, epsilon = 1e-6);
        assert_eq!((folds[1].index, folds[1].maximum), (5, false));
        assert_abs_diff_eq!(folds[1].speed, 2.0);
        assert!(branch(vec![orbit_at(1.0, Gait::BG), orbit_at(1.0 + 1e-7, Gait::BG)])
            .speed_folds()
            .is_empty());
    }

    #[test]
    fn gait_intervals_merge_runs_over_branches() {
        let run = |gaits: &[(f64, Gait)]| branch(gaits.iter().map(|&(v, g)| orbit_at(v, g)).collect());
        let atlas = Atlas {
            branches: vec![
                run(&[(1.0, Gait::BG), (2.0, Gait::BG), (3.0, Gait::BE), (4.0, Gait::BG)]),
                run(&[(1.5, Gait::BG), (2.5, Gait::BG)]),
                run(&[(6.0, Gait::BG), (5.0, Gait::BG)]),
            ],
            bifurcations: Vec::new(),
            seeding: Seeding::default(),
        };
        assert_eq!(atlas.intervals(Gait::BG), vec![(1.0, 2.5), (4.0, 4.0), (5.0, 6.0)]);
        assert_eq!(atlas.intervals(Gait::BE), vec![(3.0, 3.0)]);
        assert!(atlas.intervals(Gait::GG).is_empty());
    }

    #[test]
    fn parallel_map_keeps_the_order_on_any_number_of_threads() {
        let items: Vec<usize> = (0..37).collect();
        for threads in [0, 1, 3, 64] {
            assert_eq!(
                parallel_map(&items, threads, |&i| i * i),
                items.iter().map(|i| i * i).collect::<Vec<_>>()
            );
        }
        assert!(parallel_map(&[] as &[usize], 4, |&i| i).is_empty());
    }

    #[test]
    fn lies_on_is_within_a_hundredth_of_the_polyline() {
        let at = |x: f64, y: f64| {
            let mut u = [0.0; ORBIT_DIM];
            u[0] = x;
            u[1] = y;
            OrbitVector(u)
        };
        let curve = [at(0.0, 0.0), at(1.0, 0.0), at(1.0, 1.0)];
        assert!(lies_on(&at(0.5, 0.005), &curve));
        assert!(lies_on(&at(1.005, 0.5), &curve));
        assert!(!lies_on(&at(0.5, 0.02), &curve));
        assert!(!lies_on(&at(-0.02, 0.0), &curve));
        assert!(!lies_on(&at(0.5, 0.0), &curve[..1]));
    }
}
