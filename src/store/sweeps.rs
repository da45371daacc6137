//! The `sweeps`, `sweep_points` and `model_summaries` tables: a design
//! sweep's request and key, its points (models, in order, each with the
//! atlas job that computes it), and each model's row of a sweep table,
//! kept once computed from its atlas (it depends on nothing else).

use super::codec::*;
use super::jobs::{JobRecord, JOB_SELECT};
use super::*;

/// Rows per multi-row `INSERT` (a few hundred bound values each: within
/// both databases' limits, and one round trip per chunk, not per row).
const ROWS_PER_INSERT: usize = 200;

/// A row of `sweeps`.
#[derive(Clone, Debug)]
pub struct SweepRecordRow {
    pub id: String,
    /// The base model.
    pub model_id: String,
    /// The request as normalised (opaque to the store).
    pub request: serde_json::Value,
    pub created_at: String,
}

/// One point of a sweep: its model, the job that computes its atlas (if
/// one was queued), that job's row, and the model's row of the table if
/// it is kept for this [`ATLAS_VERSION`].
#[derive(Clone, Debug)]
pub struct SweepPointRow {
    pub position: usize,
    pub model_id: String,
    pub params: ModelParams,
    pub job: Option<JobRow>,
    pub summary: Option<gaitd_core::sweep::SweepRow>,
}

/// A point's atlas job to record: its position in the sweep, the job's
/// id and model, and on the shared queue its dedup key.
#[derive(Clone, Debug)]
pub struct SweepJob {
    pub position: usize,
    pub id: String,
    pub params: ModelParams,
    pub key: Option<String>,
}

#[derive(sqlx::FromRow)]
struct SweepRecord {
    id: String,
    model_id: String,
    request: Json<serde_json::Value>,
    created_at: String,
}

#[derive(sqlx::FromRow)]
struct PointRecord {
    position: i64,
    model_id: String,
    params: Json<ModelParams>,
    job_id: Option<String>,
    summary: Option<String>,
}

/// `($1, $2), ($3, $4), ...`: `rows` groups of `width` placeholders.
fn placeholders(rows: usize, width: usize) -> String {
    (0..rows)
        .map(|r| {
            let cells: Vec<String> = (0..width).map(|c| format!("${}", r * width + c + 1)).collect();
            format!("({})", cells.join(", "))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Links the point at `position` of a sweep to job `job`.
async fn link_point(
    conn: &mut sqlx::AnyConnection,
    sweep_id: &str,
    position: usize,
    job: &str,
) -> Result<(), StoreError> {
    sqlx::query("UPDATE sweep_points SET job_id = $1 WHERE sweep_id = $2 AND position = $3")
        .bind(job)
        .bind(sweep_id)
        .bind(i64::try_from(position).unwrap_or(i64::MAX))
        .execute(conn)
        .await?;
    Ok(())
}

impl Store {
    /// Records the sweep `id` under `key` over the models of `points` on
    /// the base model `base` (each model stored if new), in one
    /// transaction; an identical sweep recorded before (the same key) is
    /// kept instead. Returns the sweep's id and whether it is new.
    pub async fn insert_sweep(
        &self,
        id: &str,
        key: &str,
        base: &ModelParams,
        request: &serde_json::Value,
        points: &[ModelParams],
    ) -> Result<(String, bool), StoreError> {
        let mut tx = self.pool.begin().await?;
        let mut models: Vec<(String, String)> = std::iter::once(base)
            .chain(points)
            .map(|p| (model_id(p), canonical_params(p)))
            .collect();
        let point_ids: Vec<String> = models[1..].iter().map(|(id, _)| id.clone()).collect();
        models.sort();
        models.dedup();
        for chunk in models.chunks(ROWS_PER_INSERT) {
            let sql = format!(
                "INSERT INTO models (id, params) VALUES {} ON CONFLICT (id) DO NOTHING",
                placeholders(chunk.len(), 2)
            );
            let mut query = sqlx::query(&sql);
            for (id, params) in chunk {
                query = query.bind(id).bind(params);
            }
            query.execute(&mut *tx).await?;
        }
        let inserted = sqlx::query(
            "INSERT INTO sweeps (id, model_id, key, request) VALUES ($1, $2, $3, $4) ON CONFLICT (key) DO NOTHING",
        )
        .bind(id)
        .bind(model_id(base))
        .bind(key)
        .bind(to_json(request))
        .execute(&mut *tx)
        .await?
        .rows_affected()
            == 1;
        if !inserted {
            let existing: String = sqlx::query_scalar("SELECT id FROM sweeps WHERE key = $1")
                .bind(key)
                .fetch_one(&mut *tx)
                .await?;
            tx.commit().await?;
            return Ok((existing, false));
        }
        for (c, chunk) in point_ids.chunks(ROWS_PER_INSERT).enumerate() {
            let sql = format!(
                "INSERT INTO sweep_points (sweep_id, position, model_id) VALUES {}",
                placeholders(chunk.len(), 3)
            );
            let mut query = sqlx::query(&sql);
            for (i, model) in chunk.iter().enumerate() {
                let position = i64::try_from(c * ROWS_PER_INSERT + i).unwrap_or(i64::MAX);
                query = query.bind(id).bind(position).bind(model);
            }
            query.execute(&mut *tx).await?;
        }
        tx.commit().await?;
        Ok((id.to_string(), true))
    }

    /// The sweep recorded under `key`, if any.
    pub async fn sweep_id_by_key(&self, key: &str) -> Result<Option<String>, StoreError> {
        Ok(sqlx::query_scalar("SELECT id FROM sweeps WHERE key = $1")
            .bind(key)
            .fetch_optional(&self.pool)
            .await?)
    }

    /// Links points of a sweep to jobs already in flight (position, job id).
    pub async fn link_sweep_points(&self, sweep_id: &str, links: &[(usize, String)]) -> Result<(), StoreError> {
        if links.is_empty() {
            return Ok(());
        }
        let mut tx = self.pool.begin().await?;
        for (position, job) in links {
            link_point(&mut tx, sweep_id, *position, job).await?;
        }
        tx.commit().await?;
        Ok(())
    }

    pub async fn sweep(&self, id: &str) -> Result<Option<SweepRecordRow>, StoreError> {
        Ok(
            sqlx::query_as::<_, SweepRecord>("SELECT id, model_id, request, created_at FROM sweeps WHERE id = $1")
                .bind(id)
                .fetch_optional(&self.pool)
                .await?
                .map(|r| SweepRecordRow {
                    id: r.id,
                    model_id: r.model_id,
                    request: r.request.0,
                    created_at: r.created_at,
                }),
        )
    }

    /// A sweep's points in order, each with its job and its kept row.
    pub async fn sweep_points(&self, id: &str) -> Result<Vec<SweepPointRow>, StoreError> {
        let records = sqlx::query_as::<_, PointRecord>(
            "SELECT p.position, p.model_id, m.params, p.job_id, s.summary FROM sweep_points p \
             JOIN models m ON m.id = p.model_id \
             LEFT JOIN model_summaries s ON s.model_id = p.model_id AND s.atlas_version = $2 \
             WHERE p.sweep_id = $1 ORDER BY p.position",
        )
        .bind(id)
        .bind(ATLAS_VERSION)
        .fetch_all(&self.pool)
        .await?;
        let jobs: HashMap<String, JobRow> = sqlx::query_as::<_, JobRecord>(&format!(
            "{JOB_SELECT} WHERE id IN (SELECT job_id FROM sweep_points WHERE sweep_id = $1)"
        ))
        .bind(id)
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(|r| JobRow::try_from(r).map(|j| (j.id.clone(), j)))
        .collect::<Result<_, _>>()?;
        records
            .into_iter()
            .map(|r| {
                Ok(SweepPointRow {
                    position: usize::try_from(r.position).unwrap_or(0),
                    model_id: r.model_id,
                    params: r.params.0,
                    job: r.job_id.and_then(|j| jobs.get(&j).cloned()),
                    summary: r.summary.map(|s| parse_json("model_summaries", &s)).transpose()?,
                })
            })
            .collect()
    }

    /// Records the atlas jobs of a sweep's points, each as a queued atlas
    /// job marked with the sweep, and links each point to its job, in one
    /// transaction. On the shared queue (`key`s given) a point whose key
    /// has an unfinished job already is linked to that job instead.
    /// Returns each point's job id, and whether it is a new job.
    pub async fn queue_sweep_jobs(
        &self,
        sweep_id: &str,
        jobs: &[SweepJob],
    ) -> Result<Vec<(usize, String, bool)>, StoreError> {
        let mut tx = self.pool.begin().await?;
        let mut out = Vec::with_capacity(jobs.len());
        for job in jobs {
            let model = model_id(&job.params);
            // The dedup key (and its unique index) is the shared queue's.
            let sql = match job.key {
                Some(_) => {
                    "INSERT INTO jobs (id, model_id, kind, status, sweep_id, dedup_key) \
                     VALUES ($1, $2, 'atlas', 'queued', $3, $4) \
                     ON CONFLICT (dedup_key) WHERE status IN ('queued', 'running') DO NOTHING"
                }
                None => {
                    "INSERT INTO jobs (id, model_id, kind, status, sweep_id) VALUES ($1, $2, 'atlas', 'queued', $3)"
                }
            };
            let mut query = sqlx::query(sql).bind(&job.id).bind(&model).bind(sweep_id);
            if let Some(key) = &job.key {
                query = query.bind(key);
            }
            let inserted = query.execute(&mut *tx).await?.rows_affected() == 1;
            let id = if inserted {
                job.id.clone()
            } else {
                sqlx::query_scalar("SELECT id FROM jobs WHERE dedup_key = $1 AND status IN ('queued', 'running')")
                    .bind(job.key.as_deref())
                    .fetch_optional(&mut *tx)
                    .await?
                    .ok_or_else(|| corrupt("jobs", "a sweep job's key has no job"))?
            };
            link_point(&mut tx, sweep_id, job.position, &id).await?;
            out.push((job.position, id, inserted));
        }
        tx.commit().await?;
        Ok(out)
    }

    /// Keeps a model's row of a sweep table (replacing one of another
    /// atlas version).
    pub async fn put_model_summary(&self, model_id: &str, row: &gaitd_core::sweep::SweepRow) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO model_summaries (model_id, atlas_version, summary) VALUES ($1, $2, $3) \
             ON CONFLICT (model_id) DO UPDATE SET atlas_version = excluded.atlas_version, summary = excluded.summary",
        )
        .bind(model_id)
        .bind(ATLAS_VERSION)
        .bind(to_json(row))
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Whether a model's row of a sweep table is kept for this [`ATLAS_VERSION`].
    pub async fn has_model_summary(&self, model_id: &str) -> Result<bool, StoreError> {
        let n: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM model_summaries WHERE model_id = $1 AND atlas_version = $2")
                .bind(model_id)
                .bind(ATLAS_VERSION)
                .fetch_one(&self.pool)
                .await?;
        Ok(n > 0)
    }
}
