//! The application layer: every operation of the service, once. Transports
//! (`grpc`, `rest`) only translate requests into the `input` types and the
//! answers and errors back.

mod chunks;
mod details;
pub mod error;
mod export;
mod import;
pub mod input;
mod jobs;
mod library;
mod planner;
mod saturation;
pub mod serving;

pub use error::{AppError, AppResult};
pub use export::{ExportChunk, ExportTotals};
pub use library::{ImportSummary, LookupAnswer};
pub use planner::{world_course, PlanAnswer, PlannedTurnAnswer, TrajectoryPoint};

use crate::auth::Authority;
use crate::index::StateIndex;
use crate::limits::Limits;
use crate::metrics::Metrics;
use crate::store::Store;
use std::sync::Arc;
use swoop_core::vehicle::Vehicle;
use tokio::sync::{watch, Mutex, Semaphore};

/// Shared state of the running service.
pub struct App {
    pub store: Store,
    /// The hot-path index; readers never lock (see `index`).
    pub index: StateIndex,
    /// Held by whoever writes maneuvers, from the store write through the
    /// index update, so the index sees writes in the store's order (an
    /// import's commit holds it in a task of its own: `import`).
    pub library_writes: Arc<Mutex<()>>,
    pub metrics: Arc<Metrics>,
    /// Bumped whenever any job changes, so watchers re-read it.
    pub job_changes: watch::Sender<u64>,
    /// The airframe plans and training use.
    pub vehicle: Vehicle,
    pub started: std::time::Instant,
    /// Set when the server begins a graceful shutdown: open watch streams
    /// end, so in-flight requests can finish.
    pub shutting_down: watch::Sender<bool>,
    /// The API keys and the check every request goes through.
    pub authority: Authority,
    pub limits: Arc<Limits>,
    /// One permit per request being handled, over both transports; a request
    /// that finds none is shed at once.
    pub admission: Arc<Semaphore>,
    /// One permit per open job watch stream.
    pub watch_streams: Arc<Semaphore>,
    /// CPU work of requests (batch lookups, plans) runs on the blocking pool
    /// with one of these held: at most one task per core at a time.
    pub cpu_slots: Arc<Semaphore>,
    /// Voxels of plans in flight, in units of `PLAN_VOXELS_PER_PERMIT`.
    pub plan_voxels: Arc<Semaphore>,
    /// How far behind the runtime runs (measured in the background).
    pub saturation: Arc<saturation::Saturation>,
    /// Labels and primitives answers name (the index holds neither).
    pub details: details::Details,
    /// When a vehicle last asked (a lookup or a plan): training steps aside while they do.
    pub serving: Arc<serving::ServingActivity>,
}

/// The granularity of `App::plan_voxels`.
pub const PLAN_VOXELS_PER_PERMIT: u64 = 10_000;

/// The size of `App::plan_voxels` in permits; a plan asks for at most this.
pub fn plan_budget_permits(limits: &Limits) -> u32 {
    (limits.max_plan_voxels_in_flight / PLAN_VOXELS_PER_PERMIT).clamp(1, u32::MAX as u64 >> 4) as u32
}

/// Returns the heap pages freed after an index build (the rows it was
/// built from) to the system, so the server's resident memory is the
/// index's, not the peak of loading or importing it.
pub(crate) fn give_back_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases free memory held by glibc's allocator;
    // it takes no pointers and is safe to call at any time.
    unsafe {
        libc::malloc_trim(0);
    }
}

impl App {
    /// Build the service over an opened store: load the index from it.
    pub async fn new(store: Store, metrics: Arc<Metrics>, authority: Authority, limits: Limits) -> AppResult<Arc<App>> {
        let started = std::time::Instant::now();
        let all = store.load_for_index().await?;
        let loaded_s = started.elapsed().as_secs_f64();
        let index = StateIndex::from_loaded(all);
        give_back_freed_memory();
        tracing::info!(
            maneuvers = index.maneuver_count(),
            primitives = index.primitive_count(),
            loaded_s,
            built_s = started.elapsed().as_secs_f64() - loaded_s,
            "state index loaded from the store"
        );
        let saturation = Arc::new(saturation::Saturation::default());
        saturation.monitor();
        Ok(Arc::new(App {
            saturation,
            store,
            index,
            library_writes: Arc::new(Mutex::new(())),
            metrics,
            job_changes: watch::channel(0).0,
            vehicle: Vehicle::fpv250(),
            started: std::time::Instant::now(),
            shutting_down: watch::channel(false).0,
            authority,
            admission: Arc::new(Semaphore::new(limits.max_concurrent_requests.max(1))),
            watch_streams: Arc::new(Semaphore::new(limits.max_watch_streams.max(1))),
            cpu_slots: Arc::new(Semaphore::new(
                std::thread::available_parallelism().map_or(2, |n| n.get()),
            )),
            plan_voxels: Arc::new(Semaphore::new(plan_budget_permits(&limits) as usize)),
            limits: Arc::new(limits),
            details: details::Details::default(),
            serving: Arc::new(serving::ServingActivity::new()),
        }))
    }

    pub fn begin_shutdown(&self) {
        let _ = self.shutting_down.send(true);
    }

    /// A place among the requests being handled, or `Overloaded` at once:
    /// shedding instead of queueing keeps the admitted requests' latency
    /// bounded. Three tests: the runtime runs less than `max_queue_wait`
    /// behind and the request did not wait longer since it `arrived` (the
    /// server's threads are all busy: the queue is the runtime's or the
    /// connection's, unseen by a count), and fewer than
    /// `max_concurrent_requests` are being handled (handlers that await).
    pub fn admit(&self, arrived: Option<std::time::Instant>) -> AppResult<tokio::sync::OwnedSemaphorePermit> {
        let lag = self.saturation.lag();
        if lag > self.limits.max_queue_wait {
            return Err(AppError::Overloaded(format!(
                "the server is saturated: its threads run {} ms behind (at most {} ms); retry shortly",
                lag.as_millis(),
                self.limits.max_queue_wait.as_millis()
            )));
        }
        if let Some(waited) = arrived.map(|t| t.elapsed()) {
            if waited > self.limits.max_queue_wait {
                return Err(AppError::Overloaded(format!(
                    "the server is saturated: this request waited {} ms for a thread (at most {} ms); retry shortly",
                    waited.as_millis(),
                    self.limits.max_queue_wait.as_millis()
                )));
            }
        }
        Arc::clone(&self.admission).try_acquire_owned().map_err(|_| {
            AppError::Overloaded(format!(
                "the server is at its limit of {} requests in flight; retry shortly",
                self.limits.max_concurrent_requests
            ))
        })
    }

    /// Run CPU work of a request on the blocking pool, one task per core at
    /// a time, so the async threads stay free for health checks and lookups.
    pub async fn on_cpu<T: Send + 'static>(&self, work: impl FnOnce() -> T + Send + 'static) -> AppResult<T> {
        let _slot = Arc::clone(&self.cpu_slots)
            .acquire_owned()
            .await
            .map_err(|_| AppError::Unavailable("the server is shutting down".into()))?;
        tokio::task::spawn_blocking(work)
            .await
            .map_err(|e| AppError::Internal(format!("request task: {e}")))
    }

    pub fn notify_job_change(&self) {
        self.job_changes.send_modify(|n| *n = n.wrapping_add(1));
    }
}
