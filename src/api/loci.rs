//! Loci, the two-parameter view: `POST /v1/models/{model_id}/loci` ("how
//! does the speed of bifurcation point P of this model move as parameter
//! X goes from a to b"), `GET /v1/models/{model_id}/loci` (the cached
//! ones) and `GET /v1/models/{model_id}/loci/{locus_id}`.
//!
//! A request names the point by its label in the model's atlas (`point`:
//! A-G, or labels such as `D2`), the parameter by its field name or the
//! paper's symbol (`parameter`), the interval (`from`, `to`, which must
//! contain the model's value) and optionally the spacing of the points
//! (`step`). It is checked here field by field, normalised
//! ([`LocusSpec`]: upper-case label, the parameter's field name, the
//! default step made explicit) and answered from the cache (200), or by a
//! job (202 + `Location`) that makes sure the model's atlas is there and
//! runs [`gaitd_core::locus::follow`] on the blocking pool. An unknown point
//! is a 422 at once when the atlas is known; otherwise the job fails with
//! the same problem. The curves are the library's `Vec<Locus>`, stored and
//! served as they are.

use std::str::FromStr;

use axum::extract::State;
use axum::http::{header, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::ApiError;
use super::extract::{ApiJson, ApiPath};
use super::models::find_model;
use super::{jobs, links, AppState, Routes};
use crate::job::{LocusSpec, Work};
use crate::jobs::point_labels;
use crate::store::LocusRow;
use gaitd_core::locus::Parameter;
use gaitd_core::model::ModelParams;

/// Most points a locus may ask for over its interval (the numerical
/// core's limit, [`gaitd_core::locus::check_request`]).
pub const MAX_POINTS: f64 = 400.0;
/// Points over the interval when no `step` is given (the core's default).
pub const DEFAULT_POINTS: f64 = 20.0;
/// Longest label of a bifurcation point.
const MAX_LABEL_LEN: usize = 16;

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::POST, "/v1/models/{model_id}/loci", create)
        .route(Method::GET, "/v1/models/{model_id}/loci", list)
        .route(Method::GET, "/v1/models/{model_id}/loci/{locus_id}", show)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LocusBody {
    /// Label of a bifurcation point of the model's atlas.
    point: String,
    /// A model parameter, by field name or symbol ([`Parameter`]).
    parameter: String,
    from: f64,
    to: f64,
    /// Spacing of the points in the parameter; default 1/20 of the
    /// interval.
    #[serde(default)]
    step: Option<f64>,
}

/// What `parameter` accepts.
fn parameter_names() -> String {
    let names: Vec<String> = Parameter::ALL
        .iter()
        .map(|p| format!("{} ({})", p.name(), p.symbol()))
        .collect();
    format!("one of {}", names.join(", "))
}

/// The valid range of a parameter, as [`ModelParams::validate`] states it.
fn range_of(parameter: Parameter, params: &ModelParams) -> &'static str {
    // No parameter accepts NaN, and the other parameters are the stored
    // model's (valid), so the error is about this one.
    parameter
        .set(params, f64::NAN)
        .validate()
        .err()
        .map(|e| e.allowed)
        .unwrap_or("finite")
}

fn plus_zero(v: f64) -> f64 {
    if v == 0.0 {
        0.0
    } else {
        v
    }
}

/// Checks a request against the model `params`, field by field, and
/// normalises it.
fn resolve(body: LocusBody, params: &ModelParams) -> Result<LocusSpec, ApiError> {
    let LocusBody {
        point,
        parameter,
        from,
        to,
        step,
    } = body;
    let point = point.trim().to_ascii_uppercase();
    if point.is_empty() || point.len() > MAX_LABEL_LEN || !point.chars().all(|c| c.is_ascii_alphanumeric()) {
        return Err(ApiError::invalid(
            "point",
            "is not the label of a bifurcation point",
            format!("a label of the model's atlas (its bifurcations list): letters and digits, such as A or D2, at most {MAX_LABEL_LEN}"),
        ));
    }
    let parameter = Parameter::from_str(parameter.trim()).map_err(|_| {
        ApiError::invalid(
            "parameter",
            format!("= `{parameter}` is not a model parameter"),
            parameter_names(),
        )
    })?;
    let name = parameter.name();
    let range = range_of(parameter, params);
    for (field, end) in [("from", from), ("to", to)] {
        if let Err(e) = parameter.set(params, end).validate() {
            return Err(ApiError::inconsistent(
                field,
                format!("= {end:?} is not a valid {name}"),
                format!("{} ({name})", e.allowed),
            ));
        }
    }
    let value = parameter.get(params);
    let interval = |field: &str, detail: String, allowed: String| ApiError::InvalidTogether {
        field: Some(field.into()),
        fields: vec!["from".into(), "to".into()],
        detail,
        allowed,
    };
    if from >= to {
        return Err(interval(
            "to",
            format!("= {to} is not above `from` = {from}"),
            format!("> `from` = {from}"),
        ));
    }
    if from > value {
        return Err(interval(
            "from",
            format!("= {from} is above the model's {name} = {value}: the interval must contain it, where the point is known"),
            format!("<= {value} (the model's {name}) and {range}"),
        ));
    }
    if to < value {
        return Err(interval(
            "to",
            format!(
                "= {to} is below the model's {name} = {value}: the interval must contain it, where the point is known"
            ),
            format!(">= {value} (the model's {name}) and {range}"),
        ));
    }
    let width = to - from;
    let step = match step {
        None => width / DEFAULT_POINTS,
        Some(step) => {
            let smallest = width / MAX_POINTS;
            let allowed = format!("> 0 and >= {smallest} (at most {MAX_POINTS} points over [{from}, {to}])");
            if !step.is_finite() || step <= 0.0 {
                return Err(ApiError::invalid(
                    "step",
                    format!("= {step} is not a positive spacing"),
                    allowed,
                ));
            }
            if width / step > MAX_POINTS {
                return Err(ApiError::InvalidTogether {
                    field: Some("step".into()),
                    fields: vec!["from".into(), "to".into(), "step".into()],
                    detail: format!("= {step} gives {:.0} points over [{from}, {to}]", (width / step).ceil()),
                    allowed,
                });
            }
            step
        }
    };
    let spec = LocusSpec {
        point,
        parameter,
        from: plus_zero(from),
        to: plus_zero(to),
        step,
    };
    // The core's own check, for anything the checks above do not cover.
    let model = params.build()?;
    gaitd_core::locus::check_request(&model, &spec.request()).map_err(|e| ApiError::InvalidTogether {
        field: None,
        fields: vec!["from".into(), "to".into(), "step".into()],
        detail: e.to_string(),
        allowed: format!(
            "an interval of valid {name} values that contains the model's {value}, with at most {MAX_POINTS} points"
        ),
    })?;
    Ok(spec)
}

/// The request as it was normalised.
#[derive(Debug, Serialize)]
struct RequestBody<'a> {
    point: &'a str,
    /// The parameter's field name.
    parameter: &'static str,
    from: f64,
    to: f64,
    step: f64,
}

fn request_body(spec: &LocusSpec) -> RequestBody<'_> {
    RequestBody {
        point: &spec.point,
        parameter: spec.parameter.name(),
        from: spec.from,
        to: spec.to,
        step: spec.step,
    }
}

/// The JSON of a cached locus: the request, the model, the curves.
#[derive(Debug, Serialize)]
struct CachedLocus<'a> {
    id: i64,
    model_id: &'a str,
    request: RequestBody<'a>,
    parameters_used: &'a ModelParams,
    /// The library's `Vec<Locus>`, as it was stored.
    loci: &'a Value,
    created_at: &'a str,
    links: LocusLinks,
}

#[derive(Debug, Serialize)]
struct LocusLinks {
    #[serde(rename = "self")]
    this: String,
    model: String,
    bifurcations: String,
    loci: String,
}

fn locus_body<'a>(row: &'a LocusRow, params: &'a ModelParams) -> CachedLocus<'a> {
    CachedLocus {
        id: row.id,
        model_id: &row.model_id,
        request: request_body(&row.spec),
        parameters_used: params,
        loci: &row.loci,
        created_at: &row.created_at,
        links: LocusLinks {
            this: links::locus(&row.model_id, row.id),
            model: links::model(&row.model_id),
            bifurcations: links::bifurcations(&row.model_id),
            loci: links::loci(&row.model_id),
        },
    }
}

/// `GET /v1/models/{model_id}/loci`: the cached loci, without curves.
#[derive(Debug, Serialize)]
struct LocusList<'a> {
    model_id: &'a str,
    loci: Vec<LocusItem<'a>>,
}

#[derive(Debug, Serialize)]
struct LocusItem<'a> {
    id: i64,
    request: RequestBody<'a>,
    created_at: &'a str,
    links: SelfLink,
}

#[derive(Debug, Serialize)]
struct SelfLink {
    #[serde(rename = "self")]
    this: String,
}

async fn create(
    State(state): State<AppState>,
    ApiPath(model_id): ApiPath<String>,
    ApiJson(body): ApiJson<LocusBody>,
) -> Result<Response, ApiError> {
    let model = find_model(&state, &model_id).await?;
    let spec = resolve(body, &model.params)?;
    if let Some(row) = state.store.locus(&model_id, &spec).await? {
        return Ok((StatusCode::OK, Json(locus_body(&row, &model.params))).into_response());
    }
    if let Some(atlas) = state.jobs.ready_atlas(&model_id).await? {
        let labels = point_labels(&atlas);
        if !labels.contains(&spec.point) {
            return Err(ApiError::unknown_point(&model_id, &spec.point, labels));
        }
    }
    let job = state
        .jobs
        .submit(&model_id, model.params, Work::Locus { locus: spec })
        .await?;
    Ok((
        StatusCode::ACCEPTED,
        [(header::LOCATION, links::job(&job.id))],
        Json(jobs::job_body(&job)),
    )
        .into_response())
}

async fn list(State(state): State<AppState>, ApiPath(model_id): ApiPath<String>) -> Result<Response, ApiError> {
    find_model(&state, &model_id).await?;
    let rows = state.store.loci(&model_id).await?;
    let loci = rows
        .iter()
        .map(|l| LocusItem {
            id: l.id,
            request: request_body(&l.spec),
            created_at: &l.created_at,
            links: SelfLink {
                this: links::locus(&l.model_id, l.id),
            },
        })
        .collect();
    Ok(Json(LocusList {
        model_id: &model_id,
        loci,
    })
    .into_response())
}

async fn show(
    State(state): State<AppState>,
    ApiPath((model_id, id)): ApiPath<(String, i64)>,
) -> Result<Response, ApiError> {
    let model = find_model(&state, &model_id).await?;
    let row = state
        .store
        .locus_by_id(&model_id, id)
        .await?
        .ok_or_else(|| ApiError::not_found("locus", id))?;
    Ok(Json(locus_body(&row, &model.params)).into_response())
}
