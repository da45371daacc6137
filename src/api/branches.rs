//! `GET /v1/branches/{id}`: a branch of an atlas with its orbits in
//! continuation order (speed, apex height, pitch rate, period,
//! stability), in the model's units (the route takes no scaling).

use axum::extract::State;
use axum::http::Method;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use super::error::ApiError;
use super::extract::ApiPath;
use super::models::{branch_ids, branch_summary, BranchSummary};
use super::{links, AppState, Routes};
use gaitd_core::gait::{Gait, Suspension};
use gaitd_core::model::Leg;
use gaitd_core::orbit::layout;

pub fn routes() -> Routes {
    Routes::default().route(Method::GET, "/v1/branches/{id}", show)
}

/// `GET /v1/branches/{id}`: the branch's summary and its orbits.
#[derive(Debug, Serialize)]
struct BranchBody<'a> {
    #[serde(flatten)]
    summary: BranchSummary<'a>,
    orbits: Vec<BranchOrbitBody>,
}

/// An orbit of a branch, in brief.
#[derive(Debug, Serialize)]
struct BranchOrbitBody {
    id: i64,
    gait: Gait,
    speed: f64,
    mean_speed: f64,
    /// The torso COM height y at the apex (element `y` of the orbit
    /// vector), in the model's length unit (l0).
    apex_height: f64,
    dphi: f64,
    period: f64,
    stable: bool,
    spectral_radius: Option<f64>,
    footfalls: [Leg; 4],
    suspension: Suspension,
    max_abs_residual: f64,
    links: OrbitLink,
}

#[derive(Debug, Serialize)]
struct OrbitLink {
    #[serde(rename = "self")]
    this: String,
}

async fn show(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Response, ApiError> {
    let branch = state
        .store
        .branch(id)
        .await?
        .ok_or_else(|| ApiError::not_found("branch", id))?;
    let ids = branch_ids(&state.store.branches(&branch.model_id).await?);
    let orbits = state
        .store
        .branch_orbits(id)
        .await?
        .iter()
        .map(|row| {
            let o = &row.orbit;
            BranchOrbitBody {
                id: row.id,
                gait: o.gait,
                speed: o.speed,
                mean_speed: o.mean_speed,
                apex_height: o.orbit.as_array()[layout::Y],
                dphi: o.dphi,
                period: o.period,
                stable: o.stable,
                spectral_radius: o.spectral_radius,
                footfalls: o.footfalls,
                suspension: o.suspension,
                max_abs_residual: o.max_abs_residual,
                links: OrbitLink {
                    this: links::orbit(row.id),
                },
            }
        })
        .collect();
    Ok(Json(BranchBody {
        summary: branch_summary(&branch, &ids),
        orbits,
    })
    .into_response())
}
