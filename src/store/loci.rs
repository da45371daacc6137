//! The `loci` table: cached loci, keyed by the model and the normalised
//! request ([`LocusSpec`]).

use super::codec::*;
use super::*;

/// A row of `loci`: a cached locus.
#[derive(Clone, Debug)]
pub struct LocusRow {
    pub id: i64,
    pub model_id: String,
    pub spec: LocusSpec,
    /// The library's `Vec<Locus>` as JSON.
    pub loci: serde_json::Value,
    pub created_at: String,
}

/// A cached locus without its curves.
#[derive(Clone, Debug)]
pub struct LocusSummary {
    pub id: i64,
    pub model_id: String,
    pub spec: LocusSpec,
    pub created_at: String,
}

pub(super) const LOCUS_SELECT: &str =
    "SELECT id, model_id, label, parameter, from_value, to_value, step, loci, created_at FROM loci";

/// The request columns of a row of `loci`, as they decode.
#[derive(sqlx::FromRow)]
struct SpecRecord {
    label: String,
    parameter: String,
    from_value: f64,
    to_value: f64,
    step: f64,
}

impl TryFrom<SpecRecord> for LocusSpec {
    type Error = StoreError;

    fn try_from(r: SpecRecord) -> Result<Self, StoreError> {
        Ok(LocusSpec {
            point: r.label,
            parameter: Parameter::from_str(&r.parameter).map_err(|e| corrupt("loci", e))?,
            from: r.from_value,
            to: r.to_value,
            step: r.step,
        })
    }
}

/// A row of `loci` without its curves, as it decodes.
#[derive(sqlx::FromRow)]
struct SummaryRecord {
    id: i64,
    model_id: String,
    #[sqlx(flatten)]
    spec: SpecRecord,
    created_at: String,
}

impl TryFrom<SummaryRecord> for LocusSummary {
    type Error = StoreError;

    fn try_from(r: SummaryRecord) -> Result<Self, StoreError> {
        Ok(LocusSummary {
            id: r.id,
            model_id: r.model_id,
            spec: r.spec.try_into()?,
            created_at: r.created_at,
        })
    }
}

/// A row of `loci` ([`LOCUS_SELECT`]), as it decodes.
#[derive(sqlx::FromRow)]
struct LocusRecord {
    #[sqlx(flatten)]
    summary: SummaryRecord,
    loci: Json<serde_json::Value>,
}

impl TryFrom<LocusRecord> for LocusRow {
    type Error = StoreError;

    fn try_from(r: LocusRecord) -> Result<Self, StoreError> {
        let LocusSummary {
            id,
            model_id,
            spec,
            created_at,
        } = r.summary.try_into()?;
        Ok(LocusRow {
            id,
            model_id,
            spec,
            loci: r.loci.0,
            created_at,
        })
    }
}

impl Store {
    /// The cached locus for a request on a model.
    pub async fn locus(&self, model_id: &str, spec: &LocusSpec) -> Result<Option<LocusRow>, StoreError> {
        sqlx::query_as::<_, LocusRecord>(&format!(
            "{LOCUS_SELECT} WHERE model_id = $1 AND label = $2 AND parameter = $3 AND from_value = $4 AND to_value = $5 AND step = $6"
        ))
        .bind(model_id)
        .bind(&spec.point)
        .bind(spec.parameter.name())
        .bind(spec.from)
        .bind(spec.to)
        .bind(spec.step)
        .fetch_optional(&self.pool)
        .await?
        .map(LocusRow::try_from)
        .transpose()
    }

    /// A cached locus of a model by its id.
    pub async fn locus_by_id(&self, model_id: &str, id: i64) -> Result<Option<LocusRow>, StoreError> {
        sqlx::query_as::<_, LocusRecord>(&format!("{LOCUS_SELECT} WHERE model_id = $1 AND id = $2"))
            .bind(model_id)
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .map(LocusRow::try_from)
            .transpose()
    }

    /// The cached loci of a model, oldest first, without their curves.
    pub async fn loci(&self, model_id: &str) -> Result<Vec<LocusSummary>, StoreError> {
        sqlx::query_as::<_, SummaryRecord>(
            "SELECT id, model_id, label, parameter, from_value, to_value, step, created_at FROM loci \
             WHERE model_id = $1 ORDER BY id",
        )
        .bind(model_id)
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(LocusSummary::try_from)
        .collect()
    }

    /// Caches a locus (keeping an earlier one for the same request: a
    /// cached locus is never replaced) and returns the id of the cached
    /// row.
    pub async fn insert_locus(
        &self,
        model_id: &str,
        spec: &LocusSpec,
        loci: &serde_json::Value,
    ) -> Result<i64, StoreError> {
        sqlx::query(
            "INSERT INTO loci (model_id, label, parameter, from_value, to_value, step, loci) VALUES ($1, $2, $3, $4, $5, $6, $7) \
             ON CONFLICT (model_id, label, parameter, from_value, to_value, step) DO NOTHING",
        )
        .bind(model_id)
        .bind(&spec.point)
        .bind(spec.parameter.name())
        .bind(spec.from)
        .bind(spec.to)
        .bind(spec.step)
        .bind(to_json(loci))
        .execute(&self.pool)
        .await?;
        match self.locus(model_id, spec).await? {
            Some(row) => Ok(row.id),
            None => Err(corrupt("loci", "a locus just inserted cannot be read back")),
        }
    }
}
