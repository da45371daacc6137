//! `POST /v1/gaits`: "the orbit of this gait at this speed on this model".
//! Answered from the cache (200), by a job (202 + `Location`), or, when the
//! model's atlas is known and the gait absent at that speed, with 422
//! naming the speed intervals where it exists.
//!
//! The model is given either as `model` (dimensionless overrides of the
//! reference parameters) with `speed`, the apex speed in the model's
//! units, or as `robot` (SI units, [`gaitd_core::robot::Robot`]) with
//! `speed_m_per_s`, the apex speed in m/s. Each speed field has one unit,
//! so that a speed cannot be read in the wrong one; the pairs do not mix.
//! A robot is converted to its dimensionless model first, and everything
//! behind (model ids, cache, jobs, atlases) knows only that model: a robot
//! and a `model` request with the same parameters share their work. What
//! is the robot's is added to the answers here: the robot, the parameters
//! used, the SI figures and links that keep its scaling
//! ([`super::orbits::scaled_orbit_body`], [`super::jobs::scaled_job_body`]).

use std::str::FromStr;

use axum::extract::State;
use axum::http::{header, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::ApiError;
use super::extract::ApiJson;
use super::jobs::{self, JobBody};
use super::orbits::{self, OrbitBody};
use super::{links, prefer, AppState, Routes};
use crate::job::{JobFailure, JobStatus, Work};
use gaitd_core::atlas::SolveError;
use gaitd_core::gait::Gait;
use gaitd_core::model::ModelParams;
use gaitd_core::robot::Units;
use gaitd_core::robot::{self, Robot};

use gaitd_core::atlas::SOLVE_SPEED_RANGE as SPEED_RANGE;

pub fn routes() -> Routes {
    Routes::default().route(Method::POST, "/v1/gaits", create)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct GaitRequest {
    /// Overrides of the reference parameters; not with `robot`.
    /// Read by [`ModelParams::from_json`] so that every problem is
    /// reported at once, each naming the member as the client wrote it.
    #[serde(default, deserialize_with = "super::extract::present")]
    pub(super) model: Option<Value>,
    /// A robot in SI units, read by [`Robot::from_json`] so that an error
    /// names the robot's field.
    #[serde(default, deserialize_with = "super::extract::present")]
    pub(super) robot: Option<Value>,
    pub(super) gait: String,
    /// Apex speed in the model's units, sqrt(g L); not with `robot`.
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    pub(super) speed: Option<f64>,
    /// Apex speed in m/s; only with `robot`.
    #[serde(default, deserialize_with = "super::extract::number_not_null")]
    pub(super) speed_m_per_s: Option<f64>,
}

/// A robot's side of a request.
pub(super) struct RobotRequest {
    pub(super) robot: Robot,
    /// The SI value of the model's units for this robot.
    pub(super) units: Units,
    pub(super) speed_m_per_s: f64,
}

/// A request in the model's units.
pub(super) struct Resolved {
    pub(super) gait: Gait,
    pub(super) params: ModelParams,
    /// Apex speed in the model's units.
    pub(super) speed: f64,
    pub(super) robot: Option<RobotRequest>,
}

/// Parses a gait name (case-insensitive).
pub fn parse_gait(field: &str, text: &str) -> Result<Gait, ApiError> {
    // The problem lists every code with its meaning (`gaits`).
    Gait::from_str(text).map_err(|e| ApiError::InvalidInput {
        field: field.into(),
        detail: e,
        allowed: Some(format!("a gait code, one of {}", Gait::codes())),
    })
}

/// Checks an apex speed: finite and in [0, 20]; `-0` is `0`.
pub fn check_speed(speed: f64) -> Result<f64, ApiError> {
    let (lo, hi) = SPEED_RANGE;
    gaitd_core::atlas::speed_within(speed, SPEED_RANGE).ok_or_else(|| {
        ApiError::invalid(
            "speed",
            format!("= {speed:?} is out of range"),
            format!("finite and in [{lo}, {hi}]"),
        )
    })
}

/// Converts a speed in m/s to the model's apex speed for a robot whose
/// units are `units`, and checks it against [`SPEED_RANGE`]; the error
/// states the range in m/s for this robot.
fn check_speed_m_per_s(speed_m_per_s: f64, units: &Units) -> Result<f64, ApiError> {
    let speed = robot::model_speed(speed_m_per_s, units);
    check_speed(speed).map_err(|_| {
        let (lo, hi) = SPEED_RANGE;
        ApiError::inconsistent(
            "speed_m_per_s",
            format!(
                "= {speed_m_per_s:?} m/s is out of range for this robot (it is apex speed {speed:?} in units of sqrt(g L) = {:.4} m/s)",
                units.speed
            ),
            format!(
                "finite and in [{}, {:.4}] m/s for this robot (apex speed [{lo}, {hi}] times sqrt(g L) = {:.4} m/s)",
                lo * units.speed,
                hi * units.speed,
                units.speed
            ),
        )
    })
}

/// The model a request names, in the model's units: `model` (overrides
/// of the reference parameters), `robot` (SI units), or neither (the
/// reference model). [`request_model`] reads it for a request that names
/// nothing else (`POST /v1/models`); `POST /v1/gaits` reads it with its
/// speed, from the same parts.
pub(super) struct RequestModel {
    pub params: ModelParams,
    /// With `robot`: the robot and the SI value of the model's units for
    /// it.
    pub robot: Option<(Robot, Units)>,
}

/// Reads `model` or `robot` (present members, whatever JSON they hold):
/// refused together (422 naming both); every problem of their fields in
/// one answer (400 for a value out of its own range), then what the
/// fields give together (422: a derived model parameter out of range).
pub(super) fn request_model(model: Option<Value>, robot: Option<Value>) -> Result<RequestModel, ApiError> {
    model_or_robot(&model, &robot)?;
    match robot {
        None => Ok(RequestModel {
            params: model_params(model.as_ref()).map_err(ApiError::several)?,
            robot: None,
        }),
        Some(robot) => {
            let robot = parse_robot(&robot).map_err(ApiError::several)?;
            let (params, units) = robot_model(&robot)?;
            Ok(RequestModel {
                params,
                robot: Some((robot, units)),
            })
        }
    }
}

/// `model` and `robot` do not go together.
pub(super) fn model_or_robot(model: &Option<Value>, robot: &Option<Value>) -> Result<(), ApiError> {
    if model.is_some() && robot.is_some() {
        return Err(ApiError::ConflictingFields {
            fields: vec!["model", "robot"],
            detail: "give either `model` (dimensionless parameters) or `robot` (SI units), not both".into(),
        });
    }
    Ok(())
}

/// The parameters of the `model` member, or the reference model's
/// without one; every problem ([`parse_model`]).
pub(super) fn model_params(model: Option<&Value>) -> Result<ModelParams, Vec<ApiError>> {
    match model {
        None => Ok(ModelParams::default()),
        Some(model) => parse_model(model),
    }
}

/// The dimensionless model of a robot whose every field was in its range,
/// and the SI value of its units; a model parameter derived from the
/// fields together that is out of range is a 422 naming the field.
pub(super) fn robot_model(robot: &Robot) -> Result<(ModelParams, Units), ApiError> {
    let params = robot.to_params().map_err(robot_error)?;
    let units = robot.units(&params);
    Ok((params, units))
}

/// Reads the `robot` member: a JSON object of SI fields; every problem.
pub(super) fn parse_robot(value: &Value) -> Result<Robot, Vec<ApiError>> {
    let names: Vec<&str> = robot::FIELDS.iter().map(|f| f.name).collect();
    let object = value.as_object().ok_or_else(|| {
        vec![ApiError::invalid(
            "robot",
            "is not a JSON object",
            format!("an object of SI fields: {}", names.join(", ")),
        )]
    })?;
    Robot::from_json_all(object).map_err(|errors| errors.into_iter().map(robot_error).collect())
}

/// Reads the `model` member: a JSON object of parameter overrides; every
/// problem, each named `model.NAME` as the client wrote it. A value out
/// of its own range is a 400, a derived quantity out of range a 422.
pub fn parse_model(value: &Value) -> Result<ModelParams, Vec<ApiError>> {
    let names: Vec<String> = gaitd_core::model::PARAMETER_NAMES
        .iter()
        .map(|(n, s)| format!("{n} ({s})"))
        .collect();
    let object = value.as_object().ok_or_else(|| {
        vec![ApiError::invalid(
            "model",
            "is not a JSON object",
            format!("an object of model parameters: {}", names.join(", ")),
        )]
    })?;
    ModelParams::from_json(object).map_err(|errors| {
        errors
            .into_iter()
            .map(|e| {
                let field = format!("model.{}", e.field);
                if e.derived {
                    ApiError::inconsistent(field, e.problem, e.allowed)
                } else {
                    ApiError::invalid(field, e.problem, e.allowed)
                }
            })
            .collect()
    })
}

/// A robot's field out of its range is a 400; a value wrong given the
/// other fields (or fields that give no valid model) a 422.
fn robot_error(e: robot::RobotError) -> ApiError {
    let field = match e.field.as_str() {
        "robot" => "robot".to_string(),
        field => format!("robot.{field}"),
    };
    if e.relational {
        ApiError::inconsistent(field, e.problem, e.allowed)
    } else {
        ApiError::invalid(field, e.problem, e.allowed)
    }
}

/// Checks which fields were given together, then every value; the
/// request in the model's units.
pub(super) fn resolve(request: GaitRequest) -> Result<Resolved, ApiError> {
    let conflict = |fields: Vec<&'static str>, detail: &str| ApiError::ConflictingFields {
        fields,
        detail: detail.into(),
    };
    let GaitRequest {
        model,
        robot,
        gait,
        speed,
        speed_m_per_s,
    } = request;
    model_or_robot(&model, &robot)?;
    if speed.is_some() && speed_m_per_s.is_some() {
        return Err(conflict(
            vec!["speed", "speed_m_per_s"],
            "give the apex speed once: `speed` in the model's units, or `speed_m_per_s` in m/s with a `robot`",
        ));
    }
    if robot.is_some() && speed.is_some() {
        return Err(conflict(
            vec!["robot", "speed"],
            "with `robot` the apex speed is given in m/s, as `speed_m_per_s`; `speed` is in the model's units, sqrt(g L)",
        ));
    }
    if robot.is_none() && speed_m_per_s.is_some() {
        return Err(conflict(
            vec!["speed_m_per_s", "robot"],
            "`speed_m_per_s` is in m/s and needs a `robot` to convert it; with `model` (or neither), give `speed` in the model's units",
        ));
    }
    // Every problem of the fields at once, in one answer.
    let mut errors = Vec::new();
    let gait = parse_gait("gait", &gait).map_err(|e| errors.push(e)).ok();
    let Some(robot) = robot else {
        let speed = speed
            .ok_or_else(|| {
                let (lo, hi) = SPEED_RANGE;
                ApiError::invalid(
                    "speed",
                    "is missing",
                    format!("the apex speed in the model's units, finite and in [{lo}, {hi}]"),
                )
            })
            .and_then(check_speed)
            .map_err(|e| errors.push(e))
            .ok();
        let params = model_params(model.as_ref()).map_err(|e| errors.extend(e)).ok();
        return match (gait, speed, params) {
            (Some(gait), Some(speed), Some(params)) => Ok(Resolved {
                gait,
                params,
                speed,
                robot: None,
            }),
            _ => Err(ApiError::several(errors)),
        };
    };
    let speed_m_per_s = speed_m_per_s
        .ok_or_else(|| ApiError::invalid("speed_m_per_s", "is missing", "the apex speed in m/s (with `robot`)"))
        .map_err(|e| errors.push(e))
        .ok();
    let robot = parse_robot(&robot).map_err(|e| errors.extend(e)).ok();
    let (Some(gait), Some(speed_m_per_s), Some(robot)) = (gait, speed_m_per_s, robot) else {
        return Err(ApiError::several(errors));
    };
    // Every field was in its range; a model parameter derived from them
    // together is not.
    let (params, units) = robot_model(&robot)?;
    let speed = check_speed_m_per_s(speed_m_per_s, &units)?;
    Ok(Resolved {
        gait,
        params,
        speed,
        robot: Some(RobotRequest {
            robot,
            units,
            speed_m_per_s,
        }),
    })
}

/// What a robot's answer adds to a body: the robot and the parameters
/// it became (and, in the body's `si`, the speed it asked for in m/s).
#[derive(Debug, Serialize)]
struct RobotPart<'a> {
    robot: &'a Robot,
    parameters_used: &'a ModelParams,
}

/// `200` to `POST /v1/gaits`: every orbit of the gait at the speed under
/// `orbits`, most stable first, and the first one's fields also at the
/// top level.
#[derive(Debug, Serialize)]
struct Solved<'a> {
    #[serde(flatten)]
    first: OrbitBody,
    orbits: Vec<OrbitBody>,
    #[serde(flatten)]
    robot: Option<RobotPart<'a>>,
}

/// `202` to `POST /v1/gaits`: the job, and what a robot adds.
#[derive(Debug, Serialize)]
struct Accepted<'a> {
    #[serde(flatten)]
    job: JobBody,
    #[serde(flatten)]
    robot: Option<RobotPart<'a>>,
}

async fn create(
    State(state): State<AppState>,
    headers: axum::http::HeaderMap,
    ApiJson(request): ApiJson<GaitRequest>,
) -> Result<Response, ApiError> {
    let resolved = resolve(request)?;
    // A cached answer needs no write (the model's id is a function of its
    // parameters), so it is served from a database that refuses writes.
    let model_id = crate::store::model_id(&resolved.params);
    if let Some(answer) = known_answer(&state, &model_id, &resolved).await? {
        return Ok(answer);
    }
    let Resolved {
        gait,
        params,
        speed,
        robot,
    } = &resolved;
    let (gait, params, speed) = (*gait, *params, *speed);
    // The job's row and its model's are written together by the submit;
    // a request refused (queue full) writes neither.
    let mut job = state.jobs.submit(&model_id, params, Work::Gait { gait, speed }).await?;
    // `Prefer: wait=N`: the answer itself if the job ends within N s: the
    // store's (the orbits, or an absent gait on the stored atlas), else
    // the job's own failure (an absent gait on the gait's targeted
    // atlas, before the whole atlas is stored).
    let wait = prefer::wait(&headers);
    if let Some(wait) = wait {
        if let Some(ended) = state.jobs.wait(&job.id, wait).await? {
            if !matches!(ended.status, JobStatus::Queued | JobStatus::Running) {
                let answer = match known_answer(&state, &model_id, &resolved).await {
                    Ok(Some(answer)) => Some(answer),
                    Err(e) => Some(e.into_response()),
                    Ok(None) => ended
                        .error
                        .as_ref()
                        .map(|failure| failure_error(failure, &model_id, &resolved).into_response()),
                };
                if let Some(mut answer) = answer {
                    answer.headers_mut().extend([prefer::applied(wait)]);
                    return Ok(answer);
                }
            }
            job = ended;
        }
    }
    let (location, body) = match robot {
        None => (
            links::job(&job.id),
            Accepted {
                job: jobs::job_body(&job),
                robot: None,
            },
        ),
        Some(r) => {
            let scaling = r.robot.scaling();
            let mut job_body = jobs::scaled_job_body(&job, &params, &scaling);
            if let Some(si) = &mut job_body.si {
                si.requested_speed_m_per_s = Some(r.speed_m_per_s);
            }
            let body = Accepted {
                job: job_body,
                robot: Some(RobotPart {
                    robot: &r.robot,
                    parameters_used: &params,
                }),
            };
            (links::scaled(&links::job(&job.id), &scaling), body)
        }
    };
    let mut response = (StatusCode::ACCEPTED, [(header::LOCATION, location)], Json(body)).into_response();
    response.headers_mut().extend(wait.map(prefer::applied));
    Ok(response)
}

/// The 422 of a gait absent at the requested speed, with the intervals
/// where it exists (and in m/s for a robot).
fn absent_error(
    resolved: &Resolved,
    intervals: Vec<(f64, f64)>,
    advice: Option<&gaitd_core::sensitivity::Advice>,
) -> ApiError {
    let (gait, speed) = (resolved.gait, resolved.speed);
    match &resolved.robot {
        None => {
            let detail = SolveError::GaitAbsent {
                gait,
                speed,
                intervals: intervals.clone(),
            }
            .to_string();
            ApiError::gait_absent(detail, intervals, advice)
        }
        Some(r) => ApiError::GaitAbsent {
            detail: robot::absent_message(gait, speed, &intervals, &r.units),
            field: "speed_m_per_s",
            intervals_m_per_s: Some(robot::intervals_m_per_s(&intervals, &r.units)),
            intervals,
            advice: advice.map(|a| Box::new((a.text(Some(&r.robot)), a.clone()))),
        },
    }
}

/// The problem a failed gait job is answered with: its absent gait as
/// [`absent_error`] words it, any other failure as the job records it.
fn failure_error(failure: &JobFailure, model_id: &str, resolved: &Resolved) -> ApiError {
    match failure {
        JobFailure::GaitAbsent { intervals, advice, .. } => absent_error(resolved, intervals.clone(), advice.as_ref()),
        other => ApiError::from_failure(other, model_id),
    }
}

/// The answer the store has for a request now, without a job: the cached
/// orbits (200), an absent gait on an atlas that reaches the speed's
/// window (422), or the model's failed atlas; `None` when it takes a job.
async fn known_answer(state: &AppState, model_id: &str, resolved: &Resolved) -> Result<Option<Response>, ApiError> {
    let Resolved {
        gait,
        params,
        speed,
        robot,
    } = resolved;
    let (gait, speed) = (*gait, *speed);
    let solved = state.store.solved_orbits(model_id, gait, speed).await?;
    if !solved.is_empty() {
        // Every orbit of the gait at the speed under `orbits`, most stable
        // first; the first one's fields also at the top level.
        let one = |orbit| match &robot {
            None => orbits::orbit_body(orbit),
            Some(r) => orbits::scaled_orbit_body(orbit, params, &r.robot.scaling()),
        };
        let all: Vec<OrbitBody> = solved.iter().map(one).collect();
        let mut first = all[0].clone();
        if let (Some(si), Some(r)) = (&mut first.si, &robot) {
            si.requested_speed_m_per_s = Some(r.speed_m_per_s);
        }
        let body = Solved {
            first,
            orbits: all,
            robot: robot.as_ref().map(|r| RobotPart {
                robot: &r.robot,
                parameters_used: params,
            }),
        };
        return Ok(Some((StatusCode::OK, Json(body)).into_response()));
    }
    let work = Work::Gait { gait, speed };
    // Absent at once only where the atlas reaches the speed's window;
    // otherwise the job computes a wider one.
    let known = state.jobs.ready_atlas(model_id).await?;
    if let Some(atlas) = known.filter(|a| a.covers(state.jobs.atlas_window(&work))) {
        let intervals = atlas.intervals(gait);
        let inside = intervals.iter().any(|&(a, b)| speed >= a - 1e-12 && speed <= b + 1e-12);
        if !inside {
            // The advice takes a fold's location and a few Jacobians: on
            // the blocking pool.
            let advice = tokio::task::spawn_blocking(move || gaitd_core::sensitivity::advice(&atlas, gait, speed))
                .await
                .ok()
                .flatten();
            return Err(absent_error(resolved, intervals, advice.as_ref()));
        }
    }
    // The model's atlas failed before (this atlas version): the same
    // answer at once, not the same computation again.
    if let Some(failure) = state.jobs.atlas_failure(model_id).await? {
        return Err(ApiError::from_failure(&failure, model_id));
    }
    Ok(None)
}
