//! Existence maps: `POST /v1/maps` ("where does each gait exist around
//! this model (or robot) as one or two of its parameters vary") and
//! `GET /v1/maps/{id}` (JSON, or CSV with `format=csv`).
//!
//! A request names the model as `POST /v1/models` does (`model`, `robot`
//! or neither), the axes (`axes`: `{"name": [min, max, samples]}`, the
//! robot's SI fields with a robot, model parameters without), optionally
//! one gait (`gait`: its targeted atlases, much cheaper) and the atlases'
//! top speed (`max_speed`, or `max_speed_m_per_s` with a robot). It is
//! checked by the core's rules ([`gaitd_core::map::check`], each refusal
//! naming the field), answered from the cache (200) or by a job (202 +
//! `Location`) that runs [`gaitd_core::map::map`], an atlas per grid point,
//! with progress and cancellation; `Prefer: wait=N` is honoured.

use axum::extract::State;
use axum::http::{Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::ApiError;
use super::extract::{csv_response, ApiJson, ApiPath, ApiQuery, TableQuery};
use super::gaits::{parse_gait, request_model};
use super::{jobs, links, prefer, AppState, Routes};
use crate::job::{JobStatus, Work};
use crate::store::MapRow;
use gaitd_core::map::{Base, MapError, MapRequest};

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::POST, "/v1/maps", create)
        .route(Method::GET, "/v1/maps/{map_id}", show)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapBody {
    #[serde(default, deserialize_with = "super::extract::present")]
    model: Option<Value>,
    #[serde(default, deserialize_with = "super::extract::present")]
    robot: Option<Value>,
    /// `{"name": [min, max, samples]}`, one or two entries.
    axes: Value,
    #[serde(default, deserialize_with = "super::extract::not_null")]
    gait: Option<String>,
    /// In the model's speed units; not with `robot`.
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    max_speed: Option<f64>,
    /// In m/s; only with `robot`.
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    max_speed_m_per_s: Option<f64>,
}

/// Every name `axes` may hold (the schema's `propertyNames`).
fn axis_names() -> Vec<String> {
    let mut names: Vec<String> = gaitd_core::locus::Parameter::ALL
        .iter()
        .flat_map(|p| [p.name().to_string(), p.symbol().to_string()])
        .collect();
    names.extend(gaitd_core::design::ROBOT_FREE_FIELDS.iter().map(|(f, _)| f.to_string()));
    names
}

/// A refusal of the core's as a problem naming its field: a 422 when the
/// entry at fault is one the schema allows (a known name, three numbers;
/// or the speed, a number), as for every rule the schema cannot state,
/// else a 400.
fn refusal(e: MapError, axes: &serde_json::Map<String, Value>) -> ApiError {
    let MapError::Request { field, problem } = e else {
        return ApiError::Internal(anyhow::anyhow!("a map request check was cancelled"));
    };
    let allowed = match problem.split_once("must be ") {
        Some((_, allowed)) => allowed.to_string(),
        None => "see the detail".to_string(),
    };
    let names = axis_names();
    let entry_valid = |name: &str, value: &Value| {
        names.iter().any(|n| n == name)
            && value
                .as_array()
                .is_some_and(|v| v.len() == 3 && v.iter().all(Value::is_number))
    };
    let schema_valid = match field.strip_prefix("axes.") {
        Some(rest) => {
            let name = rest.split('.').next().unwrap_or(rest);
            // Named by its field name where the request used the symbol.
            let all_valid = axes.iter().all(|(n, v)| entry_valid(n, v));
            axes.get(name).map_or(all_valid, |v| entry_valid(name, v))
        }
        // The axes together (too many models): valid entries, one or two.
        None if field == "axes" => (1..=2).contains(&axes.len()) && axes.iter().all(|(name, v)| entry_valid(name, v)),
        None => true,
    };
    if schema_valid {
        ApiError::inconsistent(field, problem, allowed)
    } else {
        ApiError::invalid(field, problem, allowed)
    }
}

/// Checks the request and normalises it: the job's model and the core's request.
fn resolve(body: MapBody) -> Result<(gaitd_core::model::ModelParams, MapRequest), ApiError> {
    let MapBody {
        model,
        robot,
        axes,
        gait,
        max_speed,
        max_speed_m_per_s,
    } = body;
    if robot.is_some() && max_speed.is_some() {
        return Err(ApiError::ConflictingFields {
            fields: vec!["robot", "max_speed"],
            detail: "with `robot` the top speed is given in m/s, as `max_speed_m_per_s`".into(),
        });
    }
    if robot.is_none() && max_speed_m_per_s.is_some() {
        return Err(ApiError::ConflictingFields {
            fields: vec!["max_speed_m_per_s", "robot"],
            detail: "`max_speed_m_per_s` is in m/s and needs a `robot`; with `model` give `max_speed`".into(),
        });
    }
    let resolved = request_model(model, robot)?;
    let gait = gait.map(|g| parse_gait("gait", &g)).transpose()?;
    let Some(axes) = axes.as_object() else {
        return Err(ApiError::invalid(
            "axes",
            "is not a JSON object",
            "an object of one or two parameters, each [min, max, samples]",
        ));
    };
    let (base, parsed, speed_unit) = match &resolved.robot {
        Some((robot, units)) => (Base::Robot(*robot), gaitd_core::map::axes_for_robot(axes), units.speed),
        None => (Base::Model(resolved.params), gaitd_core::map::axes_for_model(axes), 1.0),
    };
    let axes_parsed = parsed.map_err(|e| refusal(e, axes))?;
    let max_speed = match (max_speed, max_speed_m_per_s) {
        (Some(v), _) => v,
        (_, Some(v)) => v / speed_unit,
        _ => gaitd_core::atlas::DEFAULT_MAX_SPEED,
    };
    let request = MapRequest {
        base,
        axes: axes_parsed,
        max_speed,
        gait,
    };
    gaitd_core::map::check(&request).map_err(|e| match e {
        MapError::Request { field, problem } if field == "max_speed" && speed_unit != 1.0 => {
            ApiError::inconsistent("max_speed_m_per_s", problem, "see the detail (in the model's units)")
        }
        e => refusal(e, axes),
    })?;
    Ok((resolved.params, request))
}

/// The JSON of a cached map: the request, the model's id, the map, links.
#[derive(Debug, Serialize)]
struct MapAnswer<'a> {
    id: i64,
    model_id: &'a str,
    request: &'a MapRequest,
    map: &'a Value,
    created_at: &'a str,
    links: MapLinks,
}

#[derive(Debug, Serialize)]
struct MapLinks {
    #[serde(rename = "self")]
    this: String,
    csv: String,
    model: String,
}

fn map_response(row: &MapRow, status: StatusCode) -> Response {
    let body = MapAnswer {
        id: row.id,
        model_id: &row.model_id,
        request: &row.request,
        map: &row.map,
        created_at: &row.created_at,
        links: MapLinks {
            this: links::map(row.id),
            csv: format!("{}?format=csv", links::map(row.id)),
            model: links::model(&row.model_id),
        },
    };
    (status, Json(body)).into_response()
}

async fn create(
    State(state): State<AppState>,
    headers: axum::http::HeaderMap,
    ApiJson(body): ApiJson<MapBody>,
) -> Result<Response, ApiError> {
    let (params, request) = resolve(body)?;
    let model_id = crate::store::model_id(&params);
    if let Some(row) = state.store.map(&model_id, &request).await? {
        return Ok(map_response(&row, StatusCode::OK));
    }
    let mut job = state
        .jobs
        .submit(&model_id, params, Work::Map { map: request.clone() })
        .await?;
    let wait = prefer::wait(&headers);
    if let Some(wait) = wait {
        if let Some(ended) = state.jobs.wait(&job.id, wait).await? {
            if ended.status == JobStatus::Succeeded {
                if let Some(row) = state.store.map(&model_id, &request).await? {
                    let mut answer = map_response(&row, StatusCode::OK);
                    answer.headers_mut().extend([prefer::applied(wait)]);
                    return Ok(answer);
                }
            }
            job = ended;
        }
    }
    Ok(jobs::accepted(&job, wait))
}

async fn show(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<TableQuery>,
) -> Result<Response, ApiError> {
    // An id is opaque in the URL: one that is not a map's is not found.
    let id: i64 = id.parse().map_err(|_| ApiError::not_found("map", &id))?;
    let csv = query.csv("map")?;
    let row = state
        .store
        .map_by_id(id)
        .await?
        .ok_or_else(|| ApiError::not_found("map", id))?;
    if csv {
        return Ok(csv_response(row.csv.clone()));
    }
    Ok(map_response(&row, StatusCode::OK))
}
