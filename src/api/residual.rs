//! `POST /v1/residual`: the 22 residuals of an orbit on a model, to check
//! an orbit from elsewhere (the paper's published orbits, another solver).

use axum::extract::State;
use axum::http::Method;
use axum::Json;
use serde::{Deserialize, Serialize};

use super::error::ApiError;
use super::extract::ApiJson;
use super::{AppState, Routes};
use gaitd_core::model::ModelParams;
use gaitd_core::orbit::admissible::Admissibility;
use gaitd_core::orbit::layout::{NAMES, ORBIT_DIM};
use gaitd_core::orbit::stride::{max_abs, StrideError};
use gaitd_core::orbit::OrbitVector;

pub fn routes() -> Routes {
    Routes::default().route(Method::POST, "/v1/residual", evaluate)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ResidualRequest {
    #[serde(default, deserialize_with = "super::extract::model_object")]
    model: ModelParams,
    orbit: Vec<f64>,
}

/// The residuals of an orbit, and whether it is a gait (MODEL.md §2).
#[derive(Debug, Serialize)]
struct ResidualBody {
    max_abs_residual: f64,
    residual: [f64; ORBIT_DIM],
    layout: [&'static str; ORBIT_DIM],
    admissible: bool,
    /// The first condition the orbit breaks (null for a gait).
    violation: Option<String>,
    admissibility: Admissibility,
}

async fn evaluate(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<ResidualRequest>,
) -> Result<Json<ResidualBody>, ApiError> {
    let model = request.model.build()?;
    let orbit = OrbitVector::from_slice(&request.orbit).map_err(|e| {
        ApiError::invalid(
            "orbit",
            e.to_string(),
            format!("{ORBIT_DIM} finite numbers in the reference layout"),
        )
    })?;
    let result = state
        .evaluate(move || gaitd_core::orbit::admissible::evaluate(&model, orbit.as_array()))
        .await?;
    match result {
        Ok((record, admissibility)) => Ok(Json(ResidualBody {
            max_abs_residual: max_abs(&record.residual),
            residual: record.residual,
            layout: NAMES,
            admissible: admissibility.is_admissible(),
            violation: admissibility.violation().map(|c| c.to_string()),
            admissibility,
        })),
        Err(e @ (StrideError::BadPeriod(_) | StrideError::EventOutOfRange { .. } | StrideError::NonFinite { .. })) => {
            Err(ApiError::inconsistent(
                "orbit",
                e.to_string(),
                "a period > 0 and event times within (-T, 2T)",
            ))
        }
        Err(e) => Err(ApiError::Unprocessable(format!(
            "the stride of this orbit cannot be evaluated: {e}"
        ))),
    }
}
