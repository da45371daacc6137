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

mod build;
mod dedup;
mod images;
mod query;
mod seeding;

use build::*;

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
    let lin = linearize(model, &Dop853::default(), orbit.as_array())?;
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

/// What became of a root task of a homotopy group.
enum RootOutcome {
    Branch(usize),
    Duplicate(usize),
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

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::dedup::lies_on;

    use super::*;

    /// An orbit of `gait` at apex speed `speed` (the other numbers are
    /// not looked at by the helpers under test).
    fn orbit_at(speed: f64, gait: Gait) -> BranchOrbit {
        let mut u = [0.0; ORBIT_DIM];
        u[0] = speed;
        u[ORBIT_DIM - 1] = 1.0;
        let mut o = BranchOrbit::new(OrbitVector::from(u), speed, Vec::new(), false, 0.0);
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
            OrbitVector::from(u)
        };
        let curve = [at(0.0, 0.0), at(1.0, 0.0), at(1.0, 1.0)];
        assert!(lies_on(&at(0.5, 0.005), &curve));
        assert!(lies_on(&at(1.005, 0.5), &curve));
        assert!(!lies_on(&at(0.5, 0.02), &curve));
        assert!(!lies_on(&at(-0.02, 0.0), &curve));
        assert!(!lies_on(&at(0.5, 0.0), &curve[..1]));
    }

    #[test]
    fn same_orbit_compares_within_1e7_with_event_times_modulo_the_period() {
        use crate::orbit::layout::{touchdown, PERIOD};
        let mut u = [0.0; ORBIT_DIM];
        for (i, v) in u.iter_mut().enumerate() {
            *v = 0.01 * i as f64;
        }
        u[PERIOD] = 1.0;
        u[touchdown(0)] = 0.9;
        let a = OrbitVector::from(u);
        let mut near = a;
        near.0[2] += 0.9e-7;
        assert!(query::same_orbit(&a, &near));
        let mut far = a;
        far.0[2] += 2e-7;
        assert!(!query::same_orbit(&a, &far));
        // A touchdown one period earlier is the same event.
        let mut shifted = a;
        shifted.0[touchdown(0)] -= 1.0;
        assert!(query::same_orbit(&a, &shifted));
        let mut longer = a;
        longer.0[PERIOD] += 2e-7;
        assert!(!query::same_orbit(&a, &longer));
    }
}
