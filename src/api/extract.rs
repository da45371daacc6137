//! Extractors whose rejections are [`ApiError`]s (so problem+json), for
//! JSON bodies, query strings and path segments.

use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use serde::de::DeserializeOwned;

use super::error::ApiError;

/// A JSON body (`Content-Type: application/json`).
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;
    async fn from_request(request: Request, state: &S) -> Result<Self, Self::Rejection> {
        let axum::Json(value) = axum::Json::<T>::from_request(request, state).await?;
        Ok(ApiJson(value))
    }
}

/// A query string.
pub struct ApiQuery<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let axum::extract::Query(value) = axum::extract::Query::<T>::from_request_parts(parts, state).await?;
        Ok(ApiQuery(value))
    }
}

/// Path parameters.
pub struct ApiPath<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for ApiPath<T> {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        match axum::extract::Path::<T>::from_request_parts(parts, state).await {
            Ok(axum::extract::Path(value)) => Ok(ApiPath(value)),
            Err(rejection) => Err(ApiError::InvalidInput {
                field: "path".into(),
                detail: rejection.body_text(),
                allowed: None,
            }),
        }
    }
}

/// Deserializes a model's parameters from a JSON object only (serde would
/// also take a positional array for a struct, which no client means).
pub fn model_object<'de, D>(deserializer: D) -> Result<gaitd_core::model::ModelParams, D::Error>
where
    D: serde::Deserializer<'de>,
{
    use serde::Deserialize;
    let map = serde_json::Map::<String, serde_json::Value>::deserialize(deserializer)?;
    gaitd_core::model::ModelParams::deserialize(serde_json::Value::Object(map)).map_err(serde::de::Error::custom)
}

/// Any JSON value, `null` included, as `Some` (with `#[serde(default)]`):
/// an absent field is `None`, a present one is `Some` whatever it holds,
/// for the handler to check with a message of its own.
pub fn present<'de, D>(deserializer: D) -> Result<Option<serde_json::Value>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    use serde::Deserialize;
    serde_json::Value::deserialize(deserializer).map(Some)
}

/// An optional number that may be left out but not given as `null` (the
/// spec types these fields as numbers; with `#[serde(default)]`).
pub fn number_not_null<'de, D>(deserializer: D) -> Result<Option<f64>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    use serde::Deserialize;
    f64::deserialize(deserializer).map(Some)
}

/// An optional value of any type that may be left out but not given as
/// `null` (the spec types these fields without null; with
/// `#[serde(default)]`).
pub fn not_null<'de, D, T>(deserializer: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::Deserialize<'de>,
{
    T::deserialize(deserializer).map(Some)
}

/// The query of a resource served as JSON or as a CSV table (`GET
/// /v1/maps/{id}`, `GET /v1/sweeps/{id}`): `format=json` (default) or
/// `format=csv`.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableQuery {
    #[serde(default)]
    format: Option<String>,
}

impl TableQuery {
    /// Whether the CSV table is asked for; another format is a 400 that
    /// names `format` (`what`: the resource, "map" or "sweep").
    pub fn csv(&self, what: &str) -> Result<bool, ApiError> {
        match self.format.as_deref() {
            None | Some("json") => Ok(false),
            Some("csv") => Ok(true),
            Some(other) => Err(ApiError::invalid(
                "format",
                format!("= `{other}` is not a {what} format"),
                "json (default) or csv",
            )),
        }
    }
}

/// A CSV table as a response.
pub fn csv_response(table: String) -> axum::response::Response {
    use axum::response::IntoResponse;
    ([(axum::http::header::CONTENT_TYPE, "text/csv; charset=utf-8")], table).into_response()
}
