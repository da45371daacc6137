//! The service's persistent store: an embedded SQLite file (WAL mode)
//! holding content-addressed models, their atlases (branches, orbits,
//! bifurcations), the solved orbits that answer gait requests, the loci
//! that answer locus requests, and the job log that lets an interrupted
//! job be re-run after a restart.
//!
//! The schema is in `migrations/` and applied at open. Orbit vectors are
//! stored as little-endian `f64` blobs so that a cached orbit reads back
//! bit for bit (a JSON text round trip is not guaranteed to). A locus is
//! stored as the JSON of the library's result, opaque to the store; its
//! key is the model and the normalised request ([`LocusSpec`]).

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteRow, SqliteSynchronous};
use sqlx::{Row, SqlitePool};

use gaitd_core::atlas::{Atlas, Bifurcation, Branch, BranchOrbit};
use gaitd_core::continuation::StopReason;
use gaitd_core::gait::{Gait, Permutation, Subspace};
use gaitd_core::locus::Parameter;
use gaitd_core::model::ModelParams;
use gaitd_core::observe::Progress;

use crate::job::{JobFailure, JobStatus, LocusSpec, Work};
use gaitd_core::orbit::layout::ORBIT_DIM;
use gaitd_core::orbit::OrbitVector;

/// The version of the atlas algorithm whose atlases and solved orbits the
/// store serves. Bump it when a change makes stored atlases wrong or
/// incomplete: a model whose atlas has another version counts as having
/// none, and is recomputed on the next request. Version 1: admissible
/// gaits only (MODEL.md §2), every symmetry image, every orbit at a speed.
pub const ATLAS_VERSION: i64 = 1;

/// Why a store operation failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    #[error("migration failed: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    #[error("corrupt row in table {table}: {detail}")]
    Corrupt { table: &'static str, detail: String },
}

fn corrupt(table: &'static str, detail: impl ToString) -> StoreError {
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

fn f64s_to_blob(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn blob_to_f64s(table: &'static str, blob: &[u8]) -> Result<Vec<f64>, StoreError> {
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

fn blob_to_orbit(table: &'static str, blob: &[u8]) -> Result<OrbitVector, StoreError> {
    let values = blob_to_f64s(table, blob)?;
    let array: [f64; ORBIT_DIM] = values
        .try_into()
        .map_err(|v: Vec<f64>| corrupt(table, format!("orbit has {} numbers", v.len())))?;
    Ok(OrbitVector(array))
}

fn parse_gait(table: &'static str, text: &str) -> Result<Gait, StoreError> {
    Gait::from_str(text).map_err(|e| corrupt(table, e))
}

fn parse_json<T: serde::de::DeserializeOwned>(table: &'static str, text: &str) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|e| corrupt(table, e))
}

fn to_json<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("serialisable")
}

fn subspace_text(s: Subspace) -> String {
    s.name().to_string()
}

fn parse_subspace(table: &'static str, text: &str) -> Result<Subspace, StoreError> {
    parse_json(table, &to_json(&text))
}

fn opt_usize(v: Option<i64>) -> Option<usize> {
    v.and_then(|v| usize::try_from(v).ok())
}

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
}

/// A row of `branches`, with the number of its orbits.
#[derive(Clone, Debug)]
pub struct BranchRow {
    pub id: i64,
    pub model_id: String,
    pub index: usize,
    pub gait: Gait,
    /// Every gait along the branch, in order of appearance.
    pub gaits: Vec<Gait>,
    pub subspace: Subspace,
    pub parent: Option<usize>,
    pub from_bifurcation: Option<usize>,
    pub mirror_of: Option<usize>,
    /// The leg swap that maps the branch to `mirror_of`.
    pub permutation: Option<Permutation>,
    pub speed_min: f64,
    pub speed_max: f64,
    pub stop_reason: StopReason,
    pub orbit_count: i64,
}

/// A row of `orbits`.
#[derive(Clone, Debug)]
pub struct OrbitRow {
    pub id: i64,
    pub model_id: String,
    /// The branch (public id) the orbit lies on or was corrected from.
    pub branch_id: Option<i64>,
    /// Position on the branch, for atlas orbits.
    pub seq: Option<i64>,
    /// The speed a solved orbit was requested at.
    pub request_speed: Option<f64>,
    pub orbit: BranchOrbit,
}

/// A row of `bifurcations`.
#[derive(Clone, Debug)]
pub struct BifurcationRow {
    pub id: i64,
    pub model_id: String,
    pub bifurcation: Bifurcation,
}

/// A row of `jobs`.
#[derive(Clone, Debug)]
pub struct JobRow {
    pub id: String,
    pub model_id: String,
    pub work: Work,
    pub status: JobStatus,
    pub progress: Option<Progress>,
    /// The result: an orbit for a gait job, a locus for a locus job.
    pub result: Option<i64>,
    pub error: Option<JobFailure>,
    /// How many times the job started running.
    pub attempts: i64,
    pub created_at: String,
    pub updated_at: String,
}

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

/// A handle on the database; cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    pool: SqlitePool,
}

const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

impl Store {
    /// Opens (creating it if missing) the SQLite file at `path`, in WAL
    /// mode with foreign keys on, and applies the migrations.
    pub async fn open(path: &Path) -> Result<Self, StoreError> {
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .busy_timeout(Duration::from_secs(10));
        let pool = SqlitePoolOptions::new()
            .max_connections(4)
            .connect_with(options)
            .await?;
        sqlx::migrate!().run(&pool).await?;
        Ok(Store { pool })
    }

    /// A trivial query: the database answers.
    pub async fn ping(&self) -> Result<(), StoreError> {
        sqlx::query("SELECT 1").execute(&self.pool).await?;
        Ok(())
    }

    /// Closes the pool (checkpointing the WAL).
    pub async fn close(&self) {
        self.pool.close().await;
    }

    /// Records a model (once; later calls keep the row). Returns its id.
    /// Whether the database takes writes: one row of `health` rewritten.
    pub async fn check_writable(&self) -> Result<(), StoreError> {
        sqlx::query(&format!(
            "INSERT OR REPLACE INTO health (id, checked_at) VALUES (1, {NOW})"
        ))
        .execute(&self.pool)
        .await?;
        Ok(())
    }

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
            "SELECT id, params, atlas_status, atlas_error, created_at, atlas_at, atlas_seeding, atlas_version \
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

    /// Writes an atlas (all its branches, orbits and bifurcations, replacing
    /// any earlier one) and marks the model ready, in one transaction.
    pub async fn write_atlas(&self, model_id: &str, atlas: &Atlas) -> Result<(), StoreError> {
        let mut tx = self.pool.begin().await?;
        sqlx::query("DELETE FROM orbits WHERE model_id = ? AND solved = 0")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM bifurcations WHERE model_id = ?")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM branches WHERE model_id = ?")
            .bind(model_id)
            .execute(&mut *tx)
            .await?;
        for branch in &atlas.branches {
            let branch_id: i64 = sqlx::query(
                "INSERT INTO branches (model_id, idx, gait, gaits, subspace, parent_idx, from_bifurcation, mirror_of_idx, \
                 permutation, speed_min, speed_max, stop_reason) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
            )
            .bind(model_id)
            .bind(branch.id as i64)
            .bind(branch.gait.name())
            .bind(to_json(&branch.gaits))
            .bind(subspace_text(branch.subspace))
            .bind(branch.parent.map(|v| v as i64))
            .bind(branch.from_bifurcation.map(|v| v as i64))
            .bind(branch.mirror_of.map(|v| v as i64))
            .bind(branch.permutation.map(|p| to_json(&p)))
            .bind(branch.speed_min)
            .bind(branch.speed_max)
            .bind(to_json(&branch.stop_reason))
            .fetch_one(&mut *tx)
            .await?
            .try_get("id")?;
            for (seq, orbit) in branch.orbits.iter().enumerate() {
                insert_orbit(&mut tx, model_id, Some(branch_id), Some(seq as i64), None, 0, orbit).await?;
            }
        }
        for b in &atlas.bifurcations {
            sqlx::query(
                "INSERT INTO bifurcations (model_id, idx, label, speed, on_branch_idx, into_subspace, daughters, orbit) \
                 VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            )
            .bind(model_id)
            .bind(b.id as i64)
            .bind(&b.label)
            .bind(b.speed)
            .bind(b.on_branch as i64)
            .bind(subspace_text(b.into))
            .bind(to_json(&b.daughters))
            .bind(f64s_to_blob(b.orbit.0))
            .execute(&mut *tx)
            .await?;
        }
        sqlx::query(&format!(
            "UPDATE models SET atlas_status = 'ready', atlas_error = NULL, atlas_at = {NOW}, atlas_seeding = ?, \
             atlas_version = ? WHERE id = ?"
        ))
        .bind(to_json(&atlas.seeding))
        .bind(ATLAS_VERSION)
        .bind(model_id)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// The stored atlas of a model, if it is ready.
    pub async fn load_atlas(&self, model_id: &str) -> Result<Option<Atlas>, StoreError> {
        let seeding = match self.model(model_id).await? {
            Some(m) if m.atlas_status == AtlasStatus::Ready => m.atlas_seeding.unwrap_or_default(),
            _ => return Ok(None),
        };
        let rows = self.branches(model_id).await?;
        let mut branches = Vec::with_capacity(rows.len());
        for row in rows {
            let orbits = self.branch_orbits(row.id).await?.into_iter().map(|o| o.orbit).collect();
            branches.push(Branch {
                id: row.index,
                gait: row.gait,
                gaits: row.gaits,
                subspace: row.subspace,
                parent: row.parent,
                from_bifurcation: row.from_bifurcation,
                mirror_of: row.mirror_of,
                permutation: row.permutation,
                speed_min: row.speed_min,
                speed_max: row.speed_max,
                stop_reason: row.stop_reason,
                orbits,
            });
        }
        let bifurcations = self
            .bifurcations(model_id)
            .await?
            .into_iter()
            .map(|b| b.bifurcation)
            .collect();
        Ok(Some(Atlas {
            branches,
            bifurcations,
            seeding,
        }))
    }

    /// The branches of a model, in atlas order.
    pub async fn branches(&self, model_id: &str) -> Result<Vec<BranchRow>, StoreError> {
        let rows = sqlx::query(&format!("{BRANCH_SELECT} WHERE b.model_id = ? ORDER BY b.idx"))
            .bind(model_id)
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(branch_from_row).collect()
    }

    pub async fn branch(&self, id: i64) -> Result<Option<BranchRow>, StoreError> {
        let row = sqlx::query(&format!("{BRANCH_SELECT} WHERE b.id = ?"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(branch_from_row).transpose()
    }

    /// The public id of branch `index` of a model's atlas.
    pub async fn branch_id(&self, model_id: &str, index: usize) -> Result<Option<i64>, StoreError> {
        let row = sqlx::query("SELECT id FROM branches WHERE model_id = ? AND idx = ?")
            .bind(model_id)
            .bind(index as i64)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.map(|r| r.try_get("id")).transpose()?)
    }

    /// The atlas orbits of a branch, in continuation order.
    pub async fn branch_orbits(&self, branch_id: i64) -> Result<Vec<OrbitRow>, StoreError> {
        let rows = sqlx::query(&format!(
            "{ORBIT_SELECT} WHERE branch_id = ? AND solved = 0 ORDER BY seq"
        ))
        .bind(branch_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(orbit_from_row).collect()
    }

    pub async fn bifurcations(&self, model_id: &str) -> Result<Vec<BifurcationRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, model_id, idx, label, speed, on_branch_idx, into_subspace, daughters, orbit \
             FROM bifurcations WHERE model_id = ? ORDER BY idx",
        )
        .bind(model_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                let t = "bifurcations";
                Ok(BifurcationRow {
                    id: row.try_get("id")?,
                    model_id: row.try_get("model_id")?,
                    bifurcation: Bifurcation {
                        id: row.try_get::<i64, _>("idx")? as usize,
                        label: row.try_get("label")?,
                        speed: row.try_get("speed")?,
                        on_branch: row.try_get::<i64, _>("on_branch_idx")? as usize,
                        into: parse_subspace(t, &row.try_get::<String, _>("into_subspace")?)?,
                        daughters: parse_json(t, &row.try_get::<String, _>("daughters")?)?,
                        orbit: blob_to_orbit(t, &row.try_get::<Vec<u8>, _>("orbit")?)?,
                    },
                })
            })
            .collect()
    }

    /// The cached answer to "gait at speed" on a model: its first orbit
    /// (the most stable), of the current [`ATLAS_VERSION`].
    pub async fn solved_orbit(&self, model_id: &str, gait: Gait, speed: f64) -> Result<Option<OrbitRow>, StoreError> {
        Ok(self.solved_orbits(model_id, gait, speed).await?.into_iter().next())
    }

    /// Every cached orbit of the answer to "gait at speed", in rank order
    /// (empty when the request was not answered by this atlas version).
    pub async fn solved_orbits(&self, model_id: &str, gait: Gait, speed: f64) -> Result<Vec<OrbitRow>, StoreError> {
        let rows = sqlx::query(&format!(
            "{ORBIT_SELECT} WHERE model_id = ? AND solved = 1 AND gait = ? AND request_speed = ? \
             AND atlas_version = ? ORDER BY rank"
        ))
        .bind(model_id)
        .bind(gait.name())
        .bind(speed)
        .bind(ATLAS_VERSION)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(orbit_from_row).collect()
    }

    /// Caches the answer to a request (every orbit of the gait at the
    /// speed, each with the index of the atlas branch it was corrected
    /// from, first the one to lead with), keeping an earlier answer to the
    /// same request, and returns the ids of the cached rows in rank order.
    pub async fn insert_solved(
        &self,
        model_id: &str,
        request_speed: f64,
        orbits: &[(usize, BranchOrbit)],
    ) -> Result<Vec<i64>, StoreError> {
        let Some((_, first)) = orbits.first() else {
            return Ok(Vec::new());
        };
        let existing = self.solved_orbits(model_id, first.gait, request_speed).await?;
        if !existing.is_empty() {
            return Ok(existing.into_iter().map(|row| row.id).collect());
        }
        let mut branch_ids = Vec::with_capacity(orbits.len());
        for (index, _) in orbits {
            branch_ids.push(self.branch_id(model_id, *index).await?);
        }
        let mut tx = self.pool.begin().await?;
        let mut ids = Vec::with_capacity(orbits.len());
        for (rank, ((_, orbit), branch_id)) in orbits.iter().zip(branch_ids).enumerate() {
            ids.push(
                insert_orbit(
                    &mut tx,
                    model_id,
                    branch_id,
                    None,
                    Some(request_speed),
                    rank as i64,
                    orbit,
                )
                .await?,
            );
        }
        tx.commit().await?;
        Ok(ids)
    }

    pub async fn orbit(&self, id: i64) -> Result<Option<OrbitRow>, StoreError> {
        let row = sqlx::query(&format!("{ORBIT_SELECT} WHERE id = ?"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(orbit_from_row).transpose()
    }

    pub async fn count_orbits(&self) -> Result<i64, StoreError> {
        Ok(sqlx::query("SELECT COUNT(*) AS n FROM orbits")
            .fetch_one(&self.pool)
            .await?
            .try_get("n")?)
    }

    /// Records a new queued job on the model of `params`, and the model's
    /// row if it has none, in one transaction (so that
    /// [`Store::prune_abandoned_models`] cannot delete the model in
    /// between).
    pub async fn insert_job(&self, id: &str, params: &ModelParams, work: &Work) -> Result<(), StoreError> {
        let (gait, speed, locus) = match work {
            Work::Gait { gait, speed } => (Some(gait.name()), Some(*speed), None),
            Work::Locus { locus } => (None, None, Some(to_json(locus))),
        };
        let model_id = model_id(params);
        let mut tx = self.pool.begin().await?;
        sqlx::query("INSERT OR IGNORE INTO models (id, params) VALUES (?, ?)")
            .bind(&model_id)
            .bind(canonical_params(params))
            .execute(&mut *tx)
            .await?;
        sqlx::query(
            "INSERT INTO jobs (id, model_id, kind, gait, speed, locus, status) VALUES (?, ?, ?, ?, ?, ?, 'queued')",
        )
        .bind(id)
        .bind(&model_id)
        .bind(work.kind())
        .bind(gait)
        .bind(speed)
        .bind(locus)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Updates a job's status and what it has to show for it; `result`
    /// is an orbit or a locus, by the job's kind.
    pub async fn update_job(
        &self,
        id: &str,
        status: JobStatus,
        progress: Option<&Progress>,
        result: Option<i64>,
        error: Option<&JobFailure>,
    ) -> Result<(), StoreError> {
        sqlx::query(&format!(
            "UPDATE jobs SET status = ?, progress = ?, \
             result_orbit = CASE WHEN kind = 'gait' THEN ? END, result_locus = CASE WHEN kind = 'locus' THEN ? END, \
             error = ?, updated_at = {NOW} WHERE id = ?"
        ))
        .bind(status.as_str())
        .bind(progress.map(to_json))
        .bind(result)
        .bind(result)
        .bind(error.map(to_json))
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Marks a job running and counts the attempt; returns the count.
    pub async fn start_job(&self, id: &str) -> Result<i64, StoreError> {
        let row = sqlx::query(&format!(
            "UPDATE jobs SET status = 'running', attempts = attempts + 1, updated_at = {NOW} WHERE id = ? RETURNING attempts"
        ))
        .bind(id)
        .fetch_one(&self.pool)
        .await?;
        Ok(row.try_get("attempts")?)
    }

    /// Puts a job that a shutdown stopped cleanly back in the queue; a
    /// clean stop does not count as an attempt.
    pub async fn requeue_job(&self, id: &str, started: bool) -> Result<(), StoreError> {
        sqlx::query(&format!(
            "UPDATE jobs SET status = 'queued', progress = NULL, \
             attempts = CASE WHEN ? AND attempts > 0 THEN attempts - 1 ELSE attempts END, updated_at = {NOW} WHERE id = ?"
        ))
        .bind(started)
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    pub async fn job(&self, id: &str) -> Result<Option<JobRow>, StoreError> {
        let row = sqlx::query(&format!("{JOB_SELECT} WHERE id = ?"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    /// Jobs left queued or running (by a crash or a restart), oldest first.
    pub async fn unfinished_jobs(&self) -> Result<Vec<JobRow>, StoreError> {
        let rows = sqlx::query(&format!(
            "{JOB_SELECT} WHERE status IN ('queued', 'running') ORDER BY created_at, rowid"
        ))
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(job_from_row).collect()
    }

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

const LOCUS_SELECT: &str =
    "SELECT id, model_id, label, parameter, from_value, to_value, step, loci, created_at FROM loci";

const BRANCH_SELECT: &str =
    "SELECT b.id, b.model_id, b.idx, b.gait, b.gaits, b.subspace, b.parent_idx, b.from_bifurcation, \
     b.mirror_of_idx, b.permutation, b.speed_min, b.speed_max, b.stop_reason, \
     (SELECT COUNT(*) FROM orbits o WHERE o.branch_id = b.id AND o.solved = 0) AS orbit_count FROM branches b";

const ORBIT_SELECT: &str =
    "SELECT id, model_id, branch_id, seq, request_speed, gait, speed, dphi, period, mean_speed, \
     stable, max_abs_residual, orbit, multipliers FROM orbits";

const JOB_SELECT: &str =
    "SELECT id, model_id, kind, gait, speed, locus, status, progress, result_orbit, result_locus, error, \
     attempts, created_at, updated_at FROM jobs";

async fn insert_orbit(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    model_id: &str,
    branch_id: Option<i64>,
    seq: Option<i64>,
    request_speed: Option<f64>,
    rank: i64,
    o: &BranchOrbit,
) -> Result<i64, StoreError> {
    let row = sqlx::query(
        "INSERT INTO orbits (model_id, branch_id, seq, solved, request_speed, gait, speed, dphi, period, mean_speed, \
         stable, max_abs_residual, orbit, multipliers, rank, atlas_version) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
    )
    .bind(model_id)
    .bind(branch_id)
    .bind(seq)
    .bind(request_speed.is_some() as i64)
    .bind(request_speed)
    .bind(o.gait.name())
    .bind(o.speed)
    .bind(o.dphi)
    .bind(o.period)
    .bind(o.mean_speed)
    .bind(o.stable as i64)
    .bind(o.max_abs_residual)
    .bind(f64s_to_blob(o.orbit.0))
    .bind(f64s_to_blob(o.multipliers.iter().flat_map(|m| *m)))
    .bind(rank)
    .bind(ATLAS_VERSION)
    .fetch_one(&mut **tx)
    .await?;
    Ok(row.try_get("id")?)
}

fn branch_from_row(row: &SqliteRow) -> Result<BranchRow, StoreError> {
    let t = "branches";
    Ok(BranchRow {
        id: row.try_get("id")?,
        model_id: row.try_get("model_id")?,
        index: row.try_get::<i64, _>("idx")? as usize,
        gait: parse_gait(t, &row.try_get::<String, _>("gait")?)?,
        gaits: parse_json(t, &row.try_get::<String, _>("gaits")?)?,
        subspace: parse_subspace(t, &row.try_get::<String, _>("subspace")?)?,
        parent: opt_usize(row.try_get("parent_idx")?),
        from_bifurcation: opt_usize(row.try_get("from_bifurcation")?),
        mirror_of: opt_usize(row.try_get("mirror_of_idx")?),
        permutation: row
            .try_get::<Option<String>, _>("permutation")?
            .map(|text| parse_json(t, &text))
            .transpose()?,
        speed_min: row.try_get("speed_min")?,
        speed_max: row.try_get("speed_max")?,
        stop_reason: parse_json(t, &row.try_get::<String, _>("stop_reason")?)?,
        orbit_count: row.try_get("orbit_count")?,
    })
}

fn orbit_from_row(row: &SqliteRow) -> Result<OrbitRow, StoreError> {
    let t = "orbits";
    let multipliers = blob_to_f64s(t, &row.try_get::<Vec<u8>, _>("multipliers")?)?;
    if multipliers.len() % 2 != 0 {
        return Err(corrupt(t, "odd number of multiplier parts"));
    }
    Ok(OrbitRow {
        id: row.try_get("id")?,
        model_id: row.try_get("model_id")?,
        branch_id: row.try_get("branch_id")?,
        seq: row.try_get("seq")?,
        request_speed: row.try_get("request_speed")?,
        // Speed, pitch rate, period, gait, footfalls and suspension are
        // functions of the 22 numbers; the stored columns are for queries.
        orbit: BranchOrbit::new(
            blob_to_orbit(t, &row.try_get::<Vec<u8>, _>("orbit")?)?,
            row.try_get("mean_speed")?,
            multipliers.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
            row.try_get::<i64, _>("stable")? != 0,
            row.try_get("max_abs_residual")?,
        ),
    })
}

fn job_from_row(row: &SqliteRow) -> Result<JobRow, StoreError> {
    let t = "jobs";
    let kind: String = row.try_get("kind")?;
    let (work, result) = match kind.as_str() {
        "gait" => {
            let gait = row
                .try_get::<Option<String>, _>("gait")?
                .ok_or_else(|| corrupt(t, "a gait job without a gait"))?;
            let speed = row
                .try_get::<Option<f64>, _>("speed")?
                .ok_or_else(|| corrupt(t, "a gait job without a speed"))?;
            (
                Work::Gait {
                    gait: parse_gait(t, &gait)?,
                    speed,
                },
                row.try_get("result_orbit")?,
            )
        }
        "locus" => {
            let locus = row
                .try_get::<Option<String>, _>("locus")?
                .ok_or_else(|| corrupt(t, "a locus job without its request"))?;
            (
                Work::Locus {
                    locus: parse_json(t, &locus)?,
                },
                row.try_get("result_locus")?,
            )
        }
        other => return Err(corrupt(t, format!("kind `{other}`"))),
    };
    Ok(JobRow {
        id: row.try_get("id")?,
        model_id: row.try_get("model_id")?,
        work,
        status: {
            let status: String = row.try_get("status")?;
            JobStatus::parse(&status).ok_or_else(|| corrupt(t, format!("status `{status}`")))?
        },
        progress: row
            .try_get::<Option<String>, _>("progress")?
            .map(|p| parse_json(t, &p))
            .transpose()?,
        result,
        error: row
            .try_get::<Option<String>, _>("error")?
            .map(|text| failure_from_json(&text))
            .transpose()?,
        attempts: row.try_get("attempts")?,
        created_at: row.try_get("created_at")?,
        updated_at: row.try_get("updated_at")?,
    })
}

/// A job's failure from its `error` column: a [`JobFailure`], or, in rows
/// written before failures were stored as such, the problem document
/// the service rendered then (read by its `type`).
fn failure_from_json(text: &str) -> Result<JobFailure, StoreError> {
    if let Ok(failure) = serde_json::from_str::<JobFailure>(text) {
        return Ok(failure);
    }
    #[derive(Deserialize)]
    struct RenderedProblem {
        #[serde(rename = "type")]
        kind: String,
        #[serde(default)]
        detail: String,
        #[serde(default)]
        intervals: Option<Vec<(f64, f64)>>,
        #[serde(default)]
        labels: Option<Vec<String>>,
    }
    let p: RenderedProblem = parse_json("jobs", text)?;
    Ok(match p.kind.as_str() {
        "/problems/gait-absent" => JobFailure::GaitAbsent {
            detail: p.detail,
            intervals: p.intervals.unwrap_or_default(),
        },
        "/problems/unknown-point" => JobFailure::UnknownPoint {
            // The label is quoted in the detail: "... labelled `X`; ...".
            label: p.detail.split('`').nth(1).unwrap_or_default().to_string(),
            labels: p.labels.unwrap_or_default(),
        },
        "/problems/server-failure" | "/problems/internal" => JobFailure::Internal,
        _ => JobFailure::Failed { detail: p.detail },
    })
}

fn locus_spec_from_row(row: &SqliteRow) -> Result<LocusSpec, StoreError> {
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

fn locus_from_row(row: &SqliteRow) -> Result<LocusRow, StoreError> {
    Ok(LocusRow {
        id: row.try_get("id")?,
        model_id: row.try_get("model_id")?,
        spec: locus_spec_from_row(row)?,
        loci: parse_json("loci", &row.try_get::<String, _>("loci")?)?,
        created_at: row.try_get("created_at")?,
    })
}

#[cfg(test)]
mod tests {

    /// A job's failure reads back as it was written, and so does the
    /// problem document rows written before failures were stored as such.
    #[test]
    fn job_failures_read_back_also_from_rendered_problems() {
        let absent = JobFailure::GaitAbsent {
            detail: "gait HG does not exist".into(),
            intervals: vec![(4.6, 6.2)],
        };
        assert_eq!(failure_from_json(&to_json(&absent)).unwrap(), absent);
        let old = r#"{"type":"/problems/gait-absent","title":"Gait does not exist at this speed","status":422,"detail":"gait HG does not exist","field":"speed","intervals":[[4.6,6.2]]}"#;
        assert_eq!(failure_from_json(old).unwrap(), absent);
        let old = r#"{"type":"/problems/unknown-point","title":"t","status":422,"detail":"the atlas of model m has no bifurcation point labelled `Q`; it has A, B","labels":["A","B"]}"#;
        assert_eq!(
            failure_from_json(old).unwrap(),
            JobFailure::UnknownPoint {
                label: "Q".into(),
                labels: vec!["A".into(), "B".into()]
            }
        );
        let old = r#"{"type":"/problems/computation-failed","title":"t","status":422,"detail":"took too long"}"#;
        assert_eq!(
            failure_from_json(old).unwrap(),
            JobFailure::Failed {
                detail: "took too long".into()
            }
        );
        assert!(failure_from_json("{}").is_err());
    }

    use super::*;

    #[test]
    fn model_id_ignores_spelling_and_negative_zero() {
        let a = ModelParams::default();
        let b: ModelParams = serde_json::from_str(r#"{"ks": 20.000000000000000, "k": 1e1}"#).unwrap();
        assert_eq!(model_id(&a), model_id(&b));
        let zero = ModelParams {
            swing_stiffness: 0.0,
            ..ModelParams::default()
        };
        let negative_zero = ModelParams {
            swing_stiffness: -0.0,
            ..ModelParams::default()
        };
        assert_eq!(model_id(&zero), model_id(&negative_zero));
        assert_eq!(model_id(&a).len(), 16);
        let next = ModelParams {
            leg_stiffness: 10.000000000000002,
            ..ModelParams::default()
        };
        assert_ne!(model_id(&a), model_id(&next));
    }

    #[test]
    fn canonical_json_is_parseable_and_ordered() {
        let text = canonical_params(&ModelParams::default());
        assert!(text.starts_with("{\"leg_stiffness\":10.0,\"swing_stiffness\":20.0"));
        let back: ModelParams = serde_json::from_str(&text).unwrap();
        assert_eq!(back, ModelParams::default());
    }

    fn spec(step: f64) -> LocusSpec {
        LocusSpec {
            point: "A".into(),
            parameter: Parameter::ComFromHindHip,
            from: 0.49,
            to: 0.51,
            step,
        }
    }

    /// A database made by the first schema, with a finished and an
    /// unfinished gait job, keeps both through the migration that gives
    /// jobs a kind, and then takes locus jobs and loci.
    #[tokio::test]
    async fn the_loci_migration_keeps_every_job() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.db");
        let first = dir.path().join("first");
        std::fs::create_dir(&first).unwrap();
        let init = "20261212000000_init.sql";
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations").join(init),
            first.join(init),
        )
        .unwrap();
        {
            let options = SqliteConnectOptions::new()
                .filename(&path)
                .create_if_missing(true)
                .foreign_keys(true);
            let pool = SqlitePoolOptions::new()
                .max_connections(1)
                .connect_with(options)
                .await
                .unwrap();
            sqlx::migrate::Migrator::new(first.as_path())
                .await
                .unwrap()
                .run(&pool)
                .await
                .unwrap();
            let params = ModelParams::default();
            sqlx::query("INSERT INTO models (id, params) VALUES (?, ?)")
                .bind(model_id(&params))
                .bind(canonical_params(&params))
                .execute(&pool)
                .await
                .unwrap();
            for (id, status) in [("done", "succeeded"), ("waiting", "queued")] {
                sqlx::query(
                    "INSERT INTO jobs (id, model_id, gait, speed, status, attempts) VALUES (?, ?, 'BG', 5.0, ?, 1)",
                )
                .bind(id)
                .bind(model_id(&params))
                .bind(status)
                .execute(&pool)
                .await
                .unwrap();
            }
            pool.close().await;
        }
        let store = Store::open(&path).await.unwrap();
        let done = store.job("done").await.unwrap().unwrap();
        assert_eq!(
            done.work,
            Work::Gait {
                gait: Gait::BG,
                speed: 5.0
            }
        );
        assert_eq!(
            (done.status, done.attempts, done.result),
            (JobStatus::Succeeded, 1, None)
        );
        let unfinished = store.unfinished_jobs().await.unwrap();
        assert_eq!(
            unfinished.iter().map(|j| j.id.as_str()).collect::<Vec<_>>(),
            ["waiting"]
        );

        let model = model_id(&ModelParams::default());
        let work = Work::Locus { locus: spec(0.005) };
        store.insert_job("locus", &ModelParams::default(), &work).await.unwrap();
        let id = store
            .insert_locus(&model, &spec(0.005), &serde_json::json!([{"label": "A"}]))
            .await
            .unwrap();
        store
            .update_job("locus", JobStatus::Succeeded, None, Some(id), None)
            .await
            .unwrap();
        let job = store.job("locus").await.unwrap().unwrap();
        assert_eq!((job.work, job.result), (work, Some(id)));
        store.close().await;
    }

    /// A locus is cached once per request; a later insert for the same
    /// request keeps the first, another step is another locus.
    #[tokio::test]
    async fn a_cached_locus_is_never_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("t.db")).await.unwrap();
        let model = store.upsert_model(&ModelParams::default()).await.unwrap();
        let first = store
            .insert_locus(&model, &spec(0.005), &serde_json::json!(["first"]))
            .await
            .unwrap();
        let again = store
            .insert_locus(&model, &spec(0.005), &serde_json::json!(["second"]))
            .await
            .unwrap();
        assert_eq!(first, again);
        let row = store.locus(&model, &spec(0.005)).await.unwrap().unwrap();
        assert_eq!(row.loci, serde_json::json!(["first"]));
        assert_eq!(row.spec, spec(0.005));
        let other = store
            .insert_locus(&model, &spec(0.01), &serde_json::json!(["other"]))
            .await
            .unwrap();
        assert_ne!(other, first);
        let listed: Vec<i64> = store.loci(&model).await.unwrap().iter().map(|l| l.id).collect();
        assert_eq!(listed, [first, other]);
        assert!(store.locus_by_id("0000000000000000", first).await.unwrap().is_none());
        store.close().await;
    }
}
