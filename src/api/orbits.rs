//! Orbits: `GET /v1/orbits/{id}` (the 22 numbers, gait, symmetries,
//! Floquet multipliers, timing summary) and
//! `GET /v1/orbits/{id}/trajectory` (sampled in time, JSON or CSV,
//! dimensionless or in SI units).
//!
//! Both take a scaling (`mass_kg`, `leg_length_m`, `gravity`) in the query;
//! with one, an orbit also gets its SI figures ([`scaled_orbit_body`]) and
//! links that keep the scaling, which is how the answer to a robot's
//! request (`POST /v1/gaits` with `robot`) stays in SI units all the way to
//! its trajectory.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{header, Method};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use serde_json::{json, Value};

use super::error::ApiError;
use super::extract::{ApiPath, ApiQuery};
use super::{links, AppState, Routes};
use crate::store::OrbitRow;
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::orbit::layout::NAMES;
use gaitd_core::robot::{Scaling, Units};
use gaitd_core::trajectory::{self, TrajectoryError};

/// Most samples one trajectory response may hold (the core allows more;
/// a response this size is already tens of megabytes of CSV).
pub const MAX_SERVED_SAMPLES: f64 = 50_000.0;
/// Gravity of a scaling when none is given, m/s^2.
pub const DEFAULT_GRAVITY: f64 = 9.81;

pub fn routes() -> Routes {
    Routes::default().route(Method::GET, "/v1/orbits/{id}", show).route(
        Method::GET,
        "/v1/orbits/{id}/trajectory",
        trajectory,
    )
}

/// The JSON of an orbit: its numbers and what it is, with links.
pub fn orbit_body(row: &OrbitRow) -> Value {
    let o = &row.orbit;
    let mut links = json!({
        "self": links::orbit(row.id),
        "trajectory": links::trajectory(row.id),
        "model": links::model(&row.model_id),
    });
    if let Some(branch) = row.branch_id {
        links["branch"] = json!(links::branch(branch));
    }
    json!({
        "id": row.id,
        "model_id": row.model_id,
        "gait": o.gait,
        "speed": o.speed,
        "requested_speed": row.request_speed,
        "mean_speed": o.mean_speed,
        "dphi": o.dphi,
        "period": o.period,
        "stable": o.stable,
        "spectral_radius": o.spectral_radius,
        "footfalls": o.footfalls,
        "suspension": o.suspension,
        "max_abs_residual": o.max_abs_residual,
        "orbit": o.orbit.as_array().to_vec(),
        "layout": NAMES.to_vec(),
        "branch_id": row.branch_id,
        "links": links,
    })
}

/// The SI figures of an orbit under a scaling whose factors are `units`:
/// period, apex, mean and requested speed, and the factors themselves.
fn si_figures(row: &OrbitRow, scaling: &Scaling, units: &Units) -> Value {
    let o = &row.orbit;
    json!({
        "period_s": o.period * units.time,
        "speed_m_per_s": o.speed * units.speed,
        "mean_speed_m_per_s": o.mean_speed * units.speed,
        "requested_speed_m_per_s": row.request_speed.map(|v| v * units.speed),
        "units": units,
        "scaling": scaling,
    })
}

/// [`orbit_body`] in a scaling's SI units: with `si` (the SI figures;
/// `params` are the orbit's model's) and `self` and `trajectory` links
/// that carry the scaling.
pub fn scaled_orbit_body(row: &OrbitRow, params: &ModelParams, scaling: &Scaling) -> Value {
    let mut body = orbit_body(row);
    body["si"] = si_figures(row, scaling, &scaling.units_of(params));
    body["links"]["self"] = json!(links::scaled(&links::orbit(row.id), scaling));
    body["links"]["trajectory"] = json!(links::scaled(&links::trajectory(row.id), scaling));
    body
}

/// The scaling of a request: none, or mass and leg length (gravity
/// defaults to 9.81 m/s^2).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ScalingQuery {
    mass_kg: Option<f64>,
    leg_length_m: Option<f64>,
    gravity: Option<f64>,
}

impl ScalingQuery {
    pub(super) fn scaling(&self) -> Result<Option<Scaling>, ApiError> {
        match (self.mass_kg, self.leg_length_m) {
            (None, None) => {
                if self.gravity.is_some() {
                    return Err(ApiError::inconsistent(
                        "gravity",
                        "is only used with mass_kg and leg_length_m",
                        "give mass_kg and leg_length_m too, or leave gravity out",
                    ));
                }
                Ok(None)
            }
            (Some(_), None) => Err(ApiError::inconsistent(
                "leg_length_m",
                "is missing",
                "given together with mass_kg",
            )),
            (None, Some(_)) => Err(ApiError::inconsistent(
                "mass_kg",
                "is missing",
                "given together with leg_length_m",
            )),
            (Some(mass_kg), Some(leg_length_m)) => {
                let gravity = self.gravity.unwrap_or(DEFAULT_GRAVITY);
                let scaling = Scaling {
                    mass_kg,
                    leg_length_m,
                    gravity,
                };
                scaling
                    .validate()
                    .map_err(|e| ApiError::invalid(e.field, format!("= {:?} is out of range", e.value), e.allowed))?;
                Ok(Some(scaling))
            }
        }
    }
}

async fn load(state: &AppState, id: i64) -> Result<(OrbitRow, Model), ApiError> {
    let row = state
        .store
        .orbit(id)
        .await?
        .ok_or_else(|| ApiError::not_found("orbit", id))?;
    let model = state
        .store
        .model(&row.model_id)
        .await?
        .ok_or_else(|| anyhow::anyhow!("orbit {id} has no model row"))?;
    let model = model
        .params
        .build()
        .map_err(|e| anyhow::anyhow!("stored model is invalid: {e}"))?;
    Ok((row, model))
}

fn trajectory_error(e: TrajectoryError) -> ApiError {
    match e {
        TrajectoryError::OutOfRange {
            parameter,
            value,
            allowed,
        } => ApiError::invalid(parameter, format!("= {value:?} is out of range"), allowed),
        e @ TrajectoryError::TooManySamples { .. } => ApiError::inconsistent(
            "rate_hz",
            e.to_string(),
            "rate_hz * strides * period within the sample limit",
        ),
        e @ TrajectoryError::TooFewSamples { .. } => {
            ApiError::inconsistent("rate_hz", e.to_string(), "at least one sample interval per trajectory")
        }
        TrajectoryError::Scaling(e) => {
            ApiError::invalid(e.field, format!("= {:?} is out of range", e.value), e.allowed)
        }
        TrajectoryError::Stride(e) => ApiError::Unprocessable(format!("cannot simulate the orbit: {e}")),
    }
}

async fn show(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<ScalingQuery>,
) -> Result<Json<Value>, ApiError> {
    let scaling = query.scaling()?;
    let (row, model) = load(&state, id).await?;
    let orbit = row.orbit.orbit;
    let params = model.params;
    let (symmetries, timing) = state
        .evaluate(move || {
            let symmetries = gaitd_core::gait::symmetries(&model, &orbit);
            let timing = trajectory::timing_summary(&model, &orbit, scaling.as_ref());
            (symmetries, timing)
        })
        .await?;
    let timing = timing.map_err(trajectory_error)?;
    let mut body = match &scaling {
        Some(scaling) => scaled_orbit_body(&row, &params, scaling),
        None => orbit_body(&row),
    };
    body["parameters_used"] = json!(params);
    body["multipliers"] = json!(row.orbit.multipliers);
    body["symmetries"] = json!(symmetries);
    body["timing"] = json!(timing);
    Ok(Json(body))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrajectoryQuery {
    rate_hz: Option<f64>,
    strides: Option<u64>,
    format: Option<String>,
    mass_kg: Option<f64>,
    leg_length_m: Option<f64>,
    gravity: Option<f64>,
}

async fn trajectory(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<TrajectoryQuery>,
) -> Result<Response, ApiError> {
    let csv = match query.format.as_deref() {
        None | Some("json") => false,
        Some("csv") => true,
        Some(other) => {
            return Err(ApiError::invalid(
                "format",
                format!("`{other}` is not a format"),
                "json or csv",
            ))
        }
    };
    let rate_hz = query.rate_hz.unwrap_or(500.0);
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= trajectory::MAX_RATE_HZ) {
        return Err(ApiError::invalid(
            "rate_hz",
            format!("= {rate_hz:?} is out of range"),
            format!("finite and in (0, {}]", trajectory::MAX_RATE_HZ),
        ));
    }
    let strides = query.strides.unwrap_or(1);
    if !(1..=trajectory::MAX_STRIDES as u64).contains(&strides) {
        return Err(ApiError::invalid(
            "strides",
            format!("= {strides} is out of range"),
            format!("an integer in 1..={}", trajectory::MAX_STRIDES),
        ));
    }
    let strides = strides as usize;
    let scaling = ScalingQuery {
        mass_kg: query.mass_kg,
        leg_length_m: query.leg_length_m,
        gravity: query.gravity,
    }
    .scaling()?;
    let (row, model) = load(&state, id).await?;
    let time_unit = scaling.map(|s| s.units(&model).time).unwrap_or(1.0);
    let samples = (row.orbit.period * time_unit * strides as f64 * rate_hz).floor() + 1.0;
    if !samples.is_finite() || samples > MAX_SERVED_SAMPLES {
        return Err(ApiError::inconsistent(
            "rate_hz",
            format!(
                "* strides * period gives {samples} samples; this server returns at most {MAX_SERVED_SAMPLES} (lower rate_hz or strides)"
            ),
            format!("rate_hz * strides * period <= {MAX_SERVED_SAMPLES}"),
        ));
    }
    let orbit = row.orbit.orbit;
    // The stride is simulated on the blocking pool (one evaluation slot);
    // the samples are computed and formatted a chunk at a time as the
    // client reads, so a connection holds one stride and one chunk,
    // however large the trajectory and however slow the client.
    let sampler = state
        .evaluate(move || trajectory::Sampler::new(&model, &orbit, rate_hz, strides, scaling.as_ref()))
        .await?
        .map_err(trajectory_error)?;
    let content_type = if csv {
        "text/csv; charset=utf-8"
    } else {
        "application/json"
    };
    let body = axum::body::Body::from_stream(trajectory_chunks(Arc::new(sampler), csv));
    Ok(([(header::CONTENT_TYPE, content_type)], body).into_response())
}

/// Samples formatted per chunk of a streamed trajectory body.
const SAMPLES_PER_CHUNK: usize = 256;

/// The body of a trajectory as a stream of chunks: the head (CSV header
/// line, or the JSON members before `rows`), the rows a chunk at a time,
/// and the JSON tail.
fn trajectory_chunks(
    sampler: Arc<trajectory::Sampler>,
    csv: bool,
) -> impl futures_util::Stream<Item = Result<axum::body::Bytes, std::io::Error>> + Send + 'static {
    let meta = sampler.metadata();
    let head = if csv {
        let mut out = Vec::new();
        let _ = meta.write_csv_header(&mut out);
        out
    } else {
        meta.json_head()
    };
    let total = sampler.len();
    futures_util::stream::unfold(Some(0usize), move |next| {
        let sampler = sampler.clone();
        let head = head.clone();
        async move {
            let start = next?;
            let mut out = if start == 0 { head } else { Vec::new() };
            let end = (start + SAMPLES_PER_CHUNK).min(total);
            for (i, sample) in sampler.samples(start..end).iter().enumerate() {
                let written = if csv {
                    trajectory::write_csv_row(sample, &mut out)
                } else {
                    if start + i > 0 {
                        out.push(b',');
                    }
                    trajectory::write_json_row(sample, &mut out)
                };
                if let Err(e) = written {
                    return Some((Err(e), None));
                }
            }
            let more = if end < total {
                Some(end)
            } else {
                if !csv {
                    out.extend_from_slice(b"]}");
                }
                None
            };
            Some((Ok(axum::body::Bytes::from(out)), more))
        }
    })
}
