//! `GET /v1/branches/{id}`: a branch of an atlas with its orbits in
//! continuation order (speed, pitch rate, period, stability).

use axum::extract::State;
use axum::http::Method;
use axum::Json;
use serde_json::{json, Value};

use super::error::ApiError;
use super::extract::ApiPath;
use super::models::{branch_ids, branch_summary};
use super::{links, AppState, Routes};

pub fn routes() -> Routes {
    Routes::default().route(Method::GET, "/v1/branches/{id}", show)
}

async fn show(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Json<Value>, ApiError> {
    let branch = state
        .store
        .branch(id)
        .await?
        .ok_or_else(|| ApiError::not_found("branch", id))?;
    let ids = branch_ids(&state.store.branches(&branch.model_id).await?);
    let orbits: Vec<Value> = state
        .store
        .branch_orbits(id)
        .await?
        .iter()
        .map(|row| {
            let o = &row.orbit;
            json!({
                "id": row.id,
                "gait": o.gait,
                "speed": o.speed,
                "mean_speed": o.mean_speed,
                "dphi": o.dphi,
                "period": o.period,
                "stable": o.stable,
                "spectral_radius": o.spectral_radius,
                "footfalls": o.footfalls,
                "suspension": o.suspension,
                "max_abs_residual": o.max_abs_residual,
                "links": { "self": links::orbit(row.id) },
            })
        })
        .collect();
    let mut body = branch_summary(&branch, &ids);
    body["orbits"] = json!(orbits);
    Ok(Json(body))
}
