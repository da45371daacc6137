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

/// A branch that ran back into a smaller subspace ends at a located
/// bifurcation point in that subspace within this of its last orbit (in
/// the 22-number layout; a branch ends its walk back within 0.02 of the
/// subspace, `continuation`; its last sample was 1.5e-3 to 1.4e-2 from the
/// point on the reference, lb = 0.4 and 0.6 models, the next point 0.5 or
/// more away).
pub(crate) const JOINED_NEAR_POINT: f64 = 0.05;

mod build;
mod dedup;
mod ends;
mod images;
mod query;
mod seeding;

use build::*;

/// Apex speeds an atlas's window may span: `0 <= min_speed < max_speed
/// <= 20` ([`AtlasOptions::validate`]).
pub const ATLAS_SPEED_RANGE: (f64, f64) = (0.0, 20.0);

/// The highest apex speed of the default window ([`AtlasOptions::default`]),
/// and the least window of [`crate::speed_window`].
pub const DEFAULT_MAX_SPEED: f64 = 10.0;

/// Settings of an atlas computation.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AtlasOptions {
    /// Lowest apex speed of interest (default 0).
    pub min_speed: f64,
    /// Highest apex speed of interest (default [`DEFAULT_MAX_SPEED`]).
    pub max_speed: f64,
    /// Worker threads for branches of one generation (default: all cores).
    pub threads: usize,
    /// A targeted atlas: only branches inside this subspace are followed,
    /// and only the bifurcation points that lead into it are located (for
    /// a gait, [`Gait::scope`]). Every gait that lives inside the
    /// scope gets the same orbits and intervals as in the whole atlas, at
    /// a fraction of the cost. `None` (default): every branch.
    pub scope: Option<Subspace>,
}

impl Default for AtlasOptions {
    fn default() -> Self {
        AtlasOptions {
            min_speed: ATLAS_SPEED_RANGE.0,
            max_speed: DEFAULT_MAX_SPEED,
            threads: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            scope: None,
        }
    }
}

/// A speed window an atlas cannot be computed over.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WindowError {
    /// An end of the window is not finite.
    #[error("speed window must be finite")]
    NotFinite {
        /// The window's lower end.
        min_speed: f64,
        /// The window's upper end.
        max_speed: f64,
    },
    /// The window is empty or leaves [`ATLAS_SPEED_RANGE`].
    #[error(
        "speed window [{min_speed}, {max_speed}] is out of range: need {} <= min_speed < max_speed <= {}",
        ATLAS_SPEED_RANGE.0,
        ATLAS_SPEED_RANGE.1
    )]
    OutOfRange {
        /// The window's lower end.
        min_speed: f64,
        /// The window's upper end.
        max_speed: f64,
    },
}

impl AtlasOptions {
    /// Whether branches in `subspace` are followed under [`Self::scope`].
    pub fn follows(&self, subspace: Subspace) -> bool {
        self.scope.map_or(true, |scope| scope.contains(subspace))
    }

    /// Checks the speed window against [`ATLAS_SPEED_RANGE`].
    pub fn validate(&self) -> Result<(), WindowError> {
        let (min_speed, max_speed) = (self.min_speed, self.max_speed);
        if !min_speed.is_finite() || !max_speed.is_finite() {
            return Err(WindowError::NotFinite { min_speed, max_speed });
        }
        let (lo, hi) = ATLAS_SPEED_RANGE;
        if !(lo..=hi).contains(&max_speed) || max_speed <= min_speed || min_speed < lo {
            return Err(WindowError::OutOfRange { min_speed, max_speed });
        }
        Ok(())
    }
}

/// One orbit of a branch, with what a client needs to pick it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BranchOrbit {
    /// The orbit's 22 numbers in the reference layout (MODEL.md §2).
    pub orbit: OrbitVector,
    /// Apex forward speed.
    pub speed: f64,
    /// Apex pitch rate.
    pub dphi: f64,
    /// Stride period T, in sqrt(l0/g).
    pub period: f64,
    /// Mean forward speed x(T) / T.
    pub mean_speed: f64,
    /// The gait of this orbit ([`crate::gait::classify`]: which legs are synchronised and the
    /// sign of dphi at the apex, MODEL.md §3); it can change along a branch.
    pub gait: Gait,
    /// Floquet multipliers (re, im) of the apex return map.
    pub multipliers: Vec<[f64; 2]>,
    /// Whether every non-trivial Floquet multiplier lies on or inside the unit circle (to
    /// 1e-6); `false` where the multipliers could not be computed.
    pub stable: bool,
    /// Largest modulus of the non-trivial multipliers (`None` where they
    /// could not be computed); smaller is more stable.
    pub spectral_radius: Option<f64>,
    /// Largest |residual| of the 22 (MODEL.md §2) under the integrator at its default
    /// tolerance: how nearly periodic the orbit is.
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
pub(crate) fn describe_with(orbit: &OrbitVector, lin: &Linearization) -> BranchOrbit {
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
    /// The branch's index in [`Atlas::branches`], the number `parent`, `mirror_of`,
    /// [`Bifurcation::on_branch`] and [`Solution::branch`] refer to it by.
    pub id: usize,
    /// The gait the branch is born as (that of its first orbit past the
    /// bifurcation point it starts from).
    pub gait: Gait,
    /// Every gait along the branch, in order of appearance: a branch can
    /// change gait without a bifurcation where dphi at the apex changes
    /// sign.
    pub gaits: Vec<Gait>,
    /// The symmetry subspace of the 22-number layout the branch was continued in (MODEL.md §4;
    /// for an image branch, that of the branch it mirrors).
    pub subspace: Subspace,
    /// The branch it bifurcates from, and the bifurcation point.
    pub parent: Option<usize>,
    /// Index in [`Atlas::bifurcations`] of the point on `parent` the branch grows from (its
    /// first orbit); `None` for a root branch (from the in-place hop or a homotopy sample) and
    /// for a leg-swap image added after the tree.
    pub from_bifurcation: Option<usize>,
    /// When the branch is the image of another under a leg permutation
    /// (`permutation`, an involution: it maps either branch to the other).
    pub mirror_of: Option<usize>,
    /// The leg swap that maps this branch to `mirror_of`.
    #[serde(default)]
    pub permutation: Option<Permutation>,
    /// Lowest apex speed of the branch's orbits, in sqrt(g l0).
    pub speed_min: f64,
    /// Highest apex speed of the branch's orbits, in sqrt(g l0).
    pub speed_max: f64,
    /// Why the continuation ended the branch where it did (an image branch keeps the reason of
    /// the branch it mirrors, with the leg mapped).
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
    /// Apex speed of the branch at the turning point, in sqrt(g l0).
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

    /// Whether `o` (an orbit of this branch) is a junction: an orbit of a
    /// gait whose subspace lies strictly inside the branch's (its
    /// bifurcation point on the parent, the orbit where it returns into
    /// the parent, or a located crossing of another subspace), where the
    /// branch's own gaits end ([`Atlas::intervals`]).
    pub fn is_junction(&self, o: &BranchOrbit) -> bool {
        let at = o.gait.subspace();
        at != self.subspace && self.subspace.contains(at)
    }
}

/// A bifurcation point on a branch.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Bifurcation {
    /// The point's index in [`Atlas::bifurcations`] (a daughter's
    /// [`Branch::from_bifurcation`]).
    pub id: usize,
    /// A letter (the paper's A-G where the point matches its table).
    pub label: String,
    /// Apex speed of the bifurcation orbit, in sqrt(g l0).
    pub speed: f64,
    /// Index in [`Atlas::branches`] of the branch the point lies on: its daughters' parent.
    pub on_branch: usize,
    /// Subspace of the daughters.
    pub into: Subspace,
    /// Indices in [`Atlas::branches`] of the branches grown from the point (ascending; a
    /// pitchfork's mirror-image daughter included), empty where none could be started.
    pub daughters: Vec<usize>,
    /// The located bifurcation orbit, on `on_branch`, where the test function of the breaking
    /// into `into` changes sign ([`crate::bifurcation`]).
    pub orbit: OrbitVector,
}

/// The atlas of one model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Atlas {
    /// The model it is the atlas of (in JSON: its parameters).
    #[serde(with = "model_as_params")]
    pub model: Model,
    /// The apex speed window it was computed over: `(min_speed,
    /// max_speed)` of its [`AtlasOptions`]. Its gaits are known within it
    /// only.
    pub window: (f64, f64),
    /// The scope it was computed in ([`AtlasOptions::scope`]): `None` for
    /// a whole atlas; a targeted one holds only the gaits of its scope.
    #[serde(default)]
    pub scope: Option<Subspace>,
    /// Every branch, indexed by [`Branch::id`]: the tree's branches generation by generation
    /// (a pitchfork's mirror daughter right after its sibling), then the leg-swap images.
    pub branches: Vec<Branch>,
    /// Every bifurcation point located on the branches, indexed by [`Bifurcation::id`].
    pub bifurcations: Vec<Bifurcation>,
    /// Where the atlas started.
    #[serde(default)]
    pub seeding: Seeding,
}

impl Atlas {
    /// Whether the atlas was computed up to apex speed `max_speed` at
    /// least: what it has not, it does not know of.
    pub fn covers(&self, max_speed: f64) -> bool {
        self.window.1 >= max_speed
    }

    /// Whether this atlas can seed the atlas of a model with parameters
    /// `params` over `options` ([`compute_from`]): it must be the atlas of
    /// [`centred`]`(params)`, over at least the window of `options`, and
    /// whole or of a scope that holds `options.scope`. The error says
    /// which condition fails.
    pub fn can_seed(&self, params: &ModelParams, options: &AtlasOptions) -> Result<(), &'static str> {
        if self.model.params != centred(params) {
            return Err("it is not the atlas of the model's centred model");
        }
        if self.window.0 > options.min_speed || self.window.1 < options.max_speed {
            return Err("its speed window does not cover the requested one");
        }
        let holds = match (self.scope, options.scope) {
            (None, _) => true,
            (Some(_), None) => false,
            (Some(a), Some(wanted)) => a.contains(wanted),
        };
        if holds {
            Ok(())
        } else {
            Err("its scope does not hold the requested one")
        }
    }
}

/// An atlas's model as the JSON of its parameters, built (and so
/// validated) when read back.
mod model_as_params {
    use super::{Model, ModelParams};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(model: &Model, serializer: S) -> Result<S::Ok, S::Error> {
        model.params.serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Model, D::Error> {
        ModelParams::deserialize(deserializer)?
            .build()
            .map_err(serde::de::Error::custom)
    }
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
    /// Its apex speed on the symmetric model, in sqrt(g l0): the speed it is carried at (it
    /// arrives at another only where it had to drift along its family).
    pub speed: f64,
    /// The subspace it was carried and then continued in (a pronking sample goes in the
    /// bounding subspace: off centre, hind = front is not invariant).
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
    Arrived {
        /// Apex speed of the orbit it arrived as, in sqrt(g l0).
        arrival_speed: f64,
        /// Indices in [`Atlas::branches`] of the branches it started.
        branches: Vec<usize>,
    },
    /// It arrived on a branch started by an earlier sample.
    OnBranch {
        /// Index in [`Atlas::branches`] of the branch it arrived on.
        branch: usize,
    },
    /// Its branch folded back or vanished on the way: `reached` is the
    /// fraction of the way to this model (0 = symmetric model).
    Vanished {
        /// The homotopy parameter reached, 0 (symmetric model) to 1 (this model).
        reached: f64,
        /// Why it stopped there (the last correction's failure).
        reason: String,
    },
    /// It arrived, but the atlas had reached its size limit.
    NotFollowed,
}

/// Why an atlas or a solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AtlasError {
    /// The tree could not be started: no branch point of pronking on the in-place hops, or
    /// (a model without the hop) no orbit of the centred model carried to it by homotopy
    /// (MODEL.md §4, "The seed"); the message says why.
    #[error("no in-place hop found for this model: {0}")]
    NoSeed(String),
    /// The observer asked to stop ([`Observer::cancelled`]).
    #[error("cancelled")]
    Cancelled,
    /// The centred model's atlas handed to [`compute_from`] cannot seed
    /// this one; the message says why.
    #[error("the seeding atlas does not fit: {0}")]
    Anchor(&'static str),
    /// The [`AtlasOptions`] are refused ([`AtlasOptions::validate`]); the message says why.
    #[error("invalid options: {0}")]
    Options(#[from] WindowError),
}

/// Why a solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// No two consecutive atlas orbits of `gait` bracket `speed`: the gait does not exist at
    /// that apex speed on this model.
    #[error("gait {gait} does not exist at apex speed {speed} for this model; {}", where_it_exists(.intervals))]
    GaitAbsent {
        /// The gait asked for.
        gait: Gait,
        /// The apex speed asked for, in sqrt(g l0).
        speed: f64,
        /// The apex speed intervals where the atlas has the gait ([`Atlas::intervals`]), empty
        /// if it has it nowhere.
        intervals: Vec<(f64, f64)>,
    },
    /// Atlas orbits of `gait` bracket `speed`, but no correction onto it at exactly that speed
    /// gave a periodic (1e-9), admissible orbit of the gait; `reason` is the last failure.
    #[error("the correction onto gait {gait} at speed {speed} failed: {reason}")]
    Failed {
        /// The gait asked for.
        gait: Gait,
        /// The apex speed asked for, in sqrt(g l0).
        speed: f64,
        /// The last correction's failure.
        reason: String,
    },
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
    /// The orbit, corrected to the requested apex speed exactly, with its gait, period,
    /// multipliers and residual.
    pub orbit: BranchOrbit,
    /// The atlas branch it was corrected from.
    pub branch: usize,
}

/// Computes the atlas of `model`.
///
/// A model with an in-place hop grows its tree from the hop. Any other
/// model is seeded from the atlas of its centred model ([`centred`]),
/// which is computed here first (the first 40 % of the progress) and
/// handed to [`compute_from`]; the centred model has the hop, so this
/// never recurses.
pub fn compute(model: &Model, options: &AtlasOptions, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
    options.validate()?;
    if crate::seed::has_vertical_hop(model) {
        return build(model, options, observer, None);
    }
    let anchor_params = centred(&model.params);
    if anchor_params == model.params {
        // A homotopy from the model to itself would seed nothing.
        return Err(AtlasError::NoSeed(
            "the model has no in-place hop, and it is its own centred model".into(),
        ));
    }
    let anchor = anchor_params.build().map_err(|e| AtlasError::NoSeed(e.to_string()))?;
    let stage = Stage {
        whole: observer,
        span: (0.0, 0.4),
        prefix: "centred model: ",
    };
    let anchor_atlas = build(&anchor, options, &stage, None)?;
    compute_from(model, options, &anchor_atlas, observer)
}

/// The fore-aft symmetric model an atlas of a model without an in-place
/// hop is seeded from: the same parameters with the COM centred (`lb =
/// 0.5`) and equal hind and front legs (`kr = 1`).
pub fn centred(params: &ModelParams) -> ModelParams {
    ModelParams {
        com_from_hind_hip: 0.5,
        stiffness_ratio: 1.0,
        ..*params
    }
}

/// The atlas of `model` seeded from `anchor`, the atlas of its centred
/// model computed by the caller (for one kept from an earlier request):
/// each branch of `anchor` is sampled and carried to `model` by homotopy.
/// A model with an in-place hop ignores `anchor`. `anchor` must be able
/// to seed it ([`Atlas::can_seed`]; [`AtlasError::Anchor`] otherwise).
pub fn compute_from(
    model: &Model,
    options: &AtlasOptions,
    anchor: &Atlas,
    observer: &dyn Observer,
) -> Result<Atlas, AtlasError> {
    options.validate()?;
    if crate::seed::has_vertical_hop(model) {
        return build(model, options, observer, None);
    }
    anchor.can_seed(&model.params, options).map_err(AtlasError::Anchor)?;
    build(model, options, observer, Some(anchor))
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

/// What a task produced, all of it on its worker: the walk, its orbits
/// described, the image a pitchfork daughter's mirror gives, and the
/// bifurcation points on it with the starts of their daughters. (Settling
/// it then only links it into the tree.)
struct TaskResult {
    trace: Trace,
    /// The branch's orbits described: for a daughter, its bifurcation
    /// point first (empty for a walk that was stopped).
    orbits: Vec<BranchOrbit>,
    /// For a pitchfork's daughter, the orbits of its mirror image (the
    /// second daughter), those periodic and admissible.
    mirrored: Option<Vec<BranchOrbit>>,
    points: Vec<FoundPoint>,
}

/// A bifurcation point a task located, with the starts of its daughters.
struct FoundPoint {
    located: Located,
    /// The first daughter's first orbit and direction, if one was found.
    daughter: Option<DaughterStart>,
    /// For a transcritical point, the first orbit the other way (minus
    /// the direction), if one was found.
    other_side: Option<OrbitVector>,
}

/// Most image branches added to an atlas beyond [`MAX_BRANCHES`].
const MAX_IMAGES: usize = 48;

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
    /// The branch closed on itself ([`StopReason::FoldBackToStart`]): it is
    /// the whole loop, whichever way a walk from one of its orbits goes.
    closed: bool,
    /// The continuation points (without the bifurcation point a daughter
    /// starts from, which also lies on its sibling).
    orbits: Vec<OrbitVector>,
}

impl Curve {
    /// The curve a root task's walk will settle as, before it is settled
    /// (a root branch's orbits are its walk's points).
    fn walked(task: &Task, trace: &Trace) -> Curve {
        Curve {
            branch: usize::MAX,
            subspace: task.subspace,
            group: task.group,
            closed: trace.stop == StopReason::FoldBackToStart,
            orbits: trace.points.iter().map(|p| p.orbit).collect(),
        }
    }

    fn of(branch: &Branch, group: usize) -> Curve {
        let skip = usize::from(branch.from_bifurcation.is_some());
        Curve {
            branch: branch.id,
            subspace: branch.subspace,
            group,
            closed: branch.stop_reason == StopReason::FoldBackToStart,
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
        // A pitch rate of the gait's sign (not a gait switch).
        u[crate::orbit::layout::DPHI] = match gait {
            Gait::PF => 0.0,
            Gait::BE | Gait::HE | Gait::FE | Gait::GE => -0.1,
            _ => 0.1,
        };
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
            model: Model::default(),
            window: (0.0, DEFAULT_MAX_SPEED),
            scope: None,
            branches: vec![
                run(&[(1.0, Gait::BG), (2.0, Gait::BG), (3.0, Gait::BE), (4.0, Gait::BG)]),
                run(&[(1.5, Gait::BG), (2.5, Gait::BG)]),
                run(&[(6.0, Gait::BG), (5.0, Gait::BG)]),
                run(&[(-0.2, Gait::PF), (-0.1, Gait::PF), (0.5, Gait::PF), (0.5, Gait::BE)]),
                run(&[(-0.3, Gait::HG), (-0.1, Gait::HG)]),
            ],
            bifurcations: Vec::new(),
            seeding: Seeding::default(),
        };
        // A run of one orbit has no width and is left out (BE's at 0.5
        // even though a junction with PF starts it there, on the fourth
        // branch); a run below 0 is clipped to the forward window (or left
        // out when it lies below).
        assert_eq!(atlas.intervals(Gait::BG), vec![(1.0, 2.5), (5.0, 6.0)]);
        assert!(atlas.intervals(Gait::BE).is_empty());
        assert_eq!(atlas.intervals(Gait::PF), vec![(0.0, 0.5)]);
        assert!(atlas.intervals(Gait::HG).is_empty());
        assert!(atlas.intervals(Gait::GG).is_empty());
        for gait in Gait::ALL {
            assert!(atlas.intervals(gait).iter().all(|&(a, b)| 0.0 <= a && a < b), "{gait}");
        }
        // A located gait switch (pitch rate zero) ends the runs of both
        // gaits it separates.
        let mut switch = orbit_at(2.5, Gait::BG);
        switch.orbit.0[crate::orbit::layout::DPHI] = 1e-12;
        let atlas = Atlas {
            branches: vec![branch(vec![
                orbit_at(1.0, Gait::BE),
                orbit_at(2.0, Gait::BE),
                switch,
                orbit_at(3.0, Gait::BG),
            ])],
            ..atlas
        };
        assert_eq!(atlas.intervals(Gait::BE), vec![(1.0, 2.5)]);
        assert_eq!(atlas.intervals(Gait::BG), vec![(2.5, 3.0)]);
        // A junction (an orbit of a more symmetric gait: pronking on a
        // bounding branch) ends the runs beside it at its speed, on both
        // sides, as a pitchfork's daughter's speed is extremal there; a
        // sample of another gait of the branch's own subspace does not.
        let atlas = Atlas {
            branches: vec![branch(vec![
                orbit_at(4.4, Gait::PF),
                orbit_at(4.3, Gait::BG),
                orbit_at(4.2, Gait::BG),
                orbit_at(4.35, Gait::BG),
                orbit_at(4.45, Gait::PF),
                orbit_at(4.41, Gait::BG),
                orbit_at(4.3, Gait::BG),
                orbit_at(4.0, Gait::BE),
                orbit_at(3.9, Gait::BE),
            ])],
            ..atlas
        };
        assert_eq!(atlas.intervals(Gait::BG), vec![(4.2, 4.45)]);
        assert_eq!(atlas.intervals(Gait::BE), vec![(3.9, 4.0)]);
        assert_eq!(atlas.intervals(Gait::PF), Vec::<(f64, f64)>::new());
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
    fn lies_on_is_within_a_hundredth_of_a_straight_polyline() {
        let at = |x: f64, y: f64| {
            let mut u = [0.0; ORBIT_DIM];
            u[0] = x;
            u[1] = y;
            OrbitVector::from(u)
        };
        let curve = [at(0.0, 0.0), at(1.0, 0.0), at(2.0, 0.0)];
        assert!(lies_on(&at(0.5, 0.005), &curve));
        assert!(lies_on(&at(1.5, -0.009), &curve));
        assert!(!lies_on(&at(0.5, 0.02), &curve));
        assert!(!lies_on(&at(-0.02, 0.0), &curve));
        assert!(!lies_on(&at(0.5, 0.0), &curve[..1]));
    }

    /// Long chords of a bending curve: the arc between two samples bows
    /// away from their chord, by about chord * turn / 8.
    #[test]
    fn lies_on_allows_for_the_bow_of_an_arc_between_long_chords() {
        let on_circle = |angle: f64| {
            let mut u = [0.0; ORBIT_DIM];
            u[0] = angle.cos();
            u[1] = angle.sin();
            OrbitVector::from(u)
        };
        // Samples 0.3 rad apart on the unit circle: chords of 0.3 that
        // bow 0.011 from the circle between them.
        let curve: Vec<_> = (0..6).map(|k| on_circle(0.3 * k as f64)).collect();
        assert!(lies_on(&on_circle(0.45), &curve));
        assert!(lies_on(&on_circle(1.25), &curve));
        // Off the circle by 0.05 it is not on the curve.
        let mut off = on_circle(0.45);
        off.0[0] *= 1.05;
        off.0[1] *= 1.05;
        assert!(!lies_on(&off, &curve));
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
