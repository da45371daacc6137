//! The shared job queue on PostgreSQL, in the `jobs` table: several
//! replicas on one database take jobs from it. A job is recorded once per
//! request (`dedup_key`, unique among unfinished jobs), claimed by one
//! replica with `SELECT ... FOR UPDATE SKIP LOCKED` under a lease that
//! the replica renews while it computes (the heartbeat also stores the
//! job's progress, so every replica shows it), and claimed again by
//! another once a lease runs out (its replica died). A cancel is recorded
//! in the row; the heartbeat of the replica running the job sees it.
//!
//! The SQL here is PostgreSQL's (`FOR UPDATE SKIP LOCKED`, `timestamptz`
//! leases): a SQLite store has one process, whose runner queues in memory.

use std::time::Duration;

use super::codec::*;
use super::jobs::{JobRecord, JOB_SELECT};
use super::*;

/// Whether a kind of job is a study (a design or a map), as SQL.
const IS_STUDY: &str = "kind IN ('design', 'map')";
/// Whether a job is a sweep's point, as SQL.
const IS_SWEEP: &str = "sweep_id IS NOT NULL";

/// Which classes of job a replica has room for when it claims one: a
/// study computes on the studies' slot alone, every other job on a
/// worker, and a sweep's point also takes the sweeps' slot.
#[derive(Clone, Copy, Debug)]
pub struct Room {
    /// A worker is free (gaits, atlases, loci).
    pub worker: bool,
    /// The studies' slot is free (designs and maps).
    pub study: bool,
    /// The sweeps' slot is free (a sweep's point, which also needs a worker).
    pub sweep: bool,
}

/// How many jobs the shared queue holds.
#[derive(Clone, Copy, Debug)]
pub struct QueueCounts {
    /// Waiting for a replica.
    pub queued: usize,
    /// Queued or running, but studies and sweep points (the ones
    /// [`crate::jobs::JobsConfig::max_pending`] bounds).
    pub pending: usize,
    /// Studies (designs and maps) queued or running.
    pub studies: usize,
    /// Sweep points queued or running.
    pub sweeps: usize,
}

/// A PostgreSQL advisory lock on one model's atlas, across replicas: held
/// by a connection of its own while the atlas computes, so that two
/// replicas running different jobs on one new model compute its atlas
/// once. Give it back with [`AtlasLock::release`]; dropped otherwise,
/// its connection is closed, which ends the session and the lock with it
/// (as a replica that dies does).
pub struct AtlasLock {
    conn: Option<sqlx::pool::PoolConnection<sqlx::Any>>,
    key: i64,
}

impl AtlasLock {
    pub async fn release(mut self) {
        if let Some(mut conn) = self.conn.take() {
            let unlocked = sqlx::query("SELECT pg_advisory_unlock($1)")
                .bind(self.key)
                .execute(&mut *conn)
                .await;
            if unlocked.is_err() {
                drop(conn.detach());
            }
        }
    }
}

impl Drop for AtlasLock {
    fn drop(&mut self) {
        if let Some(conn) = self.conn.take() {
            drop(conn.detach());
        }
    }
}

/// The advisory lock key of a model: the first 8 bytes of the SHA-256
/// of its id.
fn atlas_lock_key(model_id: &str) -> i64 {
    let digest = Sha256::digest(model_id.as_bytes());
    i64::from_le_bytes(digest[..8].try_into().expect("8 bytes"))
}

impl Store {
    /// Takes the lock on `model_id`'s atlas across replicas if no other
    /// session holds it ([`AtlasLock`]); `None` if one does.
    pub async fn try_lock_atlas(&self, model_id: &str) -> Result<Option<AtlasLock>, StoreError> {
        let key = atlas_lock_key(model_id);
        let mut conn = self.pool.acquire().await?;
        let taken: bool = sqlx::query_scalar("SELECT pg_try_advisory_lock($1)")
            .bind(key)
            .fetch_one(&mut *conn)
            .await?;
        Ok(taken.then_some(AtlasLock { conn: Some(conn), key }))
    }

    /// The unfinished job (queued or running) recorded under `key`, if any.
    pub async fn unfinished_job_by_key(&self, key: &str) -> Result<Option<JobRow>, StoreError> {
        sqlx::query_as::<_, JobRecord>(&format!(
            "{JOB_SELECT} WHERE dedup_key = $1 AND status IN ('queued', 'running')"
        ))
        .bind(key)
        .fetch_optional(&self.pool)
        .await?
        .map(JobRow::try_from)
        .transpose()
    }

    /// The whole queue's counts, in one read.
    pub async fn queue_counts(&self) -> Result<QueueCounts, StoreError> {
        let (queued, pending, studies, sweeps): (i64, i64, i64, i64) = sqlx::query_as(&format!(
            "SELECT COUNT(*) FILTER (WHERE status = 'queued'), \
             COUNT(*) FILTER (WHERE status IN ('queued', 'running') AND NOT ({IS_STUDY}) AND NOT ({IS_SWEEP})), \
             COUNT(*) FILTER (WHERE status IN ('queued', 'running') AND {IS_STUDY}), \
             COUNT(*) FILTER (WHERE status IN ('queued', 'running') AND {IS_SWEEP}) FROM jobs"
        ))
        .fetch_one(&self.pool)
        .await?;
        let count = |n: i64| usize::try_from(n).unwrap_or(0);
        Ok(QueueCounts {
            queued: count(queued),
            pending: count(pending),
            studies: count(studies),
            sweeps: count(sweeps),
        })
    }

    /// Jobs a replica left running (its lease ran out, or it never had
    /// one) after `max_attempts` attempts: they are failed, not claimed
    /// again. Returns each one's id and attempts.
    pub async fn exhausted_jobs(&self, max_attempts: i64) -> Result<Vec<(String, i64)>, StoreError> {
        Ok(sqlx::query_as(
            "SELECT id, attempts FROM jobs WHERE status = 'running' \
             AND (lease_until IS NULL OR lease_until < clock_timestamp()) AND attempts >= $1 ORDER BY seq",
        )
        .bind(max_attempts)
        .fetch_all(&self.pool)
        .await?)
    }

    /// Records a queued job `id` for `work` on the model of `params` under
    /// `key`, unless an unfinished job has that key already: returns the
    /// job that computes the request, the new one or the one before.
    pub async fn enqueue_job(
        &self,
        id: &str,
        params: &ModelParams,
        work: &Work,
        key: &str,
    ) -> Result<JobRow, StoreError> {
        // Twice at most: the job found under the key may end between the
        // insert that conflicted with it and the read that looks for it.
        for _ in 0..2 {
            if self.insert_job_keyed(id, params, work, Some(key)).await? {
                break;
            }
            if let Some(row) = self.unfinished_job_by_key(key).await? {
                return Ok(row);
            }
        }
        self.job(id)
            .await?
            .ok_or_else(|| corrupt("jobs", "a job just queued cannot be read back"))
    }

    /// Claims the oldest job no replica holds (queued, or running under a
    /// lease that ran out) for `owner`, under a lease of `lease`, counting
    /// the attempt; only a job of a class `room` has room for, and sweep
    /// points only when no other job waits. Two replicas never claim the
    /// same job.
    pub async fn claim_job(&self, owner: &str, lease: Duration, room: Room) -> Result<Option<JobRow>, StoreError> {
        let now = self.dialect.now();
        let mut kinds = String::new();
        if !room.worker {
            kinds.push_str(&format!("AND ({IS_STUDY}) "));
        }
        if !room.study {
            kinds.push_str(&format!("AND NOT ({IS_STUDY}) "));
        }
        if !(room.sweep && room.worker) {
            kinds.push_str(&format!("AND NOT ({IS_SWEEP}) "));
        }
        let claimed: Option<String> = sqlx::query_scalar(&format!(
            "UPDATE jobs SET status = 'running', attempts = attempts + 1, lease_owner = $1, \
             lease_until = clock_timestamp() + make_interval(secs => $2), updated_at = {now} \
             WHERE id = (SELECT id FROM jobs \
                 WHERE (status = 'queued' OR (status = 'running' AND (lease_until IS NULL OR lease_until < clock_timestamp()))) \
                 {kinds}ORDER BY ({IS_SWEEP}), seq FOR UPDATE SKIP LOCKED LIMIT 1) \
             RETURNING id"
        ))
        .bind(owner)
        .bind(lease.as_secs_f64())
        .fetch_optional(&self.pool)
        .await?;
        match claimed {
            Some(id) => self.job(&id).await,
            None => Ok(None),
        }
    }

    /// Renews `owner`'s lease on a job it runs and records its progress;
    /// returns the job's status (`cancelled` once a cancel was recorded),
    /// or `None` if the job is no longer `owner`'s (the lease ran out and
    /// another replica claimed it).
    pub async fn renew_lease(
        &self,
        id: &str,
        owner: &str,
        lease: Duration,
        progress: &Progress,
    ) -> Result<Option<JobStatus>, StoreError> {
        let status: Option<String> = sqlx::query_scalar(
            "UPDATE jobs SET lease_until = clock_timestamp() + make_interval(secs => $3), progress = $4 \
             WHERE id = $1 AND lease_owner = $2 RETURNING status",
        )
        .bind(id)
        .bind(owner)
        .bind(lease.as_secs_f64())
        .bind(to_json(progress))
        .fetch_optional(&self.pool)
        .await?;
        status
            .map(|s| JobStatus::parse(&s).ok_or_else(|| corrupt("jobs", format!("status `{s}`"))))
            .transpose()
    }

    /// Records a cancel of an unfinished job, whichever replica runs it;
    /// returns its status before (`queued` or `running`), or `None` if it
    /// had ended.
    pub async fn cancel_unfinished_job(&self, id: &str) -> Result<Option<JobStatus>, StoreError> {
        let now = self.dialect.now();
        let was: Option<String> = sqlx::query_scalar(&format!(
            "WITH old AS (SELECT id, status FROM jobs WHERE id = $1 FOR UPDATE) \
             UPDATE jobs SET status = 'cancelled', updated_at = {now} FROM old \
             WHERE jobs.id = old.id AND old.status IN ('queued', 'running') RETURNING old.status"
        ))
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        was.map(|s| JobStatus::parse(&s).ok_or_else(|| corrupt("jobs", format!("status `{s}`"))))
            .transpose()
    }
}
