//! Background jobs: "the orbit of gait G at speed V on model M", "the
//! locus of bifurcation point P of model M over parameter X in [a, b]",
//! "the whole atlas of model M", "the design nearest to M with gait G
//! at speed V" and "where each gait exists around M over parameters X
//! (and Y)". Each but the design and the map needs the model's atlas (computed
//! once, stored, shared by all requests on the model); then a gait job
//! solves on it, a locus job follows the point
//! ([`gaitd_core::locus::follow`]) and an atlas job is done. A design job
//! runs [`gaitd_core::design::design`], which computes the atlases of
//! the designs it tries, and a map job [`gaitd_core::map::map`], an
//! atlas per grid point. What a job computes is its [`Work`].
//!
//! The numerical work runs on `tokio::task::spawn_blocking`, never on the
//! async runtime, at most `concurrency` jobs at a time (a semaphore; the
//! others wait queued), and one study (a design or a map) beside them on
//! a slot of its own. Identical requests in flight share one job. A job
//! reports progress and is cancelled through [`JobObserver`], the
//! service's implementation of [`Observer`]. Every job is in the `jobs`
//! table: one that a crash or a shutdown left queued or running is run
//! again by [`Jobs::resume`] at the next start.
//!
//! This file holds the runner's state and its front (submit, cancel,
//! resume, shutdown); `engine` the computation behind a job, `runner` how
//! a job runs and ends, `cache` where its atlas comes from.

use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

use crate::store::{JobRow, Store, StoreError};
use gaitd_core::atlas::{Atlas, AtlasError, AtlasOptions, Solution, SolveError};
use gaitd_core::gait::{Gait, Subspace};
use gaitd_core::locus::{Locus, LocusError, LocusRequest};
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::{Observer, Progress};

use crate::job::{DesignSpec, JobFailure, JobStatus, LocusSpec, Work};

mod cache;
mod engine;
mod runner;
mod shared;
mod sweeps;

pub use engine::{CoreEngine, Engine, ANCHOR_CACHE};
pub use runner::{point_labels, solve_failure};
pub use shared::{replica_name, SharedQueue, DEFAULT_LEASE, DEFAULT_POLL};
pub use sweeps::{PointStatus, SweepPoint, SweepView, MAX_PENDING_SWEEP_POINTS};

/// Metric names, kept in one place for the exporter's bucket settings and
/// the tests.
pub mod metric {
    pub const QUEUE_DEPTH: &str = "gaitd_job_queue_depth";
    pub const JOBS_RUNNING: &str = "gaitd_jobs_running";
    pub const JOBS_TOTAL: &str = "gaitd_jobs_total";
    pub const ORBITS_CACHED: &str = "gaitd_orbits_cached";
    pub const SOLVE_SECONDS: &str = "gaitd_solve_seconds";
    pub const ATLAS_SECONDS: &str = "gaitd_atlas_seconds";
    pub const LOCUS_SECONDS: &str = "gaitd_locus_seconds";
    pub const DESIGN_SECONDS: &str = "gaitd_design_seconds";
    pub const MAP_SECONDS: &str = "gaitd_map_seconds";
}

/// Settings of the job runner.
#[derive(Clone, Copy, Debug)]
pub struct JobsConfig {
    /// Jobs computing at the same time (at least 1), studies aside: a
    /// design or map computes on the studies' slot, beside them.
    pub concurrency: usize,
    /// Longest a job may compute before it is stopped and failed.
    pub time_limit: Duration,
    /// Most jobs queued or running at once; a new job past it is refused
    /// ([`SubmitError::Full`]).
    pub max_pending: usize,
    /// A job that a crash or restart interrupted this many times while it
    /// was running is failed instead of being run again.
    pub max_attempts: i64,
    /// How long an ended job on a model that never got an atlas (one
    /// cancelled early, mostly) stays readable before it and its model
    /// row are deleted ([`Store::prune_abandoned_models`]).
    pub retention: Duration,
    /// The least top speed of every atlas computed (a locus job's atlas
    /// and an atlas job's are computed to it); a gait job at speed V
    /// needs one to [`gaitd_core::speed_window`]`(V)` as well
    /// ([`Jobs::atlas_window`]).
    pub min_atlas_speed: f64,
}

impl Default for JobsConfig {
    fn default() -> Self {
        JobsConfig {
            concurrency: 1,
            time_limit: Duration::from_secs(1800),
            max_pending: DEFAULT_MAX_PENDING,
            max_attempts: 3,
            retention: DEFAULT_RETENTION,
            min_atlas_speed: gaitd_core::atlas::DEFAULT_MAX_SPEED,
        }
    }
}

/// Default of [`JobsConfig::retention`]: a day.
pub const DEFAULT_RETENTION: Duration = Duration::from_secs(24 * 3600);

/// Default bound of the job queue (queued and running jobs).
pub const DEFAULT_MAX_PENDING: usize = 32;

/// Why a job could not be submitted.
#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The queue holds `limit` jobs already.
    #[error("the job queue is full ({limit} jobs queued or running); try again later")]
    Full { limit: usize },
    /// [`MAX_PENDING_STUDIES`] designs and maps are queued or running already.
    #[error("{limit} design and map jobs are queued or running already, the most at once; try again later")]
    StudiesFull { limit: usize },
    /// The sweep would take the sweep points queued or running past
    /// [`MAX_PENDING_SWEEP_POINTS`].
    #[error("{pending} sweep points are queued or running and this sweep needs {asked} more, past the most at once ({limit}); try again later")]
    SweepsFull { pending: usize, asked: usize, limit: usize },
}

/// Most design and map jobs ([`Work::is_study`]) queued or running at
/// once; they do not count in [`JobsConfig::max_pending`].
pub const MAX_PENDING_STUDIES: usize = 4;

/// The one-at-a-time slot a job takes before a worker, by its class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Slot {
    /// A design or a map ([`Work::is_study`]).
    Study,
    /// An atlas job of a sweep's point.
    Sweep,
}

impl Slot {
    /// The slot of a job doing `work`, queued by a sweep or not; `None`
    /// for every other job (it takes a worker only).
    fn of(work: &Work, sweep: bool) -> Option<Slot> {
        match (work.is_study(), sweep) {
            (true, _) => Some(Slot::Study),
            (false, true) => Some(Slot::Sweep),
            (false, false) => None,
        }
    }
}

/// A job as the API shows it (the API renders it as JSON).
#[derive(Clone, Debug)]
pub struct JobView {
    pub id: String,
    pub status: JobStatus,
    pub model_id: String,
    /// What it computes.
    pub work: Work,
    pub progress: Progress,
    /// Set once a cancel was asked for a job still running.
    pub cancel_requested: bool,
    /// What the job made, when it succeeded: the solved orbit of a gait
    /// job, the cached locus of a locus job, the cached design of a
    /// design job. The API names it by kind
    /// (`result_orbit`, `result_locus`) and links it. An atlas job has
    /// none: what it made is the model's stored atlas.
    pub result: Option<i64>,
    /// Why the job failed, when it failed.
    pub error: Option<JobFailure>,
    pub created_at: String,
    pub updated_at: String,
}

/// The shared state of a job in flight.
struct JobState {
    id: String,
    model_id: String,
    params: ModelParams,
    work: Work,
    status: Mutex<JobStatus>,
    progress: Mutex<Progress>,
    cancel: CancellationToken,
    shutdown: CancellationToken,
    /// Cancelled when the job exceeds its time limit.
    deadline: CancellationToken,
    /// Cancelled when the job has ended and its end is recorded
    /// ([`Jobs::wait`]).
    ended: CancellationToken,
    /// Set when another replica of the shared queue took the job (this
    /// one's lease ran out): it stops, and records nothing.
    lost: std::sync::atomic::AtomicBool,
    /// The sweep that queued it, for an atlas job of a sweep's point: it
    /// takes the sweeps' slot, has its own bound, and waits behind every
    /// other job.
    sweep: Option<String>,
    created_at: String,
    updated_at: Mutex<String>,
}

impl JobState {
    fn view(&self) -> JobView {
        JobView {
            id: self.id.clone(),
            status: *lock(&self.status),
            model_id: self.model_id.clone(),
            work: self.work.clone(),
            progress: lock(&self.progress).clone(),
            cancel_requested: self.cancel.is_cancelled(),
            result: None,
            error: None,
            created_at: self.created_at.clone(),
            updated_at: lock(&self.updated_at).clone(),
        }
    }

    fn set_status(&self, status: JobStatus) {
        *lock(&self.status) = status;
        *lock(&self.updated_at) = now();
    }

    fn set_current(&self, current: impl Into<String>) {
        lock(&self.progress).current = current.into();
    }
}

/// The job's [`Observer`]: progress goes to the job's shared state (read
/// by `GET /v1/jobs/{id}`); `cancelled` is true once the job was cancelled
/// or the server is shutting down.
///
/// A computation that is one stage of its job reports its fraction
/// within `span`, the part of the job's progress that is its own, and
/// its messages after `prefix`.
pub struct JobObserver {
    job: Arc<JobState>,
    span: (f64, f64),
    prefix: &'static str,
}

impl JobObserver {
    /// Progress of the whole job.
    fn whole(job: &Arc<JobState>) -> Self {
        JobObserver {
            job: job.clone(),
            span: (0.0, 1.0),
            prefix: "",
        }
    }
}

impl Observer for JobObserver {
    fn progress(&self, progress: &Progress) {
        // Spans lie within 0..=1, so the job's fraction does too.
        *lock(&self.job.progress) = progress.within(self.span, self.prefix);
    }
    fn cancelled(&self) -> bool {
        self.job.cancel.is_cancelled() || self.job.shutdown.is_cancelled() || self.job.deadline.is_cancelled()
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A panic while holding one of these short locks cannot leave the
    // data half-written (each is a plain assignment), so go on.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn now() -> String {
    // The in-memory view; the table keeps SQLite's timestamps, in the same
    // format (`YYYY-MM-DDTHH:MM:SS.mmmZ`, UTC).
    humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string()
}

/// What a job ended with.
enum Outcome {
    /// Succeeded with its result (an orbit or a locus, by kind).
    Succeeded(i64),
    /// Succeeded with no result of its own: an atlas job, whose model's
    /// atlas is stored.
    AtlasReady,
    Failed(Box<JobFailure>),
    Cancelled,
    /// Stopped by a shutdown: left queued for the next start.
    Interrupted,
}

fn failed(failure: JobFailure) -> Outcome {
    Outcome::Failed(Box::new(failure))
}

/// What makes two jobs the same: the model and the request, numbers by
/// their bits (requests are normalised before, `-0` to `0`).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
enum Key {
    Gait {
        model_id: String,
        gait: Gait,
        speed: u64,
    },
    Locus {
        model_id: String,
        point: String,
        parameter: &'static str,
        interval: [u64; 3],
    },
    Atlas {
        model_id: String,
    },
    Design {
        model_id: String,
        /// The request's canonical JSON ([`crate::job::DesignSpec::key`]).
        request: String,
    },
    Map {
        model_id: String,
        /// The request's canonical JSON ([`crate::job::map_key`]).
        request: String,
    },
    /// The atlas of a sweep's point: apart from a plain atlas job, so
    /// that a request for the model's atlas does not wait behind a sweep.
    SweepAtlas {
        model_id: String,
    },
}

impl Key {
    /// The key of a job in flight.
    fn of_job(job: &JobState) -> Key {
        match job.sweep {
            Some(_) => Key::SweepAtlas {
                model_id: job.model_id.clone(),
            },
            None => Key::of(&job.model_id, &job.work),
        }
    }

    fn of(model_id: &str, work: &Work) -> Key {
        let model_id = model_id.to_string();
        match work {
            Work::Gait { gait, speed } => Key::Gait {
                model_id,
                gait: *gait,
                speed: speed.to_bits(),
            },
            Work::Locus { locus } => Key::Locus {
                model_id,
                point: locus.point.clone(),
                parameter: locus.parameter.name(),
                interval: [locus.from.to_bits(), locus.to.to_bits(), locus.step.to_bits()],
            },
            Work::Atlas => Key::Atlas { model_id },
            Work::Design { design } => Key::Design {
                model_id,
                request: design.key(),
            },
            Work::Map { map } => Key::Map {
                model_id,
                request: crate::job::map_key(map),
            },
        }
    }
}

/// The share of a locus job's progress that computing the atlas takes,
/// when it has to.
const ATLAS_SHARE_OF_LOCUS: f64 = 0.5;

struct Inner {
    store: Store,
    engine: Arc<dyn Engine>,
    config: JobsConfig,
    permits: Arc<Semaphore>,
    /// Jobs in flight by id, and by request.
    active: Mutex<HashMap<String, Arc<JobState>>>,
    by_key: Mutex<HashMap<Key, String>>,
    /// Serialises submissions, so that identical ones find each other.
    submit: tokio::sync::Mutex<()>,
    /// One atlas computation per model at a time.
    atlas_locks: Mutex<HashMap<String, Arc<tokio::sync::Mutex<()>>>>,
    /// The most recently used atlases (least recently used evicted).
    atlases: Mutex<lru::LruCache<String, Arc<Atlas>>>,
    /// The most recently used targeted atlases, by model and scope: they
    /// answer the gaits of their scope until the whole atlas is ready.
    targeted: Mutex<lru::LruCache<(String, Subspace), Arc<Atlas>>>,
    /// The models whose whole atlas waits or computes in the background.
    background: Mutex<HashSet<String>>,
    /// The one slot of background atlases.
    background_permits: Arc<Semaphore>,
    /// The one slot of studies (designs and maps), taken before a worker.
    study_permits: Arc<Semaphore>,
    /// The one slot of sweep points, taken before a worker.
    sweep_permits: Arc<Semaphore>,
    shutdown: CancellationToken,
    tracker: TaskTracker,
    /// The shared queue this replica takes jobs from, if it is on one.
    queue: Option<SharedQueue>,
    /// Wakes the claim loop when this replica queues a job.
    wake: tokio::sync::Notify,
    /// The shared queue's unfinished jobs but studies, as last counted.
    shared_pending: std::sync::atomic::AtomicUsize,
}

/// How many atlases are kept in memory (whole ones, and targeted ones
/// apart).
const ATLAS_CACHE: usize = 8;

/// Most whole atlases waiting or computing in the background at once
/// (the whole atlas a gait job answered from a targeted atlas leaves behind).
pub const BACKGROUND_ATLASES: usize = 16;

/// The job runner; cheap to clone.
#[derive(Clone)]
pub struct Jobs {
    inner: Arc<Inner>,
}

/// The result of a cancel request.
pub enum Cancel {
    /// Cancelled now (it was queued), or cancelled before.
    Cancelled(JobView),
    /// Asked to stop (it was running): it stops at its next check.
    Stopping(JobView),
    /// It had finished already.
    Finished(JobView),
    NotFound,
}

impl Jobs {
    /// A runner of at most `config.concurrency` jobs at a time.
    pub fn new(store: Store, engine: Arc<dyn Engine>, config: JobsConfig) -> Self {
        Jobs::with_queue(store, engine, config, None)
    }

    /// A runner on the shared queue of a PostgreSQL store (`queue`), with
    /// other replicas on the same database, or in-process (`None`).
    pub fn with_queue(store: Store, engine: Arc<dyn Engine>, config: JobsConfig, queue: Option<SharedQueue>) -> Self {
        let inner = Inner {
            store,
            engine,
            config,
            permits: Arc::new(Semaphore::new(config.concurrency.max(1))),
            active: Mutex::new(HashMap::new()),
            by_key: Mutex::new(HashMap::new()),
            submit: tokio::sync::Mutex::new(()),
            atlas_locks: Mutex::new(HashMap::new()),
            atlases: Mutex::new(lru::LruCache::new(
                std::num::NonZeroUsize::new(ATLAS_CACHE).unwrap_or(std::num::NonZeroUsize::MIN),
            )),
            targeted: Mutex::new(lru::LruCache::new(
                std::num::NonZeroUsize::new(ATLAS_CACHE).unwrap_or(std::num::NonZeroUsize::MIN),
            )),
            background: Mutex::new(HashSet::new()),
            background_permits: Arc::new(Semaphore::new(1)),
            study_permits: Arc::new(Semaphore::new(1)),
            sweep_permits: Arc::new(Semaphore::new(1)),
            shutdown: CancellationToken::new(),
            tracker: TaskTracker::new(),
            queue,
            wake: tokio::sync::Notify::new(),
            shared_pending: std::sync::atomic::AtomicUsize::new(0),
        };
        Jobs { inner: Arc::new(inner) }
    }

    /// Re-runs the jobs a crash or a shutdown left queued or running.
    /// Returns how many. On the shared queue, starts claiming instead:
    /// a job left unfinished is claimed like any other once its lease has
    /// run out, by whichever replica is free (returns 0).
    pub async fn resume(&self) -> Result<usize, StoreError> {
        self.prune().await;
        if self.inner.queue.is_some() {
            self.fail_exhausted().await?;
            self.recount().await;
            self.start_claiming();
            return Ok(0);
        }
        let rows = self.inner.store.unfinished_jobs().await?;
        let mut n = 0;
        for row in rows {
            let Some(model) = self.inner.store.model(&row.model_id).await? else {
                continue;
            };
            if row.attempts >= self.inner.config.max_attempts {
                tracing::warn!(job = %row.id, attempts = row.attempts, "not resuming a job that was interrupted too often");
                let failure = JobFailure::Interrupted { attempts: row.attempts };
                self.inner
                    .store
                    .update_job(&row.id, JobStatus::Failed, row.progress.as_ref(), None, Some(&failure))
                    .await?;
                continue;
            }
            tracing::info!(job = %row.id, model = %row.model_id, work = %row.work, "resuming job");
            self.inner
                .store
                .update_job(&row.id, JobStatus::Queued, None, None, None)
                .await?;
            let job = self.state(
                row.id.clone(),
                row.model_id.clone(),
                model.params,
                row.work,
                row.sweep,
                row.created_at,
            );
            self.launch(job);
            n += 1;
        }
        Ok(n)
    }

    fn state(
        &self,
        id: String,
        model_id: String,
        params: ModelParams,
        work: Work,
        sweep: Option<String>,
        created_at: String,
    ) -> Arc<JobState> {
        Arc::new(JobState {
            id,
            model_id,
            params,
            work,
            status: Mutex::new(JobStatus::Queued),
            progress: Mutex::new(Progress {
                fraction: 0.0,
                current: "queued".into(),
                orbits: 0,
            }),
            cancel: CancellationToken::new(),
            shutdown: self.inner.shutdown.clone(),
            deadline: CancellationToken::new(),
            ended: CancellationToken::new(),
            lost: std::sync::atomic::AtomicBool::new(false),
            sweep,
            updated_at: Mutex::new(created_at.clone()),
            created_at,
        })
    }

    fn launch(&self, job: Arc<JobState>) {
        let key = Key::of_job(&job);
        lock(&self.inner.active).insert(job.id.clone(), job.clone());
        lock(&self.inner.by_key).insert(key, job.id.clone());
        // Waiting from now, not from when the task first runs: a client
        // that was told `queued` sees it in the gauge.
        metrics::gauge!(metric::QUEUE_DEPTH).increment(1.0);
        let this = self.clone();
        self.inner.tracker.spawn(async move { this.run(job).await });
    }

    /// The job for `work` on this model ("gait at speed", "locus of a
    /// point"): the one in flight for the same request, or a new one.
    /// `model_id` must be the stored id of `params`.
    /// Past [`JobsConfig::max_pending`] jobs in flight a new one is
    /// refused; a request that joins a job in flight always is answered.
    pub async fn submit(&self, model_id: &str, params: ModelParams, work: Work) -> Result<JobView, SubmitError> {
        if self.inner.queue.is_some() {
            return self.submit_shared(model_id, params, work).await;
        }
        let _guard = self.inner.submit.lock().await;
        let key = Key::of(model_id, &work);
        let existing = lock(&self.inner.by_key).get(&key).cloned();
        if let Some(id) = existing {
            if let Some(job) = lock(&self.inner.active).get(&id).cloned() {
                if !job.cancel.is_cancelled() {
                    return Ok(job.view());
                }
            }
        }
        if work.is_study() {
            let studies = lock(&self.inner.active).values().filter(|j| j.work.is_study()).count();
            if studies >= MAX_PENDING_STUDIES {
                return Err(SubmitError::StudiesFull {
                    limit: MAX_PENDING_STUDIES,
                });
            }
        } else {
            let limit = self.inner.config.max_pending.max(1);
            if self.pending().0 >= limit {
                return Err(SubmitError::Full { limit });
            }
        }
        let id = uuid::Uuid::new_v4().simple().to_string();
        debug_assert_eq!(crate::store::model_id(&params), model_id);
        self.inner.store.insert_job(&id, &params, &work).await?;
        let created_at = self
            .inner
            .store
            .job(&id)
            .await?
            .map(|j| j.created_at)
            .unwrap_or_else(now);
        let job = self.state(id, model_id.to_string(), params, work, None, created_at);
        let view = job.view();
        self.launch(job);
        Ok(view)
    }

    /// The job after it ended, or after `limit` if it has not by then
    /// (`None` if there is no such job): for a request that would rather
    /// wait for the answer than poll.
    pub async fn wait(&self, id: &str, limit: Duration) -> Result<Option<JobView>, StoreError> {
        let job = lock(&self.inner.active).get(id).cloned();
        if let Some(job) = job {
            let _ = tokio::time::timeout(limit, job.ended.cancelled()).await;
        } else if let Some(queue) = &self.inner.queue {
            return self.wait_shared(id, limit, queue.poll).await;
        }
        self.get(id).await
    }

    /// A job, in flight or from the table.
    pub async fn get(&self, id: &str) -> Result<Option<JobView>, StoreError> {
        if let Some(job) = lock(&self.inner.active).get(id).cloned() {
            return Ok(Some(job.view()));
        }
        Ok(self.inner.store.job(id).await?.map(view_of_row))
    }

    /// Cancels a job: a queued one at once, a running one at the next
    /// point where the computation checks its observer.
    pub async fn cancel(&self, id: &str) -> Result<Cancel, StoreError> {
        let job = lock(&self.inner.active).get(id).cloned();
        if let Some(job) = job {
            // The status before the token is cancelled: a running job may
            // notice and record its cancellation before this returns.
            let was = *lock(&job.status);
            if matches!(was, JobStatus::Succeeded | JobStatus::Failed) {
                // Finished, not yet out of the table of active jobs.
                return Ok(Cancel::Finished(job.view()));
            }
            job.cancel.cancel();
            // Recorded at once, so that a restart before the computation
            // notices does not run the job again.
            self.inner
                .store
                .update_job(id, JobStatus::Cancelled, None, None, None)
                .await?;
            return Ok(match was {
                JobStatus::Running => Cancel::Stopping(job.view()),
                JobStatus::Queued | JobStatus::Cancelled | JobStatus::Succeeded | JobStatus::Failed => {
                    // A queued task wakes from its wait for a permit and
                    // records the cancellation; show it as cancelled already.
                    job.set_status(JobStatus::Cancelled);
                    Cancel::Cancelled(job.view())
                }
            });
        }
        if self.inner.queue.is_some() {
            return self.cancel_shared(id).await;
        }
        match self.inner.store.job(id).await? {
            None => Ok(Cancel::NotFound),
            Some(row) => Ok(Cancel::Finished(view_of_row(row))),
        }
    }

    /// Whether a job is computing this model's atlas or waiting to, or its
    /// whole atlas is computing or waiting in the background.
    pub fn model_busy(&self, model_id: &str) -> bool {
        lock(&self.inner.active).values().any(|j| j.model_id == model_id)
            || lock(&self.inner.background).contains(model_id)
    }

    /// Jobs queued or running now but studies ([`Work::is_study`]) and
    /// sweep points, and their bound.
    pub fn pending(&self) -> (usize, usize) {
        if self.inner.queue.is_some() {
            let pending = self.inner.shared_pending.load(std::sync::atomic::Ordering::Relaxed);
            return (pending, self.inner.config.max_pending);
        }
        let pending = lock(&self.inner.active)
            .values()
            .filter(|j| !j.work.is_study() && j.sweep.is_none())
            .count();
        (pending, self.inner.config.max_pending)
    }

    /// Whether the runner takes jobs (it stops at shutdown).
    pub fn accepting(&self) -> bool {
        !self.inner.shutdown.is_cancelled()
    }

    /// Stops taking work: running computations see `cancelled()` and their
    /// jobs go back to `queued` in the table, to be resumed at the next
    /// start. Waits up to `grace` for them.
    pub async fn shutdown(&self, grace: Duration) {
        self.inner.shutdown.cancel();
        self.inner.tracker.close();
        if tokio::time::timeout(grace, self.inner.tracker.wait()).await.is_err() {
            tracing::warn!("jobs still running after {grace:?}; they will be re-run at the next start");
        }
    }
}

fn view_of_row(row: JobRow) -> JobView {
    JobView {
        id: row.id,
        status: row.status,
        model_id: row.model_id,
        work: row.work,
        progress: row.progress.unwrap_or_default(),
        cancel_requested: false,
        result: row.result,
        error: row.error,
        created_at: row.created_at,
        updated_at: row.updated_at,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn timestamps_have_the_tables_format() {
        let t = super::now();
        // 2026-12-16T21:29:11.123Z
        assert_eq!(t.len(), 24, "{t}");
        assert!(t.ends_with('Z') && &t[10..11] == "T" && &t[19..20] == ".", "{t}");
    }
}
