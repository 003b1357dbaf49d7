//! The application layer: every operation of the service, once. Transports
//! (`grpc`, `rest`) only translate requests into the `input` types and the
//! answers and errors back.

pub mod error;
pub mod input;
mod jobs;
mod library;
mod planner;

pub use error::{AppError, AppResult};
pub use library::LookupAnswer;
pub use planner::{world_course, PlanAnswer, PlannedTurnAnswer, TrajectoryPoint};

use crate::index::StateIndex;
use crate::metrics::Metrics;
use crate::store::Store;
use std::sync::Arc;
use swoop_core::vehicle::Vehicle;
use tokio::sync::{watch, Mutex};

/// Shared state of the running service.
pub struct App {
    pub store: Store,
    /// The hot-path index; readers never lock (see `index`).
    pub index: StateIndex,
    /// Held by whoever writes maneuvers, from the store write through the
    /// index update, so the index sees writes in the store's order.
    pub library_writes: Mutex<()>,
    pub metrics: Arc<Metrics>,
    /// Bumped whenever any job changes, so watchers re-read it.
    pub job_changes: watch::Sender<u64>,
    /// The airframe plans and training use.
    pub vehicle: Vehicle,
    pub started: std::time::Instant,
    /// Set when the server begins a graceful shutdown: open watch streams
    /// end, so in-flight requests can finish.
    pub shutting_down: watch::Sender<bool>,
}

impl App {
    /// Build the service over an opened store: load the index from it.
    pub async fn new(store: Store, metrics: Arc<Metrics>) -> AppResult<Arc<App>> {
        let all = store.load_all().await?;
        tracing::info!(maneuvers = all.len(), "state index loaded from the store");
        Ok(Arc::new(App {
            store,
            index: StateIndex::from_maneuvers(all),
            library_writes: Mutex::new(()),
            metrics,
            job_changes: watch::channel(0).0,
            vehicle: Vehicle::fpv250(),
            started: std::time::Instant::now(),
            shutting_down: watch::channel(false).0,
        }))
    }

    pub fn begin_shutdown(&self) {
        let _ = self.shutting_down.send(true);
    }

    pub fn notify_job_change(&self) {
        self.job_changes.send_modify(|n| *n = n.wrapping_add(1));
    }
}
