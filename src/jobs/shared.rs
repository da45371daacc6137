//! The runner on the shared queue ([`SharedQueue`], a PostgreSQL store that
//! several replicas use at once): a job is recorded in the table once per
//! request, whichever replica was asked, and computed by whichever replica
//! claims it ([`crate::store::Store::claim_job`]).
//!
//! Each replica runs one claim loop: while it has room (a free worker, or
//! the studies' slot, on which a study computes alone) it claims the
//! oldest job of a class it has room for that no replica holds, and runs
//! it as the in-process runner
//! runs its own ([`Jobs::execute`], [`Jobs::finish`]), renewing its lease
//! and storing the job's progress every third of the lease. A cancel
//! recorded by any replica is seen at the next renewal; a replica that
//! dies stops renewing, and once its lease runs out another replica claims
//! the job and runs it again (counted as an attempt; past
//! [`JobsConfig::max_attempts`] it fails). A replica that finds its lease
//! taken stops the job without recording anything.

use std::sync::atomic::Ordering;

use super::*;
use crate::store::{QueueCounts, Room};

/// Settings of the shared queue.
#[derive(Clone, Debug)]
pub struct SharedQueue {
    /// This replica's name in the table (`lease_owner`), unique among the
    /// replicas on the database.
    pub owner: String,
    /// How long a claim holds without renewal; renewed every third of it.
    pub lease: Duration,
    /// How often an idle replica looks for work another replica queued
    /// (work queued here wakes it at once).
    pub poll: Duration,
}

/// Default of [`SharedQueue::lease`].
pub const DEFAULT_LEASE: Duration = Duration::from_secs(30);
/// Default of [`SharedQueue::poll`].
pub const DEFAULT_POLL: Duration = Duration::from_millis(200);

/// A name for this replica: the host's name (`HOSTNAME`), the process id
/// and a random suffix.
pub fn replica_name() -> String {
    let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "gaitd".into());
    let random = uuid::Uuid::new_v4().simple().to_string();
    format!("{host}-{}-{}", std::process::id(), &random[..8])
}

/// The dedup key of a job: the SHA-256 of the model and the normalised
/// request ([`Key`]), in hex.
pub(super) fn dedup_key(key: Key) -> String {
    let text = match key {
        Key::Gait { model_id, gait, speed } => format!("gait|{model_id}|{gait}|{speed:016x}"),
        Key::Locus {
            model_id,
            point,
            parameter,
            interval,
        } => format!(
            "locus|{model_id}|{point}|{parameter}|{:016x}|{:016x}|{:016x}",
            interval[0], interval[1], interval[2]
        ),
        Key::Atlas { model_id } => format!("atlas|{model_id}"),
        Key::Design { model_id, request } => format!("design|{model_id}|{request}"),
        Key::Map { model_id, request } => format!("map|{model_id}|{request}"),
        Key::SweepAtlas { model_id } => format!("sweep-atlas|{model_id}"),
    };
    hex_sha256(&text)
}

/// The SHA-256 of `text`, in hex: the key of a job or of a sweep.
pub(super) fn hex_sha256(text: &str) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Jobs {
    /// The replica's name on the shared queue, if it is on one.
    pub(super) fn owner(&self) -> Option<&str> {
        self.inner.queue.as_ref().map(|q| q.owner.as_str())
    }

    /// `submit` on the shared queue: the unfinished job of the same
    /// request, whichever replica recorded it, or a new one in the table
    /// for whichever replica claims it first.
    pub(super) async fn submit_shared(
        &self,
        model_id: &str,
        params: ModelParams,
        work: Work,
    ) -> Result<JobView, SubmitError> {
        let store = &self.inner.store;
        let key = dedup_key(Key::of(model_id, &work));
        if let Some(row) = store.unfinished_job_by_key(&key).await? {
            return Ok(self.view_of(row));
        }
        let counts = self.count_queue().await?;
        if work.is_study() {
            if counts.studies >= MAX_PENDING_STUDIES {
                return Err(SubmitError::StudiesFull {
                    limit: MAX_PENDING_STUDIES,
                });
            }
        } else {
            let limit = self.inner.config.max_pending.max(1);
            if counts.pending >= limit {
                return Err(SubmitError::Full { limit });
            }
        }
        let id = uuid::Uuid::new_v4().simple().to_string();
        let row = store.enqueue_job(&id, &params, &work, &key).await?;
        self.inner.wake.notify_one();
        self.recount().await;
        Ok(self.view_of(row))
    }

    /// Reads the whole queue's counts into the queue-depth gauge and
    /// [`Jobs::pending`], and returns them.
    async fn count_queue(&self) -> Result<QueueCounts, StoreError> {
        let counts = self.inner.store.queue_counts().await?;
        metrics::gauge!(metric::QUEUE_DEPTH).set(counts.queued as f64);
        self.inner.shared_pending.store(counts.pending, Ordering::Relaxed);
        Ok(counts)
    }

    /// [`Jobs::count_queue`] where a failure only means stale counts.
    pub(super) async fn recount(&self) {
        if let Err(e) = self.count_queue().await {
            tracing::warn!(error = %e, "could not count the shared queue");
        }
    }

    /// At the start on the shared queue: fails the jobs left running
    /// [`JobsConfig::max_attempts`] times (as the in-process runner's
    /// resume does); the claim loop takes every other unfinished job.
    pub(super) async fn fail_exhausted(&self) -> Result<(), StoreError> {
        let max = self.inner.config.max_attempts;
        for (id, attempts) in self.inner.store.exhausted_jobs(max).await? {
            tracing::warn!(job = %id, attempts, "not resuming a job that was interrupted too often");
            let failure = JobFailure::Interrupted { attempts };
            self.inner
                .store
                .end_job(&id, None, JobStatus::Failed, None, None, Some(&failure))
                .await?;
        }
        Ok(())
    }

    /// A row of the table as the API shows it; a job this replica runs
    /// shows its live state.
    pub(super) fn view_of(&self, row: JobRow) -> JobView {
        match lock(&self.inner.active).get(&row.id) {
            Some(job) => job.view(),
            None => view_of_row(row),
        }
    }

    /// `wait` for a job another replica may run: the table, read every
    /// [`SharedQueue::poll`] until the job ends or `limit` passes.
    pub(super) async fn wait_shared(
        &self,
        id: &str,
        limit: Duration,
        poll: Duration,
    ) -> Result<Option<JobView>, StoreError> {
        let until = Instant::now() + limit;
        loop {
            let job = self.get(id).await?;
            let ended = match &job {
                None => true,
                Some(j) => !matches!(j.status, JobStatus::Queued | JobStatus::Running),
            };
            if ended || Instant::now() >= until {
                return Ok(job);
            }
            tokio::time::sleep(poll.min(until - Instant::now())).await;
        }
    }

    /// `cancel` of a job this replica does not run: recorded in the
    /// table; the replica that runs it sees it at its next renewal.
    pub(super) async fn cancel_shared(&self, id: &str) -> Result<Cancel, StoreError> {
        let store = &self.inner.store;
        let was = store.cancel_unfinished_job(id).await?;
        // Claimed here meanwhile (after `cancel` looked for it): stop it
        // now rather than at the next renewal.
        if let Some(job) = lock(&self.inner.active).get(id).cloned() {
            job.cancel.cancel();
        }
        let Some(row) = store.job(id).await? else {
            return Ok(Cancel::NotFound);
        };
        let mut view = view_of_row(row);
        Ok(match was {
            Some(JobStatus::Running) => {
                view.cancel_requested = true;
                Cancel::Stopping(view)
            }
            Some(_) => {
                // It ended here, without a result.
                self.recount().await;
                self.prune().await;
                Cancel::Cancelled(view)
            }
            None => Cancel::Finished(view),
        })
    }

    /// Starts the claim loop (once, at the start of the service).
    pub(super) fn start_claiming(&self) {
        let this = self.clone();
        self.inner.tracker.spawn(async move { this.claim_loop().await });
    }

    async fn claim_loop(&self) {
        let Some(queue) = self.inner.queue.clone() else {
            return;
        };
        let shutdown = self.inner.shutdown.clone();
        let (workers, studies) = (&self.inner.permits, &self.inner.study_permits);
        loop {
            // Room for a job: a free worker, or the studies' slot (a study
            // computes on that slot alone, so a design never holds up a
            // gait), whichever frees first, and whatever else is free then.
            let (worker, study) = tokio::select! {
                p = workers.clone().acquire_owned() => match p {
                    Ok(p) => (Some(p), studies.clone().try_acquire_owned().ok()),
                    Err(_) => return,
                },
                s = studies.clone().acquire_owned() => match s {
                    Ok(s) => (workers.clone().try_acquire_owned().ok(), Some(s)),
                    Err(_) => return,
                },
                _ = shutdown.cancelled() => return,
            };
            let sweep = match worker {
                Some(_) => self.inner.sweep_permits.clone().try_acquire_owned().ok(),
                None => None,
            };
            let room = Room {
                worker: worker.is_some(),
                study: study.is_some(),
                sweep: sweep.is_some(),
            };
            match self.inner.store.claim_job(&queue.owner, queue.lease, room).await {
                Ok(Some(row)) => {
                    // What the job's class computes on; the rest is given back.
                    let permits = match Slot::of(&row.work, row.sweep.is_some()) {
                        Some(Slot::Study) => (study, None),
                        Some(Slot::Sweep) => (worker, sweep),
                        None => (worker, None),
                    };
                    let (this, queue) = (self.clone(), queue.clone());
                    self.inner.tracker.spawn(async move {
                        this.run_claimed(row, &queue).await;
                        drop(permits);
                        // Room again: claim the next job now, not at the
                        // next poll.
                        this.inner.wake.notify_one();
                    });
                    continue;
                }
                Ok(None) => {}
                Err(e) => tracing::warn!(error = %e, "could not claim a job from the shared queue"),
            }
            drop((worker, study, sweep));
            self.recount().await;
            tokio::select! {
                _ = self.inner.wake.notified() => {}
                _ = tokio::time::sleep(queue.poll) => {}
                _ = shutdown.cancelled() => return,
            }
        }
    }

    /// Runs a job this replica claimed (its caller holds the worker or
    /// the slot it computes on until it ends).
    async fn run_claimed(&self, row: JobRow, queue: &SharedQueue) {
        let store = &self.inner.store;
        let params = match store.model(&row.model_id).await {
            Ok(Some(model)) => model.params,
            Ok(None) => {
                tracing::error!(job = %row.id, "a claimed job's model is gone");
                let _ = store
                    .end_job(
                        &row.id,
                        Some(&queue.owner),
                        JobStatus::Failed,
                        None,
                        None,
                        Some(&JobFailure::Internal),
                    )
                    .await;
                return;
            }
            Err(e) => {
                tracing::error!(job = %row.id, error = %e, "could not read a claimed job's model");
                let _ = store.requeue_job(&row.id, Some(&queue.owner), true).await;
                return;
            }
        };
        if row.attempts > self.inner.config.max_attempts {
            tracing::warn!(job = %row.id, attempts = row.attempts, "not running a job that was interrupted too often");
            let failure = JobFailure::Interrupted {
                attempts: row.attempts - 1,
            };
            let _ = store
                .end_job(
                    &row.id,
                    Some(&queue.owner),
                    JobStatus::Failed,
                    row.progress.as_ref(),
                    None,
                    Some(&failure),
                )
                .await;
            return;
        }
        tracing::info!(job = %row.id, model = %row.model_id, work = %row.work, attempt = row.attempts, "claimed job");
        let job = self.state(
            row.id.clone(),
            row.model_id.clone(),
            params,
            row.work,
            row.sweep,
            row.created_at,
        );
        // Running from its claim on, as the table says, before anyone can
        // find it here: a cancel that found it still `queued` would record
        // it cancelled and answer 200, and this would then overwrite that.
        job.set_status(JobStatus::Running);
        job.set_current("starting");
        lock(&self.inner.active).insert(job.id.clone(), job.clone());
        // A cancel between the claim and the line above found the row but
        // not the job (`cancel_shared` records it, then looks here): stop
        // now rather than at the first renewal, a third of a lease away.
        if let Ok(Some(now)) = self.inner.store.job(&job.id).await {
            if now.status == JobStatus::Cancelled {
                job.cancel.cancel();
            }
        }
        metrics::gauge!(metric::JOBS_RUNNING).increment(1.0);
        let heartbeat = self.renew_while_running(&job, queue);
        let timer = self.start_deadline(&job.deadline);
        let outcome = match self.execute(&job).await {
            Ok(o) => o,
            Err(e) => {
                tracing::error!(job = %job.id, error = %e, "job failed on the store");
                failed(JobFailure::Internal)
            }
        };
        timer.abort();
        heartbeat.abort();
        metrics::gauge!(metric::JOBS_RUNNING).decrement(1.0);
        self.finish(&job, outcome).await;
    }

    /// Renews the job's lease and stores its progress every third of the
    /// lease; a cancel recorded meanwhile cancels the job, and a lease
    /// found taken stops it as lost.
    fn renew_while_running(&self, job: &Arc<JobState>, queue: &SharedQueue) -> tokio::task::JoinHandle<()> {
        let (job, queue, store) = (job.clone(), queue.clone(), self.inner.store.clone());
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(queue.lease / 3);
            tick.tick().await;
            loop {
                tick.tick().await;
                let progress = lock(&job.progress).clone();
                match store.renew_lease(&job.id, &queue.owner, queue.lease, &progress).await {
                    Ok(Some(JobStatus::Cancelled)) => job.cancel.cancel(),
                    Ok(Some(_)) => {}
                    Ok(None) => {
                        tracing::warn!(job = %job.id, "lost the job's lease to another replica; stopping it here");
                        job.lost.store(true, Ordering::SeqCst);
                        job.cancel.cancel();
                        return;
                    }
                    Err(e) => tracing::warn!(job = %job.id, error = %e, "could not renew the job's lease"),
                }
            }
        })
    }
}
