//! Loci, the two-parameter view: `POST /v1/models/{model_id}/loci` ("how
//! does the speed of bifurcation point P of this model move as parameter
//! X goes from a to b"), `GET /v1/models/{model_id}/loci` (the cached
//! ones) and `GET /v1/models/{model_id}/loci/{locus_id}`.
//!
//! A request names the point by its label in the model's atlas (`point`:
//! A-G, or labels such as `D2`), the parameter by its field name or the
//! paper's symbol (`parameter`), the interval (`from`, `to`, which must
//! contain the model's value) and optionally the spacing of the points
//! (`step`). It is checked by the core's rules
//! ([`gaitd_core::locus::check_request`], each refusal mapped to the field
//! at fault), normalised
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
use gaitd_core::locus::{End, LocusRequest, Parameter, RequestError, MAX_POINTS};
use gaitd_core::model::ModelParams;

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
    /// interval. May be left out, not given as `null` (the spec types it
    /// as a number).
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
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
    let request = LocusRequest {
        label: point,
        parameter,
        from: plus_zero(from),
        to: plus_zero(to),
        step,
    };
    // The core's rules (gaitd_core::locus::check_request), each refusal
    // answered with the field to change and what it accepts.
    let step = gaitd_core::locus::check_request(&params.build()?, &request).map_err(|e| request_problem(e, params))?;
    Ok(LocusSpec {
        point: request.label,
        parameter,
        from: request.from,
        to: request.to,
        step,
    })
}

/// How a locus request the core refuses is answered: 400 for a `step`
/// that is not a positive number (the schema's rule), 422 for the rules
/// about the fields together.
fn request_problem(e: RequestError, params: &ModelParams) -> ApiError {
    let interval = |field: &str, detail: String, allowed: String| ApiError::InvalidTogether {
        field: Some(field.into()),
        fields: vec!["from".into(), "to".into()],
        detail,
        allowed,
    };
    let step_allowed = |from: f64, to: f64| {
        format!(
            "> 0 and >= {} (at most {MAX_POINTS} points over [{from}, {to}])",
            RequestError::smallest_step(from, to)
        )
    };
    match e {
        RequestError::Order { from, to } => interval(
            "to",
            format!("= {to} is not above `from` = {from}"),
            format!("> `from` = {from}"),
        ),
        RequestError::End {
            end,
            parameter,
            value,
            error,
        } => {
            let name = parameter.name();
            ApiError::inconsistent(
                end.field(),
                format!("= {value:?} is not a valid {name}"),
                format!("{} ({name})", error.allowed),
            )
        }
        RequestError::Excludes {
            end,
            from,
            to,
            parameter,
            value,
        } => {
            let name = parameter.name();
            let range = range_of(parameter, params);
            match end {
                End::From => interval(
                    "from",
                    format!("= {from} is above the model's {name} = {value}: the interval must contain it, where the point is known"),
                    format!("<= {value} (the model's {name}) and {range}"),
                ),
                End::To => interval(
                    "to",
                    format!("= {to} is below the model's {name} = {value}: the interval must contain it, where the point is known"),
                    format!(">= {value} (the model's {name}) and {range}"),
                ),
            }
        }
        RequestError::Step { step, from, to } => ApiError::invalid(
            "step",
            format!("= {step} is not a positive spacing"),
            step_allowed(from, to),
        ),
        RequestError::TooManyPoints { step, from, to } => ApiError::InvalidTogether {
            field: Some("step".into()),
            fields: vec!["from".into(), "to".into(), "step".into()],
            detail: format!(
                "= {step} gives {:.0} points over [{from}, {to}]",
                ((to - from) / step).ceil()
            ),
            allowed: step_allowed(from, to),
        },
    }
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
