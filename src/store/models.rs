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
/// A row of `models` as its columns decode.
#[derive(sqlx::FromRow)]
struct ModelRecord {
    id: String,
    params: Json<ModelParams>,
    atlas_status: String,
    atlas_error: Option<String>,
    created_at: String,
    atlas_at: Option<String>,
    atlas_seeding: Option<Json<gaitd_core::atlas::Seeding>>,
    atlas_version: i64,
    atlas_window: Option<Json<(f64, f64)>>,
}

impl TryFrom<ModelRecord> for ModelRow {
    type Error = StoreError;

    fn try_from(r: ModelRecord) -> Result<Self, StoreError> {
        let status = AtlasStatus::parse(&r.atlas_status)?;
        Ok(ModelRow {
            id: r.id,
            params: r.params.0,
            // An atlas (or a failure) of another algorithm version is no
            // answer of this one: the model has no atlas yet.
            atlas_status: if r.atlas_version == ATLAS_VERSION {
                status
            } else {
                AtlasStatus::None
            },
            atlas_error: r.atlas_error,
            created_at: r.created_at,
            atlas_at: r.atlas_at,
            atlas_seeding: r.atlas_seeding.map(|s| s.0),
            atlas_window: r.atlas_window.map(|w| w.0),
        })
    }
}

impl Store {
    /// Deletes the models that never got an atlas and that nothing needs
    /// any more: no queued or running job, no job that ended within
    /// `retention`, no orbit, no locus, no design, no map, no sweep, created more than `retention` ago.
    /// Their ended jobs (cancelled ones, mostly) go with them. A model
    /// whose atlas failed keeps its row: it is the remembered failure.
    /// Returns how many models were deleted.
    pub async fn prune_abandoned_models(&self, retention: std::time::Duration) -> Result<u64, StoreError> {
        let ago = self.dialect.ago();
        let sql = format!(
            "DELETE FROM models WHERE atlas_status = 'none' \
             AND created_at < {ago} \
             AND NOT EXISTS (SELECT 1 FROM jobs j WHERE j.model_id = models.id \
                 AND (j.status IN ('queued', 'running') OR j.updated_at >= {ago})) \
             AND NOT EXISTS (SELECT 1 FROM orbits o WHERE o.model_id = models.id) \
             AND NOT EXISTS (SELECT 1 FROM loci l WHERE l.model_id = models.id) \
             AND NOT EXISTS (SELECT 1 FROM designs d WHERE d.model_id = models.id) \
             AND NOT EXISTS (SELECT 1 FROM maps p WHERE p.model_id = models.id) \
             AND NOT EXISTS (SELECT 1 FROM sweeps s WHERE s.model_id = models.id) \
             AND NOT EXISTS (SELECT 1 FROM sweep_points s WHERE s.model_id = models.id)"
        );
        let done = sqlx::query(&sql)
            .bind(i64::try_from(retention.as_secs()).unwrap_or(i64::MAX))
            .execute(&self.pool)
            .await?;
        Ok(done.rows_affected())
    }

    pub async fn upsert_model(&self, params: &ModelParams) -> Result<String, StoreError> {
        let id = model_id(params);
        sqlx::query("INSERT INTO models (id, params) VALUES ($1, $2) ON CONFLICT (id) DO NOTHING")
            .bind(&id)
            .bind(canonical_params(params))
            .execute(&self.pool)
            .await?;
        Ok(id)
    }

    pub async fn model(&self, id: &str) -> Result<Option<ModelRow>, StoreError> {
        sqlx::query_as::<_, ModelRecord>(
            "SELECT id, params, atlas_status, atlas_error, created_at, atlas_at, atlas_seeding, atlas_version, atlas_window \
             FROM models WHERE id = $1",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?
        .map(ModelRow::try_from)
        .transpose()
    }

    /// Records that the atlas of a model could not be computed.
    pub async fn set_atlas_failed(&self, model_id: &str, error: &str) -> Result<(), StoreError> {
        let now = self.dialect.now();
        sqlx::query(&format!(
            "UPDATE models SET atlas_status = 'failed', atlas_error = $1, atlas_at = {now}, atlas_version = $2 WHERE id = $3"
        ))
        .bind(error)
        .bind(ATLAS_VERSION)
        .bind(model_id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }
}
