//! Designs: `POST /v1/designs` ("which model (or robot) nearest to mine
//! has gait G at speed V, changing only these parameters within these
//! bounds") and `GET /v1/designs/{id}`.
//!
//! A request names the model as `POST /v1/gaits` does (`model` with
//! `speed` in the model's units, or `robot` with `speed_m_per_s`), the
//! gait, the parameters set free with their bounds (`free`: the robot's
//! SI fields with a robot, model parameters without) and optionally the
//! least margin inside the gait's interval (`min_margin`, or
//! `min_margin_m_per_s` with a robot). It is checked field by field
//! (every refusal names the field), normalised ([`DesignSpec`]) and
//! answered from the cache (200) or by a job (202 + `Location`) that runs
//! [`gaitd_core::design::design`] on the blocking pool; `Prefer: wait=N`
//! answers with the design itself if the job ends within N seconds. The
//! answer is the core's report ([`gaitd_core::design::report`]), in the
//! request's units, beside the request, the model's id and links.

use axum::extract::State;
use axum::http::{Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::ApiError;
use super::extract::{ApiJson, ApiPath};
use super::gaits::{resolve, GaitRequest};
use super::{jobs, links, prefer, AppState, Routes};
use crate::job::{DesignSpec, JobStatus, Work};
use crate::store::DesignRow;
use gaitd_core::design::DesignRequestError;

pub fn routes() -> Routes {
    Routes::default()
        .route(Method::POST, "/v1/designs", create)
        .route(Method::GET, "/v1/designs/{design_id}", show)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignBody {
    #[serde(default, deserialize_with = "super::extract::present")]
    model: Option<Value>,
    #[serde(default, deserialize_with = "super::extract::present")]
    robot: Option<Value>,
    gait: String,
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    speed: Option<f64>,
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    speed_m_per_s: Option<f64>,
    /// Instead of `speed`: `[lo, hi]`, the speeds the gait's interval
    /// must cover (model units).
    #[serde(default, deserialize_with = "super::extract::not_null")]
    speed_interval: Option<[f64; 2]>,
    /// Instead of `speed_m_per_s`: the same in m/s, with `robot`.
    #[serde(default, deserialize_with = "super::extract::not_null")]
    speed_interval_m_per_s: Option<[f64; 2]>,
    /// The parameters the design may change: `{"name": [min, max]}`.
    free: Value,
    /// In the model's speed units; not with `robot`.
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    min_margin: Option<f64>,
    /// In m/s; only with `robot`.
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    min_margin_m_per_s: Option<f64>,
    /// `nearest` (default), `stable` or `smallest_spectral_radius`.
    #[serde(default, deserialize_with = "super::extract::not_null")]
    objective: Option<Value>,
}

/// `objective` of a request: its name, or the refusal naming the field.
fn objective(value: Option<Value>) -> Result<gaitd_core::design::Objective, ApiError> {
    use gaitd_core::design::Objective;
    let Some(value) = value else {
        return Ok(Objective::Nearest);
    };
    [Objective::Nearest, Objective::Stable, Objective::SmallestSpectralRadius]
        .into_iter()
        .find(|o| value.as_str() == Some(o.name()))
        .ok_or_else(|| {
            ApiError::invalid(
                "objective",
                format!("= {value} is not an objective"),
                "\"nearest\" (default), \"stable\" or \"smallest_spectral_radius\"",
            )
        })
}

/// Most free parameters a request may name (every parameter a design can
/// change, each once).
const MAX_FREE: usize = gaitd_core::design::ROBOT_FREE_FIELDS.len() + 1;

/// Every name `free` may hold (the schema's `propertyNames`): the model
/// parameters by name and symbol, and the robot fields a design can change.
fn free_names() -> Vec<String> {
    let mut names: Vec<String> = gaitd_core::locus::Parameter::ALL
        .iter()
        .flat_map(|p| [p.name().to_string(), p.symbol().to_string()])
        .collect();
    names.extend(gaitd_core::design::ROBOT_FREE_FIELDS.iter().map(|(f, _)| f.to_string()));
    names
}

/// What `free` accepts, by whether the request gave a robot.
fn free_allowed(robot: bool) -> String {
    if robot {
        let names: Vec<&str> = gaitd_core::design::ROBOT_FREE_FIELDS.iter().map(|(f, _)| *f).collect();
        format!(
            "an object of the robot's fields a design may change, each [min, max] in SI: {}",
            names.join(", ")
        )
    } else {
        let names: Vec<String> = gaitd_core::locus::Parameter::ALL
            .iter()
            .map(|p| format!("{} ({})", p.name(), p.symbol()))
            .collect();
        format!("an object of model parameters, each [min, max]: {}", names.join(", "))
    }
}

/// A refusal of the core's, as a problem naming its field: a value out of
/// its own range is a 400, one wrong given the others a 422.
fn request_problem(e: DesignRequestError, together: bool) -> ApiError {
    let allowed = match e.problem.split_once("must be ") {
        Some((_, allowed)) => allowed.to_string(),
        None => "see the detail".to_string(),
    };
    if together {
        ApiError::inconsistent(e.field, e.problem, allowed)
    } else {
        ApiError::invalid(e.field, e.problem, allowed)
    }
}

/// A problem of the speed that a speed interval's low end stood for, as
/// one of the interval (`name`).
fn named_interval(e: ApiError, name: &'static str) -> ApiError {
    let rename = |field: String| {
        if field == "speed" || field == "speed_m_per_s" {
            format!("{name}[0]")
        } else {
            field
        }
    };
    match e {
        ApiError::InvalidInput { field, detail, allowed } => ApiError::InvalidInput {
            field: rename(field),
            detail,
            allowed,
        },
        ApiError::InvalidTogether {
            field,
            fields,
            detail,
            allowed,
        } => ApiError::InvalidTogether {
            field: field.map(rename),
            fields: fields.into_iter().map(rename).collect(),
            detail,
            allowed,
        },
        ApiError::Several(errors) => ApiError::Several(errors.into_iter().map(|e| named_interval(e, name)).collect()),
        other => other,
    }
}

/// Checks the request and normalises it: the job's model and the spec.
fn resolve_design(body: DesignBody) -> Result<(gaitd_core::model::ModelParams, DesignSpec), ApiError> {
    let DesignBody {
        model,
        robot,
        gait,
        speed,
        speed_m_per_s,
        free,
        min_margin,
        min_margin_m_per_s,
        speed_interval,
        speed_interval_m_per_s,
        objective: asked_objective,
    } = body;
    let objective = objective(asked_objective)?;
    let has_robot = robot.is_some();
    // A speed interval stands for its low end in the checks of a speed
    // (the given fields must not mix), then for its middle.
    let interval = match (speed_interval, speed_interval_m_per_s) {
        (Some(_), Some(_)) => {
            return Err(ApiError::ConflictingFields {
                fields: vec!["speed_interval", "speed_interval_m_per_s"],
                detail: "give the speed interval once".into(),
            })
        }
        (Some(i), None) => Some(("speed_interval", i)),
        (None, Some(i)) => Some(("speed_interval_m_per_s", i)),
        (None, None) => None,
    };
    if let Some((field, _)) = interval {
        if speed.is_some() || speed_m_per_s.is_some() {
            return Err(ApiError::ConflictingFields {
                fields: vec![field, if speed.is_some() { "speed" } else { "speed_m_per_s" }],
                detail: "give either one speed or a speed interval to cover".into(),
            });
        }
    }
    let (speed, speed_m_per_s) = match interval {
        Some(("speed_interval", [lo, _])) => (Some(lo), None),
        Some((_, [lo, _])) => (None, Some(lo)),
        None => (speed, speed_m_per_s),
    };
    if has_robot && min_margin.is_some() {
        return Err(ApiError::ConflictingFields {
            fields: vec!["robot", "min_margin"],
            detail: "with `robot` the margin is given in m/s, as `min_margin_m_per_s`".into(),
        });
    }
    if !has_robot && min_margin_m_per_s.is_some() {
        return Err(ApiError::ConflictingFields {
            fields: vec!["min_margin_m_per_s", "robot"],
            detail: "`min_margin_m_per_s` is in m/s and needs a `robot`; with `model` give `min_margin`".into(),
        });
    }
    let resolved = resolve(GaitRequest {
        model,
        robot,
        gait,
        speed,
        speed_m_per_s,
    })
    .map_err(|e| match interval {
        Some((name, _)) => named_interval(e, name),
        None => e,
    })?;
    let Some(free) = free.as_object().filter(|f| !f.is_empty() && f.len() <= MAX_FREE) else {
        return Err(ApiError::invalid(
            "free",
            format!("is not an object of 1 to {MAX_FREE} parameters"),
            free_allowed(has_robot),
        ));
    };
    let (margin, field) = match (&resolved.robot, min_margin, min_margin_m_per_s) {
        (Some(r), _, m) => (m.unwrap_or(0.0) / r.units.speed, "min_margin_m_per_s"),
        (None, m, _) => (m.unwrap_or(0.0), "min_margin"),
    };
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(ApiError::invalid(
            field,
            "is not a finite number >= 0",
            "a finite number >= 0 (default 0)",
        ));
    }
    // The interval's middle, at least half its width inside.
    let (speed, margin, covering) = match interval {
        None => (resolved.speed, margin, None),
        Some((field, [lo, hi])) => {
            let unit = resolved.robot.as_ref().map_or(1.0, |r| r.units.speed);
            let hi_model = gaitd_core::robot::round_significant(hi / unit);
            let top = gaitd_core::atlas::SOLVE_SPEED_RANGE.1;
            if !(hi_model >= resolved.speed && hi_model <= top) {
                return Err(ApiError::inconsistent(
                    field,
                    format!("= [{lo:?}, {hi:?}] is not an interval [lo, hi] of speeds with lo <= hi in range"),
                    format!("lo <= hi <= {} (apex speed {top})", top * unit),
                ));
            }
            let (mid, half) = gaitd_core::design::covering(resolved.speed, hi_model);
            (mid, margin.max(half), Some((resolved.speed, hi_model)))
        }
    };
    let spec = DesignSpec {
        gait: resolved.gait,
        speed,
        robot: resolved.robot.as_ref().map(|r| r.robot),
        free: free.clone(),
        min_margin: if margin == 0.0 { 0.0 } else { margin },
        covering,
        objective,
    };
    // A robot's bounds must hold its own value, checked in its SI terms
    // (the core checks the model's, in model units).
    if let Some(r) = &resolved.robot {
        let fields = serde_json::to_value(r.robot).unwrap_or_default();
        for (name, bounds) in free {
            let value = fields.get(name).and_then(Value::as_f64);
            let pair = bounds
                .as_array()
                .map(|b| b.iter().map(Value::as_f64).collect::<Vec<_>>());
            if let (Some(value), Some([Some(min), Some(max)])) = (value, pair.as_deref()) {
                if !(min <= &value && &value <= max) {
                    return Err(ApiError::inconsistent(
                        format!("free.{name}"),
                        format!("= [{min:?}, {max:?}] does not contain the robot's {name} = {value:?}"),
                        format!("[min, max] with min <= {value:?} <= max"),
                    ));
                }
            }
        }
    }
    // The free parameters in the model's terms, then the core's rules
    // about the request as a whole. A refusal of an entry the schema
    // allows (a known name, two numbers) is about the values together:
    // a 422, as for every rule the schema cannot state.
    let asked = spec.request(&resolved.params).map_err(|e| {
        let entry = e.field.strip_prefix("free.").and_then(|name| free.get_key_value(name));
        let schema_valid = entry.is_some_and(|(name, bounds)| {
            free_names().iter().any(|n| n == name)
                && bounds
                    .as_array()
                    .is_some_and(|b| b.len() == 2 && b.iter().all(Value::is_number))
        });
        request_problem(e, schema_valid)
    })?;
    gaitd_core::design::check(&asked).map_err(|e| match e {
        gaitd_core::design::DesignError::Request(e) => request_problem(e, true),
        other => ApiError::inconsistent("free", other.to_string(), free_allowed(has_robot)),
    })?;
    Ok((resolved.params, spec))
}

/// The JSON of a cached design: the core's report with the request, the
/// model's id and links.
#[derive(Debug, Serialize)]
struct DesignAnswer<'a> {
    id: i64,
    model_id: &'a str,
    request: &'a DesignSpec,
    #[serde(flatten)]
    report: &'a Value,
    created_at: &'a str,
    links: DesignLinks,
}

#[derive(Debug, Serialize)]
struct DesignLinks {
    #[serde(rename = "self")]
    this: String,
    /// The user's model (the design's is in `parameters_used`).
    model: String,
}

fn design_body(row: &DesignRow) -> DesignAnswer<'_> {
    DesignAnswer {
        id: row.id,
        model_id: &row.model_id,
        request: &row.spec,
        report: &row.report,
        created_at: &row.created_at,
        links: DesignLinks {
            this: links::design(row.id),
            model: links::model(&row.model_id),
        },
    }
}

async fn create(
    State(state): State<AppState>,
    headers: axum::http::HeaderMap,
    ApiJson(body): ApiJson<DesignBody>,
) -> Result<Response, ApiError> {
    let (params, spec) = resolve_design(body)?;
    let model_id = crate::store::model_id(&params);
    if let Some(row) = state.store.design(&model_id, &spec).await? {
        return Ok((StatusCode::OK, Json(design_body(&row))).into_response());
    }
    let mut job = state
        .jobs
        .submit(&model_id, params, Work::Design { design: spec.clone() })
        .await?;
    let wait = prefer::wait(&headers);
    if let Some(wait) = wait {
        if let Some(ended) = state.jobs.wait(&job.id, wait).await? {
            if ended.status == JobStatus::Succeeded {
                if let Some(row) = state.store.design(&model_id, &spec).await? {
                    let mut answer = (StatusCode::OK, Json(design_body(&row))).into_response();
                    answer.headers_mut().extend([prefer::applied(wait)]);
                    return Ok(answer);
                }
            }
            job = ended;
        }
    }
    Ok(jobs::accepted(&job, wait))
}

async fn show(State(state): State<AppState>, ApiPath(id): ApiPath<String>) -> Result<Response, ApiError> {
    // An id is opaque in the URL: one that is not a design's is not found.
    let id: i64 = id.parse().map_err(|_| ApiError::not_found("design", &id))?;
    let row = state
        .store
        .design_by_id(id)
        .await?
        .ok_or_else(|| ApiError::not_found("design", id))?;
    Ok(Json(design_body(&row)).into_response())
}
