//! The answer to "this gait at this speed" on the command line
//! (`gaitd solve`, `gaitd trajectory`): the request's options, checked
//! ([`RequestArgs::resolve`]), and its orbits ([`answer`]): the cached
//! answer, else solved on the model's cached atlas, else solved on the
//! targeted atlas of the gait, computed with a progress bar; a new answer
//! is cached.

use gaitd_core::atlas::{AtlasOptions, BranchOrbit, SolveError};
use gaitd_core::gait::Gait;
use gaitd_core::model::Model;
use gaitd_core::robot::{Robot, Units};

use super::cache::{Cache, Source};
use super::{check_speed, check_speed_m_per_s, compute_with_progress, parse_model, parse_robot, CliError};
use gaitd_core::atlas::SOLVE_SPEED_RANGE;

/// The options that name a gait request.
#[derive(Debug, Clone, clap::Args)]
pub struct RequestArgs {
    /// Gait: PF, BG, BE, HG, HE, FG, FE, GG or GE.
    #[arg(long)]
    pub gait: String,
    /// Apex forward speed: in the model's units, sqrt(g L), or in m/s
    /// with --robot.
    #[arg(long, allow_hyphen_values = true)]
    pub speed: f64,
    /// Model parameters as JSON, or @FILE.
    #[arg(long, conflicts_with = "robot")]
    pub model: Option<String>,
    /// The robot in SI units as JSON (see `gaitd::robot::Robot`), or
    /// @FILE; speeds, times and lengths are then in SI.
    #[arg(long)]
    pub robot: Option<String>,
}

/// A checked request.
pub struct Request {
    pub gait: Gait,
    pub model: Model,
    pub robot: Option<Robot>,
    /// The robot's units, with a robot.
    pub units: Option<Units>,
    /// The apex speed in the model's units.
    pub speed: f64,
}

impl RequestArgs {
    /// Checks every option; an error names the option.
    pub fn resolve(&self) -> Result<Request, CliError> {
        let gait: Gait = self.gait.parse().map_err(|e| CliError::Input(format!("--gait: {e}")))?;
        let robot = self.robot.as_deref().map(parse_robot).transpose()?;
        let model = match &robot {
            Some(r) => {
                let params = r.to_params().map_err(|e| CliError::Input(format!("--robot: {e}")))?;
                params.build().map_err(|e| CliError::Input(format!("--robot: {e}")))?
            }
            None => parse_model(self.model.as_deref())?,
        };
        let units = robot.as_ref().map(|r| r.units(&model.params));
        let speed = match &units {
            Some(units) => check_speed_m_per_s(self.speed, units)?,
            None => check_speed(self.speed, SOLVE_SPEED_RANGE)?,
        };
        Ok(Request {
            gait,
            model,
            robot,
            units,
            speed,
        })
    }
}

/// One orbit of an answer.
pub struct Answered {
    pub orbit: BranchOrbit,
    /// The branch of the atlas it was solved on (`None` from a cached
    /// answer).
    pub branch: Option<usize>,
    /// Its id in the cache.
    pub id: Option<i64>,
}

/// Every orbit of the gait at the speed, most stable first.
pub struct Answer {
    pub orbits: Vec<Answered>,
    pub source: Source,
}

/// Answers `request` from `cache` if it can, else computes (and caches
/// the answer).
pub fn answer(request: &Request, cache: Option<&Cache>) -> Result<Answer, CliError> {
    let Request { gait, model, speed, .. } = request;
    let (gait, speed) = (*gait, *speed);
    let model_id = cache.map(|c| c.model(&model.params)).transpose()?;
    let cached = |c: &Cache, id: &str| -> Result<Option<Answer>, CliError> {
        let rows = c.answer(id, gait, speed)?;
        Ok((!rows.is_empty()).then(|| Answer {
            orbits: rows
                .into_iter()
                .map(|(id, orbit)| Answered {
                    orbit,
                    branch: None,
                    id: Some(id),
                })
                .collect(),
            source: Source::CachedAnswer,
        }))
    };
    let window = gaitd_core::speed_window(speed);
    let mut atlas = None;
    if let (Some(c), Some(id)) = (cache, model_id.as_deref()) {
        if let Some(found) = cached(c, id)? {
            return Ok(found);
        }
        atlas = c.atlas(id)?.filter(|a| a.covers(window));
    }
    let (atlas, source) = match atlas {
        Some(atlas) => (atlas, Source::CachedAtlas),
        None => {
            // The targeted atlas of the gait: the whole atlas's answer,
            // without the branches that cannot hold the gait.
            let options = AtlasOptions {
                max_speed: window,
                scope: gaitd_core::scope_of(gait),
                ..AtlasOptions::default()
            };
            (compute_with_progress(model, &options)?, Source::Computed)
        }
    };
    let solutions = atlas.solve_all(gait, speed).map_err(|e| {
        let message = match (&e, &request.units) {
            (SolveError::GaitAbsent { gait, speed, intervals }, Some(units)) => {
                gaitd_core::robot::absent_message(*gait, *speed, intervals, units)
            }
            _ => e.to_string(),
        };
        // What would move the gait's interval to the speed, if known.
        match gaitd_core::sensitivity::advice(&atlas, gait, speed) {
            Some(advice) if matches!(e, SolveError::GaitAbsent { .. }) => {
                CliError::Compute(format!("{message}. {}", advice.text(request.robot.as_ref())))
            }
            _ => CliError::Compute(message),
        }
    })?;
    // Only the cached atlas's branches are the model's branches.
    let on_cached_atlas = source == Source::CachedAtlas;
    let ids = match (cache, model_id.as_deref()) {
        (Some(c), Some(id)) => {
            let orbits: Vec<(Option<usize>, BranchOrbit)> = solutions
                .iter()
                .map(|s| (on_cached_atlas.then_some(s.branch), s.orbit.clone()))
                .collect();
            c.keep_answer(id, speed, &orbits)?.into_iter().map(Some).collect()
        }
        _ => vec![None; solutions.len()],
    };
    Ok(Answer {
        orbits: solutions
            .into_iter()
            .zip(ids)
            .map(|(s, id)| Answered {
                orbit: s.orbit,
                branch: Some(s.branch),
                id,
            })
            .collect(),
        source,
    })
}
