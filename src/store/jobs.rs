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
    /// The result: an orbit for a gait job, a locus for a locus job.
    pub result: Option<i64>,
    pub error: Option<JobFailure>,
    /// How many times the job started running.
    pub attempts: i64,
    pub created_at: String,
    pub updated_at: String,
}

pub(super) const JOB_SELECT: &str =
    "SELECT id, model_id, kind, gait, speed, locus, status, progress, result_orbit, result_locus, error, \
     attempts, created_at, updated_at FROM jobs";

pub(super) fn job_from_row(row: &SqliteRow) -> Result<JobRow, StoreError> {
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

impl Store {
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
}
