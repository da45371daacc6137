//! Design sweeps on the runner: the atlases of many models around a base
//! model, each point an atlas job, summarised as one table
//! ([`gaitd_core::sweep::SweepRow`] per model).
//!
//! A sweep is recorded once per request (its key: the base model and the
//! normalised request), with its points in order. Each point whose
//! model's row is not kept yet gets an atlas job marked with the sweep:
//! on the shared queue any replica claims it, in-process the runner runs
//! it. Sweep points do not count in [`JobsConfig::max_pending`]; they have
//! their own bound ([`MAX_PENDING_SWEEP_POINTS`]), one slot per replica
//! (taken before a worker, as studies take theirs), and wait behind every
//! other job, so that a sweep of thousands of models never holds up a gait
//! answer by more than one atlas. An atlas job ends by keeping its
//! model's row ([`Jobs::keep_summary`]), which every later sweep reuses.
//! The same request again queues the points that have no row and no job
//! in flight (cancelled ones, say), and shows the rest.

use super::*;
use crate::store::{SweepJob, SweepPointRow};
use gaitd_core::sweep::SweepRow;

/// Most sweep points queued or running at once (two sweeps of the most
/// points each); a sweep that would take them past it is refused
/// ([`SubmitError::SweepsFull`]).
pub const MAX_PENDING_SWEEP_POINTS: usize = 2 * gaitd_core::sweep::MAX_POINTS;

/// Where a point of a sweep is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PointStatus {
    Queued,
    Running,
    /// Its row is in the table.
    Succeeded,
    /// Its atlas failed; the row says why.
    Failed,
    Cancelled,
    /// No job computes it (its row was kept for an older atlas version):
    /// the same request again queues it.
    NotQueued,
}

/// One point of a sweep.
#[derive(Clone, Debug)]
pub struct SweepPoint {
    pub position: usize,
    pub model_id: String,
    pub params: ModelParams,
    pub status: PointStatus,
    /// The job computing its atlas, if one was queued.
    pub job_id: Option<String>,
    /// Its job's progress (1 once it has a row or failed).
    pub fraction: f64,
    /// Its row of the table: the atlas's summary, or why it failed.
    pub row: Option<SweepRow>,
}

/// A sweep and its points.
#[derive(Clone, Debug)]
pub struct SweepView {
    pub id: String,
    /// The base model.
    pub model_id: String,
    /// The request as normalised.
    pub request: serde_json::Value,
    pub created_at: String,
    pub points: Vec<SweepPoint>,
}

impl SweepView {
    /// Points per status.
    pub fn count(&self, status: PointStatus) -> usize {
        self.points.iter().filter(|p| p.status == status).count()
    }

    /// The share of the sweep done: finished points count whole, running
    /// ones by their progress.
    pub fn fraction(&self) -> f64 {
        let n = self.points.len().max(1) as f64;
        self.points.iter().map(|p| p.fraction).sum::<f64>() / n
    }

    /// Whether any point is queued or running.
    pub fn in_flight(&self) -> bool {
        self.points
            .iter()
            .any(|p| matches!(p.status, PointStatus::Queued | PointStatus::Running))
    }

    /// The table of the points finished so far, as CSV
    /// ([`gaitd_core::sweep::csv_of`]).
    pub fn csv(&self) -> String {
        gaitd_core::sweep::csv_of(
            self.points
                .iter()
                .filter_map(|p| p.row.as_ref().map(|r| (p.position, r))),
        )
    }
}

/// What a failed atlas job says in its point's row.
fn failure_text(failure: Option<&JobFailure>) -> String {
    match failure {
        Some(JobFailure::Failed { detail }) | Some(JobFailure::GaitAbsent { detail, .. }) => detail.clone(),
        Some(JobFailure::InvalidModel { field, allowed, .. }) => format!("`{field}` must be {allowed}"),
        Some(JobFailure::Interrupted { attempts }) => {
            format!("the server was stopped {attempts} times while it computed this atlas")
        }
        Some(JobFailure::UnknownPoint { label, .. }) => format!("no bifurcation point {label}"),
        Some(JobFailure::Internal) | None => "a failure of the server (logged)".to_string(),
    }
}

/// The key of a sweep: the SHA-256 of its base model's id and its points'
/// model ids in order, in hex (requests that name the same models the
/// same way, by a grid or a list, are one sweep).
fn sweep_key(base: &ModelParams, points: &[ModelParams]) -> String {
    let mut text = format!("sweep|{}", crate::store::model_id(base));
    for p in points {
        text.push('|');
        text.push_str(&crate::store::model_id(p));
    }
    shared::hex_sha256(&text)
}

impl Jobs {
    /// Sweep points queued or running now.
    async fn sweep_points_pending(&self) -> Result<usize, StoreError> {
        if self.inner.queue.is_some() {
            return Ok(self.inner.store.queue_counts().await?.sweeps);
        }
        Ok(lock(&self.inner.active).values().filter(|j| j.sweep.is_some()).count())
    }

    /// The sweep over `points` around `base` (`request` is what the client
    /// asked, normalised): the one recorded before for the same request,
    /// or a new one; either way each point with no row and no job in
    /// flight is queued. Returns the sweep and whether it is new.
    pub async fn submit_sweep(
        &self,
        base: &ModelParams,
        request: &serde_json::Value,
        points: &[ModelParams],
    ) -> Result<(SweepView, bool), SubmitError> {
        let store = &self.inner.store;
        // Serialises sweeps with the other submissions of this replica,
        // so that identical points find each other's jobs.
        let _guard = self.inner.submit.lock().await;
        let key = sweep_key(base, points);
        let pending = self.sweep_points_pending().await?;
        let refuse = |asked: usize| SubmitError::SweepsFull {
            pending,
            asked,
            limit: MAX_PENDING_SWEEP_POINTS,
        };
        // A new sweep is checked against the bound before it is recorded
        // (all its points may need a job); one recorded before, by what
        // it still needs.
        let id = uuid::Uuid::new_v4().simple().to_string();
        let known = store.sweep_id_by_key(&key).await?;
        if known.is_none() && pending + points.len() > MAX_PENDING_SWEEP_POINTS {
            return Err(refuse(points.len()));
        }
        let (id, new) = match known {
            Some(id) => (id, false),
            None => store.insert_sweep(&id, &key, base, request, points).await?,
        };
        let rows = store.sweep_points(&id).await?;
        let needs: Vec<&SweepPointRow> = rows
            .iter()
            .filter(|p| p.summary.is_none() && p.job.as_ref().map_or(true, |j| j.status.is_finished()))
            .collect();
        if !new && pending + needs.len() > MAX_PENDING_SWEEP_POINTS {
            return Err(refuse(needs.len()));
        }
        if !needs.is_empty() {
            self.queue_points(&id, &needs).await?;
        }
        let view = self
            .sweep(&id)
            .await?
            .ok_or_else(|| crate::store::StoreError::Corrupt {
                table: "sweeps",
                detail: "a sweep just recorded cannot be read back".into(),
            })?;
        Ok((view, new))
    }

    /// Queues the atlas jobs of `points` of sweep `sweep_id`. In-process, a
    /// point whose model has a sweep job in flight joins it; on the shared
    /// queue the store finds it by its key.
    async fn queue_points(&self, sweep_id: &str, points: &[&SweepPointRow]) -> Result<(), StoreError> {
        let store = &self.inner.store;
        let shared = self.inner.queue.is_some();
        let mut jobs: Vec<SweepJob> = Vec::with_capacity(points.len());
        let mut joins: Vec<(usize, String)> = Vec::new();
        let mut new_here: HashMap<String, String> = HashMap::new();
        for p in points {
            let key = Key::SweepAtlas {
                model_id: p.model_id.clone(),
            };
            if !shared {
                let in_flight = lock(&self.inner.by_key).get(&key).cloned().filter(|id| {
                    lock(&self.inner.active)
                        .get(id)
                        .is_some_and(|j| !j.cancel.is_cancelled())
                });
                if let Some(id) = in_flight.or_else(|| new_here.get(&p.model_id).cloned()) {
                    joins.push((p.position, id));
                    continue;
                }
            }
            let id = uuid::Uuid::new_v4().simple().to_string();
            new_here.insert(p.model_id.clone(), id.clone());
            jobs.push(SweepJob {
                position: p.position,
                id,
                params: p.params,
                key: shared.then(|| shared::dedup_key(key)),
            });
        }
        let queued = store.queue_sweep_jobs(sweep_id, &jobs).await?;
        store.link_sweep_points(sweep_id, &joins).await?;
        if shared {
            self.inner.wake.notify_one();
            self.recount().await;
            return Ok(());
        }
        let params: HashMap<&str, ModelParams> = jobs.iter().map(|j| (j.id.as_str(), j.params)).collect();
        for (_, id, inserted) in queued {
            if !inserted {
                continue;
            }
            let Some(&p) = params.get(id.as_str()) else {
                continue;
            };
            let job = self.state(
                id,
                crate::store::model_id(&p),
                p,
                Work::Atlas,
                Some(sweep_id.to_string()),
                now(),
            );
            self.launch(job);
        }
        Ok(())
    }

    /// A sweep and where each of its points is (`None` if there is no
    /// such sweep).
    pub async fn sweep(&self, id: &str) -> Result<Option<SweepView>, StoreError> {
        let store = &self.inner.store;
        let Some(record) = store.sweep(id).await? else {
            return Ok(None);
        };
        let rows = store.sweep_points(id).await?;
        let points = rows
            .into_iter()
            .map(|p| {
                // A job this replica runs shows its live progress.
                let live = p
                    .job
                    .as_ref()
                    .and_then(|j| lock(&self.inner.active).get(&j.id).map(|s| s.view()));
                let (status, fraction, row) = match (&p.summary, &p.job) {
                    (Some(row), _) => (PointStatus::Succeeded, 1.0, Some(row.clone())),
                    (None, None) => (PointStatus::NotQueued, 0.0, None),
                    (None, Some(job)) => {
                        let status = live.as_ref().map_or(job.status, |v| v.status);
                        let progress = live
                            .as_ref()
                            .map(|v| v.progress.fraction)
                            .or(job.progress.as_ref().map(|p| p.fraction))
                            .unwrap_or(0.0);
                        match status {
                            JobStatus::Queued => (PointStatus::Queued, 0.0, None),
                            JobStatus::Running => (PointStatus::Running, progress.clamp(0.0, 1.0), None),
                            JobStatus::Cancelled => (PointStatus::Cancelled, 0.0, None),
                            JobStatus::Failed => (
                                PointStatus::Failed,
                                1.0,
                                Some(SweepRow::failed(&p.params, failure_text(job.error.as_ref()))),
                            ),
                            // Kept for an older atlas version only.
                            JobStatus::Succeeded => (PointStatus::NotQueued, 0.0, None),
                        }
                    }
                };
                SweepPoint {
                    position: p.position,
                    model_id: p.model_id,
                    params: p.params,
                    status,
                    job_id: p.job.map(|j| j.id),
                    fraction,
                    row,
                }
            })
            .collect();
        Ok(Some(SweepView {
            id: record.id,
            model_id: record.model_id,
            request: record.request,
            created_at: record.created_at,
            points,
        }))
    }

    /// Cancels every point of the sweep still queued or running (a point
    /// that another sweep shares is cancelled for both); returns the sweep
    /// after (`None` if there is no such sweep).
    pub async fn cancel_sweep(&self, id: &str) -> Result<Option<SweepView>, StoreError> {
        let Some(view) = self.sweep(id).await? else {
            return Ok(None);
        };
        for p in &view.points {
            if let (Some(job), PointStatus::Queued | PointStatus::Running) = (&p.job_id, p.status) {
                self.cancel(job).await?;
            }
        }
        self.sweep(id).await
    }

    /// Keeps the model's row of a sweep table from its atlas, unless it is
    /// kept already.
    pub(super) async fn keep_summary(&self, job: &Arc<JobState>, atlas: Arc<Atlas>) -> Result<(), StoreError> {
        let store = &self.inner.store;
        if store.has_model_summary(&job.model_id).await? {
            return Ok(());
        }
        job.set_current("summarising the atlas");
        let params = job.params;
        match tokio::task::spawn_blocking(move || SweepRow::of(&params, &atlas)).await {
            Ok(row) => store.put_model_summary(&job.model_id, &row).await,
            Err(join) => {
                tracing::error!(job = %job.id, error = %join, "summarising an atlas panicked");
                Ok(())
            }
        }
    }
}
