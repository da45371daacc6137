//! Orbits: `GET /v1/orbits/{id}` (the 22 numbers, gait, stability and
//! spectral radius, symmetries, Floquet multipliers, timing summary) and
//! `GET /v1/orbits/{id}/trajectory` (sampled in time on a uniform or an
//! exact clock, optionally as a loop, JSON or CSV, with its events table,
//! also alone as `format=events.csv`, or as `npz`, `amp`, `mcap` or `ocs2`
//! for pipelines ([`super::trajectory_formats`]); dimensionless or in SI
//! units).
//!
//! Both take a scaling (`mass_kg`, `leg_length_m`, `gravity`) in the query;
//! with one, an orbit also gets its SI figures ([`scaled_orbit_body`]) and
//! links that keep the scaling, which is how the answer to a robot's
//! request (`POST /v1/gaits` with `robot`) stays in SI units all the way to
//! its trajectory.

use std::sync::Arc;

use axum::extract::State;
use axum::http::Method;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};

use super::error::ApiError;
use super::extract::{ApiPath, ApiQuery};
use super::trajectory_cache::MAX_CACHED_SAMPLES;
use super::trajectory_formats as formats;
use super::trajectory_render::{self as render, Format, JointQuery, Rendered, TrajectoryRequest};
use super::{links, AppState, Routes};
use crate::store::OrbitRow;
use gaitd_core::gait::{Gait, Suspension, Symmetries};
use gaitd_core::joints::{GeometryError, GeometryField, KneeDirection, LegGeometry};
use gaitd_core::model::{Leg, Model, ModelParams};
use gaitd_core::orbit::layout::{NAMES, ORBIT_DIM};
use gaitd_core::robot::{Scaling, Units};
use gaitd_core::trajectory::{self, GaitTiming, Grid, Sampling, TrajectoryError};

/// Most samples one trajectory response may hold (the core allows more;
/// a response this size is already tens of megabytes of CSV).
pub const MAX_SERVED_SAMPLES: f64 = 50_000.0;
/// Gravity of a scaling when none is given, m/s^2.
pub const DEFAULT_GRAVITY: f64 = 9.81;

pub fn routes() -> Routes {
    // Trajectories are compressed by `Accept-Encoding` (gzip, br); a coded
    // body gets its own strong ETag.
    let coded = tower::ServiceBuilder::new()
        .map_response(render::tag_encoding)
        .layer(tower_http::compression::CompressionLayer::new().gzip(true).br(true));
    Routes::default().route(Method::GET, "/v1/orbits/{id}", show).route(
        Method::GET,
        "/v1/orbits/{id}/trajectory",
        axum::handler::Handler::layer(trajectory, coded),
    )
}

/// The JSON of an orbit: its numbers and what it is, with links; with a
/// scaling, its SI figures too ([`scaled_orbit_body`]).
#[derive(Clone, Debug, Serialize)]
pub struct OrbitBody {
    pub id: i64,
    pub model_id: String,
    pub gait: Gait,
    pub speed: f64,
    /// The speed a solved orbit was asked at (null for an atlas orbit).
    pub requested_speed: Option<f64>,
    pub mean_speed: f64,
    pub dphi: f64,
    pub period: f64,
    pub stable: bool,
    pub spectral_radius: Option<f64>,
    pub footfalls: [Leg; 4],
    pub suspension: Suspension,
    pub max_abs_residual: f64,
    pub orbit: [f64; ORBIT_DIM],
    pub layout: [&'static str; ORBIT_DIM],
    pub branch_id: Option<i64>,
    pub links: OrbitLinks,
    /// Only with a scaling.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub si: Option<OrbitSi>,
}

/// The links of an orbit; `self` and `trajectory` carry the scaling, if
/// any.
#[derive(Clone, Debug, Serialize)]
pub struct OrbitLinks {
    #[serde(rename = "self")]
    pub this: String,
    pub trajectory: String,
    pub model: String,
    /// Only for an orbit of (or corrected from) a branch.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub branch: Option<String>,
}

/// The SI figures of an orbit under a scaling: period, apex, mean and
/// requested speed, and the factors themselves.
#[derive(Clone, Debug, Serialize)]
pub struct OrbitSi {
    pub period_s: f64,
    pub speed_m_per_s: f64,
    pub mean_speed_m_per_s: f64,
    /// The requested speed in m/s: of the orbit's `requested_speed`, or, at
    /// the top of a robot's answer, the speed the robot asked for.
    pub requested_speed_m_per_s: Option<f64>,
    pub units: Units,
    pub scaling: Scaling,
}

/// `GET /v1/orbits/{id}`: the orbit, and what is evaluated on request.
#[derive(Debug, Serialize)]
struct OrbitDetail {
    #[serde(flatten)]
    orbit: OrbitBody,
    parameters_used: ModelParams,
    multipliers: Vec<[f64; 2]>,
    symmetries: Symmetries,
    timing: GaitTiming,
}

/// The JSON of an orbit without a scaling.
pub fn orbit_body(row: &OrbitRow) -> OrbitBody {
    let o = &row.orbit;
    OrbitBody {
        id: row.id,
        model_id: row.model_id.clone(),
        gait: o.gait,
        speed: o.speed,
        requested_speed: row.request_speed,
        mean_speed: o.mean_speed,
        dphi: o.dphi,
        period: o.period,
        stable: o.stable,
        spectral_radius: o.spectral_radius,
        footfalls: o.footfalls,
        suspension: o.suspension,
        max_abs_residual: o.max_abs_residual,
        orbit: *o.orbit.as_array(),
        layout: NAMES,
        branch_id: row.branch_id,
        links: OrbitLinks {
            this: links::orbit(row.id),
            trajectory: links::trajectory(row.id),
            model: links::model(&row.model_id),
            branch: row.branch_id.map(links::branch),
        },
        si: None,
    }
}

/// The SI figures of an orbit under a scaling whose factors are `units`.
fn si_figures(row: &OrbitRow, scaling: &Scaling, units: &Units) -> OrbitSi {
    let o = &row.orbit;
    OrbitSi {
        period_s: o.period * units.time,
        speed_m_per_s: o.speed * units.speed,
        mean_speed_m_per_s: o.mean_speed * units.speed,
        requested_speed_m_per_s: row.request_speed.map(|v| v * units.speed),
        units: *units,
        scaling: *scaling,
    }
}

/// [`orbit_body`] in a scaling's SI units: with `si` (the SI figures;
/// `params` are the orbit's model's) and `self` and `trajectory` links
/// that carry the scaling.
pub fn scaled_orbit_body(row: &OrbitRow, params: &ModelParams, scaling: &Scaling) -> OrbitBody {
    let mut body = orbit_body(row);
    body.si = Some(si_figures(row, scaling, &scaling.units_of(params)));
    body.links.this = links::scaled(&links::orbit(row.id), scaling);
    body.links.trajectory = links::scaled(&links::trajectory(row.id), scaling);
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
        e @ TrajectoryError::LoopOfOneStride { .. } => {
            ApiError::inconsistent("strides", e.to_string(), "1 (or left out) with loop=true")
        }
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
        TrajectoryError::Geometry(e) => geometry_error(&e, false, 1.0),
        // A leg that cannot follow the orbit: its time and leg.
        TrajectoryError::Joint(e) => ApiError::Unprocessable(e.to_string()),
    }
}

/// A rejected leg geometry, named as the query wrote it (`thigh_m` with
/// bounds in m when `si`, `thigh` in model units otherwise; the reach rule
/// `thigh + shank > leg length` is charged to the shank).
fn geometry_error(e: &GeometryError, si: bool, metres: f64) -> ApiError {
    let suffix = if si { "_m" } else { "" };
    let (scale, unit) = if si {
        (metres, " m")
    } else {
        (1.0, " (model units, l0)")
    };
    let field = e.field.input();
    let detail = match e.field {
        GeometryField::Reach => format!(
            "makes thigh{suffix} + shank{suffix} = {} too short: the leg must reach the rest leg length (a straight knee is singular)",
            e.value * scale
        ),
        _ => format!("= {} is out of range", e.value * scale),
    };
    ApiError::invalid(
        format!("{field}{suffix}"),
        detail,
        format!("{}{unit}", e.allowed(scale)),
    )
}

impl JointQuery {
    /// The joint space from the query's fields, checked for consistency
    /// (ranges are checked against the model once it is loaded:
    /// [`JointQuery::geometry`]).
    fn from_query(q: &TrajectoryQuery, scaled: bool) -> Result<Option<JointQuery>, ApiError> {
        let knee = match q.knee.as_deref() {
            None => None,
            Some(name) => Some(KneeDirection::from_name(name).ok_or_else(|| {
                ApiError::invalid(
                    "knee",
                    format!("`{name}` is not a knee direction"),
                    "forward or backward",
                )
            })?),
        };
        let si = q.thigh_m.is_some() || q.shank_m.is_some() || q.clearance_m.is_some();
        let model = q.thigh.is_some() || q.shank.is_some() || q.clearance.is_some();
        if si && model {
            return Err(ApiError::inconsistent(
                if q.thigh.is_some() {
                    "thigh"
                } else if q.shank.is_some() {
                    "shank"
                } else {
                    "clearance"
                },
                "is in model units, and the other leg fields are in m",
                "thigh_m, shank_m and clearance_m together, or thigh, shank and clearance together",
            ));
        }
        let (thigh, shank, clearance, suffix) = if si {
            (q.thigh_m, q.shank_m, q.clearance_m, "_m")
        } else {
            (q.thigh, q.shank, q.clearance, "")
        };
        match (thigh, shank) {
            (None, None) => {
                if clearance.is_some() || knee.is_some() {
                    let field = if clearance.is_some() {
                        format!("clearance{suffix}")
                    } else {
                        "knee".to_string()
                    };
                    return Err(ApiError::inconsistent(
                        field,
                        "is only used with a thigh and a shank",
                        format!("given together with thigh{suffix} and shank{suffix}"),
                    ));
                }
                Ok(None)
            }
            (Some(_), None) => Err(ApiError::inconsistent(
                format!("shank{suffix}"),
                "is missing",
                format!("given together with thigh{suffix}"),
            )),
            (None, Some(_)) => Err(ApiError::inconsistent(
                format!("thigh{suffix}"),
                "is missing",
                format!("given together with shank{suffix}"),
            )),
            (Some(thigh), Some(shank)) => {
                if si && !scaled {
                    return Err(ApiError::inconsistent(
                        "thigh_m",
                        "is in m, and the trajectory has no scaling",
                        "given with mass_kg and leg_length_m (or use thigh and shank, in model units)",
                    ));
                }
                Ok(Some(JointQuery {
                    thigh,
                    shank,
                    si,
                    knee: knee.unwrap_or_default(),
                    clearance,
                }))
            }
        }
    }

    /// The geometry in model units for `model` (`metres` per model unit
    /// with a scaling), validated; the clearance defaults to
    /// [`DEFAULT_CLEARANCE_FRACTION`] of the rest leg length.
    fn geometry(&self, model: &Model, metres: f64) -> Result<LegGeometry, ApiError> {
        let scale = if self.si { metres } else { 1.0 };
        LegGeometry::from_lengths(
            self.thigh,
            self.shank,
            self.knee,
            self.clearance,
            scale,
            model.params.leg_length,
        )
        .map_err(|e| geometry_error(&e, self.si, metres))
    }
}

async fn show(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<ScalingQuery>,
) -> Result<Response, ApiError> {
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
    let orbit = match &scaling {
        Some(scaling) => scaled_orbit_body(&row, &params, scaling),
        None => orbit_body(&row),
    };
    Ok(Json(OrbitDetail {
        orbit,
        parameters_used: params,
        multipliers: row.orbit.multipliers,
        symmetries,
        timing,
    })
    .into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrajectoryQuery {
    rate_hz: Option<f64>,
    strides: Option<u64>,
    /// `uniform` (default) or `exact`.
    grid: Option<String>,
    /// `true` or `false` (default): read here, so that a bad value names
    /// the field.
    #[serde(rename = "loop")]
    looped: Option<String>,
    format: Option<String>,
    mass_kg: Option<f64>,
    leg_length_m: Option<f64>,
    gravity: Option<f64>,
    /// The joint space: thigh and shank in m (with a scaling) or in model
    /// units, the knee direction, the swing clearance.
    thigh_m: Option<f64>,
    shank_m: Option<f64>,
    clearance_m: Option<f64>,
    thigh: Option<f64>,
    shank: Option<f64>,
    clearance: Option<f64>,
    knee: Option<String>,
}

async fn trajectory(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<TrajectoryQuery>,
    headers: axum::http::HeaderMap,
) -> Result<Response, ApiError> {
    let format = match query.format.as_deref() {
        None => Format::Json,
        Some(name) => Format::from_name(name).ok_or_else(|| {
            let names: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
            ApiError::invalid("format", format!("`{name}` is not a format"), names.join(", "))
        })?,
    };
    let grid = match query.grid.as_deref() {
        None => Grid::Uniform,
        Some(name) => Grid::from_name(name)
            .ok_or_else(|| ApiError::invalid("grid", format!("`{name}` is not a grid"), "uniform or exact"))?,
    };
    let looped = match query.looped.as_deref() {
        // An AMP motion loops (`LoopMode: "Wrap"`).
        None => format == Format::Amp,
        Some("false") if format == Format::Amp => {
            return Err(ApiError::inconsistent(
                "loop",
                "is false, but an AMP motion is a loop",
                "true (or left out) with format=amp",
            ))
        }
        Some("false") => false,
        Some("true") => true,
        Some(other) => {
            return Err(ApiError::invalid(
                "loop",
                format!("`{other}` is not a boolean"),
                "true or false",
            ))
        }
    };
    let rate_hz = query.rate_hz.unwrap_or(500.0);
    trajectory::check_rate(rate_hz).map_err(trajectory_error)?;
    let strides = trajectory::check_strides(query.strides.unwrap_or(1)).map_err(trajectory_error)?;
    let sampling = Sampling {
        rate_hz,
        strides,
        grid,
        looped,
    };
    sampling.check().map_err(trajectory_error)?;
    let scaling = ScalingQuery {
        mass_kg: query.mass_kg,
        leg_length_m: query.leg_length_m,
        gravity: query.gravity,
    }
    .scaling()?;
    let joints = JointQuery::from_query(&query, scaling.is_some())?;
    let request = TrajectoryRequest {
        orbit_id: id,
        rate_hz,
        strides,
        grid,
        looped,
        scaling,
        format,
        joints,
    };
    // Rendered before: no store read, no evaluation slot.
    if let Some(cached) = state.trajectories.get(&request.key()) {
        return Ok(match render::matching_tag(&headers, &cached.etag) {
            Some(tag) => render::not_modified(tag),
            None => cached.response_for(&headers).await,
        }
        .into_response());
    }
    let (row, model) = load(&state, id).await?;
    let time_unit = scaling.map(|s| s.units(&model).time).unwrap_or(1.0);
    let metres = scaling.map(|s| s.units(&model).length).unwrap_or(1.0);
    let geometry = joints.map(|j| j.geometry(&model, metres)).transpose()?;

    let duration = row.orbit.period * time_unit * strides as f64;
    // The events table holds 8 rows a stride, whatever the rate.
    let samples = match format {
        Format::EventsCsv | Format::Ocs2 => 0,
        _ => sampling.count(duration).map_err(trajectory_error)?,
    };
    if samples as f64 > MAX_SERVED_SAMPLES {
        return Err(ApiError::inconsistent(
            "rate_hz",
            format!(
                "* strides * period gives {samples} samples; this server returns at most {MAX_SERVED_SAMPLES} (lower rate_hz or strides)"
            ),
            format!("rate_hz * strides * period <= {MAX_SERVED_SAMPLES}"),
        ));
    }
    let orbit = row.orbit.orbit;
    // The tag is known from the inputs: a client that holds the body gets
    // its 304 without a render.
    let etag = request.etag(&row.model_id, orbit.as_array());
    if let Some(tag) = render::matching_tag(&headers, &etag) {
        return Ok(render::not_modified(tag).into_response());
    }
    if format == Format::EventsCsv {
        // Nothing to integrate: the orbit's own event times.
        let rendered = state
            .trajectories
            .get_or_render(request.key(), || async {
                let events =
                    trajectory::events(&model, &orbit, &sampling, scaling.as_ref()).map_err(trajectory_error)?;
                Ok::<_, ApiError>(Rendered::new(
                    etag,
                    format,
                    render::events_csv(&events, scaling.is_some()).into(),
                ))
            })
            .await?;
        return Ok(rendered.response_for(&headers).await.into_response());
    }
    if format.is_whole() || samples as f64 <= MAX_CACHED_SAMPLES {
        // npz, amp, mcap, ocs2, and JSON or CSV up to the cache's bound:
        // rendered whole (trajectory_formats) on one evaluation slot, once
        // however many ask at the same time, then kept.
        let provenance = formats::Provenance {
            orbit_id: Some(id),
            model_id: row.model_id.clone(),
            gait: row.orbit.gait,
        };
        let rendered = state
            .trajectories
            .get_or_render(request.key(), || async {
                let body = state
                    .evaluate(move || {
                        formats::render(
                            format,
                            &model,
                            &orbit,
                            &sampling,
                            scaling.as_ref(),
                            geometry,
                            &provenance,
                        )
                    })
                    .await?
                    .map_err(|e| match e {
                        formats::FormatError::Trajectory(e) => trajectory_error(e),
                        e @ formats::FormatError::Write { .. } => ApiError::Internal(e.into()),
                    })?;
                Ok::<_, ApiError>(Rendered::new(etag, format, body.into()))
            })
            .await?;
        return Ok(rendered.response_for(&headers).await.into_response());
    }
    // A large trajectory: the stride is simulated on the blocking pool
    // (one evaluation slot); the samples are computed and formatted a
    // chunk at a time as the client reads, so a connection holds one
    // stride and one chunk, however large the trajectory and however slow
    // the client.
    let sampler = state
        .evaluate(move || formats::sampler(&model, &orbit, &sampling, scaling.as_ref(), geometry))
        .await?
        .map_err(trajectory_error)?;
    // Fused: the compression layer polls once more after the end.
    let chunks = futures_util::StreamExt::fuse(trajectory_chunks(Arc::new(sampler), format));
    let mut response = axum::body::Body::from_stream(chunks).into_response();
    render::headers(response.headers_mut(), &etag, format);
    Ok(response)
}

/// The body of a trajectory as a stream of chunks: the head (CSV header
/// line, or the JSON members before `rows`), the rows a chunk at a time,
/// and the JSON tail; the same bytes as [`render::render`].
fn trajectory_chunks(
    sampler: Arc<trajectory::Sampler>,
    format: Format,
) -> impl futures_util::Stream<Item = Result<axum::body::Bytes, std::io::Error>> + Send + 'static {
    let head = render::head(&sampler, format);
    let total = sampler.len();
    futures_util::stream::unfold(Some(0usize), move |next| {
        let sampler = sampler.clone();
        let head = head.clone();
        async move {
            let start = next?;
            let mut out = if start == 0 { head } else { Vec::new() };
            render::write_rows(&sampler, start, format, &mut ryu::Buffer::new(), &mut out);
            let end = (start + render::SAMPLES_PER_CHUNK).min(total);
            let more = if end < total {
                Some(end)
            } else {
                if format == Format::Json {
                    out.extend_from_slice(b"]}");
                }
                None
            };
            Some((Ok(axum::body::Bytes::from(out)), more))
        }
    })
}
