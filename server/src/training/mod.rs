//! Training workers: a bounded number of async tasks that claim jobs from
//! the store's queue and run `core::learning` for them on blocking threads
//! (never on the async runtime), one maneuver at a time, each result written
//! with the job's progress in one transaction.

mod set;
mod worker;

pub use worker::{spawn_workers, WorkerConfig, Workers};
