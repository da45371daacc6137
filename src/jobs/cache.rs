//! Atlases for jobs: in memory (least recently used kept), in the store,
//! or computed once per model at a time; a failed atlas is remembered.

use super::*;

impl Jobs {
    /// The apex speed the atlas of a job for `work` must reach: for a gait
    /// at speed V, [`gaitd_core::speed_window`]`(V)` (the rule of the
    /// command line and the library), at least
    /// [`JobsConfig::min_atlas_speed`]. An atlas that stops short of it
    /// cannot say a gait is absent there.
    pub fn atlas_window(&self, work: &Work) -> f64 {
        let least = self.inner.config.min_atlas_speed;
        match work {
            Work::Gait { speed, .. } => gaitd_core::speed_window(*speed).max(least),
            Work::Locus { .. } => least,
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

    /// The model's atlas, reaching [`Jobs::atlas_window`] of the job:
    /// cached, stored, or computed now (once per model at a time; a job
    /// that waited for another's computation uses its result). A cached
    /// atlas that stops short is replaced by a wider one.
    pub(super) async fn atlas_for(
        &self,
        job: &Arc<JobState>,
        model: Model,
    ) -> Result<Result<Arc<Atlas>, Outcome>, StoreError> {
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

    pub(super) async fn atlas_under(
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
        let max_speed = self.atlas_window(&job.work);
        if let Some(atlas) = self.ready_atlas(&job.model_id).await? {
            if atlas.covers(max_speed) {
                return Ok(Ok(atlas));
            }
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
        let computed = tokio::task::spawn_blocking(move || engine.atlas(&model, max_speed, &observer)).await;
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
