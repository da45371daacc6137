//! Atlases for jobs: in memory (least recently used kept), in the store,
//! or computed once per model at a time; a failed atlas is remembered.

use super::*;

impl Jobs {
    /// The apex speed the atlas of a job for `work` must reach: for a gait
    /// at speed V, [`gaitd_core::speed_window`]`(V)` (the rule of the
    /// command line and the library), at least
    /// [`JobsConfig::min_atlas_speed`]. An atlas that stops short of it
    /// cannot say a gait is absent there. A locus job's atlas and an
    /// atlas job's reach the least window.
    pub fn atlas_window(&self, work: &Work) -> f64 {
        let least = self.inner.config.min_atlas_speed;
        match work {
            Work::Gait { speed, .. } => gaitd_core::speed_window(*speed).max(least),
            Work::Locus { .. } | Work::Atlas | Work::Design { .. } | Work::Map { .. } => least,
        }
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

    pub(super) fn remember_atlas(&self, model_id: &str, atlas: Arc<Atlas>) {
        lock(&self.inner.atlases).put(model_id.to_string(), atlas);
    }

    /// The lock that lets one computation of a model's atlas run at a
    /// time; give it back with [`Jobs::release_model_lock`].
    fn model_lock(&self, model_id: &str) -> Arc<tokio::sync::Mutex<()>> {
        lock(&self.inner.atlas_locks)
            .entry(model_id.to_string())
            .or_default()
            .clone()
    }

    /// Forgets the model's lock when no other task holds or waits for it.
    fn release_model_lock(&self, model_id: &str, model_lock: Arc<tokio::sync::Mutex<()>>) {
        let mut locks = lock(&self.inner.atlas_locks);
        if Arc::strong_count(&model_lock) == 2 {
            locks.remove(model_id);
        }
    }

    /// The model's atlas, reaching [`Jobs::atlas_window`] of the job:
    /// cached, stored, or computed now (once per model at a time; a job
    /// that waited for another's computation uses its result). A cached
    /// atlas that stops short is replaced by a wider one.
    pub(super) async fn atlas_for(
        &self,
        job: &Arc<JobState>,
        model: Model,
    ) -> Result<Result<Arc<Atlas>, Outcome>, StoreError> {
        let model_lock = self.model_lock(&job.model_id);
        let result = self.atlas_under(job, model, &model_lock).await;
        self.release_model_lock(&job.model_id, model_lock);
        result
    }

    pub(super) async fn atlas_under(
        &self,
        job: &Arc<JobState>,
        model: Model,
        model_lock: &tokio::sync::Mutex<()>,
    ) -> Result<Result<Arc<Atlas>, Outcome>, StoreError> {
        job.set_current("waiting for the model's atlas");
        let _guard = match self.unless_stopped(job, model_lock.lock()).await {
            Ok(g) => g,
            Err(stopped) => return Ok(Err(stopped)),
        };
        let max_speed = self.atlas_window(&job.work);
        let model_id = &job.model_id;
        if let Some(answer) = self
            .settled(model_id, max_speed, self.ready_atlas(model_id).await?)
            .await?
        {
            return Ok(answer);
        }
        // On the shared queue another replica may compute it for another
        // job: one at a time across replicas, and its result is taken.
        let shared = match &self.inner.queue {
            None => None,
            Some(queue) => loop {
                if let Some(taken) = self.inner.store.try_lock_atlas(model_id).await? {
                    break Some(taken);
                }
                job.set_current("waiting for another replica's atlas of the model");
                if let Err(stopped) = self.unless_stopped(job, tokio::time::sleep(queue.poll)).await {
                    return Ok(Err(stopped));
                }
            },
        };
        let locked = shared.is_some();
        let outcome = async {
            if locked {
                // Stored meanwhile by the replica that held the lock.
                let stored = self.inner.store.load_atlas(model_id).await?.map(Arc::new);
                if let Some(atlas) = stored.as_ref().filter(|a| a.covers(max_speed)) {
                    self.remember_atlas(model_id, atlas.clone());
                }
                if let Some(answer) = self.settled(model_id, max_speed, stored).await? {
                    return Ok(answer);
                }
            }
            self.compute_under(job, model, max_speed).await
        }
        .await;
        if let Some(l) = shared {
            l.release().await;
        }
        outcome
    }

    /// `wait`, unless the job is cancelled, shut down or past its time
    /// limit first: then how it stopped. Biased: a job cancelled and then
    /// caught by a shutdown stays cancelled (an unbiased select could
    /// requeue it as interrupted).
    async fn unless_stopped<T>(
        &self,
        job: &JobState,
        wait: impl std::future::Future<Output = T>,
    ) -> Result<T, Outcome> {
        tokio::select! {
            biased;
            _ = job.cancel.cancelled() => Err(Outcome::Cancelled),
            v = wait => Ok(v),
            _ = job.shutdown.cancelled() => Err(Outcome::Interrupted),
            _ = job.deadline.cancelled() => Err(self.timed_out()),
        }
    }

    /// What needs no computation: `atlas` if it reaches `max_speed`, or
    /// the model's failure of this atlas version (remembered: answered
    /// again rather than computed again).
    async fn settled(
        &self,
        model_id: &str,
        max_speed: f64,
        atlas: Option<Arc<Atlas>>,
    ) -> Result<Option<Result<Arc<Atlas>, Outcome>>, StoreError> {
        if let Some(atlas) = atlas.filter(|a| a.covers(max_speed)) {
            return Ok(Some(Ok(atlas)));
        }
        Ok(self.atlas_failure(model_id).await?.map(|f| Err(failed(f))))
    }

    /// [`Jobs::compute_atlas`] for a job, with its progress and its ending.
    async fn compute_under(
        &self,
        job: &Arc<JobState>,
        model: Model,
        max_speed: f64,
    ) -> Result<Result<Arc<Atlas>, Outcome>, StoreError> {
        job.set_current("computing the atlas");
        // The atlas is the whole of a gait job (its solve is quick) and of
        // an atlas job; half of a locus job.
        let observer = match job.work {
            Work::Gait { .. } | Work::Atlas | Work::Design { .. } | Work::Map { .. } => JobObserver::whole(job),
            Work::Locus { .. } => JobObserver {
                job: job.clone(),
                span: (0.0, ATLAS_SHARE_OF_LOCUS),
                prefix: "atlas: ",
            },
        };
        Ok(
            match self.compute_atlas(&job.model_id, model, max_speed, observer).await? {
                AtlasRun::Ready(atlas) => Ok(atlas),
                AtlasRun::Stopped => Err(self.stopped(job)),
                AtlasRun::Failed(e) => Err(failed(match &e {
                    AtlasError::Options(_) => JobFailure::Internal,
                    _ => JobFailure::Failed {
                        detail: format!("the atlas of model {} could not be computed: {e}", job.model_id),
                    },
                })),
                AtlasRun::Panicked => Err(failed(JobFailure::Internal)),
            },
        )
    }

    /// Computes the model's whole atlas on the blocking pool and stores
    /// it (a failure is recorded on the model: [`Jobs::atlas_failure`]).
    /// The caller holds the model's lock.
    async fn compute_atlas(
        &self,
        model_id: &str,
        model: Model,
        max_speed: f64,
        observer: impl Observer + Send + 'static,
    ) -> Result<AtlasRun, StoreError> {
        let engine = self.inner.engine.clone();
        let start = Instant::now();
        let computed = tokio::task::spawn_blocking(move || engine.atlas(&model, max_speed, &observer)).await;
        metrics::histogram!(metric::ATLAS_SECONDS).record(start.elapsed().as_secs_f64());
        match computed {
            Ok(Ok(atlas)) => {
                let atlas = Arc::new(atlas);
                let links = self.links_to(model_id, atlas.clone()).await?;
                self.inner.store.write_atlas(model_id, &atlas, &links).await?;
                metrics::gauge!(metric::ORBITS_CACHED).set(self.inner.store.count_orbits().await? as f64);
                self.remember_atlas(model_id, atlas.clone());
                Ok(AtlasRun::Ready(atlas))
            }
            Ok(Err(AtlasError::Cancelled)) => Ok(AtlasRun::Stopped),
            Ok(Err(e)) => {
                tracing::warn!(model = %model_id, error = %e, "atlas failed");
                self.inner.store.set_atlas_failed(model_id, &e.to_string()).await?;
                Ok(AtlasRun::Failed(e))
            }
            Err(join) => {
                tracing::error!(model = %model_id, error = %join, "atlas computation panicked");
                Ok(AtlasRun::Panicked)
            }
        }
    }

    /// Where the model's cached answers lie on `atlas`, a new whole atlas
    /// of the model (they may have been solved on a targeted atlas, or on
    /// a narrower one this replaces): `(orbit id, branch index)` for
    /// [`Store::write_atlas`]. The atlas solves each request again; the
    /// orbit it finds within [`LINK_TOLERANCE`] of the cached one names
    /// the branch. At most [`MOST_LINKED`] answers (the oldest) are
    /// linked; the cached rows themselves (and their ids) never change.
    async fn links_to(&self, model_id: &str, atlas: Arc<Atlas>) -> Result<Vec<(i64, usize)>, StoreError> {
        let mut rows = self.inner.store.solved_of_model(model_id).await?;
        rows.truncate(MOST_LINKED);
        if rows.is_empty() {
            return Ok(Vec::new());
        }
        let engine = self.inner.engine.clone();
        let found = tokio::task::spawn_blocking(move || {
            let mut links = Vec::new();
            for row in &rows {
                let Some(speed) = row.request_speed else { continue };
                let Ok(solutions) = engine.solve(&atlas, row.orbit.gait, speed) else {
                    continue;
                };
                let near = solutions
                    .iter()
                    .find(|s| (s.orbit.orbit.0 - row.orbit.orbit.0).amax() <= LINK_TOLERANCE);
                if let Some(s) = near {
                    links.push((row.id, s.branch));
                }
            }
            links
        })
        .await;
        Ok(found.unwrap_or_else(|join| {
            tracing::error!(model = %model_id, error = %join, "linking cached answers panicked");
            Vec::new()
        }))
    }

    /// The answer to a gait job from the atlas of the gait's subspace
    /// only ([`Engine::targeted`]), when the model has no whole atlas
    /// reaching the job's window yet: the first answer on a new model
    /// without waiting for every branch. The whole atlas is then computed
    /// in the background ([`Jobs::atlas_in_background`]). `None`: answer
    /// from the whole atlas instead (it is ready, its failure is known,
    /// or the targeted atlas could not be computed).
    pub(super) async fn answer_targeted(
        &self,
        job: &Arc<JobState>,
        model: Model,
        gait: Gait,
        speed: f64,
        scope: Subspace,
    ) -> Result<Option<Outcome>, StoreError> {
        let max_speed = self.atlas_window(&job.work);
        if let Some(atlas) = self.ready_atlas(&job.model_id).await? {
            if atlas.covers(max_speed) {
                return Ok(None);
            }
        }
        if self.atlas_failure(&job.model_id).await?.is_some() {
            return Ok(None);
        }
        let key = (job.model_id.clone(), scope);
        let kept = lock(&self.inner.targeted)
            .get(&key)
            .filter(|a| a.covers(max_speed))
            .cloned();
        let atlas = match kept {
            Some(atlas) => atlas,
            None => {
                job.set_current(format!("computing the atlas of the {} subspace", scope.name()));
                // Recorded as atlas time too: it is the atlas this answer needs.
                let engine = self.inner.engine.clone();
                let observer = JobObserver::whole(job);
                let start = Instant::now();
                let computed =
                    tokio::task::spawn_blocking(move || engine.targeted(&model, max_speed, scope, &observer)).await;
                metrics::histogram!(metric::ATLAS_SECONDS).record(start.elapsed().as_secs_f64());
                match computed {
                    Ok(Ok(Some(atlas))) => {
                        let atlas = Arc::new(atlas);
                        lock(&self.inner.targeted).put(key, atlas.clone());
                        atlas
                    }
                    Ok(Ok(None)) => return Ok(None),
                    Ok(Err(AtlasError::Cancelled)) => return Ok(Some(self.stopped(job))),
                    Ok(Err(e)) => {
                        tracing::info!(job = %job.id, error = %e, "targeted atlas failed; computing the whole atlas");
                        return Ok(None);
                    }
                    Err(join) => {
                        tracing::error!(job = %job.id, error = %join, "targeted atlas panicked; computing the whole atlas");
                        return Ok(None);
                    }
                }
            }
        };
        if job.cancel.is_cancelled() {
            return Ok(Some(Outcome::Cancelled));
        }
        // Its branches are not the stored atlas's: the orbits are stored
        // without a branch.
        let outcome = self.solve(job, atlas, gait, speed, false).await?;
        self.atlas_in_background(&job.model_id, model, max_speed);
        Ok(Some(outcome))
    }

    /// Computes and stores the model's whole atlas in the background (for
    /// `GET /v1/models/{id}` and the requests that need it), unless one
    /// is ready, failed, or already waiting or computing. At most
    /// [`BACKGROUND_ATLASES`] wait at once (others are left to the next
    /// request that needs them); one computes at a time, on its own slot
    /// so that no job waits behind it; each stops at shutdown and at the
    /// job time limit.
    pub(super) fn atlas_in_background(&self, model_id: &str, model: Model, max_speed: f64) {
        if self.inner.shutdown.is_cancelled() {
            return;
        }
        {
            let mut waiting = lock(&self.inner.background);
            if waiting.len() >= BACKGROUND_ATLASES || !waiting.insert(model_id.to_string()) {
                return;
            }
        }
        let this = self.clone();
        let model_id = model_id.to_string();
        self.inner.tracker.spawn(async move {
            if let Err(e) = this.background_atlas(&model_id, model, max_speed).await {
                tracing::warn!(model = %model_id, error = %e, "background atlas not stored");
            }
            lock(&this.inner.background).remove(&model_id);
        });
    }

    async fn background_atlas(&self, model_id: &str, model: Model, max_speed: f64) -> Result<(), StoreError> {
        let shutdown = self.inner.shutdown.clone();
        let slot = tokio::select! {
            p = self.inner.background_permits.clone().acquire_owned() => p.ok(),
            _ = shutdown.cancelled() => None,
        };
        let Some(_slot) = slot else {
            return Ok(());
        };
        let model_lock = self.model_lock(model_id);
        let result = async {
            let _guard = tokio::select! {
                g = model_lock.lock() => g,
                _ = shutdown.cancelled() => return Ok(()),
            };
            if self
                .settled(model_id, max_speed, self.ready_atlas(model_id).await?)
                .await?
                .is_some()
            {
                return Ok(());
            }
            // On the shared queue: not while another replica computes it
            // (it stores it), and not if one stored it meanwhile.
            let shared = match self.inner.queue {
                None => None,
                Some(_) => match self.inner.store.try_lock_atlas(model_id).await? {
                    None => return Ok(()),
                    Some(taken) => {
                        let stored = self.inner.store.load_atlas(model_id).await?;
                        if stored.is_some_and(|a| a.covers(max_speed)) {
                            taken.release().await;
                            return Ok(());
                        }
                        Some(taken)
                    }
                },
            };
            let deadline = CancellationToken::new();
            let timer = self.start_deadline(&deadline);
            let observer = BackgroundObserver {
                shutdown: shutdown.clone(),
                deadline,
            };
            let run = self.compute_atlas(model_id, model, max_speed, observer).await;
            timer.abort();
            if let Some(taken) = shared {
                taken.release().await;
            }
            if let AtlasRun::Ready(atlas) = run? {
                tracing::info!(model = %model_id, branches = atlas.branches.len(), "background atlas stored");
            }
            Ok(())
        }
        .await;
        self.release_model_lock(model_id, model_lock);
        result
    }
}

/// How near (largest difference of the 22 numbers) an orbit the whole
/// atlas solves must be to a cached answer to name its branch
/// ([`Jobs::links_to`]): both are corrected to 1e-9 residual, so the
/// same orbit agrees far closer; another orbit of the gait at the speed
/// is far further.
const LINK_TOLERANCE: f64 = 1e-6;

/// Most cached answers of a model linked to a new atlas's branches
/// ([`Jobs::links_to`]): each costs a correction.
const MOST_LINKED: usize = 256;

/// How a computation of a whole atlas ended.
enum AtlasRun {
    Ready(Arc<Atlas>),
    /// Its observer asked it to stop (cancel, shutdown or time limit).
    Stopped,
    Failed(AtlasError),
    Panicked,
}

/// The observer of a background atlas: no one reads its progress; it
/// stops at shutdown or at the time limit.
struct BackgroundObserver {
    shutdown: CancellationToken,
    deadline: CancellationToken,
}

impl Observer for BackgroundObserver {
    fn progress(&self, _: &Progress) {}
    fn cancelled(&self) -> bool {
        self.shutdown.is_cancelled() || self.deadline.is_cancelled()
    }
}
