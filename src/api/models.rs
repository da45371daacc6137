//! Models: `POST /v1/models` (compute a model's whole atlas, or find it
//! stored), `GET /v1/models/{model_id}` (parameters and atlas status),
//! `GET /v1/models/{model_id}/branches` and
//! `GET /v1/models/{model_id}/bifurcations` (its loci are in
//! [`super::loci`]).
//!
//! A model is created by the first gait or atlas request that names it;
//! its id is the content address of its parameters
//! ([`crate::store::model_id`]).
//!
//! `POST /v1/models` takes the model as `POST /v1/gaits` does (`model`,
//! `robot` or neither, read by the same code: [`gaits::request_model`])
//! and answers the model's document (200, as `GET` renders it, in SI
//! units for a robot) once its whole atlas is stored, else a job
//! ([`Work::Atlas`]: 202 + `Location`) that computes it, shared by
//! identical requests in flight; an atlas that failed before is answered
//! with its failure at once. `Prefer: wait=N` is honoured as by
//! `POST /v1/gaits` ([`prefer`]).

use std::collections::{BTreeMap, HashMap};

use axum::extract::State;
use axum::http::{header, HeaderMap, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::ApiError;
use super::extract::{ApiJson, ApiPath, ApiQuery};
use super::gaits::{self, RequestModel};
use super::orbits::ScalingQuery;
use super::{jobs, links, prefer, AppState, Routes};
use crate::job::{JobStatus, Work};
use crate::store::{AtlasStatus, BranchRow, ModelRow};
use gaitd_core::atlas::CarriedSample;
use gaitd_core::continuation::StopReason;
use gaitd_core::gait::{Gait, Permutation, Subspace};
use gaitd_core::model::ModelParams;
use gaitd_core::orbit::layout::ORBIT_DIM;
use gaitd_core::robot::{self, Scaling, Units};

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::POST, "/v1/models", compute)
        .route(Method::GET, "/v1/models/{model_id}", show)
        .route(Method::GET, "/v1/models/{model_id}/branches", branches)
        .route(Method::GET, "/v1/models/{model_id}/bifurcations", bifurcations)
}

pub(super) async fn find_model(state: &AppState, id: &str) -> Result<ModelRow, ApiError> {
    state
        .store
        .model(id)
        .await?
        .ok_or_else(|| ApiError::not_found("model", id))
}

/// `GET /v1/models/{model_id}`.
#[derive(Debug, Serialize)]
struct ModelBody<'a> {
    id: &'a str,
    parameters: &'a ModelParams,
    created_at: &'a str,
    atlas: AtlasBody<'a>,
    links: ModelLinks,
    /// Only with a scaling.
    #[serde(skip_serializing_if = "Option::is_none")]
    si: Option<ModelSi>,
}

/// A model's atlas: its status and what it holds.
#[derive(Debug, Serialize)]
struct AtlasBody<'a> {
    /// `none`, `computing`, `ready` or `failed`.
    status: &'static str,
    error: Option<&'a str>,
    computed_at: Option<&'a str>,
    branches: usize,
    /// Where the atlas started: null for an in-place hop, else the
    /// centred model and each carried sample's outcome.
    homotopy_from: Option<&'a ModelParams>,
    homotopy_samples: Option<&'a [CarriedSample]>,
    /// Which gait at which apex speeds (null until the atlas is ready).
    gaits: Option<&'a BTreeMap<Gait, Vec<(f64, f64)>>>,
    /// What ends each interval of each gait and how it moves with each
    /// model parameter (null until the atlas is ready).
    ends: Option<BTreeMap<Gait, Vec<EndBody<'a>>>>,
}

/// One end of a gait's interval, with its sensitivities
/// ([`gaitd_core::sensitivity::IntervalEnd`]).
#[derive(Debug, Serialize)]
struct EndBody<'a> {
    /// The lower end of its interval (else the upper).
    lower: bool,
    /// Its apex speed (a fold's located speed).
    speed: f64,
    /// What it is: `fold`, `gait_switch` (into `detail`),
    /// `bifurcation_point` (`detail` its label), `branch_end`.
    kind: &'a gaitd_core::sensitivity::EndKind,
    /// d speed / d parameter in model units, by parameter name; null where
    /// this kind of end is not differentiated.
    derivatives: BTreeMap<&'static str, Option<f64>>,
}

/// One end of a gait's interval in a robot's SI terms.
#[derive(Debug, Serialize)]
struct EndSi {
    lower: bool,
    speed_m_per_s: f64,
    /// d speed [m/s] / d field [its SI unit], by robot field.
    derivatives: BTreeMap<&'static str, Option<f64>>,
    /// The unit each derivative is per.
    per: BTreeMap<&'static str, &'static str>,
}

#[derive(Debug, Serialize)]
struct ModelLinks {
    #[serde(rename = "self")]
    this: String,
    branches: String,
    bifurcations: String,
    loci: String,
}

/// A model's gaits in a scaling's SI units.
#[derive(Debug, Serialize)]
struct ModelSi {
    gaits_m_per_s: Option<BTreeMap<Gait, Vec<(f64, f64)>>>,
    /// The ends of `atlas.ends` in m/s, their derivatives per unit of the
    /// robot's fields (the robot of the scaling and the model).
    ends_m_per_s: Option<BTreeMap<Gait, Vec<EndSi>>>,
    units: Units,
    scaling: Scaling,
}

async fn show(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<ScalingQuery>,
) -> Result<Response, ApiError> {
    model_response(&state, &id, query.scaling()?).await
}

/// The model's document ([`ModelBody`]), in SI units too with a scaling:
/// the answer of `GET /v1/models/{model_id}`, and of `POST /v1/models`
/// once the atlas is stored.
async fn model_response(state: &AppState, id: &str, scaling: Option<Scaling>) -> Result<Response, ApiError> {
    let model = find_model(state, id).await?;
    let status = match model.atlas_status {
        AtlasStatus::Ready => "ready",
        _ if state.jobs.model_busy(id) => "computing",
        AtlasStatus::Failed => "failed",
        AtlasStatus::None => "none",
    };
    let branch_count = state.store.branches(id).await?.len();
    // Which gait at which apex speeds (null until the atlas is ready); with
    // a scaling, the same in m/s under `si`.
    let atlas = match model.atlas_status {
        AtlasStatus::Ready => state.jobs.ready_atlas(id).await?,
        _ => None,
    };
    let gaits = atlas.as_ref().map(|atlas| atlas.gait_intervals());
    let ends = match atlas {
        Some(atlas) => Some(interval_ends(state, id, atlas).await?),
        None => None,
    };
    let mut links = ModelLinks {
        this: links::model(&model.id),
        branches: links::branches(&model.id),
        bifurcations: links::bifurcations(&model.id),
        loci: links::loci(&model.id),
    };
    // With a scaling, the gaits' speeds in m/s under `si`.
    let si = scaling.map(|scaling| {
        let units = scaling.units_of(&model.params);
        let gaits_m_per_s = gaits.as_ref().map(|gaits| {
            gaits
                .iter()
                .map(|(gait, intervals)| (*gait, robot::intervals_m_per_s(intervals, &units)))
                .collect()
        });
        links.this = links::scaled(&links::model(&model.id), &scaling);
        let torso = scaling.leg_length_m / model.params.leg_length;
        let robot = robot::Robot::from_params(&model.params, scaling.mass_kg, torso, scaling.gravity);
        let ends_m_per_s = ends.as_ref().map(|ends| {
            let mut by_gait: BTreeMap<Gait, Vec<EndSi>> = BTreeMap::new();
            for end in ends.iter() {
                let si = gaitd_core::sensitivity::derivatives_si(&end.derivatives, &model.params, &robot);
                by_gait.entry(end.gait).or_default().push(EndSi {
                    lower: end.lower,
                    speed_m_per_s: end.speed * units.speed,
                    derivatives: si.iter().map(|&(f, d, _)| (f, d)).collect(),
                    per: si.iter().map(|&(f, _, u)| (f, u)).collect(),
                });
            }
            by_gait
        });
        ModelSi {
            gaits_m_per_s,
            ends_m_per_s,
            units,
            scaling,
        }
    });
    let seeding = model.atlas_seeding.as_ref();
    let body = ModelBody {
        id: &model.id,
        parameters: &model.params,
        created_at: &model.created_at,
        atlas: AtlasBody {
            status,
            error: model.atlas_error.as_deref(),
            computed_at: model.atlas_at.as_deref(),
            branches: branch_count,
            homotopy_from: seeding.and_then(|s| s.homotopy_from.as_ref()),
            homotopy_samples: seeding.map(|s| s.samples.as_slice()),
            gaits: gaits.as_ref(),
            ends: ends.as_ref().map(|ends| {
                let mut by_gait: BTreeMap<Gait, Vec<EndBody>> = BTreeMap::new();
                for end in ends.iter() {
                    by_gait.entry(end.gait).or_default().push(EndBody {
                        lower: end.lower,
                        speed: end.speed,
                        kind: &end.kind,
                        derivatives: end.derivatives.iter().map(|&(p, d)| (p.name(), d)).collect(),
                    });
                }
                by_gait
            }),
        },
        links,
        si,
    };
    Ok(Json(body).into_response())
}

/// The ends of every gait's intervals on a model's atlas, with their
/// sensitivities: from the state's cache, or computed on an evaluation
/// slot (a fold's location and a few Jacobians per end) and kept.
async fn interval_ends(
    state: &AppState,
    id: &str,
    atlas: std::sync::Arc<gaitd_core::Atlas>,
) -> Result<std::sync::Arc<Vec<gaitd_core::sensitivity::IntervalEnd>>, ApiError> {
    let cached = state
        .interval_ends
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .get(id)
        .cloned();
    if let Some(ends) = cached {
        return Ok(ends);
    }
    let ends = state
        .evaluate(move || {
            let gaits: Vec<Gait> = atlas.gait_intervals().into_keys().collect();
            gaits
                .into_iter()
                .flat_map(|g| gaitd_core::sensitivity::interval_ends(&atlas, g))
                .collect::<Vec<_>>()
        })
        .await?;
    let ends = std::sync::Arc::new(ends);
    state
        .interval_ends
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .put(id.to_string(), ends.clone());
    Ok(ends)
}

/// `POST /v1/models`: the model, as `POST /v1/gaits` takes it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AtlasRequest {
    /// Overrides of the reference parameters; not with `robot`.
    #[serde(default, deserialize_with = "super::extract::present")]
    model: Option<Value>,
    /// A robot in SI units; not with `model`.
    #[serde(default, deserialize_with = "super::extract::present")]
    robot: Option<Value>,
}

async fn compute(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiJson(request): ApiJson<AtlasRequest>,
) -> Result<Response, ApiError> {
    let RequestModel { params, robot } = gaits::request_model(request.model, request.robot)?;
    // A robot's answers are in its SI units, as `GET` with its scaling.
    let scaling = robot.map(|(robot, _)| robot.scaling());
    // A stored atlas (or its failure) needs no write, so it is served from
    // a database that refuses writes.
    let model_id = crate::store::model_id(&params);
    if let Some(answer) = known_atlas(&state, &model_id, scaling).await? {
        return Ok(answer);
    }
    // The job's row and its model's are written together by the submit;
    // a request refused (queue full) writes neither.
    let mut job = state.jobs.submit(&model_id, params, Work::Atlas).await?;
    // `Prefer: wait=N`: the model itself if the job ends within N s (or
    // the atlas's failure).
    let wait = prefer::wait(&headers);
    if let Some(wait) = wait {
        if let Some(ended) = state.jobs.wait(&job.id, wait).await? {
            if !matches!(ended.status, JobStatus::Queued | JobStatus::Running) {
                let answer = match known_atlas(&state, &model_id, scaling).await {
                    Ok(Some(answer)) => Some(answer),
                    Err(e) => Some(e.into_response()),
                    Ok(None) => ended
                        .error
                        .as_ref()
                        .map(|failure| ApiError::from_failure(failure, &model_id).into_response()),
                };
                if let Some(mut answer) = answer {
                    answer.headers_mut().extend([prefer::applied(wait)]);
                    return Ok(answer);
                }
            }
            job = ended;
        }
    }
    let (location, body) = match &scaling {
        None => (links::job(&job.id), jobs::job_body(&job)),
        Some(scaling) => (
            links::scaled(&links::job(&job.id), scaling),
            jobs::scaled_job_body(&job, &params, scaling),
        ),
    };
    let mut response = (StatusCode::ACCEPTED, [(header::LOCATION, location)], Json(body)).into_response();
    response.headers_mut().extend(wait.map(prefer::applied));
    Ok(response)
}

/// The answer the store has for the model's atlas now, without a job:
/// the model's document (200) once its whole atlas is stored and reaches
/// the service's least window, or the atlas's failure (this atlas
/// version); `None` when it takes a job.
async fn known_atlas(state: &AppState, model_id: &str, scaling: Option<Scaling>) -> Result<Option<Response>, ApiError> {
    let window = state.jobs.atlas_window(&Work::Atlas);
    if let Some(atlas) = state.jobs.ready_atlas(model_id).await? {
        if atlas.covers(window) {
            return model_response(state, model_id, scaling).await.map(Some);
        }
    }
    if let Some(failure) = state.jobs.atlas_failure(model_id).await? {
        return Err(ApiError::from_failure(&failure, model_id));
    }
    Ok(None)
}

/// Public branch ids by atlas index.
pub(super) fn branch_ids(rows: &[BranchRow]) -> HashMap<usize, i64> {
    rows.iter().map(|b| (b.branch.id, b.id)).collect()
}

/// The JSON of a branch without its orbits.
#[derive(Debug, Serialize)]
pub(super) struct BranchSummary<'a> {
    id: i64,
    model_id: &'a str,
    index: usize,
    gait: Gait,
    gaits: &'a [Gait],
    subspace: Subspace,
    /// Public ids (null for none).
    parent: Option<i64>,
    from_bifurcation_index: Option<usize>,
    mirror_of: Option<i64>,
    permutation: Option<Permutation>,
    speed_min: f64,
    speed_max: f64,
    stop_reason: &'a StopReason,
    orbit_count: i64,
    links: BranchLinks,
}

#[derive(Debug, Serialize)]
struct BranchLinks {
    #[serde(rename = "self")]
    this: String,
    model: String,
}

/// A branch's [`BranchSummary`]; `ids` are the public ids of the model's
/// branches by atlas index.
pub(super) fn branch_summary<'a>(row: &'a BranchRow, ids: &HashMap<usize, i64>) -> BranchSummary<'a> {
    let id_of = |index: Option<usize>| index.and_then(|i| ids.get(&i).copied());
    let b = &row.branch;
    BranchSummary {
        id: row.id,
        model_id: &row.model_id,
        index: b.id,
        gait: b.gait,
        gaits: &b.gaits,
        subspace: b.subspace,
        parent: id_of(b.parent),
        from_bifurcation_index: b.from_bifurcation,
        mirror_of: id_of(b.mirror_of),
        permutation: b.permutation,
        speed_min: b.speed_min,
        speed_max: b.speed_max,
        stop_reason: &b.stop_reason,
        orbit_count: row.orbit_count,
        links: BranchLinks {
            this: links::branch(row.id),
            model: links::model(&row.model_id),
        },
    }
}

/// `GET /v1/models/{model_id}/branches`.
#[derive(Debug, Serialize)]
struct BranchList<'a> {
    model_id: &'a str,
    branches: Vec<BranchSummary<'a>>,
}

async fn branches(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Response, ApiError> {
    find_model(&state, &id).await?;
    let rows = state.store.branches(&id).await?;
    let ids = branch_ids(&rows);
    let branches = rows.iter().map(|b| branch_summary(b, &ids)).collect();
    Ok(Json(BranchList {
        model_id: &id,
        branches,
    })
    .into_response())
}

/// `GET /v1/models/{model_id}/bifurcations`.
#[derive(Debug, Serialize)]
struct BifurcationList<'a> {
    model_id: &'a str,
    bifurcations: Vec<BifurcationBody<'a>>,
}

/// A bifurcation point, with the public ids of its branches.
#[derive(Debug, Serialize)]
struct BifurcationBody<'a> {
    id: i64,
    index: usize,
    label: &'a str,
    speed: f64,
    on_branch: Option<i64>,
    into: Subspace,
    daughters: Vec<i64>,
    orbit: [f64; ORBIT_DIM],
}

async fn bifurcations(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Response, ApiError> {
    find_model(&state, &id).await?;
    let ids = branch_ids(&state.store.branches(&id).await?);
    let rows = state.store.bifurcations(&id).await?;
    let bifurcations = rows
        .iter()
        .map(|row| {
            let b = &row.bifurcation;
            BifurcationBody {
                id: row.id,
                index: b.id,
                label: &b.label,
                speed: b.speed,
                on_branch: ids.get(&b.on_branch).copied(),
                into: b.into,
                daughters: b.daughters.iter().filter_map(|d| ids.get(d).copied()).collect(),
                orbit: *b.orbit.as_array(),
            }
        })
        .collect();
    Ok(Json(BifurcationList {
        model_id: &id,
        bifurcations,
    })
    .into_response())
}
