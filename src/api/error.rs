//! The service's one error type and its RFC 9457 `application/problem+json`
//! rendering.
//!
//! Handlers return `Result<_, ApiError>` and use `?`; every 4xx says what
//! was wrong with the request (the field, the value, the allowed range),
//! every 5xx is logged here with its cause and answered with a generic
//! text, so internal details never reach the client. Responses that do not
//! come from a handler (axum's 404/405, the body limit's 413, the timeout's
//! 408) are rewritten into problems by [`problem_for_plain_errors`].

use axum::extract::rejection::{JsonRejection, QueryRejection};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use gaitd_core::model::ParameterError;

use crate::job::JobFailure;
use crate::jobs::SubmitError;
use crate::store::StoreError;

/// The media type of a problem document.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// A problem document (RFC 9457 §3) with this service's extension members.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Problem {
    /// A URI reference naming the kind of problem (`/problems/...`).
    #[serde(rename = "type")]
    pub kind: String,
    pub title: String,
    pub status: u16,
    pub detail: String,
    /// The request field at fault (a JSON pointer-like dotted path or a
    /// query parameter name).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub field: Option<String>,
    /// For fields that cannot be given together (or one without the
    /// other): every field involved.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub fields: Option<Vec<String>>,
    /// The values the field accepts.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub allowed: Option<String>,
    /// For an absent gait: the speed intervals where it exists (apex
    /// speeds in the model's units).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub intervals: Option<Vec<[f64; 2]>>,
    /// For an absent gait of a robot: the same intervals in m/s.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub intervals_m_per_s: Option<Vec<[f64; 2]>>,
    /// For an absent gait: what would move its nearest interval to the
    /// speed, in words.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub advice: Option<String>,
    /// The same as numbers: the interval's end, and d end / d parameter
    /// for each parameter that moves it (model units).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub sensitivities: Option<gaitd_core::sensitivity::Advice>,
    /// For an unknown bifurcation point: the labels of the points the
    /// model's atlas has.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub labels: Option<Vec<String>>,
    /// For a request body with invalid fields: every problem found, each
    /// naming the field as the client wrote it (`model.k`, `robot.mass_kg`);
    /// `field`, `detail` and `allowed` are the first one's.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub errors: Option<Vec<FieldProblem>>,
    /// For a gait name that is not a code: every code with its meaning.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub gaits: Option<Vec<GaitCode>>,
}

/// One problem of a request's field.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct FieldProblem {
    pub field: String,
    pub detail: String,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub allowed: Option<String>,
}

/// A gait code and its meaning.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct GaitCode {
    pub code: String,
    pub meaning: String,
}

/// Every gait code with its meaning, in the paper's order.
pub fn gait_codes() -> Vec<GaitCode> {
    gaitd_core::Gait::ALL
        .iter()
        .map(|g| GaitCode {
            code: g.name().to_string(),
            meaning: g.description().to_string(),
        })
        .collect()
}

/// Longest `detail` of a problem, in characters: a detail that quotes the
/// request (a 60 KB gait name, say) is cut to a prefix.
pub const MAX_DETAIL_CHARS: usize = 512;

/// `text` cut to at most `max` characters, marked with an ellipsis.
pub fn bounded(text: String, max: usize) -> String {
    match text.char_indices().nth(max) {
        None => text,
        Some((end, _)) => format!("{}...", &text[..end]),
    }
}

impl Problem {
    /// A problem of kind `/problems/{kind}` with no extension members; the
    /// detail is cut to [`MAX_DETAIL_CHARS`].
    pub fn new(kind: &str, title: &str, status: StatusCode, detail: String) -> Problem {
        Problem {
            kind: format!("/problems/{kind}"),
            title: title.to_string(),
            status: status.as_u16(),
            detail: bounded(detail, MAX_DETAIL_CHARS),
            field: None,
            fields: None,
            allowed: None,
            intervals: None,
            intervals_m_per_s: None,
            advice: None,
            sensitivities: None,
            labels: None,
            errors: None,
            gaits: None,
        }
    }
}

/// Every way a request can fail.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// The body is not the JSON the route expects (syntax, types, unknown
    /// fields), or is not JSON at all.
    #[error("{detail}")]
    MalformedBody { status: StatusCode, detail: String },
    /// A query string that does not parse.
    #[error("{0}")]
    MalformedQuery(String),
    /// A well-formed value outside what is accepted.
    #[error("`{field}` {detail}")]
    InvalidInput {
        field: String,
        detail: String,
        allowed: Option<String>,
    },
    /// A value that is wrong given the others (an interval that does not
    /// contain the model's value, a speed in m/s outside what the robot's
    /// units allow): `field` is the one to change, if one is, `fields`
    /// every field involved. Such a rule cannot be stated in the schema,
    /// so the request is well formed (422), not malformed (400).
    #[error("{}{detail}", field.as_ref().map(|f| format!("`{f}` ")).unwrap_or_default())]
    InvalidTogether {
        field: Option<String>,
        fields: Vec<String>,
        detail: String,
        allowed: String,
    },
    /// A model parameter outside its range.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// Fields that exclude each other were given together, or one was
    /// given without the one it needs.
    #[error("{detail}")]
    ConflictingFields { fields: Vec<&'static str>, detail: String },
    /// The gait does not exist at the requested speed on this model.
    /// `field` is the request's speed field; for a robot the intervals
    /// are also given in m/s.
    #[error("{detail}")]
    GaitAbsent {
        detail: String,
        field: &'static str,
        intervals: Vec<(f64, f64)>,
        intervals_m_per_s: Option<Vec<(f64, f64)>>,
        /// What would move the nearest interval to the speed, in words
        /// (the request's units) and as numbers (model units).
        advice: Option<Box<(String, gaitd_core::sensitivity::Advice)>>,
    },
    /// Several problems of one request, all reported in one answer
    /// (never fewer than two; see [`ApiError::several`]). A 400 when one
    /// of them is, else a 422.
    #[error("{} problems: {}", .0.len(), .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Several(Vec<ApiError>),
    /// The model's atlas has no bifurcation point with this label.
    #[error("{detail}")]
    UnknownPoint { detail: String, labels: Vec<String> },
    #[error("{what} `{id}` does not exist")]
    NotFound { what: &'static str, id: String },
    #[error("{0}")]
    Conflict(String),
    /// A computation that ran and failed for a reason that is about the
    /// request, not the server (a correction that did not converge).
    #[error("{0}")]
    Unprocessable(String),
    /// The server takes no more work now (its job queue is full); the
    /// client may retry after `Retry-After` seconds.
    #[error("{0}")]
    Overloaded(String),
    /// The most designs and maps are queued or running already (429, with
    /// `Retry-After`): other requests are still taken.
    #[error("{0}")]
    StudiesBusy(String),
    /// The most sweep points are queued or running already (429, with
    /// `Retry-After`): other requests are still taken.
    #[error("{0}")]
    SweepsBusy(String),
    /// A failure of the server, not of the request, whose detail is safe
    /// to show (a job interrupted by crashes too often).
    #[error("{0}")]
    ServerFailure(String),
    #[error("database error")]
    Database(#[from] sqlx::Error),
    #[error("internal error")]
    Internal(#[from] anyhow::Error),
}

impl ApiError {
    pub fn invalid(field: impl Into<String>, detail: impl Into<String>, allowed: impl Into<String>) -> Self {
        ApiError::InvalidInput {
            field: field.into(),
            detail: detail.into(),
            allowed: Some(allowed.into()),
        }
    }

    /// A value wrong given the others ([`ApiError::InvalidTogether`]), with
    /// `field` the one to change and the only one named.
    pub fn inconsistent(field: impl Into<String>, detail: impl Into<String>, allowed: impl Into<String>) -> Self {
        let field = field.into();
        ApiError::InvalidTogether {
            fields: vec![field.clone()],
            field: Some(field),
            detail: detail.into(),
            allowed: allowed.into(),
        }
    }

    /// An absent gait, for a request in the model's units.
    pub fn gait_absent(
        detail: String,
        intervals: Vec<(f64, f64)>,
        advice: Option<&gaitd_core::sensitivity::Advice>,
    ) -> Self {
        ApiError::GaitAbsent {
            detail,
            field: "speed",
            intervals,
            intervals_m_per_s: None,
            advice: advice.map(|a| Box::new((a.text(None), a.clone()))),
        }
    }

    /// No point `point` among the bifurcation points `labels` of the
    /// atlas of model `model_id`.
    pub fn unknown_point(model_id: &str, point: &str, labels: Vec<String>) -> Self {
        let has = if labels.is_empty() {
            "it has none".to_string()
        } else {
            format!("it has {}", labels.join(", "))
        };
        ApiError::UnknownPoint {
            detail: format!("the atlas of model {model_id} has no bifurcation point labelled `{point}`; {has}"),
            labels,
        }
    }

    pub fn not_found(what: &'static str, id: impl ToString) -> Self {
        ApiError::NotFound {
            what,
            id: id.to_string(),
        }
    }

    /// All of `errors` in one answer: the error itself when there is one.
    /// Panics on an empty list.
    pub fn several(mut errors: Vec<ApiError>) -> Self {
        if errors.len() == 1 {
            errors.swap_remove(0)
        } else {
            assert!(!errors.is_empty(), "ApiError::several of no errors");
            ApiError::Several(errors)
        }
    }

    /// A problem of one field, for a problem's `errors`.
    fn field_problem(&self) -> Option<FieldProblem> {
        let p = self.problem();
        p.field.map(|field| FieldProblem {
            field,
            detail: p.detail,
            allowed: p.allowed,
        })
    }

    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::Several(errors) => {
                if errors.iter().any(|e| e.status() == StatusCode::BAD_REQUEST) {
                    StatusCode::BAD_REQUEST
                } else {
                    StatusCode::UNPROCESSABLE_ENTITY
                }
            }
            ApiError::MalformedBody { status, .. } => *status,
            ApiError::MalformedQuery(_) | ApiError::InvalidInput { .. } => StatusCode::BAD_REQUEST,
            ApiError::Parameter(e) if !e.derived => StatusCode::BAD_REQUEST,
            ApiError::Parameter(_)
            | ApiError::InvalidTogether { .. }
            | ApiError::ConflictingFields { .. }
            | ApiError::GaitAbsent { .. }
            | ApiError::UnknownPoint { .. }
            | ApiError::Unprocessable(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::NotFound { .. } => StatusCode::NOT_FOUND,
            ApiError::Conflict(_) => StatusCode::CONFLICT,
            ApiError::Overloaded(_) => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::StudiesBusy(_) | ApiError::SweepsBusy(_) => StatusCode::TOO_MANY_REQUESTS,
            ApiError::ServerFailure(_) | ApiError::Database(_) | ApiError::Internal(_) => {
                StatusCode::INTERNAL_SERVER_ERROR
            }
        }
    }

    /// The problem document; internal errors get a generic detail.
    pub fn problem(&self) -> Problem {
        let status = self.status();
        let base = |kind: &str, title: &str, detail: String| Problem::new(kind, title, status, detail);
        let pairs = |intervals: &[(f64, f64)]| intervals.iter().map(|&(a, b)| [a, b]).collect::<Vec<_>>();
        match self {
            // A body over the limit is the same problem however it was
            // sent: announced by Content-Length (the limit layer's 413) or
            // found while reading a chunked one (this rejection's 413).
            ApiError::MalformedBody { status, .. } if *status == StatusCode::PAYLOAD_TOO_LARGE => base(
                "body-too-large",
                "Request body too large",
                "the request body exceeds the server's limit".into(),
            ),
            ApiError::MalformedBody { detail, .. } => {
                let mut p = base("malformed-body", "Malformed request body", detail.clone());
                p.field = Some("body".into());
                p
            }
            ApiError::MalformedQuery(detail) => {
                let mut p = base("malformed-query", "Malformed query string", detail.clone());
                p.field = Some("query".into());
                p
            }
            ApiError::InvalidInput { field, allowed, .. } => {
                let mut p = base("invalid-input", "Invalid input", self.to_string());
                p.field = Some(field.clone());
                p.allowed = allowed.clone();
                p.errors = Some(vec![FieldProblem {
                    field: field.clone(),
                    detail: p.detail.clone(),
                    allowed: allowed.clone(),
                }]);
                if field == "gait" || field.ends_with(".gait") {
                    p.gaits = Some(gait_codes());
                }
                p
            }
            ApiError::Several(errors) => {
                let first = errors[0].problem();
                let kind = if status == StatusCode::BAD_REQUEST {
                    "invalid-input"
                } else {
                    "inconsistent-input"
                };
                let title = if status == StatusCode::BAD_REQUEST {
                    "Invalid input"
                } else {
                    "Inconsistent input"
                };
                let mut p = base(kind, title, self.to_string());
                p.field = first.field;
                p.allowed = first.allowed;
                p.errors = Some(errors.iter().filter_map(ApiError::field_problem).collect());
                p.gaits = errors.iter().find_map(|e| e.problem().gaits);
                p
            }
            ApiError::InvalidTogether {
                field, fields, allowed, ..
            } => {
                let mut p = base("inconsistent-input", "Inconsistent input", self.to_string());
                p.field = field.clone();
                p.fields = Some(fields.clone());
                p.allowed = Some(allowed.clone());
                p
            }
            ApiError::Parameter(e) if e.derived => {
                let field = format!("model.{}", e.field);
                let mut p = base("inconsistent-input", "Inconsistent input", e.to_string());
                p.fields = Some(vec![field.clone()]);
                p.field = Some(field);
                p.allowed = Some(e.allowed.to_string());
                p
            }
            ApiError::Parameter(e) => {
                let mut p = base("invalid-model-parameter", "Invalid model parameter", e.to_string());
                p.field = Some(format!("model.{}", e.field));
                p.allowed = Some(e.allowed.to_string());
                p.errors = Some(vec![FieldProblem {
                    field: format!("model.{}", e.field),
                    detail: p.detail.clone(),
                    allowed: p.allowed.clone(),
                }]);
                p
            }
            ApiError::ConflictingFields { fields, detail } => {
                let mut p = base("conflicting-fields", "Conflicting fields", detail.clone());
                p.fields = Some(fields.iter().map(|f| f.to_string()).collect());
                p
            }
            ApiError::GaitAbsent {
                detail,
                field,
                intervals,
                intervals_m_per_s,
                advice,
            } => {
                let mut p = base("gait-absent", "Gait does not exist at this speed", detail.clone());
                p.field = Some(field.to_string());
                p.intervals = Some(pairs(intervals));
                p.intervals_m_per_s = intervals_m_per_s.as_deref().map(pairs);
                if let Some(pair) = advice {
                    let (text, numbers) = &**pair;
                    p.advice = Some(text.clone());
                    p.sensitivities = Some(numbers.clone());
                }
                p
            }
            ApiError::UnknownPoint { detail, labels } => {
                let mut p = base("unknown-point", "No such bifurcation point", detail.clone());
                p.field = Some("point".into());
                p.allowed = Some(if labels.is_empty() {
                    "none: the model's atlas has no bifurcation points".into()
                } else {
                    format!("one of {}", labels.join(", "))
                });
                p.labels = Some(labels.clone());
                p
            }
            ApiError::NotFound { .. } => base("not-found", "Not found", self.to_string()),
            ApiError::Conflict(detail) => base("conflict", "Conflict", detail.clone()),
            ApiError::Unprocessable(detail) => base("computation-failed", "Computation failed", detail.clone()),
            ApiError::Overloaded(detail) => base("overloaded", "Server busy", detail.clone()),
            ApiError::StudiesBusy(detail) => base("studies-busy", "Too many designs and maps", detail.clone()),
            ApiError::SweepsBusy(detail) => base("sweeps-busy", "Too many sweep points", detail.clone()),
            ApiError::ServerFailure(detail) => base("server-failure", "Server failure", detail.clone()),
            ApiError::Database(_) | ApiError::Internal(_) => base(
                "internal",
                "Internal server error",
                "the server failed to handle this request; the failure has been logged".into(),
            ),
        }
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::Database(e) => ApiError::Database(e),
            other => ApiError::Internal(other.into()),
        }
    }
}

impl From<SubmitError> for ApiError {
    fn from(e: SubmitError) -> Self {
        match e {
            SubmitError::Store(e) => e.into(),
            full @ SubmitError::Full { .. } => ApiError::Overloaded(full.to_string()),
            busy @ SubmitError::StudiesFull { .. } => ApiError::StudiesBusy(busy.to_string()),
            busy @ SubmitError::SweepsFull { .. } => ApiError::SweepsBusy(busy.to_string()),
        }
    }
}

impl ApiError {
    /// How a job's failure is answered; `model_id` is the job's model.
    pub fn from_failure(failure: &JobFailure, model_id: &str) -> ApiError {
        match failure {
            JobFailure::GaitAbsent {
                detail,
                intervals,
                advice,
            } => ApiError::gait_absent(detail.clone(), intervals.clone(), advice.as_ref()),
            JobFailure::UnknownPoint { label, labels } => ApiError::unknown_point(model_id, label, labels.clone()),
            JobFailure::InvalidModel {
                field,
                value,
                allowed,
                derived,
            } => {
                let detail = format!("= {value:?} is out of range");
                let field = format!("model.{field}");
                if *derived {
                    ApiError::inconsistent(field, detail, allowed.clone())
                } else {
                    ApiError::invalid(field, detail, allowed.clone())
                }
            }
            JobFailure::Failed { detail } => ApiError::Unprocessable(detail.clone()),
            JobFailure::Interrupted { attempts } => ApiError::ServerFailure(format!(
                "the job was interrupted {attempts} times while running (the server crashed or was killed) and is not run again"
            )),
            JobFailure::Internal => ApiError::Internal(anyhow::anyhow!("a job failed inside the server")),
        }
    }
}

/// Seconds a client is asked to wait (`Retry-After`) after a 503: the
/// job queue is full or a request ran over its time limit.
pub const RETRY_AFTER_SECS: u64 = 5;

/// Renders a problem with its status and media type; a 503 or 429 carries
/// `Retry-After`.
pub fn problem_response(problem: &Problem) -> Response {
    let status = StatusCode::from_u16(problem.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    let body = serde_json::to_vec(problem).unwrap_or_else(|_| b"{}".to_vec());
    let mut response = (status, body).into_response();
    response
        .headers_mut()
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    if status == StatusCode::SERVICE_UNAVAILABLE || status == StatusCode::TOO_MANY_REQUESTS {
        response
            .headers_mut()
            .insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_SECS));
    }
    response
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        match &self {
            ApiError::Database(e) => tracing::error!(error = %e, "database error"),
            ApiError::Internal(e) => tracing::error!(error = format!("{e:#}"), "internal error"),
            _ => {}
        }
        problem_response(&self.problem())
    }
}

impl From<JsonRejection> for ApiError {
    fn from(rejection: JsonRejection) -> Self {
        let status = match &rejection {
            JsonRejection::MissingJsonContentType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            JsonRejection::BytesRejection(_) => rejection.status(),
            _ => StatusCode::BAD_REQUEST,
        };
        // The rejection text names serde's error (field, line, column); it
        // is about the client's input, so it is safe to show.
        ApiError::MalformedBody {
            status,
            detail: rejection.body_text(),
        }
    }
}

impl From<QueryRejection> for ApiError {
    fn from(rejection: QueryRejection) -> Self {
        ApiError::MalformedQuery(rejection.body_text())
    }
}

/// Middleware: turns error responses that are not problems yet (axum's
/// 404 and 405, the body limit's 413, the timeout's 408, ...) into
/// problem documents, so that every 4xx/5xx is `application/problem+json`.
pub async fn problem_for_plain_errors(request: axum::extract::Request, next: axum::middleware::Next) -> Response {
    let response = next.run(request).await;
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let is_problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with(PROBLEM_JSON));
    if is_problem {
        return response;
    }
    let (parts, body) = response.into_parts();
    // Plain error bodies are short texts from axum or tower-http; keep a
    // bounded prefix as the detail when they are about the request.
    let text = match axum::body::to_bytes(body, 4096).await {
        Ok(bytes) => String::from_utf8_lossy(&bytes).trim().to_string(),
        Err(_) => String::new(),
    };
    let (kind, title, detail) = match status {
        StatusCode::NOT_FOUND => ("not-found", "Not found", "no resource at this path".to_string()),
        StatusCode::METHOD_NOT_ALLOWED => (
            "method-not-allowed",
            "Method not allowed",
            "this path does not accept this method".to_string(),
        ),
        StatusCode::PAYLOAD_TOO_LARGE => (
            "body-too-large",
            "Request body too large",
            "the request body exceeds the server's limit".to_string(),
        ),
        // The timeout layer answers 503; nothing else does.
        StatusCode::REQUEST_TIMEOUT | StatusCode::SERVICE_UNAVAILABLE => (
            "timeout",
            "Request timed out",
            "the request took longer than the server's time limit".to_string(),
        ),
        s if s.is_server_error() => (
            "internal",
            "Internal server error",
            "the server failed to handle this request; the failure has been logged".to_string(),
        ),
        s => (
            "client-error",
            s.canonical_reason().unwrap_or("Client error"),
            if text.is_empty() { s.to_string() } else { text },
        ),
    };
    if status.is_server_error() && status != StatusCode::SERVICE_UNAVAILABLE {
        tracing::error!(
            status = status.as_u16(),
            "plain server error response replaced by a problem"
        );
    }
    let problem = Problem::new(kind, title, status, detail);
    let mut response = problem_response(&problem);
    for (name, value) in parts.headers.iter() {
        if name != header::CONTENT_TYPE && name != header::CONTENT_LENGTH {
            response.headers_mut().insert(name.clone(), value.clone());
        }
    }
    response
}
