//! Models: `GET /v1/models/{model_id}` (parameters and atlas status),
//! `GET /v1/models/{model_id}/branches` and
//! `GET /v1/models/{model_id}/bifurcations` (its loci are in
//! [`super::loci`]).
//!
//! A model is created by the first gait request that names it; its id is
//! the content address of its parameters ([`crate::store::model_id`]).

use std::collections::{BTreeMap, HashMap};

use axum::extract::State;
use axum::http::Method;
use axum::Json;
use serde_json::{json, Value};

use super::error::ApiError;
use super::extract::{ApiPath, ApiQuery};
use super::orbits::ScalingQuery;
use super::{links, AppState, Routes};
use crate::store::{AtlasStatus, BranchRow, ModelRow};
use gaitd_core::robot;

pub fn routes() -> Routes {
    Routes::default()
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

async fn show(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<ScalingQuery>,
) -> Result<Json<Value>, ApiError> {
    let scaling = query.scaling()?;
    let model = find_model(&state, &id).await?;
    let status = match model.atlas_status {
        AtlasStatus::Ready => "ready",
        _ if state.jobs.model_busy(&id) => "computing",
        AtlasStatus::Failed => "failed",
        AtlasStatus::None => "none",
    };
    let branch_count = state.store.branches(&id).await?.len();
    // Which gait at which apex speeds (null until the atlas is ready); with
    // a scaling, the same in m/s under `si`.
    let gaits = match model.atlas_status {
        AtlasStatus::Ready => state.jobs.ready_atlas(&id).await?.map(|atlas| atlas.gait_intervals()),
        _ => None,
    };
    let mut body = json!({
        "id": model.id,
        "parameters": model.params,
        "created_at": model.created_at,
        "atlas": {
            "status": status,
            "error": model.atlas_error,
            "computed_at": model.atlas_at,
            "branches": branch_count,
            // Where the atlas started: null for an in-place hop, else the
            // centred model and each carried sample's outcome.
            "homotopy_from": model.atlas_seeding.as_ref().and_then(|s| s.homotopy_from),
            "homotopy_samples": model.atlas_seeding.as_ref().map(|s| &s.samples),
            "gaits": gaits,
        },
        "links": {
            "self": links::model(&model.id),
            "branches": links::branches(&model.id),
            "bifurcations": links::bifurcations(&model.id),
            "loci": links::loci(&model.id),
        },
    });
    if let Some(scaling) = scaling {
        let units = scaling.units_of(&model.params);
        let gaits_m_per_s: Option<BTreeMap<_, _>> = gaits.as_ref().map(|gaits| {
            gaits
                .iter()
                .map(|(gait, intervals)| (*gait, robot::intervals_m_per_s(intervals, &units)))
                .collect()
        });
        body["si"] = json!({
            "gaits_m_per_s": gaits_m_per_s,
            "units": units,
            "scaling": scaling,
        });
        body["links"]["self"] = json!(links::scaled(&links::model(&model.id), &scaling));
    }
    Ok(Json(body))
}

/// Public branch ids by atlas index.
pub(super) fn branch_ids(rows: &[BranchRow]) -> HashMap<usize, i64> {
    rows.iter().map(|b| (b.index, b.id)).collect()
}

/// The JSON of a branch without its orbits.
pub(super) fn branch_summary(b: &BranchRow, ids: &HashMap<usize, i64>) -> Value {
    let id_of = |index: Option<usize>| index.and_then(|i| ids.get(&i).copied());
    json!({
        "id": b.id,
        "model_id": b.model_id,
        "index": b.index,
        "gait": b.gait,
        "gaits": b.gaits,
        "subspace": b.subspace,
        "parent": id_of(b.parent),
        "from_bifurcation_index": b.from_bifurcation,
        "mirror_of": id_of(b.mirror_of),
        "permutation": b.permutation,
        "speed_min": b.speed_min,
        "speed_max": b.speed_max,
        "stop_reason": b.stop_reason,
        "orbit_count": b.orbit_count,
        "links": { "self": links::branch(b.id), "model": links::model(&b.model_id) },
    })
}

async fn branches(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Json<Value>, ApiError> {
    find_model(&state, &id).await?;
    let rows = state.store.branches(&id).await?;
    let ids = branch_ids(&rows);
    let list: Vec<Value> = rows.iter().map(|b| branch_summary(b, &ids)).collect();
    Ok(Json(json!({ "model_id": id, "branches": list })))
}

async fn bifurcations(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Json<Value>, ApiError> {
    find_model(&state, &id).await?;
    let ids = branch_ids(&state.store.branches(&id).await?);
    let list: Vec<Value> = state
        .store
        .bifurcations(&id)
        .await?
        .iter()
        .map(|row| {
            let b = &row.bifurcation;
            json!({
                "id": row.id,
                "index": b.id,
                "label": b.label,
                "speed": b.speed,
                "on_branch": ids.get(&b.on_branch),
                "into": b.into,
                "daughters": b.daughters.iter().filter_map(|d| ids.get(d)).collect::<Vec<_>>(),
                "orbit": b.orbit.as_array().to_vec(),
            })
        })
        .collect();
    Ok(Json(json!({ "model_id": id, "bifurcations": list })))
}
