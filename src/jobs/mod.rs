//! Background jobs: "the orbit of gait G at speed V on model M" and "the
//! locus of bifurcation point P of model M over parameter X in [a, b]".
//! Both need the model's atlas (computed once, stored, shared by all
//! requests on the model); then a gait job solves on it and a locus job
//! follows the point ([`gaitd_core::locus::follow`]). What a job computes is
//! its [`Work`].
//!
//! The numerical work runs on `tokio::task::spawn_blocking`, never on the
//! async runtime, at most `concurrency` jobs at a time (a semaphore; the
//! others wait queued). Identical requests in flight share one job. A job
//! reports progress and is cancelled through [`JobObserver`], the
//! service's implementation of [`Observer`]. Every job is in the `jobs`
//! table: one that a crash or a shutdown left queued or running is run
//! again by [`Jobs::resume`] at the next start.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

use crate::store::{JobRow, Store, StoreError};
use gaitd_core::atlas::{Atlas, AtlasError, AtlasOptions, Solution, SolveError};
use gaitd_core::gait::Gait;
use gaitd_core::locus::{Locus, LocusError, LocusRequest};
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::{Observer, Progress};

use crate::job::{JobFailure, JobStatus, LocusSpec, Work};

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
}

/// The computation behind a job. The service uses [`CoreEngine`]; tests
/// can substitute an engine whose timing they control.
pub trait Engine: Send + Sync + 'static {
    /// The atlas of a model; must return [`AtlasError::Cancelled`] soon
    /// after `observer.cancelled()` turns true.
    fn atlas(&self, model: &Model, observer: &dyn Observer) -> Result<Atlas, AtlasError>;
    /// Every orbit of `gait` at apex speed `speed`, the first to lead
    /// the answer first ([`Atlas::solve_all`]).
    fn solve(&self, atlas: &Atlas, model: &Model, gait: Gait, speed: f64) -> Result<Vec<Solution>, SolveError> {
        atlas.solve_all(model, gait, speed)
    }
    /// The locus of a bifurcation point of `atlas` (the atlas of `model`);
    /// must return [`LocusError::Cancelled`] soon after
    /// `observer.cancelled()` turns true.
    fn locus(
        &self,
        model: &Model,
        atlas: &Atlas,
        request: &LocusRequest,
        observer: &dyn Observer,
    ) -> Result<Vec<Locus>, LocusError> {
        gaitd_core::locus::follow(model, atlas, request, observer)
    }
}

/// Settings of the job runner.
#[derive(Clone, Copy, Debug)]
pub struct JobsConfig {
    /// Jobs computing at the same time (at least 1).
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
}

impl Default for JobsConfig {
    fn default() -> Self {
        JobsConfig {
            concurrency: 1,
            time_limit: Duration::from_secs(1800),
            max_pending: DEFAULT_MAX_PENDING,
            max_attempts: 3,
            retention: DEFAULT_RETENTION,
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
}

/// The numerical core: [`gaitd_core::atlas::compute`] and [`Atlas::solve`].
#[derive(Clone, Debug, Default)]
pub struct CoreEngine {
    pub options: AtlasOptions,
}

impl Engine for CoreEngine {
    fn atlas(&self, model: &Model, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        gaitd_core::atlas::compute(model, &self.options, observer)
    }
}

/// A job as the API shows it.
#[derive(Clone, Debug, Serialize)]
pub struct JobView {
    pub id: String,
    pub status: JobStatus,
    pub model_id: String,
    /// What it computes: `kind` and the request's members.
    #[serde(flatten)]
    pub work: Work,
    pub progress: Progress,
    /// Set once a cancel was asked for a job still running.
    pub cancel_requested: bool,
    /// What the job made, when it succeeded: the solved orbit of a gait
    /// job, the cached locus of a locus job. The API names it by kind
    /// (`result_orbit`, `result_locus`) and links it.
    #[serde(skip)]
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
        let mut p = progress.clone();
        if !p.fraction.is_finite() {
            p.fraction = 0.0;
        }
        let (lo, hi) = self.span;
        p.fraction = (lo + (hi - lo) * p.fraction.clamp(0.0, 1.0)).clamp(0.0, 1.0);
        if !self.prefix.is_empty() {
            p.current = format!("{}{}", self.prefix, p.current);
        }
        *lock(&self.job.progress) = p;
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
    Succeeded(i64),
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
}

impl Key {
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
    shutdown: CancellationToken,
    tracker: TaskTracker,
}

/// How many atlases are kept in memory.
const ATLAS_CACHE: usize = 8;

/// The job runner; cheap to clone.
#[derive(Clone)]
pub struct Jobs {
    inner: Arc<Inner>,
}

/// The result of a cancel request.
pub enum Cancel {
    /// Cancelled now (it was queued) or asked to stop (it was running).
    Done(JobView),
    /// It had finished already.
    Finished(JobView),
    NotFound,
}

impl Jobs {
    /// A runner of at most `config.concurrency` jobs at a time.
    pub fn new(store: Store, engine: Arc<dyn Engine>, config: JobsConfig) -> Self {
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
            shutdown: CancellationToken::new(),
            tracker: TaskTracker::new(),
        };
        Jobs { inner: Arc::new(inner) }
    }

    /// Re-runs the jobs a crash or a shutdown left queued or running.
    /// Returns how many.
    pub async fn resume(&self) -> Result<usize, StoreError> {
        self.prune().await;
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
            updated_at: Mutex::new(created_at.clone()),
            created_at,
        })
    }

    fn launch(&self, job: Arc<JobState>) {
        let key = Key::of(&job.model_id, &job.work);
        lock(&self.inner.active).insert(job.id.clone(), job.clone());
        lock(&self.inner.by_key).insert(key, job.id.clone());
        let this = self.clone();
        self.inner.tracker.spawn(async move { this.run(job).await });
    }

    /// The job for `work` on this model ("gait at speed", "locus of a
    /// point"): the one in flight for the same request, or a new one.
    /// `model_id` must be the stored id of `params`.
    /// Past [`JobsConfig::max_pending`] jobs in flight a new one is
    /// refused; a request that joins a job in flight always is answered.
    pub async fn submit(&self, model_id: &str, params: ModelParams, work: Work) -> Result<JobView, SubmitError> {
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
        let limit = self.inner.config.max_pending.max(1);
        if lock(&self.inner.active).len() >= limit {
            return Err(SubmitError::Full { limit });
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
        let job = self.state(id, model_id.to_string(), params, work, created_at);
        let view = job.view();
        self.launch(job);
        Ok(view)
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
            job.cancel.cancel();
            // Recorded at once, so that a restart before the computation
            // notices does not run the job again.
            self.inner
                .store
                .update_job(id, JobStatus::Cancelled, None, None, None)
                .await?;
            let status = *lock(&job.status);
            if status == JobStatus::Queued {
                // The task wakes from its wait for a permit and records
                // the cancellation; show it as cancelled already.
                job.set_status(JobStatus::Cancelled);
                return Ok(Cancel::Done(job.view()));
            }
            return Ok(Cancel::Done(job.view()));
        }
        match self.inner.store.job(id).await? {
            None => Ok(Cancel::NotFound),
            Some(row) => Ok(Cancel::Finished(view_of_row(row))),
        }
    }

    /// Whether a job is computing this model's atlas or waiting to.
    pub fn model_busy(&self, model_id: &str) -> bool {
        lock(&self.inner.active).values().any(|j| j.model_id == model_id)
    }

    /// Why the model's atlas could not be computed, if it could not (by
    /// this atlas version): the answer to every request that needs it.
    pub async fn atlas_failure(&self, model_id: &str) -> Result<Option<JobFailure>, StoreError> {
        Ok(self.inner.store.model(model_id).await?.and_then(|m| {
            (m.atlas_status == crate::store::AtlasStatus::Failed).then(|| JobFailure::Failed {
                detail: format!(
                    "the atlas of model {model_id} could not be computed: {}",
                    m.atlas_error.unwrap_or_default()
                ),
            })
        }))
    }

    /// Jobs queued or running now, and the bound.
    pub fn pending(&self) -> (usize, usize) {
        (lock(&self.inner.active).len(), self.inner.config.max_pending)
    }

    /// Whether the runner takes jobs (it stops at shutdown).
    pub fn accepting(&self) -> bool {
        !self.inner.shutdown.is_cancelled()
    }

    /// The atlas of a model if it is ready (memory, else the store).
    pub async fn ready_atlas(&self, model_id: &str) -> Result<Option<Arc<Atlas>>, StoreError> {
        if let Some(a) = lock(&self.inner.atlases).get(model_id).cloned() {
            return Ok(Some(a));
        }
        let Some(atlas) = self.inner.store.load_atlas(model_id).await? else {
            return Ok(None);
        };
        let atlas = Arc::new(atlas);
        self.remember_atlas(model_id, atlas.clone());
        Ok(Some(atlas))
    }

    fn remember_atlas(&self, model_id: &str, atlas: Arc<Atlas>) {
        lock(&self.inner.atlases).put(model_id.to_string(), atlas);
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

    async fn run(&self, job: Arc<JobState>) {
        metrics::gauge!(metric::QUEUE_DEPTH).increment(1.0);
        let permit = tokio::select! {
            p = self.inner.permits.clone().acquire_owned() => p.ok(),
            _ = job.cancel.cancelled() => None,
            _ = job.shutdown.cancelled() => None,
        };
        metrics::gauge!(metric::QUEUE_DEPTH).decrement(1.0);
        let outcome = match permit {
            None if job.cancel.is_cancelled() => Outcome::Cancelled,
            None => Outcome::Interrupted,
            Some(_permit) => {
                job.set_status(JobStatus::Running);
                job.set_current("starting");
                metrics::gauge!(metric::JOBS_RUNNING).increment(1.0);
                let timer = {
                    let (deadline, limit) = (job.deadline.clone(), self.inner.config.time_limit);
                    tokio::spawn(async move {
                        tokio::time::sleep(limit).await;
                        deadline.cancel();
                    })
                };
                let outcome = match self.inner.store.start_job(&job.id).await {
                    Ok(_) => self.execute(&job).await,
                    Err(e) => Err(e),
                };
                timer.abort();
                metrics::gauge!(metric::JOBS_RUNNING).decrement(1.0);
                match outcome {
                    Ok(o) => o,
                    Err(e) => {
                        tracing::error!(job = %job.id, error = %e, "job failed on the store");
                        failed(JobFailure::Internal)
                    }
                }
            }
        };
        self.finish(&job, outcome).await;
    }

    async fn finish(&self, job: &Arc<JobState>, outcome: Outcome) {
        let mut progress = lock(&job.progress).clone();
        let (status, result, error, label) = match outcome {
            Outcome::Succeeded(id) => {
                progress.fraction = 1.0;
                progress.current = "done".into();
                (JobStatus::Succeeded, Some(id), None, "succeeded")
            }
            Outcome::Failed(failure) => (JobStatus::Failed, None, Some(*failure), "failed"),
            Outcome::Cancelled => (JobStatus::Cancelled, None, None, "cancelled"),
            Outcome::Interrupted => (JobStatus::Queued, None, None, "interrupted"),
        };
        metrics::counter!(metric::JOBS_TOTAL, "outcome" => label).increment(1);
        tracing::info!(job = %job.id, outcome = label, "job finished");
        let saved = if status == JobStatus::Queued {
            let started = *lock(&job.status) == JobStatus::Running;
            self.inner.store.requeue_job(&job.id, started).await
        } else {
            self.inner
                .store
                .update_job(&job.id, status, Some(&progress), result, error.as_ref())
                .await
        };
        if let Err(e) = saved {
            tracing::error!(job = %job.id, error = %e, "could not record the end of a job");
        }
        // Leave the in-memory maps before the state shows the end, so
        // that whoever sees the final status in memory or in the table
        // also sees the job gone from the maps.
        let key = Key::of(&job.model_id, &job.work);
        {
            let mut by_key = lock(&self.inner.by_key);
            if by_key.get(&key) == Some(&job.id) {
                by_key.remove(&key);
            }
        }
        lock(&self.inner.active).remove(&job.id);
        job.set_status(status);
        *lock(&job.progress) = progress;
        if status != JobStatus::Succeeded {
            self.prune().await;
        }
    }

    /// Deletes abandoned models past the retention (at start and whenever
    /// a job ends without a result); a failure is logged, not fatal.
    async fn prune(&self) {
        match self
            .inner
            .store
            .prune_abandoned_models(self.inner.config.retention)
            .await
        {
            Ok(0) => {}
            Ok(n) => tracing::info!(models = n, "deleted models abandoned before their atlas"),
            Err(e) => tracing::warn!(error = %e, "could not delete abandoned models"),
        }
    }

    /// Atlas, then solve or follow.
    async fn execute(&self, job: &Arc<JobState>) -> Result<Outcome, StoreError> {
        let model = match job.params.build() {
            Ok(m) => m,
            Err(e) => {
                return Ok(failed(JobFailure::InvalidModel {
                    field: e.field.to_string(),
                    value: e.value,
                    allowed: e.allowed.to_string(),
                    derived: e.derived,
                }))
            }
        };
        if let Work::Locus { locus } = &job.work {
            // Cached meanwhile (by a job that finished after this one was
            // submitted, or before a restart).
            if let Some(row) = self.inner.store.locus(&job.model_id, locus).await? {
                return Ok(Outcome::Succeeded(row.id));
            }
        }
        let atlas = match self.atlas_for(job, model).await? {
            Ok(a) => a,
            Err(outcome) => return Ok(outcome),
        };
        if job.cancel.is_cancelled() {
            return Ok(Outcome::Cancelled);
        }
        match &job.work {
            Work::Gait { gait, speed } => self.solve(job, model, atlas, *gait, *speed).await,
            Work::Locus { locus } => self.follow(job, model, atlas, locus).await,
        }
    }

    /// The orbit of `gait` at `speed` on the atlas, stored.
    async fn solve(
        &self,
        job: &Arc<JobState>,
        model: Model,
        atlas: Arc<Atlas>,
        gait: Gait,
        speed: f64,
    ) -> Result<Outcome, StoreError> {
        job.set_current(format!("solving {gait} at speed {speed}"));
        let engine = self.inner.engine.clone();
        let start = Instant::now();
        let solved = tokio::task::spawn_blocking(move || engine.solve(&atlas, &model, gait, speed)).await;
        metrics::histogram!(metric::SOLVE_SECONDS).record(start.elapsed().as_secs_f64());
        match solved {
            Ok(Ok(solutions)) => {
                let orbits: Vec<(usize, _)> = solutions.into_iter().map(|s| (s.branch, s.orbit)).collect();
                let ids = self.inner.store.insert_solved(&job.model_id, speed, &orbits).await?;
                metrics::gauge!(metric::ORBITS_CACHED).set(self.inner.store.count_orbits().await? as f64);
                match ids.first() {
                    Some(&id) => Ok(Outcome::Succeeded(id)),
                    None => Ok(failed(JobFailure::Internal)),
                }
            }
            Ok(Err(e)) => Ok(failed(solve_failure(e))),
            Err(join) => {
                tracing::error!(job = %job.id, error = %join, "solve panicked");
                Ok(failed(JobFailure::Internal))
            }
        }
    }

    /// The locus of a point of the atlas, stored; its progress fills what
    /// the atlas left of the job's.
    async fn follow(
        &self,
        job: &Arc<JobState>,
        model: Model,
        atlas: Arc<Atlas>,
        spec: &LocusSpec,
    ) -> Result<Outcome, StoreError> {
        job.set_current(format!("following {} over {}", spec.point, spec.parameter.name()));
        let done = lock(&job.progress).fraction;
        let observer = JobObserver {
            job: job.clone(),
            span: (done, 1.0),
            prefix: "",
        };
        let engine = self.inner.engine.clone();
        let request = spec.request();
        let labels = point_labels(&atlas);
        let start = Instant::now();
        let followed = tokio::task::spawn_blocking(move || engine.locus(&model, &atlas, &request, &observer)).await;
        metrics::histogram!(metric::LOCUS_SECONDS).record(start.elapsed().as_secs_f64());
        match followed {
            Ok(Ok(loci)) => {
                let loci = match serde_json::to_value(&loci) {
                    Ok(v) => v,
                    Err(e) => {
                        tracing::error!(job = %job.id, error = %e, "a locus could not be written as JSON");
                        return Ok(failed(JobFailure::Internal));
                    }
                };
                job.set_current("storing the locus");
                let id = self.inner.store.insert_locus(&job.model_id, spec, &loci).await?;
                Ok(Outcome::Succeeded(id))
            }
            Ok(Err(LocusError::Cancelled)) => Ok(self.stopped(job)),
            Ok(Err(LocusError::UnknownLabel { label, .. })) => Ok(failed(JobFailure::UnknownPoint { label, labels })),
            Ok(Err(e @ LocusError::Interval(_))) => Ok(failed(JobFailure::Failed {
                detail: format!("the locus cannot be followed: {e}"),
            })),
            Err(join) => {
                tracing::error!(job = %job.id, error = %join, "locus panicked");
                Ok(failed(JobFailure::Internal))
            }
        }
    }

    /// How a computation that saw `cancelled()` ended: cancelled, stopped
    /// by a shutdown, or over the time limit.
    fn stopped(&self, job: &JobState) -> Outcome {
        if job.cancel.is_cancelled() {
            Outcome::Cancelled
        } else if job.shutdown.is_cancelled() {
            Outcome::Interrupted
        } else {
            self.timed_out()
        }
    }

    fn timed_out(&self) -> Outcome {
        let limit = self.inner.config.time_limit;
        failed(JobFailure::Failed {
            detail: format!(
                "the computation took longer than the job time limit of {} s",
                limit.as_secs()
            ),
        })
    }

    /// The model's atlas: cached, stored, or computed now (once per model
    /// at a time; a job that waited for another's computation uses its
    /// result).
    async fn atlas_for(&self, job: &Arc<JobState>, model: Model) -> Result<Result<Arc<Atlas>, Outcome>, StoreError> {
        let lock_for_model = lock(&self.inner.atlas_locks)
            .entry(job.model_id.clone())
            .or_default()
            .clone();
        let result = self.atlas_under(job, model, &lock_for_model).await;
        // Forget the model's lock when no other job holds or waits for it.
        let mut locks = lock(&self.inner.atlas_locks);
        if Arc::strong_count(&lock_for_model) == 2 {
            locks.remove(&job.model_id);
        }
        result
    }

    async fn atlas_under(
        &self,
        job: &Arc<JobState>,
        model: Model,
        lock_for_model: &tokio::sync::Mutex<()>,
    ) -> Result<Result<Arc<Atlas>, Outcome>, StoreError> {
        job.set_current("waiting for the model's atlas");
        let _guard = tokio::select! {
            g = lock_for_model.lock() => g,
            _ = job.cancel.cancelled() => return Ok(Err(Outcome::Cancelled)),
            _ = job.shutdown.cancelled() => return Ok(Err(Outcome::Interrupted)),
            _ = job.deadline.cancelled() => return Ok(Err(self.timed_out())),
        };
        if let Some(atlas) = self.ready_atlas(&job.model_id).await? {
            return Ok(Ok(atlas));
        }
        // A failure of this atlas version is remembered: answer it again
        // rather than computing it again.
        if let Some(failure) = self.atlas_failure(&job.model_id).await? {
            return Ok(Err(failed(failure)));
        }
        job.set_current("computing the atlas");
        let engine = self.inner.engine.clone();
        let observer = match job.work {
            Work::Gait { .. } => JobObserver::whole(job),
            Work::Locus { .. } => JobObserver {
                job: job.clone(),
                span: (0.0, ATLAS_SHARE_OF_LOCUS),
                prefix: "atlas: ",
            },
        };
        let start = Instant::now();
        let computed = tokio::task::spawn_blocking(move || engine.atlas(&model, &observer)).await;
        metrics::histogram!(metric::ATLAS_SECONDS).record(start.elapsed().as_secs_f64());
        match computed {
            Ok(Ok(atlas)) => {
                job.set_current("storing the atlas");
                self.inner.store.write_atlas(&job.model_id, &atlas).await?;
                metrics::gauge!(metric::ORBITS_CACHED).set(self.inner.store.count_orbits().await? as f64);
                let atlas = Arc::new(atlas);
                self.remember_atlas(&job.model_id, atlas.clone());
                Ok(Ok(atlas))
            }
            Ok(Err(AtlasError::Cancelled)) => Ok(Err(self.stopped(job))),
            Ok(Err(e)) => {
                tracing::warn!(job = %job.id, model = %job.model_id, error = %e, "atlas failed");
                let failure = match &e {
                    AtlasError::Options(_) => JobFailure::Internal,
                    _ => JobFailure::Failed {
                        detail: format!("the atlas of model {} could not be computed: {e}", job.model_id),
                    },
                };
                self.inner.store.set_atlas_failed(&job.model_id, &e.to_string()).await?;
                Ok(Err(failed(failure)))
            }
            Err(join) => {
                tracing::error!(job = %job.id, error = %join, "atlas computation panicked");
                Ok(Err(failed(JobFailure::Internal)))
            }
        }
    }
}

/// The labels of the bifurcation points of an atlas, in atlas order.
pub fn point_labels(atlas: &Atlas) -> Vec<String> {
    let mut labels: Vec<String> = Vec::with_capacity(atlas.bifurcations.len());
    for b in &atlas.bifurcations {
        if !labels.contains(&b.label) {
            labels.push(b.label.clone());
        }
    }
    labels
}

/// The failure a failed solve is recorded as.
pub fn solve_failure(e: SolveError) -> JobFailure {
    match e {
        SolveError::GaitAbsent { ref intervals, .. } => JobFailure::GaitAbsent {
            detail: e.to_string(),
            intervals: intervals.clone(),
        },
        SolveError::Failed { .. } => JobFailure::Failed { detail: e.to_string() },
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
