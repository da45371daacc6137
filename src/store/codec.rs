//! How values become columns and back: canonical model JSON and its id,
//! orbit vectors as little-endian `f64` blobs, gaits, subspaces and JSON
//! members, and the `corrupt` error for a row that does not decode.

use sqlx::any::{AnyTypeInfo, AnyValueRef};
use sqlx::error::BoxDynError;

use super::*;

/// A column holding `T` as JSON text. sqlx's own `Json` does not decode
/// through the `Any` driver (it is a per-database type), so this one reads
/// the column as text and parses it.
pub(super) struct Json<T>(pub T);

impl<T> sqlx::Type<sqlx::Any> for Json<T> {
    fn type_info() -> AnyTypeInfo {
        <String as sqlx::Type<sqlx::Any>>::type_info()
    }

    fn compatible(ty: &AnyTypeInfo) -> bool {
        <String as sqlx::Type<sqlx::Any>>::compatible(ty)
    }
}

impl<'r, T: serde::de::DeserializeOwned> sqlx::Decode<'r, sqlx::Any> for Json<T> {
    fn decode(value: AnyValueRef<'r>) -> Result<Self, BoxDynError> {
        let text = <String as sqlx::Decode<'r, sqlx::Any>>::decode(value)?;
        Ok(Json(serde_json::from_str(&text)?))
    }
}

pub(super) fn corrupt(table: &'static str, detail: impl ToString) -> StoreError {
    StoreError::Corrupt {
        table,
        detail: detail.to_string(),
    }
}

/// The canonical JSON of a parameter set: fixed field order, each number
/// as its shortest round-trip decimal (Rust's `{:?}` for `f64`), `-0.0`
/// written as `0.0`. Equal models give equal text, whatever the aliases,
/// field order or number spelling of the request.
pub fn canonical_params(params: &ModelParams) -> String {
    let fields = [
        ("leg_stiffness", params.leg_stiffness),
        ("swing_stiffness", params.swing_stiffness),
        ("pitch_inertia", params.pitch_inertia),
        ("leg_length", params.leg_length),
        ("com_from_hind_hip", params.com_from_hind_hip),
        ("stiffness_ratio", params.stiffness_ratio),
    ];
    let body: Vec<String> = fields
        .iter()
        .map(|(name, v)| {
            let v = if *v == 0.0 { 0.0 } else { *v };
            format!("\"{name}\":{v:?}")
        })
        .collect();
    format!("{{{}}}", body.join(","))
}

/// The content address of a model: the first 16 hex digits of the SHA-256
/// of its canonical JSON.
pub fn model_id(params: &ModelParams) -> String {
    let digest = Sha256::digest(canonical_params(params).as_bytes());
    digest.iter().take(8).map(|b| format!("{b:02x}")).collect()
}

pub(super) fn f64s_to_blob(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(|v| v.to_le_bytes()).collect()
}

pub(super) fn blob_to_f64s(table: &'static str, blob: &[u8]) -> Result<Vec<f64>, StoreError> {
    if blob.len() % 8 != 0 {
        return Err(corrupt(
            table,
            format!("blob of {} bytes is not a list of f64", blob.len()),
        ));
    }
    Ok(blob
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

pub(super) fn blob_to_orbit(table: &'static str, blob: &[u8]) -> Result<OrbitVector, StoreError> {
    let values = blob_to_f64s(table, blob)?;
    let array: [f64; ORBIT_DIM] = values
        .try_into()
        .map_err(|v: Vec<f64>| corrupt(table, format!("orbit has {} numbers", v.len())))?;
    Ok(OrbitVector::from(array))
}

pub(super) fn parse_gait(table: &'static str, text: &str) -> Result<Gait, StoreError> {
    Gait::from_str(text).map_err(|e| corrupt(table, e))
}

pub(super) fn parse_json<T: serde::de::DeserializeOwned>(table: &'static str, text: &str) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|e| corrupt(table, e))
}

pub(super) fn to_json<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("serialisable")
}

pub(super) fn subspace_text(s: Subspace) -> String {
    s.name().to_string()
}

pub(super) fn parse_subspace(table: &'static str, text: &str) -> Result<Subspace, StoreError> {
    parse_json(table, &to_json(&text))
}

pub(super) fn opt_usize(v: Option<i64>) -> Option<usize> {
    v.and_then(|v| usize::try_from(v).ok())
}
