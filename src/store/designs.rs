//! The `designs` table: cached answers to design requests, keyed by the
//! model and the normalised request ([`DesignSpec`], by its canonical
//! JSON). The answer is the core's report, opaque to the store.

use super::codec::*;
use super::*;

/// A row of `designs`: a cached design.
#[derive(Clone, Debug)]
pub struct DesignRow {
    pub id: i64,
    pub model_id: String,
    pub spec: DesignSpec,
    /// The answer ([`gaitd_core::design::report`]).
    pub report: serde_json::Value,
    pub created_at: String,
}

const DESIGN_SELECT: &str = "SELECT id, model_id, request, report, created_at FROM designs";

/// A row of `designs` as its columns decode.
#[derive(sqlx::FromRow)]
struct DesignRecord {
    id: i64,
    model_id: String,
    request: Json<DesignSpec>,
    report: Json<serde_json::Value>,
    created_at: String,
}

impl From<DesignRecord> for DesignRow {
    fn from(r: DesignRecord) -> Self {
        DesignRow {
            id: r.id,
            model_id: r.model_id,
            spec: r.request.0,
            report: r.report.0,
            created_at: r.created_at,
        }
    }
}

impl Store {
    /// The cached design for a request on a model.
    pub async fn design(&self, model_id: &str, spec: &DesignSpec) -> Result<Option<DesignRow>, StoreError> {
        Ok(
            sqlx::query_as::<_, DesignRecord>(&format!("{DESIGN_SELECT} WHERE model_id = $1 AND request = $2"))
                .bind(model_id)
                .bind(spec.key())
                .fetch_optional(&self.pool)
                .await?
                .map(DesignRow::from),
        )
    }

    /// A cached design by its id.
    pub async fn design_by_id(&self, id: i64) -> Result<Option<DesignRow>, StoreError> {
        Ok(
            sqlx::query_as::<_, DesignRecord>(&format!("{DESIGN_SELECT} WHERE id = $1"))
                .bind(id)
                .fetch_optional(&self.pool)
                .await?
                .map(DesignRow::from),
        )
    }

    /// Caches a design (keeping an earlier one for the same request: a
    /// cached design is never replaced) and returns the id of the cached
    /// row.
    pub async fn insert_design(
        &self,
        model_id: &str,
        spec: &DesignSpec,
        report: &serde_json::Value,
    ) -> Result<i64, StoreError> {
        sqlx::query(
            "INSERT INTO designs (model_id, request, report) VALUES ($1, $2, $3) \
             ON CONFLICT (model_id, request) DO NOTHING",
        )
        .bind(model_id)
        .bind(spec.key())
        .bind(to_json(report))
        .execute(&self.pool)
        .await?;
        match self.design(model_id, spec).await? {
            Some(row) => Ok(row.id),
            None => Err(corrupt("designs", "a design just inserted cannot be read back")),
        }
    }
}
