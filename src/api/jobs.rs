//! Jobs: `GET /v1/jobs/{id}` (status, progress, result link) and
//! `DELETE /v1/jobs/{id}` (cancel).

use axum::extract::State;
use axum::http::{Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::{json, Value};

use super::error::ApiError;
use super::extract::ApiPath;
use super::{links, AppState, Routes};
use crate::jobs::{Cancel, JobStatus, JobView};

pub fn routes() -> Routes {
    Routes::default().route(Method::GET, "/v1/jobs/{id}", show).route(Method::DELETE, "/v1/jobs/{id}", cancel)
}

/// The JSON of a job, with its links.
pub fn job_body(job: &JobView) -> Value {
    let mut links = json!({ "self": links::job(&job.id), "model": links::model(&job.model_id) });
    if let Some(orbit) = job.result_orbit {
        links["result"] = json!(links::orbit(orbit));
    }
    let mut body = serde_json::to_value(job).unwrap_or_else(|_| json!({}));
    body["links"] = links;
    body
}

async fn show(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Json<Value>, ApiError> {
    let job = state.jobs.get(&id).await?.ok_or_else(|| ApiError::not_found("job", &id))?;
    Ok(Json(job_body(&job)))
}

/// 200 with the job when it is cancelled (it was queued, or had been
/// cancelled before), 202 when a running job was asked to stop, 409 when
/// it had finished otherwise.
async fn cancel(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Response, ApiError> {
    match state.jobs.cancel(&id).await? {
        Cancel::NotFound => Err(ApiError::not_found("job", &id)),
        Cancel::Done(job) => {
            let status = if job.status == JobStatus::Cancelled { StatusCode::OK } else { StatusCode::ACCEPTED };
            Ok((status, Json(job_body(&job))).into_response())
        }
        Cancel::Finished(job) if job.status == JobStatus::Cancelled => Ok((StatusCode::OK, Json(job_body(&job))).into_response()),
        Cancel::Finished(job) => Err(ApiError::Conflict(format!(
            "job {} has already finished ({}); only a queued or running job can be cancelled",
            job.id,
            job.status.as_str()
        ))),
    }
}
