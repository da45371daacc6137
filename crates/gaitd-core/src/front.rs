//! The front door: "gait G at apex speed V on the model with these
//! parameters", in one call that validates the request, chooses the
//! atlas's speed window, computes the atlas and solves on it, with one
//! error type.
//!
//! ```
//! use gaitd_core::{solve, Gait, ModelParams, Silent};
//!
//! let params = ModelParams::default(); // the paper's reference model
//! let solution = solve(&params, Gait::BG, 5.0, &Silent)?;
//! let orbit = &solution.orbit;
//! assert!((orbit.speed - 5.0).abs() < 1e-9);
//! assert!(orbit.max_abs_residual <= 1e-9);
//! # Ok::<(), gaitd_core::Error>(())
//! ```

use crate::atlas::WindowError;
use crate::atlas::{
    self, AtlasError, AtlasOptions, Solution, SolveError, ATLAS_SPEED_RANGE, DEFAULT_MAX_SPEED, SOLVE_SPEED_RANGE,
};
use crate::gait::Gait;
use crate::locus::{LocusError, RequestError};
use crate::model::{ModelParams, ParameterError};
use crate::observe::Observer;
use crate::orbit::OrbitInputError;
use crate::trajectory::TrajectoryError;

/// Everything the front door can refuse or fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A model parameter (or a quantity derived from them) is out of range.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// The requested apex speed is outside [`SOLVE_SPEED_RANGE`].
    /// `value` is the speed given, `range` the accepted (lowest, highest) apex speed.
    #[error("`speed` = {value:?} is out of range: must be finite and in [{}, {}]", .range.0, .range.1)]
    Speed {
        /// The speed given.
        value: f64,
        /// The accepted (lowest, highest) apex speed, [`SOLVE_SPEED_RANGE`].
        range: (f64, f64),
    },
    /// The atlas could not be computed (or the computation was cancelled).
    #[error(transparent)]
    Atlas(#[from] AtlasError),
    /// The gait does not exist at the speed, or the correction onto it
    /// failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// A speed window an atlas cannot be computed over.
    #[error(transparent)]
    Window(#[from] WindowError),
    /// A list of numbers that is not an orbit.
    #[error(transparent)]
    Orbit(#[from] OrbitInputError),
    /// A locus request refused, or a locus that could not be followed.
    #[error(transparent)]
    Locus(#[from] LocusError),
    /// A trajectory request refused, or a stride that could not be sampled.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
}

impl From<RequestError> for Error {
    fn from(e: RequestError) -> Self {
        Error::Locus(e.into())
    }
}

/// The highest apex speed the atlas is computed to for a request at
/// `speed`: the default window ([`DEFAULT_MAX_SPEED`]), or a little above
/// the speed asked for, at most the top of [`ATLAS_SPEED_RANGE`]. The one
/// rule for the command line, the library and the service.
pub fn speed_window(speed: f64) -> f64 {
    (speed + 1.0).clamp(DEFAULT_MAX_SPEED, ATLAS_SPEED_RANGE.1)
}

/// The targeted atlas that answers for `gait` ([`AtlasOptions::scope`]):
/// only the branches of the gait's subspace and of those it contains.
/// The answer is the whole atlas's (same orbits, same intervals), at a
/// fraction of its cost: a bound does not wait for the gallops.
pub fn scope_of(gait: Gait) -> Option<crate::gait::Subspace> {
    Some(gait.scope()).filter(|s| *s != crate::gait::Subspace::Full)
}

/// The orbit of `gait` at apex speed `speed` exactly on the model of
/// `params`: the most stable of [`atlas::Atlas::solve_all`] on the
/// targeted atlas of the gait ([`scope_of`]) computed to
/// [`speed_window`]`(speed)`. `observer` sees the atlas's
/// progress and can cancel it.
pub fn solve(params: &ModelParams, gait: Gait, speed: f64, observer: &dyn Observer) -> Result<Solution, Error> {
    let model = params.build()?;
    let speed = atlas::speed_within(speed, SOLVE_SPEED_RANGE).ok_or(Error::Speed {
        value: speed,
        range: SOLVE_SPEED_RANGE,
    })?;
    let options = AtlasOptions {
        max_speed: speed_window(speed),
        scope: scope_of(gait),
        ..AtlasOptions::default()
    };
    let atlas = atlas::compute(&model, &options, observer)?;
    Ok(atlas.solve(gait, speed)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::Silent;

    #[test]
    fn the_window_covers_the_speed_within_the_range() {
        assert_eq!(speed_window(2.0), 10.0);
        assert_eq!(speed_window(12.0), 13.0);
        assert_eq!(speed_window(19.5), 20.0);
    }

    #[test]
    fn bad_requests_are_refused_before_any_computation() {
        let bad = ModelParams {
            leg_stiffness: -1.0,
            ..ModelParams::default()
        };
        assert!(matches!(solve(&bad, Gait::BG, 5.0, &Silent), Err(Error::Parameter(e)) if e.field == "leg_stiffness"));
        for speed in [-1.0, 25.0, f64::NAN] {
            let e = solve(&ModelParams::default(), Gait::BG, speed, &Silent).unwrap_err();
            assert!(matches!(e, Error::Speed { .. }), "{e}");
            assert!(e.to_string().contains("`speed`"), "{e}");
        }
    }
}
