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

pub(super) fn locus_spec_from_row(row: &SqliteRow) -> Result<LocusSpec, StoreError> {
    let t = "loci";
    let parameter: String = row.try_get("parameter")?;
    Ok(LocusSpec {
        point: row.try_get("label")?,
        parameter: Parameter::from_str(&parameter).map_err(|e| corrupt(t, e))?,
        from: row.try_get("from_value")?,
        to: row.try_get("to_value")?,
        step: row.try_get("step")?,
    })
}

pub(super) fn locus_from_row(row: &SqliteRow) -> Result<LocusRow, StoreError> {
    Ok(LocusRow {
        id: row.try_get("id")?,
        model_id: row.try_get("model_id")?,
        spec: locus_spec_from_row(row)?,
        loci: parse_json("loci", &row.try_get::<String, _>("loci")?)?,
        created_at: row.try_get("created_at")?,
    })
}

impl Store {
    /// The cached locus for a request on a model.
    pub async fn locus(&self, model_id: &str, spec: &LocusSpec) -> Result<Option<LocusRow>, StoreError> {
        let row = sqlx::query(&format!(
            "{LOCUS_SELECT} WHERE model_id = ? AND label = ? AND parameter = ? AND from_value = ? AND to_value = ? AND step = ?"
        ))
        .bind(model_id)
        .bind(&spec.point)
        .bind(spec.parameter.name())
        .bind(spec.from)
        .bind(spec.to)
        .bind(spec.step)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(locus_from_row).transpose()
    }

    /// A cached locus of a model by its id.
    pub async fn locus_by_id(&self, model_id: &str, id: i64) -> Result<Option<LocusRow>, StoreError> {
        let row = sqlx::query(&format!("{LOCUS_SELECT} WHERE model_id = ? AND id = ?"))
            .bind(model_id)
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(locus_from_row).transpose()
    }

    /// The cached loci of a model, oldest first, without their curves.
    pub async fn loci(&self, model_id: &str) -> Result<Vec<LocusSummary>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, model_id, label, parameter, from_value, to_value, step, created_at FROM loci \
             WHERE model_id = ? ORDER BY id",
        )
        .bind(model_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                Ok(LocusSummary {
                    id: row.try_get("id")?,
                    model_id: row.try_get("model_id")?,
                    spec: locus_spec_from_row(row)?,
                    created_at: row.try_get("created_at")?,
                })
            })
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
            "INSERT INTO loci (model_id, label, parameter, from_value, to_value, step, loci) VALUES (?, ?, ?, ?, ?, ?, ?) \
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
