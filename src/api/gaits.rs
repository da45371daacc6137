//! `POST /v1/gaits`: "the orbit of this gait at this speed on this model".
//! Answered from the cache (200), by a job (202 + `Location`), or, when the
//! model's atlas is known and the gait absent at that speed, with 422
//! naming the speed intervals where it exists.

use std::str::FromStr;

use axum::extract::State;
use axum::http::{header, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;

use super::error::ApiError;
use super::extract::ApiJson;
use super::{jobs, links, orbits, AppState, Routes};
use crate::atlas::SolveError;
use crate::gait::Gait;
use crate::model::ModelParams;

/// Apex speeds a request may ask for.
pub const SPEED_RANGE: (f64, f64) = (0.0, 20.0);

pub fn routes() -> Routes {
    Routes::default().route(Method::POST, "/v1/gaits", create)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GaitRequest {
    /// Overrides of the reference parameters.
    #[serde(default, deserialize_with = "super::extract::model_object")]
    model: ModelParams,
    gait: String,
    speed: f64,
}

/// Parses a gait name (case-insensitive).
pub fn parse_gait(field: &str, text: &str) -> Result<Gait, ApiError> {
    Gait::from_str(text).map_err(|e| ApiError::InvalidInput {
        field: field.into(),
        detail: e,
        allowed: Some("one of PF, BG, BE, HG, HE, FG, FE, GG, GE".into()),
    })
}

/// Checks an apex speed: finite and in [0, 20]; `-0` is `0`.
pub fn check_speed(speed: f64) -> Result<f64, ApiError> {
    let (lo, hi) = SPEED_RANGE;
    if !speed.is_finite() || !(lo..=hi).contains(&speed) {
        return Err(ApiError::invalid("speed", format!("= {speed} is out of range"), format!("finite and in [{lo}, {hi}]")));
    }
    Ok(if speed == 0.0 { 0.0 } else { speed })
}

async fn create(State(state): State<AppState>, ApiJson(request): ApiJson<GaitRequest>) -> Result<Response, ApiError> {
    let gait = parse_gait("gait", &request.gait)?;
    let speed = check_speed(request.speed)?;
    request.model.validate()?;
    let model_id = state.store.upsert_model(&request.model).await?;
    if let Some(orbit) = state.store.solved_orbit(&model_id, gait, speed).await? {
        return Ok((StatusCode::OK, Json(orbits::orbit_body(&orbit))).into_response());
    }
    if let Some(atlas) = state.jobs.ready_atlas(&model_id).await? {
        let intervals = atlas.intervals(gait);
        let inside = intervals.iter().any(|&(a, b)| speed >= a - 1e-12 && speed <= b + 1e-12);
        if !inside {
            let detail = SolveError::GaitAbsent { gait, speed, intervals: intervals.clone() }.to_string();
            return Err(ApiError::GaitAbsent { detail, intervals });
        }
    }
    let job = state.jobs.submit(&model_id, request.model, gait, speed).await?;
    let location = links::job(&job.id);
    Ok((StatusCode::ACCEPTED, [(header::LOCATION, location)], Json(jobs::job_body(&job))).into_response())
}
