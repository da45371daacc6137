//! The `jobs` table: the job log that lets an interrupted job be re-run
//! after a restart, and its failures ([`JobFailure`], also as rows
//! written before they were stored as such).

use super::codec::*;
use super::*;

/// A row of `jobs`.
#[derive(Clone, Debug)]
pub struct JobRow {
    pub id: String,
    pub model_id: String,
    pub work: Work,
    pub status: JobStatus,
    pub progress: Option<Progress>,
    /// The result: an orbit for a gait job, a locus for a locus job, a
    /// design for a design job, a map for a map job;
    /// always `None` for an atlas job (its result is the model's atlas).
    pub result: Option<i64>,
    pub error: Option<JobFailure>,
    /// How many times the job started running.
    pub attempts: i64,
    /// The sweep that queued it (an atlas job of a sweep's point).
    pub sweep: Option<String>,
    pub created_at: String,
    pub updated_at: String,
}

pub(super) const JOB_SELECT: &str =
    "SELECT id, model_id, kind, gait, speed, locus, design, map, status, progress, result_orbit, result_locus, result_design, \
     result_map, error, attempts, sweep_id, created_at, updated_at FROM jobs";

/// A row of `jobs` as its columns decode; [`JobRow`] is what it means.
#[derive(sqlx::FromRow)]
pub(super) struct JobRecord {
    id: String,
    model_id: String,
    kind: String,
    gait: Option<String>,
    speed: Option<f64>,
    locus: Option<Json<LocusSpec>>,
    design: Option<Json<DesignSpec>>,
    map: Option<Json<gaitd_core::map::MapRequest>>,
    status: String,
    progress: Option<Json<Progress>>,
    result_orbit: Option<i64>,
    result_locus: Option<i64>,
    result_design: Option<i64>,
    result_map: Option<i64>,
    /// A [`JobFailure`], or a problem document in older rows
    /// ([`failure_from_json`]).
    error: Option<String>,
    attempts: i64,
    sweep_id: Option<String>,
    created_at: String,
    updated_at: String,
}

impl TryFrom<JobRecord> for JobRow {
    type Error = StoreError;

    fn try_from(r: JobRecord) -> Result<Self, StoreError> {
        let t = "jobs";
        let (work, result) = match r.kind.as_str() {
            "gait" => {
                let gait = r.gait.ok_or_else(|| corrupt(t, "a gait job without a gait"))?;
                let speed = r.speed.ok_or_else(|| corrupt(t, "a gait job without a speed"))?;
                (
                    Work::Gait {
                        gait: parse_gait(t, &gait)?,
                        speed,
                    },
                    r.result_orbit,
                )
            }
            "locus" => {
                let Json(locus) = r.locus.ok_or_else(|| corrupt(t, "a locus job without its request"))?;
                (Work::Locus { locus }, r.result_locus)
            }
            "atlas" => (Work::Atlas, None),
            "design" => {
                let Json(design) = r.design.ok_or_else(|| corrupt(t, "a design job without its request"))?;
                (Work::Design { design }, r.result_design)
            }
            "map" => {
                let Json(map) = r.map.ok_or_else(|| corrupt(t, "a map job without its request"))?;
                (Work::Map { map }, r.result_map)
            }
            other => return Err(corrupt(t, format!("kind `{other}`"))),
        };
        Ok(JobRow {
            id: r.id,
            model_id: r.model_id,
            work,
            status: JobStatus::parse(&r.status).ok_or_else(|| corrupt(t, format!("status `{}`", r.status)))?,
            progress: r.progress.map(|Json(p)| p),
            result,
            error: r.error.as_deref().map(failure_from_json).transpose()?,
            attempts: r.attempts,
            sweep: r.sweep_id,
            created_at: r.created_at,
            updated_at: r.updated_at,
        })
    }
}

/// A job's failure from its `error` column: a [`JobFailure`], or, in rows
/// written before failures were stored as such, the problem document
/// the service rendered then (read by its `type`).
pub(super) fn failure_from_json(text: &str) -> Result<JobFailure, StoreError> {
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
            advice: None,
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

/// The SQL that ends a shared-queue lease (`SET` items) and keeps an
/// update to the owner's job (`WHERE` condition, the owner bound as
/// `$param`); both empty without an owner. The owner's name stays: the
/// replica that ran the job last.
fn lease_guard(owner: Option<&str>, param: usize) -> (String, String) {
    match owner {
        None => (String::new(), String::new()),
        Some(_) => (
            ", lease_until = NULL".to_string(),
            format!(" AND lease_owner = ${param}"),
        ),
    }
}

impl Store {
    /// Records a new queued job on the model of `params`, and the model's
    /// row if it has none, in one transaction (so that
    /// [`Store::prune_abandoned_models`] cannot delete the model in
    /// between).
    pub async fn insert_job(&self, id: &str, params: &ModelParams, work: &Work) -> Result<(), StoreError> {
        self.insert_job_keyed(id, params, work, None).await?;
        Ok(())
    }

    /// [`Store::insert_job`], and on the shared queue ([`Store::enqueue_job`])
    /// under `key`, unless an unfinished job has that key: returns whether
    /// the job was recorded.
    pub(super) async fn insert_job_keyed(
        &self,
        id: &str,
        params: &ModelParams,
        work: &Work,
        key: Option<&str>,
    ) -> Result<bool, StoreError> {
        let (gait, speed, locus, design, map) = match work {
            Work::Gait { gait, speed } => (Some(gait.name()), Some(*speed), None, None, None),
            Work::Locus { locus } => (None, None, Some(to_json(locus)), None, None),
            Work::Atlas => (None, None, None, None, None),
            Work::Design { design } => (None, None, None, Some(to_json(design)), None),
            Work::Map { map } => (None, None, None, None, Some(to_json(map))),
        };
        let model_id = model_id(params);
        let mut tx = self.pool.begin().await?;
        sqlx::query("INSERT INTO models (id, params) VALUES ($1, $2) ON CONFLICT (id) DO NOTHING")
            .bind(&model_id)
            .bind(canonical_params(params))
            .execute(&mut *tx)
            .await?;
        let sql = match key {
            None => {
                "INSERT INTO jobs (id, model_id, kind, gait, speed, locus, design, map, status) \
                     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, 'queued')"
            }
            Some(_) => {
                "INSERT INTO jobs (id, model_id, kind, gait, speed, locus, design, map, status, dedup_key) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, 'queued', $9) \
                 ON CONFLICT (dedup_key) WHERE status IN ('queued', 'running') DO NOTHING"
            }
        };
        let mut query = sqlx::query(sql)
            .bind(id)
            .bind(&model_id)
            .bind(work.kind())
            .bind(gait)
            .bind(speed)
            .bind(locus)
            .bind(design)
            .bind(map);
        if let Some(key) = key {
            query = query.bind(key);
        }
        let inserted = query.execute(&mut *tx).await?.rows_affected() == 1;
        tx.commit().await?;
        Ok(inserted)
    }

    /// Updates a job's status and what it has to show for it; `result`
    /// is an orbit or a locus, by the job's kind (an atlas job keeps
    /// none).
    pub async fn update_job(
        &self,
        id: &str,
        status: JobStatus,
        progress: Option<&Progress>,
        result: Option<i64>,
        error: Option<&JobFailure>,
    ) -> Result<(), StoreError> {
        self.end_job(id, None, status, progress, result, error).await
    }

    /// [`Store::update_job`]; with an `owner`, on the shared queue, only
    /// if the job is still that replica's, and its lease then ends.
    pub async fn end_job(
        &self,
        id: &str,
        owner: Option<&str>,
        status: JobStatus,
        progress: Option<&Progress>,
        result: Option<i64>,
        error: Option<&JobFailure>,
    ) -> Result<(), StoreError> {
        let now = self.dialect.now();
        let lease = lease_guard(owner, 9);
        let sql = format!(
            "UPDATE jobs SET status = $1, progress = $2, \
             result_orbit = CASE WHEN kind = 'gait' THEN $3 END, result_locus = CASE WHEN kind = 'locus' THEN $4 END, \
             result_design = CASE WHEN kind = 'design' THEN $5 END, result_map = CASE WHEN kind = 'map' THEN $6 END, error = $7, \
             updated_at = {now}{} WHERE id = $8{}",
            lease.0, lease.1
        );
        let mut query = sqlx::query(&sql)
            .bind(status.as_str())
            .bind(progress.map(to_json))
            .bind(result)
            .bind(result)
            .bind(result)
            .bind(result)
            .bind(error.map(to_json))
            .bind(id);
        if let Some(owner) = owner {
            query = query.bind(owner);
        }
        query.execute(&self.pool).await?;
        Ok(())
    }

    /// Marks a job running and counts the attempt; returns the count. A
    /// job cancelled meanwhile (`Jobs::cancel` records it at once) stays
    /// cancelled, so that a restart does not run it again.
    pub async fn start_job(&self, id: &str) -> Result<i64, StoreError> {
        let now = self.dialect.now();
        Ok(sqlx::query_scalar(&format!(
            "UPDATE jobs SET status = CASE WHEN status = 'cancelled' THEN status ELSE 'running' END, attempts = attempts + 1, updated_at = {now} WHERE id = $1 RETURNING attempts"
        ))
        .bind(id)
        .fetch_one(&self.pool)
        .await?)
    }

    /// Puts a job that a shutdown stopped cleanly back in the queue; a
    /// clean stop does not count as an attempt.
    /// A job cancelled meanwhile stays cancelled (on the shared queue the
    /// cancel may come through another replica, or land between a claim and
    /// the job's start here). With an `owner`, on the shared queue, only if
    /// the job is still that replica's; its lease then ends, and another
    /// replica may take it.
    pub async fn requeue_job(&self, id: &str, owner: Option<&str>, started: bool) -> Result<(), StoreError> {
        let now = self.dialect.now();
        let lease = lease_guard(owner, 3);
        let sql = format!(
            "UPDATE jobs SET status = CASE WHEN status = 'cancelled' THEN status ELSE 'queued' END, progress = NULL, \
             attempts = CASE WHEN $1 AND attempts > 0 THEN attempts - 1 ELSE attempts END, updated_at = {now}{} \
             WHERE id = $2{}",
            lease.0, lease.1
        );
        let mut query = sqlx::query(&sql).bind(started).bind(id);
        if let Some(owner) = owner {
            query = query.bind(owner);
        }
        query.execute(&self.pool).await?;
        Ok(())
    }

    pub async fn job(&self, id: &str) -> Result<Option<JobRow>, StoreError> {
        sqlx::query_as::<_, JobRecord>(&format!("{JOB_SELECT} WHERE id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .map(JobRow::try_from)
            .transpose()
    }

    /// Jobs left queued or running (by a crash or a restart), oldest first.
    pub async fn unfinished_jobs(&self) -> Result<Vec<JobRow>, StoreError> {
        let order = self.dialect.insertion_order();
        sqlx::query_as::<_, JobRecord>(&format!(
            "{JOB_SELECT} WHERE status IN ('queued', 'running') ORDER BY created_at, {order}"
        ))
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(JobRow::try_from)
        .collect()
    }
}
