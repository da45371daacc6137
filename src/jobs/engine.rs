//! The computation behind a job: the [`Engine`] trait (tests substitute
//! engines whose timing they control) and [`CoreEngine`], the numerical
//! core, which keeps the atlases of centred models that seed off-centre
//! ones.

use super::*;
use gaitd_core::atlas::{centred, compute, compute_from};
use gaitd_core::design::{DesignError, DesignOutcome, DesignRequest};
use gaitd_core::gait::Subspace;
use gaitd_core::Stage;

/// The computation behind a job. The service uses [`CoreEngine`]; tests
/// can substitute an engine whose timing they control.
pub trait Engine: Send + Sync + 'static {
    /// The atlas of a model over apex speeds up to `max_speed` (at
    /// least); must return [`AtlasError::Cancelled`] soon after
    /// `observer.cancelled()` turns true.
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError>;
    /// The atlas of a model in the subspace `scope` only
    /// ([`AtlasOptions::scope`]): what answers a gait of that scope, as
    /// the whole atlas would, at a fraction of its cost. `Ok(None)`: the
    /// engine has no such atlas (the default), and a gait is answered
    /// from the whole atlas.
    fn targeted(
        &self,
        model: &Model,
        max_speed: f64,
        scope: Subspace,
        observer: &dyn Observer,
    ) -> Result<Option<Atlas>, AtlasError> {
        let _ = (model, max_speed, scope, observer);
        Ok(None)
    }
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
    /// The design a request asks for ([`gaitd_core::design::design`]); must
    /// return [`AtlasError::Cancelled`] (as [`DesignError::Atlas`]) soon
    /// after `observer.cancelled()` turns true.
    fn design(&self, request: &DesignRequest, observer: &dyn Observer) -> Result<DesignOutcome, DesignError> {
        gaitd_core::design::design(request, observer)
    }
}

/// The numerical core: [`gaitd_core::atlas::compute`], its targeted form
/// and [`Atlas::solve`]. The atlas of an off-centre model is seeded from
/// its centred model's atlas ([`gaitd_core::atlas::compute_from`]); the
/// last [`ANCHOR_CACHE`] of those are kept, so that the models of one
/// robot design (which share a centred model) compute it once.
#[derive(Debug, Default)]
pub struct CoreEngine {
    /// The settings of every atlas but its `max_speed` and scope, which
    /// each computation is given.
    pub options: AtlasOptions,
    anchors: Anchors,
}

/// How many atlases of centred models a [`CoreEngine`] keeps.
pub const ANCHOR_CACHE: usize = 4;

impl CoreEngine {
    /// An engine computing atlases with `options` (but their top speed
    /// and scope).
    pub fn new(options: AtlasOptions) -> Self {
        CoreEngine {
            options,
            anchors: Anchors::default(),
        }
    }

    fn compute(&self, model: &Model, options: &AtlasOptions, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        if gaitd_core::seed::has_vertical_hop(model) {
            return compute(model, options, observer);
        }
        let anchor = match self.anchors.find(&model.params, options) {
            Some(anchor) => anchor,
            None => {
                let centred_model = centred(&model.params)
                    .build()
                    .map_err(|e| AtlasError::NoSeed(e.to_string()))?;
                // The same span the core gives the centred atlas when it
                // computes it itself, so progress reads the same.
                let stage = Stage {
                    whole: observer,
                    span: (0.0, 0.4),
                    prefix: "centred model: ",
                };
                let anchor = Arc::new(compute(&centred_model, options, &stage)?);
                self.anchors.keep(anchor.clone());
                anchor
            }
        };
        compute_from(model, options, &anchor, observer)
    }
}

impl Engine for CoreEngine {
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        let options = AtlasOptions {
            max_speed,
            scope: None,
            ..self.options.clone()
        };
        self.compute(model, &options, observer)
    }

    fn targeted(
        &self,
        model: &Model,
        max_speed: f64,
        scope: Subspace,
        observer: &dyn Observer,
    ) -> Result<Option<Atlas>, AtlasError> {
        let options = AtlasOptions {
            max_speed,
            scope: Some(scope),
            ..self.options.clone()
        };
        self.compute(model, &options, observer).map(Some)
    }
}

/// The atlases of centred models kept by a [`CoreEngine`], most recently
/// used last, at most [`ANCHOR_CACHE`].
#[derive(Default)]
struct Anchors(Mutex<Vec<Arc<Atlas>>>);

impl Anchors {
    /// A kept atlas that can seed the atlas of `params` over `options`
    /// ([`Atlas::can_seed`]), marked as used.
    fn find(&self, params: &ModelParams, options: &AtlasOptions) -> Option<Arc<Atlas>> {
        let mut kept = lock(&self.0);
        let at = kept.iter().rposition(|a| a.can_seed(params, options).is_ok())?;
        let anchor = kept.remove(at);
        kept.push(anchor.clone());
        Some(anchor)
    }

    fn keep(&self, anchor: Arc<Atlas>) {
        let mut kept = lock(&self.0);
        if kept.len() >= ANCHOR_CACHE {
            kept.remove(0);
        }
        kept.push(anchor);
    }
}

impl std::fmt::Debug for Anchors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Anchors({} kept)", lock(&self.0).len())
    }
}
