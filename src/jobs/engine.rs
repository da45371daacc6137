//! The computation behind a job: the [`Engine`] trait (tests substitute
//! engines whose timing they control) and [`CoreEngine`], the numerical
//! core.

use super::*;

/// The computation behind a job. The service uses [`CoreEngine`]; tests
/// can substitute an engine whose timing they control.
pub trait Engine: Send + Sync + 'static {
    /// The atlas of a model over apex speeds up to `max_speed` (at
    /// least); must return [`AtlasError::Cancelled`] soon after
    /// `observer.cancelled()` turns true.
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError>;
    /// Every orbit of `gait` at apex speed `speed` on the atlas's model,
    /// the first to lead the answer first ([`Atlas::solve_all`]).
    fn solve(&self, atlas: &Atlas, gait: Gait, speed: f64) -> Result<Vec<Solution>, SolveError> {
        atlas.solve_all(gait, speed)
    }
    /// The locus of a bifurcation point of `atlas` (the atlas of `model`);
    /// must return [`LocusError::Cancelled`] soon after
    /// `observer.cancelled()` turns true.
    fn locus(
        &self,
        model: &Model,
        atlas: &Atlas,
        request: &LocusRequest,
        observer: &dyn Observer,
    ) -> Result<Vec<Locus>, LocusError> {
        gaitd_core::locus::follow(model, atlas, request, observer)
    }
}

/// The numerical core: [`gaitd_core::atlas::compute`] and [`Atlas::solve`].
#[derive(Clone, Debug, Default)]
pub struct CoreEngine {
    /// The settings of every atlas but its `max_speed`, which each
    /// computation is given.
    pub options: AtlasOptions,
}

impl Engine for CoreEngine {
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        let options = AtlasOptions {
            max_speed,
            ..self.options.clone()
        };
        gaitd_core::atlas::compute(model, &options, observer)
    }
}
