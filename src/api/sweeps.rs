//! Design sweeps: `POST /v1/sweeps` ("the atlases of these models around
//! a base model: which gaits exist where on each"), `GET /v1/sweeps/{id}`
//! (progress and the table so far, JSON or CSV with `format=csv`) and
//! `POST /v1/sweeps/{id}/cancel`.
//!
//! A request names the base model as `POST /v1/models` does (`model`, or
//! the reference model without one) and the points: a `grid`
//! (`{"name": [min, max, samples]}` over any model parameters, every
//! combination) or a list of `points` (objects of parameters that replace
//! the base's), at most [`gaitd_core::sweep::MAX_POINTS`], every one a
//! valid model (a refusal names the field). Each point is an atlas job on
//! the queue ([`crate::jobs`]' sweeps); the answer is 202 with `Location`
//! while any point is computing, else 200. The same points again are the
//! same sweep.

use axum::extract::State;
use axum::http::{header, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::ApiError;
use super::extract::{csv_response, ApiJson, ApiPath, ApiQuery, TableQuery};
use super::gaits::model_params;
use super::{links, AppState, Routes};
use crate::jobs::{SweepPoint, SweepView};
use gaitd_core::sweep::{GaitSummary, SweepError};

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::POST, "/v1/sweeps", create)
        .route(Method::GET, "/v1/sweeps/{sweep_id}", show)
        .route(Method::POST, "/v1/sweeps/{sweep_id}/cancel", cancel)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepBody {
    #[serde(default, deserialize_with = "super::extract::present")]
    model: Option<Value>,
    /// `{"name": [min, max, samples], ...}`.
    #[serde(default, deserialize_with = "super::extract::present")]
    grid: Option<Value>,
    /// `[{"name": value, ...}, ...]`.
    #[serde(default, deserialize_with = "super::extract::present")]
    points: Option<Value>,
}

/// Whether `name` is a model parameter the schema allows, by name or symbol.
fn known_parameter(name: &str) -> bool {
    name.parse::<gaitd_core::locus::Parameter>().is_ok()
}

/// A refusal of the core's as a problem naming its field: a 422 where the
/// part at fault is one the schema allows (a known parameter with three
/// numbers, or a number; a point that is not a valid model; too many
/// grid points), as for every rule the schema cannot state, else a 400.
fn refusal(e: SweepError, grid: Option<&serde_json::Map<String, Value>>) -> ApiError {
    let SweepError::Request { field, problem } = e else {
        return ApiError::Internal(anyhow::anyhow!("a sweep request check was cancelled"));
    };
    let allowed = match problem.split_once("must be ") {
        Some((_, allowed)) => allowed.to_string(),
        None => "see the detail".to_string(),
    };
    let triple = |v: &Value| {
        v.as_array()
            .is_some_and(|a| a.len() == 3 && a.iter().all(Value::is_number))
    };
    let semantic = if field.starts_with("grid (point") {
        true
    } else if let Some(name) = field.strip_prefix("grid.") {
        known_parameter(name) && grid.and_then(|g| g.get(name)).is_some_and(triple)
    } else if field == "grid" {
        // Too many points from valid entries; an empty grid is the schema's.
        grid.is_some_and(|g| !g.is_empty() && g.iter().all(|(n, v)| known_parameter(n) && triple(v)))
    } else if let Some((_, name)) = field.split_once("].") {
        // `points[i].name`: a known parameter with a number that makes no
        // valid model.
        known_parameter(name) && !problem.starts_with("is not") && !problem.contains("is not a number")
    } else {
        false
    };
    if semantic {
        ApiError::inconsistent(field, problem, allowed)
    } else {
        ApiError::invalid(field, problem, allowed)
    }
}

/// The base model, the points, and the request as normalised.
fn resolve(
    body: SweepBody,
) -> Result<
    (
        gaitd_core::model::ModelParams,
        Vec<gaitd_core::model::ModelParams>,
        Value,
    ),
    ApiError,
> {
    let SweepBody { model, grid, points } = body;
    let base = model_params(model.as_ref()).map_err(ApiError::several)?;
    match (grid, points) {
        (Some(_), Some(_)) => Err(ApiError::ConflictingFields {
            fields: vec!["grid", "points"],
            detail:
                "give either `grid` (every combination of parameter values) or `points` (a list of models), not both"
                    .into(),
        }),
        (None, None) => Err(ApiError::invalid(
            "grid",
            "is missing, and so is `points`",
            "`grid`: {\"name\": [min, max, samples], ...}, or `points`: [{\"name\": value, ...}, ...]",
        )),
        (Some(grid), None) => {
            let Some(over) = grid.as_object() else {
                return Err(ApiError::invalid(
                    "grid",
                    "is not a JSON object",
                    "an object of model parameters, each [min, max, samples]",
                ));
            };
            let points = gaitd_core::sweep::grid(&base, over).map_err(|e| refusal(e, Some(over)))?;
            Ok((base, points, serde_json::json!({ "grid": grid })))
        }
        (None, Some(list)) => {
            let Some(items) = list.as_array() else {
                return Err(ApiError::invalid(
                    "points",
                    "is not a JSON array",
                    "an array of objects of model parameters",
                ));
            };
            let points = gaitd_core::sweep::list(&base, items).map_err(|e| refusal(e, None))?;
            Ok((base, points, serde_json::json!({ "points": list })))
        }
    }
}

#[derive(Debug, Serialize)]
struct SweepAnswer<'a> {
    id: &'a str,
    /// `running` while a point is queued or running; then `succeeded`, or
    /// `incomplete` where a point was cancelled or is not queued.
    status: &'static str,
    model_id: &'a str,
    request: &'a Value,
    created_at: &'a str,
    progress: SweepProgress,
    /// One row per point, in the request's order.
    table: Vec<PointAnswer<'a>>,
    links: SweepLinks,
}

#[derive(Debug, Serialize)]
struct SweepProgress {
    fraction: f64,
    points: usize,
    queued: usize,
    running: usize,
    succeeded: usize,
    failed: usize,
    cancelled: usize,
    not_queued: usize,
}

#[derive(Debug, Serialize)]
struct PointAnswer<'a> {
    point: usize,
    model_id: &'a str,
    params: &'a gaitd_core::model::ModelParams,
    status: crate::jobs::PointStatus,
    #[serde(skip_serializing_if = "Option::is_none")]
    job_id: Option<&'a str>,
    /// Every gait of the atlas (finished points).
    #[serde(skip_serializing_if = "Option::is_none")]
    gaits: Option<&'a [GaitSummary]>,
    /// Each bifurcation point of the atlas: label and apex speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    bifurcations: Option<&'a [(String, f64)]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'a str>,
    links: PointLinks,
}

#[derive(Debug, Serialize)]
struct PointLinks {
    model: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    job: Option<String>,
}

#[derive(Debug, Serialize)]
struct SweepLinks {
    #[serde(rename = "self")]
    this: String,
    csv: String,
    cancel: String,
    model: String,
}

fn point_answer(p: &SweepPoint) -> PointAnswer<'_> {
    use crate::jobs::PointStatus;
    let row = p.row.as_ref();
    let done = p.status == PointStatus::Succeeded;
    PointAnswer {
        point: p.position,
        model_id: &p.model_id,
        params: &p.params,
        status: p.status,
        job_id: p.job_id.as_deref(),
        gaits: row.filter(|_| done).map(|r| r.gaits.as_slice()),
        bifurcations: row.filter(|_| done).map(|r| r.bifurcations.as_slice()),
        error: row.and_then(|r| r.error.as_deref()),
        links: PointLinks {
            model: links::model(&p.model_id),
            job: p.job_id.as_deref().map(links::job),
        },
    }
}

fn sweep_response(view: &SweepView, status: StatusCode) -> Response {
    use crate::jobs::PointStatus as S;
    let progress = SweepProgress {
        fraction: view.fraction(),
        points: view.points.len(),
        queued: view.count(S::Queued),
        running: view.count(S::Running),
        succeeded: view.count(S::Succeeded),
        failed: view.count(S::Failed),
        cancelled: view.count(S::Cancelled),
        not_queued: view.count(S::NotQueued),
    };
    let state = if view.in_flight() {
        "running"
    } else if progress.cancelled + progress.not_queued > 0 {
        "incomplete"
    } else {
        "succeeded"
    };
    let body = SweepAnswer {
        id: &view.id,
        status: state,
        model_id: &view.model_id,
        request: &view.request,
        created_at: &view.created_at,
        progress,
        table: view.points.iter().map(point_answer).collect(),
        links: SweepLinks {
            this: links::sweep(&view.id),
            csv: format!("{}?format=csv", links::sweep(&view.id)),
            cancel: format!("{}/cancel", links::sweep(&view.id)),
            model: links::model(&view.model_id),
        },
    };
    let mut response = (status, Json(body)).into_response();
    if status == StatusCode::ACCEPTED {
        if let Ok(location) = header::HeaderValue::from_str(&links::sweep(&view.id)) {
            response.headers_mut().insert(header::LOCATION, location);
        }
    }
    response
}

async fn create(State(state): State<AppState>, ApiJson(body): ApiJson<SweepBody>) -> Result<Response, ApiError> {
    let (base, points, request) = resolve(body)?;
    let (view, _new) = state.jobs.submit_sweep(&base, &request, &points).await?;
    let status = if view.in_flight() {
        StatusCode::ACCEPTED
    } else {
        StatusCode::OK
    };
    Ok(sweep_response(&view, status))
}

async fn show(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<TableQuery>,
) -> Result<Response, ApiError> {
    let csv = query.csv("sweep")?;
    let view = state
        .jobs
        .sweep(&id)
        .await?
        .ok_or_else(|| ApiError::not_found("sweep", &id))?;
    if csv {
        return Ok(csv_response(view.csv()));
    }
    Ok(sweep_response(&view, StatusCode::OK))
}

async fn cancel(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Response, ApiError> {
    let view = state
        .jobs
        .cancel_sweep(&id)
        .await?
        .ok_or_else(|| ApiError::not_found("sweep", &id))?;
    Ok(sweep_response(&view, StatusCode::OK))
}
