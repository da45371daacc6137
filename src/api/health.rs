//! Operational routes: liveness (`/healthz`), Prometheus metrics
//! (`/metrics`) and the API description (`/openapi.yaml`).

use axum::extract::State;
use axum::http::{header, Method};
use axum::response::IntoResponse;
use axum::Json;
use serde_json::json;

use super::error::ApiError;
use super::{AppState, Routes};

/// The OpenAPI 3.1 description of this service.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::GET, "/healthz", healthz)
        .route(Method::GET, "/metrics", metrics)
        .route(Method::GET, "/openapi.yaml", openapi)
}

/// Up, with a database that answers.
async fn healthz(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    state.store.ping().await?;
    Ok(Json(json!({ "status": "ok", "version": env!("CARGO_PKG_VERSION") })))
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
