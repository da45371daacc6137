//! The `models` table: content-addressed models, the status of their
//! atlas, and the pruning of models abandoned before their atlas.

use super::codec::*;
use super::*;

/// Whether a model's atlas has been computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AtlasStatus {
    None,
    Ready,
    Failed,
}

impl AtlasStatus {
    fn parse(text: &str) -> Result<Self, StoreError> {
        match text {
            "none" => Ok(AtlasStatus::None),
            "ready" => Ok(AtlasStatus::Ready),
            "failed" => Ok(AtlasStatus::Failed),
            other => Err(corrupt("models", format!("atlas_status `{other}`"))),
        }
    }
}

/// A row of `models`.
#[derive(Clone, Debug)]
pub struct ModelRow {
    pub id: String,
    pub params: ModelParams,
    pub atlas_status: AtlasStatus,
    pub atlas_error: Option<String>,
    pub created_at: String,
    pub atlas_at: Option<String>,
    /// How the atlas was started (`None` before it is computed, or for an
    /// atlas stored before this was recorded).
    pub atlas_seeding: Option<gaitd_core::atlas::Seeding>,
    /// The apex speed window of the atlas ([`Atlas::window`]); `None`
    /// before it is computed, or for an atlas stored before this was
    /// recorded (then [`LEGACY_WINDOW`]).
    pub atlas_window: Option<(f64, f64)>,
}

/// The window of an atlas stored before windows were recorded: the
/// service's default then.
pub const LEGACY_WINDOW: (f64, f64) = (
    gaitd_core::atlas::ATLAS_SPEED_RANGE.0,
    gaitd_core::atlas::DEFAULT_MAX_SPEED,
);

impl Store {
    /// Deletes the models that never got an atlas and that nothing needs
    /// any more: no queued or running job, no job that ended within
    /// `retention`, no orbit, no locus, created more than `retention` ago.
    /// Their ended jobs (cancelled ones, mostly) go with them. A model
    /// whose atlas failed keeps its row: it is the remembered failure.
    /// Returns how many models were deleted.
    pub async fn prune_abandoned_models(&self, retention: std::time::Duration) -> Result<u64, StoreError> {
        let cutoff = format!("-{} seconds", retention.as_secs());
        let done = sqlx::query(
            "DELETE FROM models WHERE atlas_status = 'none' \
             AND created_at < strftime('%Y-%m-%dT%H:%M:%fZ', 'now', ?1) \
             AND NOT EXISTS (SELECT 1 FROM jobs j WHERE j.model_id = models.id \
                 AND (j.status IN ('queued', 'running') \
                      OR j.updated_at >= strftime('%Y-%m-%dT%H:%M:%fZ', 'now', ?1))) \
             AND NOT EXISTS (SELECT 1 FROM orbits o WHERE o.model_id = models.id) \
             AND NOT EXISTS (SELECT 1 FROM loci l WHERE l.model_id = models.id)",
        )
        .bind(cutoff)
        .execute(&self.pool)
        .await?;
        Ok(done.rows_affected())
    }

    pub async fn upsert_model(&self, params: &ModelParams) -> Result<String, StoreError> {
        let id = model_id(params);
        sqlx::query("INSERT OR IGNORE INTO models (id, params) VALUES (?, ?)")
            .bind(&id)
            .bind(canonical_params(params))
            .execute(&self.pool)
            .await?;
        Ok(id)
    }

    pub async fn model(&self, id: &str) -> Result<Option<ModelRow>, StoreError> {
        let row = sqlx::query(
            "SELECT id, params, atlas_status, atlas_error, created_at, atlas_at, atlas_seeding, atlas_version, atlas_window \
             FROM models WHERE id = ?",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        row.map(|row| {
            // An atlas (or a failure) of another algorithm version is no
            // answer of this one: the model has no atlas yet.
            let current = row.try_get::<i64, _>("atlas_version")? == ATLAS_VERSION;
            let status = AtlasStatus::parse(&row.try_get::<String, _>("atlas_status")?)?;
            Ok(ModelRow {
                id: row.try_get("id")?,
                params: parse_json("models", &row.try_get::<String, _>("params")?)?,
                atlas_status: if current { status } else { AtlasStatus::None },
                atlas_error: row.try_get("atlas_error")?,
                created_at: row.try_get("created_at")?,
                atlas_at: row.try_get("atlas_at")?,
                atlas_seeding: row
                    .try_get::<Option<String>, _>("atlas_seeding")?
                    .map(|text| parse_json("models", &text))
                    .transpose()?,
                atlas_window: row
                    .try_get::<Option<String>, _>("atlas_window")?
                    .map(|text| parse_json("models", &text))
                    .transpose()?,
            })
        })
        .transpose()
    }

    /// Records that the atlas of a model could not be computed.
    pub async fn set_atlas_failed(&self, model_id: &str, error: &str) -> Result<(), StoreError> {
        sqlx::query(&format!(
            "UPDATE models SET atlas_status = 'failed', atlas_error = ?, atlas_at = {NOW}, atlas_version = ? WHERE id = ?"
        ))
        .bind(error)
        .bind(ATLAS_VERSION)
        .bind(model_id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }
}
