//! Training jobs as callers see them: submit, inspect, cancel, watch. The
//! work itself happens in `crate::training`.

use super::input::{id, page, required, ListJobsInput, SubmitJobInput};
use super::{App, AppError, AppResult};
use crate::metrics::DeniedReason;
use crate::model::{JobRecord, JobState, Page};
use crate::store::JobListFilter;
use futures::Stream;
use std::sync::Arc;
use std::time::Duration;

/// Watchers re-read their job at least this often, even without a change
/// notice (another process's worker, a lease taken over).
const WATCH_POLL: Duration = Duration::from_millis(500);

impl App {
    pub async fn submit_job(&self, req: &SubmitJobInput) -> AppResult<JobRecord> {
        let spec = required("spec", req.spec.as_ref())?.parse("spec")?;
        // A bounded queue: past it, jobs would wait for hours or days.
        let queued = self.store.queued_job_count().await?;
        if queued >= self.limits.max_queued_jobs {
            return Err(AppError::Exhausted(
                DeniedReason::QueueFull,
                format!(
                    "the job queue is full ({queued} jobs waiting, at most {}); retry when some have run",
                    self.limits.max_queued_jobs
                ),
            ));
        }
        let job = self.store.create_job(&spec).await?;
        tracing::info!(job = job.id, ?spec, "job submitted");
        self.notify_job_change();
        Ok(job)
    }

    pub async fn get_job(&self, raw_id: i64) -> AppResult<JobRecord> {
        let jid = id("id", raw_id)?;
        self.store
            .get_job(jid)
            .await?
            .ok_or_else(|| AppError::not_found("job", jid))
    }

    pub async fn list_jobs(&self, req: &ListJobsInput) -> AppResult<Page<JobRecord>> {
        let (limit, before) = page(req.page_size, &req.page_token)?;
        let state = if req.state.is_empty() {
            None
        } else {
            Some(JobState::parse(&req.state).ok_or_else(|| {
                AppError::invalid(
                    "state",
                    format!(
                        "unknown job state `{}`; states: queued, running, succeeded, failed, canceled",
                        req.state
                    ),
                )
            })?)
        };
        let items = self
            .store
            .list_jobs(&JobListFilter { state }, before.unwrap_or(i64::MAX), limit)
            .await?;
        let next_page_token = match items.last() {
            Some(last) if items.len() as u32 == limit => last.id.to_string(),
            _ => String::new(),
        };
        Ok(Page { items, next_page_token })
    }

    pub async fn cancel_job(&self, raw_id: i64) -> AppResult<JobRecord> {
        let jid = id("id", raw_id)?;
        let job = self
            .store
            .request_cancel(jid)
            .await?
            .ok_or_else(|| AppError::not_found("job", jid))?;
        tracing::info!(job = jid, state = job.state.as_str(), "job cancel requested");
        self.notify_job_change();
        Ok(job)
    }

    /// The job now, then each time it changes, ending after its terminal state.
    pub async fn watch_job(
        self: &Arc<Self>,
        raw_id: i64,
    ) -> AppResult<impl Stream<Item = AppResult<JobRecord>> + Send + 'static> {
        let first = self.get_job(raw_id).await?;
        let permit = Arc::clone(&self.watch_streams).try_acquire_owned().map_err(|_| {
            AppError::Exhausted(
                DeniedReason::WatchStreamsFull,
                format!(
                    "too many open watch streams (at most {}); poll the job instead or retry later",
                    self.limits.max_watch_streams
                ),
            )
        })?;
        let watch = Watch {
            _permit: permit,
            app: Arc::clone(self),
            changes: self.job_changes.subscribe(),
            shutdown: self.shutting_down.subscribe(),
            previous: None,
            pending: Some(first),
        };
        Ok(futures::stream::unfold(Some(watch), |watch| async move {
            let mut w = watch?;
            if let Some(job) = w.pending.take() {
                return Some(w.emit(job));
            }
            let previous = w.previous.clone().expect("set by the first item");
            loop {
                // A change notice, or the poll interval: either way re-read.
                tokio::select! {
                    _ = tokio::time::timeout(WATCH_POLL, w.changes.changed()) => {}
                    _ = w.shutdown.wait_for(|s| *s) => {
                        return Some((Err(AppError::Unavailable("the server is shutting down; watch again".into())), None));
                    }
                }
                match w.app.get_job(previous.id).await {
                    Err(e) => return Some((Err(e), None)),
                    Ok(now) if now != previous => return Some(w.emit(now)),
                    Ok(_) => {}
                }
            }
        }))
    }
}

struct Watch {
    /// Held while the stream is open (`App::watch_streams`).
    _permit: tokio::sync::OwnedSemaphorePermit,
    app: Arc<App>,
    changes: tokio::sync::watch::Receiver<u64>,
    shutdown: tokio::sync::watch::Receiver<bool>,
    previous: Option<JobRecord>,
    pending: Option<JobRecord>,
}

impl Watch {
    /// Yield `job`; the stream ends after a terminal state.
    fn emit(mut self, job: JobRecord) -> (AppResult<JobRecord>, Option<Watch>) {
        let end = job.state.is_terminal();
        self.previous = Some(job.clone());
        (Ok(job), if end { None } else { Some(self) })
    }
}
