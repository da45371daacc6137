//! Pseudo-arclength continuation of a branch of orbits (Keller 1977;
//! Allgower & Georg, *Numerical Continuation Methods*, ch. 2), and the
//! observer trait through which progress, new orbits and bifurcations are
//! reported to whoever drives the computation (the CLI's progress bar, the
//! service's job progress).

use serde::{Deserialize, Serialize};

use crate::atlas::BranchOrbit;
use crate::integrate::Dop853;
use crate::model::Model;
use crate::orbit::jacobian::linearize;
use crate::orbit::stride::{max_abs, StrideError};
use crate::orbit::OrbitVector;

/// Progress of a long computation.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Progress {
    /// Estimated fraction done, 0..=1.
    pub fraction: f64,
    /// What is being computed now (e.g. "branch 3 (HG)").
    pub current: String,
    /// Orbits computed so far.
    pub orbits: usize,
}

/// Receives progress from continuation and atlas building. All methods
/// have defaults; `cancelled` returning true stops the work.
pub trait Observer: Sync {
    fn progress(&self, _progress: &Progress) {}
    fn cancelled(&self) -> bool {
        false
    }
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// Why a branch ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "detail")]
pub enum StopReason {
    /// The apex speed left the window.
    SpeedLimit,
    /// The branch closed on itself.
    FoldBackToStart,
    /// A leg's stance crossed the apex section or the event pattern broke.
    EventOrderChanged(String),
    /// A stance leg became longer than its rest length.
    NonPhysical(String),
    /// The step size fell below the minimum.
    StepBelowMinimum(String),
    /// The branch returned into a more symmetric subspace (joined its
    /// parent gait).
    JoinedParent(String),
    /// The point budget of a branch was used up.
    MaxPoints,
    Cancelled,
}

/// Describes a converged orbit: speeds, gait, multipliers.
pub fn describe(model: &Model, orbit: &OrbitVector) -> Result<BranchOrbit, StrideError> {
    let solver = Dop853::default();
    let lin = linearize(model, &solver, &orbit.0)?;
    let floquet = crate::orbit::floquet::multipliers(&lin.jacobian);
    Ok(BranchOrbit {
        orbit: *orbit,
        speed: orbit.speed(),
        dphi: orbit.pitch_rate(),
        period: orbit.period(),
        mean_speed: lin.final_x / orbit.period(),
        gait: crate::gait::classify(orbit),
        multipliers: floquet.as_ref().map(|f| f.multipliers.clone()).unwrap_or_default(),
        stable: floquet.as_ref().map(|f| f.stable).unwrap_or(false),
        max_abs_residual: max_abs(lin.residual.as_slice()),
    })
}
