//! Operational routes: liveness (`/healthz`), readiness (`/readyz`), Prometheus metrics
//! (`/metrics`) and the API description (`/openapi.yaml`).

use axum::extract::State;
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::error::{ApiError, PROBLEM_JSON, RETRY_AFTER_SECS};
use super::{AppState, Routes};

/// The OpenAPI 3.1 description of this service.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::GET, "/healthz", healthz)
        .route(Method::GET, "/readyz", readyz)
        .route(Method::GET, "/metrics", metrics)
        .route(Method::GET, "/openapi.yaml", openapi)
}

/// Up, with a database that answers.
async fn healthz(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    state.store.ping().await?;
    Ok(Json(Health {
        status: "ok",
        version: env!("CARGO_PKG_VERSION"),
    }))
}

/// `GET /healthz`.
#[derive(Debug, Serialize)]
struct Health {
    status: &'static str,
    version: &'static str,
}

/// `GET /readyz`: what readiness depends on; when not ready, also the
/// members of a problem document (RFC 9457) whose extension members these
/// fields are.
#[derive(Debug, Serialize)]
struct Readiness {
    ready: bool,
    database_writable: bool,
    database_error: Option<String>,
    jobs_accepting: bool,
    jobs_pending: usize,
    jobs_limit: usize,
    #[serde(flatten)]
    problem: Option<NotReady>,
}

/// The problem members of a readiness that fails.
#[derive(Debug, Serialize)]
struct NotReady {
    status: u16,
    #[serde(rename = "type")]
    kind: &'static str,
    title: &'static str,
    detail: String,
}

/// Ready for work: the database takes writes, the job runner takes jobs,
/// and the queue has room. 503 (with what fails) otherwise; liveness
/// (`/healthz`) can hold while readiness fails.
async fn readyz(State(state): State<AppState>) -> Response {
    let writable = state.store.check_writable().await;
    let accepting = state.jobs.accepting();
    let (pending, limit) = state.jobs.pending();
    let room = pending < limit;
    let ready = writable.is_ok() && accepting && room;
    let mut body = Readiness {
        ready,
        database_writable: writable.is_ok(),
        database_error: writable.err().map(|e| e.to_string()),
        jobs_accepting: accepting,
        jobs_pending: pending,
        jobs_limit: limit,
        problem: None,
    };
    if ready {
        return (StatusCode::OK, Json(body)).into_response();
    }
    let failing: Vec<&str> = [
        (!body.database_writable, "the database refuses writes"),
        (!accepting, "the job runner is shutting down"),
        (!room, "the job queue is full"),
    ]
    .into_iter()
    .filter_map(|(fails, what)| fails.then_some(what))
    .collect();
    body.problem = Some(NotReady {
        status: StatusCode::SERVICE_UNAVAILABLE.as_u16(),
        kind: "/problems/not-ready",
        title: "Not ready",
        detail: failing.join("; "),
    });
    let mut response = (StatusCode::SERVICE_UNAVAILABLE, Json(body)).into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    headers.insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_SECS));
    response
}

async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")],
        state.metrics.render(),
    )
}

async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI_YAML)
}
