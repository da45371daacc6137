//! Jobs: `GET /v1/jobs/{id}` (status, progress, result link) and
//! `POST /v1/jobs/{id}/cancel`, for every kind of job: a gait's orbit
//! (`POST /v1/gaits`), a locus (`POST /v1/models/{model_id}/loci`), a
//! model's whole atlas (`POST /v1/models`) and a design (`POST /v1/designs`).
//!
//! Cancelling is a POST to a `cancel` action, not a DELETE of the job:
//! the job stays, readable as `cancelled`, for every client that shares
//! it, where a DELETE would promise that the resource is gone (the
//! contract schemathesis's `use_after_free` check holds an API to).
//!
//! A job is shared by every request for the same gait, speed and
//! dimensionless model, so it does not know any one robot; a robot's
//! request gets a `Location` with the robot's scaling in the query
//! (`mass_kg`, `leg_length_m`, `gravity`), and `GET` with a scaling shows
//! the job in SI units ([`scaled_job_body`]); a locus job has no SI
//! figures and ignores a scaling; an atlas job has no SI figures either,
//! but its `self` and `result` (the model) links keep the scaling.

use axum::extract::State;
use axum::http::{Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::error::ApiError;
use super::error::Problem;
use super::extract::{ApiPath, ApiQuery};
use super::models::find_model;
use super::orbits::ScalingQuery;
use super::{links, AppState, Routes};
use crate::job::{JobFailure, JobStatus, Work};
use crate::jobs::{Cancel, JobView};
use gaitd_core::model::ModelParams;
use gaitd_core::observe::Progress;
use gaitd_core::robot::{Scaling, Units};

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::GET, "/v1/jobs/{id}", show)
        .route(Method::POST, "/v1/jobs/{id}/cancel", cancel)
}

/// The JSON of a job, with its links. The result is `result_orbit` for a
/// gait job, `result_locus` for a locus job and `result_design` for a
/// design job (null until it succeeded),
/// and `links.result` leads to it. An atlas job has no result member: once
/// it succeeded, `links.result` leads to the model, whose atlas it is.
#[derive(Debug, Serialize)]
pub struct JobBody {
    id: String,
    status: JobStatus,
    model_id: String,
    /// What it computes: `kind` and the request's members.
    #[serde(flatten)]
    work: Work,
    progress: Progress,
    cancel_requested: bool,
    /// The job's failure as a problem document (null unless it failed).
    error: Option<Problem>,
    /// `None` for an atlas job: no member at all.
    #[serde(flatten)]
    result: Option<JobResult>,
    created_at: String,
    updated_at: String,
    links: JobLinks,
    /// Only with a scaling, for a gait job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub si: Option<JobSi>,
}

/// A job's result, named by the job's kind.
#[derive(Debug, Serialize)]
enum JobResult {
    #[serde(rename = "result_orbit")]
    Orbit(Option<i64>),
    #[serde(rename = "result_locus")]
    Locus(Option<i64>),
    #[serde(rename = "result_design")]
    Design(Option<i64>),
    #[serde(rename = "result_map")]
    Map(Option<i64>),
}

/// The links of a job; with a scaling, `self` and `result` carry it.
#[derive(Debug, Serialize)]
struct JobLinks {
    #[serde(rename = "self")]
    this: String,
    model: String,
    /// Only once the job has a result (for an atlas job, once it
    /// succeeded: the model).
    #[serde(skip_serializing_if = "Option::is_none")]
    result: Option<String>,
}

/// A gait job in a scaling's SI units.
#[derive(Debug, Serialize)]
pub struct JobSi {
    speed_m_per_s: f64,
    /// The speed a robot's request asked for, in m/s: only in the answer
    /// to that request.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub requested_speed_m_per_s: Option<f64>,
    units: Units,
    scaling: Scaling,
}

/// The 202 of a request answered by a job: the job, its `Location`, and
/// `Preference-Applied` if the request waited (`Prefer: wait`).
pub fn accepted(job: &JobView, wait: Option<std::time::Duration>) -> Response {
    let mut response = (
        StatusCode::ACCEPTED,
        [(axum::http::header::LOCATION, links::job(&job.id))],
        Json(job_body(job)),
    )
        .into_response();
    response.headers_mut().extend(wait.map(super::prefer::applied));
    response
}

/// The JSON of a job ([`JobBody`]).
pub fn job_body(job: &JobView) -> JobBody {
    let problem = job
        .error
        .as_ref()
        .map(|f| ApiError::from_failure(f, &job.model_id).problem());
    body_with(job, problem)
}

/// [`job_body`] with the job's failure rendered as `problem`.
fn body_with(job: &JobView, problem: Option<Problem>) -> JobBody {
    let (result, link) = match job.work {
        Work::Gait { .. } => (Some(JobResult::Orbit(job.result)), job.result.map(links::orbit)),
        Work::Locus { .. } => (
            Some(JobResult::Locus(job.result)),
            job.result.map(|locus| links::locus(&job.model_id, locus)),
        ),
        Work::Design { .. } => (Some(JobResult::Design(job.result)), job.result.map(links::design)),
        Work::Map { .. } => (Some(JobResult::Map(job.result)), job.result.map(links::map)),
        // Its result is the model, once its atlas is stored.
        Work::Atlas => (
            None,
            (job.status == JobStatus::Succeeded).then(|| links::model(&job.model_id)),
        ),
    };
    JobBody {
        id: job.id.clone(),
        status: job.status,
        model_id: job.model_id.clone(),
        work: job.work.clone(),
        progress: job.progress.clone(),
        cancel_requested: job.cancel_requested,
        error: problem,
        result,
        created_at: job.created_at.clone(),
        updated_at: job.updated_at.clone(),
        links: JobLinks {
            this: links::job(&job.id),
            model: links::model(&job.model_id),
            result: link,
        },
        si: None,
    }
}

/// [`job_body`] in a scaling's SI units (`params` are the job's model's):
/// `si` gives the requested speed in m/s, the `self` and `result` links
/// carry the scaling, and an absent gait's problem gives its speeds in
/// m/s too (`intervals_m_per_s`). An atlas job has no speed: only its
/// links carry the scaling (the model then answers in m/s). A locus job
/// ignores it.
pub fn scaled_job_body(job: &JobView, params: &ModelParams, scaling: &Scaling) -> JobBody {
    let (gait, speed) = match job.work {
        Work::Gait { gait, speed } => (gait, speed),
        Work::Atlas => {
            let mut body = job_body(job);
            body.links.this = links::scaled(&links::job(&job.id), scaling);
            body.links.result = body
                .links
                .result
                .map(|_| links::scaled(&links::model(&job.model_id), scaling));
            return body;
        }
        // A design's report is in the request's units already.
        Work::Locus { .. } | Work::Design { .. } | Work::Map { .. } => return job_body(job),
    };
    let units = scaling.units_of(params);
    let problem = job.error.as_ref().map(|failure| match failure {
        JobFailure::GaitAbsent { intervals, advice, .. } => ApiError::GaitAbsent {
            detail: gaitd_core::robot::absent_message(gait, speed, intervals, &units),
            field: "speed_m_per_s",
            intervals: intervals.clone(),
            intervals_m_per_s: Some(gaitd_core::robot::intervals_m_per_s(intervals, &units)),
            advice: advice.as_ref().map(|a| {
                let torso = scaling.leg_length_m / params.leg_length;
                let robot = gaitd_core::robot::Robot::from_params(params, scaling.mass_kg, torso, scaling.gravity);
                Box::new((a.text(Some(&robot)), a.clone()))
            }),
        }
        .problem(),
        other => ApiError::from_failure(other, &job.model_id).problem(),
    });
    let mut body = body_with(job, problem);
    body.links.this = links::scaled(&links::job(&job.id), scaling);
    body.links.result = job.result.map(|orbit| links::scaled(&links::orbit(orbit), scaling));
    body.si = Some(JobSi {
        speed_m_per_s: speed * units.speed,
        requested_speed_m_per_s: None,
        units,
        scaling: *scaling,
    });
    body
}

async fn show(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<ScalingQuery>,
) -> Result<Json<JobBody>, ApiError> {
    let scaling = query.scaling()?;
    let job = state
        .jobs
        .get(&id)
        .await?
        .ok_or_else(|| ApiError::not_found("job", &id))?;
    match scaling {
        None => Ok(Json(job_body(&job))),
        Some(scaling) => {
            let model = find_model(&state, &job.model_id).await?;
            Ok(Json(scaled_job_body(&job, &model.params, &scaling)))
        }
    }
}

/// 200 with the job when it is cancelled (it was queued, or had been
/// cancelled before), 202 when a running job was asked to stop, 409 when
/// it had finished otherwise.
async fn cancel(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Response, ApiError> {
    match state.jobs.cancel(&id).await? {
        Cancel::NotFound => Err(ApiError::not_found("job", &id)),
        Cancel::Cancelled(job) => Ok((StatusCode::OK, Json(job_body(&job))).into_response()),
        Cancel::Stopping(job) => Ok((StatusCode::ACCEPTED, Json(job_body(&job))).into_response()),
        Cancel::Finished(job) if job.status == JobStatus::Cancelled => {
            Ok((StatusCode::OK, Json(job_body(&job))).into_response())
        }
        Cancel::Finished(job) => Err(ApiError::Conflict(format!(
            "job {} has already finished ({}); only a queued or running job can be cancelled",
            job.id,
            job.status.as_str()
        ))),
    }
}
