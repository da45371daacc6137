//! Running a job: waiting for a slot, the atlas, then the solve or the
//! locus (nothing more for an atlas job), or the design, and recording how it ended
//! (succeeded, failed, cancelled, or interrupted by a shutdown).

use super::*;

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
pub fn solve_failure(e: SolveError, advice: Option<gaitd_core::sensitivity::Advice>) -> JobFailure {
    match e {
        SolveError::GaitAbsent { ref intervals, .. } => JobFailure::GaitAbsent {
            detail: e.to_string(),
            intervals: intervals.clone(),
            advice,
        },
        SolveError::Failed { .. } => JobFailure::Failed { detail: e.to_string() },
    }
}

impl Jobs {
    /// Runs a job [`Jobs::launch`] counted as waiting in the queue-depth
    /// gauge: it stops waiting once it has a worker or is stopped.
    pub(super) async fn run(&self, job: Arc<JobState>) {
        // A study waits for the studies' slot and computes on it alone,
        // beside the workers, so a design of many atlases never holds up a
        // gait answer (with `--jobs 1` it used to hold the one worker for
        // its whole run). A sweep's point waits for the sweeps' slot, then
        // for a worker; any other job for a worker.
        let class = Slot::of(&job.work, job.sweep.is_some());
        let slot = class.map(|s| match s {
            Slot::Study => &self.inner.study_permits,
            Slot::Sweep => &self.inner.sweep_permits,
        });
        let mut held_slot = match slot {
            None => None,
            Some(slot) => tokio::select! {
                p = slot.clone().acquire_owned() => p.ok(),
                _ = job.cancel.cancelled() => None,
                _ = job.shutdown.cancelled() => None,
            },
        };
        let permit = if slot.is_some() && held_slot.is_none() {
            None
        } else if matches!(class, Some(Slot::Study)) {
            held_slot.take()
        } else {
            tokio::select! {
                p = self.inner.permits.clone().acquire_owned() => p.ok(),
                _ = job.cancel.cancelled() => None,
                _ = job.shutdown.cancelled() => None,
            }
        };
        metrics::gauge!(metric::QUEUE_DEPTH).decrement(1.0);
        let outcome = match permit {
            None if job.cancel.is_cancelled() => Outcome::Cancelled,
            None => Outcome::Interrupted,
            // A permit and a cancel at once: the cancel has answered that the
            // job is cancelled, so it does not start.
            Some(_) if job.cancel.is_cancelled() => Outcome::Cancelled,
            Some(_permit) => {
                job.set_status(JobStatus::Running);
                job.set_current("starting");
                metrics::gauge!(metric::JOBS_RUNNING).increment(1.0);
                let timer = self.start_deadline(&job.deadline);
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

    pub(super) async fn finish(&self, job: &Arc<JobState>, outcome: Outcome) {
        // A cancel wins over a shutdown that came after it, on every path:
        // the job is not requeued to run again at the next start.
        let outcome = match outcome {
            Outcome::Interrupted if job.cancel.is_cancelled() => Outcome::Cancelled,
            other => other,
        };
        let mut progress = lock(&job.progress).clone();
        let (status, result, error, label) = match outcome {
            Outcome::Succeeded(id) => {
                progress.fraction = 1.0;
                progress.current = "done".into();
                (JobStatus::Succeeded, Some(id), None, "succeeded")
            }
            Outcome::AtlasReady => {
                progress.fraction = 1.0;
                progress.current = "done".into();
                (JobStatus::Succeeded, None, None, "succeeded")
            }
            Outcome::Failed(failure) => (JobStatus::Failed, None, Some(*failure), "failed"),
            Outcome::Cancelled => (JobStatus::Cancelled, None, None, "cancelled"),
            Outcome::Interrupted => (JobStatus::Queued, None, None, "interrupted"),
        };
        metrics::counter!(metric::JOBS_TOTAL, "outcome" => label).increment(1);
        tracing::info!(job = %job.id, outcome = label, "job finished");
        let saved = if job.lost.load(std::sync::atomic::Ordering::SeqCst) {
            // Another replica runs it now.
            Ok(())
        } else if status == JobStatus::Queued {
            let started = *lock(&job.status) == JobStatus::Running;
            if !started && self.owner().is_none() {
                // Never started: its row is queued already (a shutdown
                // with thousands of sweep points waiting writes none).
                Ok(())
            } else {
                self.inner.store.requeue_job(&job.id, self.owner(), started).await
            }
        } else {
            self.inner
                .store
                .end_job(&job.id, self.owner(), status, Some(&progress), result, error.as_ref())
                .await
        };
        if let Err(e) = saved {
            tracing::error!(job = %job.id, error = %e, "could not record the end of a job");
        }
        // Leave the in-memory maps before the state shows the end, so
        // that whoever sees the final status in memory or in the table
        // also sees the job gone from the maps.
        let key = Key::of_job(job);
        {
            let mut by_key = lock(&self.inner.by_key);
            if by_key.get(&key) == Some(&job.id) {
                by_key.remove(&key);
            }
        }
        lock(&self.inner.active).remove(&job.id);
        job.set_status(status);
        *lock(&job.progress) = progress;
        job.ended.cancel();
        if status != JobStatus::Succeeded {
            self.prune().await;
        }
    }

    /// Deletes abandoned models past the retention (at start and whenever
    /// a job ends without a result); a failure is logged, not fatal.
    pub(super) async fn prune(&self) {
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

    /// Atlas, then solve or follow (an atlas job is done with its atlas).
    pub(super) async fn execute(&self, job: &Arc<JobState>) -> Result<Outcome, StoreError> {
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
        if let Work::Design { design } = &job.work {
            return self.design(job, design).await;
        }
        if let Work::Map { map } = &job.work {
            return self.map(job, map).await;
        }
        if let Work::Gait { gait, speed } = job.work {
            // The gait's subspace first, the whole atlas after.
            if let Some(scope) = gaitd_core::scope_of(gait) {
                if let Some(outcome) = self.answer_targeted(job, model, gait, speed, scope).await? {
                    return Ok(outcome);
                }
            }
        }
        // The whole atlas, cached, stored, or computed now; another job
        // computing it meanwhile holds the model's lock, and this one then
        // takes its result (`Jobs::atlas_for`).
        let atlas = match self.atlas_for(job, model).await? {
            Ok(a) => a,
            Err(outcome) => return Ok(outcome),
        };
        match &job.work {
            // Done: the atlas is stored, whether or not a cancel came
            // meanwhile; its row of a sweep table is kept with it.
            Work::Atlas => {
                self.keep_summary(job, atlas).await?;
                Ok(Outcome::AtlasReady)
            }
            _ if job.cancel.is_cancelled() => Ok(Outcome::Cancelled),
            Work::Gait { gait, speed } => self.solve(job, atlas, *gait, *speed, true).await,
            Work::Locus { locus } => self.follow(job, model, atlas, locus).await,
            // Answered above.
            Work::Design { design } => self.design(job, design).await,
            Work::Map { map } => self.map(job, map).await,
        }
    }

    /// The orbit of `gait` at `speed` on the atlas, stored; linked to the
    /// stored atlas's branch it was solved on if `linked` (the atlas is
    /// the model's stored one).
    pub(super) async fn solve(
        &self,
        job: &Arc<JobState>,
        atlas: Arc<Atlas>,
        gait: Gait,
        speed: f64,
        linked: bool,
    ) -> Result<Outcome, StoreError> {
        job.set_current(format!("solving {gait} at speed {speed}"));
        let engine = self.inner.engine.clone();
        let start = Instant::now();
        // An absent gait comes with what would move its interval there.
        let solved = tokio::task::spawn_blocking(move || {
            let solved = engine.solve(&atlas, gait, speed);
            let advice = solved
                .is_err()
                .then(|| gaitd_core::sensitivity::advice(&atlas, gait, speed))
                .flatten();
            solved.map_err(|e| Box::new(solve_failure(e, advice)))
        })
        .await;
        metrics::histogram!(metric::SOLVE_SECONDS).record(start.elapsed().as_secs_f64());
        match solved {
            Ok(Ok(solutions)) => {
                let orbits: Vec<(Option<usize>, _)> = solutions
                    .into_iter()
                    .map(|s| (linked.then_some(s.branch), s.orbit))
                    .collect();
                let ids = self.inner.store.insert_solved(&job.model_id, speed, &orbits).await?;
                metrics::gauge!(metric::ORBITS_CACHED).set(self.inner.store.count_orbits().await? as f64);
                match ids.first() {
                    Some(&id) => Ok(Outcome::Succeeded(id)),
                    None => Ok(failed(JobFailure::Internal)),
                }
            }
            Ok(Err(failure)) => Ok(failed(*failure)),
            Err(join) => {
                tracing::error!(job = %job.id, error = %join, "solve panicked");
                Ok(failed(JobFailure::Internal))
            }
        }
    }

    /// The locus of a point of the atlas, stored; its progress fills what
    /// the atlas left of the job's.
    pub(super) async fn follow(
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

    /// The design a request asks for, reported in its terms and stored.
    pub(super) async fn design(&self, job: &Arc<JobState>, spec: &DesignSpec) -> Result<Outcome, StoreError> {
        // Cached meanwhile, by a job that finished after this one was
        // submitted or before a restart.
        if let Some(row) = self.inner.store.design(&job.model_id, spec).await? {
            return Ok(Outcome::Succeeded(row.id));
        }
        let asked = match spec.request(&job.params) {
            Ok(a) => a,
            Err(e) => return Ok(failed(JobFailure::Failed { detail: e.to_string() })),
        };
        job.set_current(format!("designing for {} at speed {}", spec.gait, spec.speed));
        let observer = JobObserver::whole(job);
        let request = spec.clone();
        let engine = self.inner.engine.clone();
        let start = Instant::now();
        let designed = tokio::task::spawn_blocking(move || {
            let outcome = engine.design(&asked, &observer)?;
            let report = gaitd_core::design::report(&outcome, &asked, request.robot.as_ref(), &request.free);
            Ok::<_, gaitd_core::design::DesignError>(report)
        })
        .await;
        metrics::histogram!(metric::DESIGN_SECONDS).record(start.elapsed().as_secs_f64());
        let stopped = job.cancel.is_cancelled() || job.shutdown.is_cancelled() || job.deadline.is_cancelled();
        match designed {
            Ok(Ok(Ok(report))) => {
                job.set_current("storing the design");
                let id = self.inner.store.insert_design(&job.model_id, spec, &report).await?;
                Ok(Outcome::Succeeded(id))
            }
            Ok(Err(_)) if stopped => Ok(self.stopped(job)),
            Ok(Ok(Err(detail))) => Ok(failed(JobFailure::Failed { detail })),
            Ok(Err(e)) => Ok(failed(JobFailure::Failed {
                detail: format!("the design could not be computed: {e}"),
            })),
            Err(join) => {
                tracing::error!(job = %job.id, error = %join, "design panicked");
                Ok(failed(JobFailure::Internal))
            }
        }
    }

    /// The existence map a request asks for, stored as JSON and CSV.
    pub(super) async fn map(
        &self,
        job: &Arc<JobState>,
        request: &gaitd_core::map::MapRequest,
    ) -> Result<Outcome, StoreError> {
        if let Some(row) = self.inner.store.map(&job.model_id, request).await? {
            return Ok(Outcome::Succeeded(row.id));
        }
        job.set_current("mapping");
        let observer = JobObserver::whole(job);
        let asked = request.clone();
        let start = Instant::now();
        let mapped = tokio::task::spawn_blocking(move || {
            gaitd_core::map::map(&asked, &observer).map(|m| (serde_json::to_value(&m), m.to_csv()))
        })
        .await;
        metrics::histogram!(metric::MAP_SECONDS).record(start.elapsed().as_secs_f64());
        match mapped {
            Ok(Ok((Ok(json), csv))) => {
                job.set_current("storing the map");
                let id = self.inner.store.insert_map(&job.model_id, request, &json, &csv).await?;
                Ok(Outcome::Succeeded(id))
            }
            Ok(Ok((Err(e), _))) => {
                tracing::error!(job = %job.id, error = %e, "a map could not be written as JSON");
                Ok(failed(JobFailure::Internal))
            }
            Ok(Err(gaitd_core::map::MapError::Cancelled)) => Ok(self.stopped(job)),
            Ok(Err(e)) => Ok(failed(JobFailure::Failed {
                detail: format!("the map could not be computed: {e}"),
            })),
            Err(join) => {
                tracing::error!(job = %job.id, error = %join, "map panicked");
                Ok(failed(JobFailure::Internal))
            }
        }
    }

    /// How a computation that saw `cancelled()` ended: cancelled, stopped
    /// by a shutdown, or over the time limit.
    pub(super) fn stopped(&self, job: &JobState) -> Outcome {
        if job.cancel.is_cancelled() {
            Outcome::Cancelled
        } else if job.shutdown.is_cancelled() {
            Outcome::Interrupted
        } else {
            self.timed_out()
        }
    }

    /// Cancels `deadline` once the job time limit has passed from now;
    /// abort the returned task when the computation ends first.
    pub(super) fn start_deadline(&self, deadline: &CancellationToken) -> tokio::task::JoinHandle<()> {
        let (deadline, limit) = (deadline.clone(), self.inner.config.time_limit);
        tokio::spawn(async move {
            tokio::time::sleep(limit).await;
            deadline.cancel();
        })
    }

    pub(super) fn timed_out(&self) -> Outcome {
        let limit = self.inner.config.time_limit;
        failed(JobFailure::Failed {
            detail: format!(
                "the computation took longer than the job time limit of {} s",
                limit.as_secs()
            ),
        })
    }
}
